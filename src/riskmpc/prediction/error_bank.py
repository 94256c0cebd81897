"""Online record of a neighbour's q-step prediction errors w^(q) (paper Sec. II-A).

At step k agent i observes z_j(k|k) and compares it with what it predicted for step k at the
previous T steps: w^(q) = z_j(k|k) - z_j(k|k-q), q = 1..T. The most recent N_s samples per q
form the empirical distribution behind the DR-CVaR constraint for horizon step l = q.
"""

from __future__ import annotations

import operator
from typing import SupportsIndex, cast

import numpy as np

from riskmpc.types import FloatArray

__all__ = ["ErrorBank"]


def _positive_int(value: object, name: str, meaning: str) -> int:
    if isinstance(value, bool):
        raise ValueError(f"{name} ({meaning}) must be an integer >= 1, got {value!r}")
    try:
        number = operator.index(cast(SupportsIndex, value))  # raises TypeError if not an int
    except TypeError:
        raise ValueError(f"{name} ({meaning}) must be an integer >= 1, got {value!r}") from None
    if number < 1:
        raise ValueError(f"{name} ({meaning}) must be an integer >= 1, got {number}")
    return number


class ErrorBank:
    """The most recent N_s prediction errors for each q = 1..T, for ONE neighbour.

    Kept in one fixed array, each row oldest first, so that an update and `as_arrays` cost a
    few array operations whatever T and N_s are: an agent keeps a bank per neighbour.

    Args:
        horizon: Number of horizon steps T >= 1 (errors are kept for q = 1..T).
        n_samples: Samples kept per q, N_s >= 1; older ones are evicted first.
    """

    def __init__(self, horizon: int, n_samples: int) -> None:
        self._horizon = T = _positive_int(horizon, "horizon", "horizon steps T")
        self._n_samples = n = _positive_int(n_samples, "n_samples", "samples per step N_s")
        self._errors = np.zeros((T, n, 3))
        self._count = np.zeros(T, dtype=np.int64)  # samples held per q (zeros beyond them)
        # The predictions made at the last T steps, in slot step % T (valid where made_at says).
        self._predictions = np.zeros((T, T + 1, 3))
        self._made_at = np.full(T, np.iinfo(np.int64).min, dtype=np.int64)
        self._q = np.arange(1, T + 1)
        self._last_step: int | None = None
        self._last_errors = np.full((T, 3), np.nan)

    @property
    def horizon(self) -> int:
        """Number of horizon steps T."""
        return self._horizon

    @property
    def n_samples(self) -> int:
        """Maximum number of samples N_s kept per q."""
        return self._n_samples

    def update(
        self, step: int, observed_position: FloatArray, prediction: FloatArray | None
    ) -> None:
        """Record the errors observed at `step`, then store the prediction made at `step`.

        For every q = 1..T whose prediction from step k-q is stored, appends
        observed_position - prediction_{k-q}[q] to the q-th buffer. A skipped step just
        yields fewer errors later.

        Args:
            step: Current control step k; must exceed the previous update's step.
            observed_position: Observed position z_j(k|k), shape (3,), metres.
            prediction: Prediction made now, rows z_j(k+l|k) for l = 0..T, shape (T+1, 3);
                None stores nothing (a stand-in prediction that should not teach the bank,
                e.g. the distributed setting's guess before the first plan arrives).

        Raises:
            ValueError: On a non-increasing step or wrongly shaped / non-finite arrays.
        """
        if isinstance(step, bool):
            raise ValueError(f"step must be an integer control step, got {step!r}")
        try:
            k = operator.index(step)
        except TypeError:
            raise ValueError(f"step must be an integer control step, got {step!r}") from None
        if self._last_step is not None and k <= self._last_step:
            raise ValueError(
                f"step must increase strictly between updates: got {k} after {self._last_step}"
            )
        observed = np.array(observed_position, dtype=np.float64)
        if observed.shape != (3,) or not np.all(np.isfinite(observed)):
            raise ValueError(
                f"observed_position must be a finite array of shape (3,), got shape "
                f"{observed.shape}"
            )
        predicted = None if prediction is None else np.array(prediction, dtype=np.float64)
        if predicted is not None and (
            predicted.shape != (self._horizon + 1, 3) or not np.all(np.isfinite(predicted))
        ):
            raise ValueError(
                f"prediction must be a finite array of shape ({self._horizon + 1}, 3) "
                f"(rows l = 0..T), got shape {predicted.shape}"
            )

        T, q = self._horizon, self._q
        slots = (k - q) % T
        made = self._made_at[slots] == k - q  # a prediction from step k - q is held
        rows = q[made] - 1
        errors = observed - self._predictions[slots[made], q[made]]
        # Each row holds its samples oldest first: a full row moves up one slot to make room.
        full = rows[self._count[rows] == self._n_samples]
        self._errors[full, :-1] = self._errors[full, 1:]
        self._count[rows] = np.minimum(self._count[rows] + 1, self._n_samples)
        self._errors[rows, self._count[rows] - 1] = errors
        self._last_errors = np.full((T, 3), np.nan)
        self._last_errors[rows] = errors

        if predicted is not None:
            self._predictions[k % T] = predicted
            self._made_at[k % T] = k
        self._last_step = k

    def samples(self, q: int) -> FloatArray:
        """The stored q-step errors w^(q), oldest first.

        Args:
            q: Prediction distance in steps, 1 <= q <= T.

        Returns:
            Array of shape (n, 3), metres, with n <= N_s (n = 0 before any exist).
        """
        if (
            isinstance(q, bool)
            or not isinstance(q, int | np.integer)
            or not 1 <= q <= self._horizon
        ):
            raise ValueError(f"q must be an integer in 1..{self._horizon}, got {q!r}")
        return self._errors[q - 1, : self._count[q - 1]].copy()

    def as_arrays(self) -> tuple[FloatArray, FloatArray]:
        """All samples as fixed-size arrays, ready to be passed as NLP parameters.

        Row q-1 holds the samples of w^(q), oldest first, zero-padded after the n available
        ones, with weight 1/n on each available slot and 0 on padding. Warm-up rule (ours):
        with fewer than N_s samples the empirical distribution uses the ones there are; a row
        of zero weights (none yet) tells the controller to impose the deterministic constraint.

        Returns:
            samples of shape (T, N_s, 3), metres, and weights of shape (T, N_s); each
            weight row sums to 1, or to 0 when no sample exists for that q.
        """
        used = np.arange(self._n_samples) < self._count[:, None]
        weights = used / np.maximum(self._count, 1)[:, None]
        return self._errors.copy(), weights

    @property
    def last_errors(self) -> FloatArray:
        """Errors recorded in the most recent update, shape (T, 3), NaN where none (copy)."""
        return self._last_errors.copy()
