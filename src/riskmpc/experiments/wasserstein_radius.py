"""How large must the Wasserstein radius theta be for the guarantee? Measured from a run.

The paper's promise needs the real error distribution P at step l inside the type-1 Wasserstein
ball of radius theta around the N_s errors of the bank. Mohajerin Esfahani & Kuhn (2018,
Thm. 3.4) give a radius eps_N(beta) that holds with confidence 1 - beta for light-tailed P,
eps_N(beta) = (log(c1/beta) / (c2 N))^(1/max(m, 2)) for N >= log(c1/beta)/c2 (m = 3 here), with
constants c1, c2 that depend on P's tail and that the theorem does not give, so it cannot be
evaluated from the data. What can be measured is the radius it bounds from above. Take, for one
(agent, neighbour, l), the distribution P_l of every l-step error of the run (the audit's
`errors`) as the truth:

- the *i.i.d. radius*, the (1 - beta) quantile of W1(P_l, P_hat_N) over N = N_s errors drawn
  i.i.d. from P_l: the smallest radius that would contain P_l with confidence 1 - beta if the
  errors were i.i.d., so eps_N(beta) >= it for any such P;
- the *bank radius*, W1(P_l, bank_k) for the banks the controller really used (the audit's
  `samples` of every period whose bank is full), whose errors are recent and correlated.

Both are put beside the theta in force (the audit's `theta`).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np
import pandas as pd

from riskmpc.records.run_dir import load_audit, load_summary
from riskmpc.risk import wasserstein1

__all__ = ["error_distributions", "radius_rows", "radius_table"]

DEFAULT_BETA = 0.05
DEFAULT_DRAWS = 200


def error_distributions(run_dir: str | os.PathLike[str]) -> list[dict]:
    """Every (agent, neighbour, l) of a run with its errors over the run and its full banks.

    Returns:
        One dict per (agent, neighbour, l): agent, neighbour, l, errors (M, 3) [m] (every
        l-step error recorded, in time order), banks (K', N_s, 3) [m] (the bank of each period
        that held N_s equally weighted samples), theta (K',) [m] (theta used with each bank).

    Raises:
        FileNotFoundError: the run has no audit record (`riskmpc run --no-audit`).
    """
    run = Path(run_dir)
    agents = [a["id"] for a in load_summary(run)["scenario"]["agents"]]
    found = []
    for agent in agents:
        audit = load_audit(run, agent)
        errors, samples, weights = audit["errors"], audit["samples"], audit["weights"]
        slots = audit.get("slot_neighbour")
        if slots is None:  # format 3: slot n was neighbour n
            slots = np.broadcast_to(np.arange(errors.shape[1]), errors.shape[:2])
        n_s, horizon = samples.shape[3], samples.shape[2]
        for index, neighbour in enumerate(audit["neighbour_ids"]):
            k, s = np.nonzero(slots == index)  # the periods and slots of this neighbour's data
            for l in range(1, horizon + 1):
                stream = errors[k, s, l - 1]
                stream = stream[np.all(np.isfinite(stream), axis=1)]
                full = np.all(np.abs(weights[k, s, l - 1] - 1.0 / n_s) < 1e-12, axis=1)
                found.append(
                    {
                        "agent": agent,
                        "neighbour": str(neighbour),
                        "l": l,
                        "errors": stream,
                        "banks": samples[k[full], s[full], l - 1],
                        "theta": audit["theta"][k[full], s[full], l - 1],
                    }
                )
    return found


def _iid_quantile(errors: np.ndarray, n_s: int, beta: float, draws: int, rng) -> float:
    """(1 - beta) quantile of W1(P, P_hat) over P_hat of n_s i.i.d. draws from P (the errors)."""
    distances = [
        wasserstein1(errors[rng.integers(len(errors), size=n_s)], errors) for _ in range(draws)
    ]
    return float(np.quantile(distances, 1.0 - beta))


def radius_table(
    run_dirs: Iterable[str | os.PathLike[str]],
    beta: float = DEFAULT_BETA,
    draws: int = DEFAULT_DRAWS,
    seed: int = 0,
    progress: Callable[[int, int], None] | None = None,
) -> pd.DataFrame:
    """`radius_rows` over every (agent, neighbour, l) of the runs (`error_distributions`)."""
    cases = [case for run in run_dirs for case in error_distributions(run)]
    return radius_rows(cases, beta, draws, seed, progress)


def radius_rows(
    cases: list[dict],
    beta: float = DEFAULT_BETA,
    draws: int = DEFAULT_DRAWS,
    seed: int = 0,
    progress: Callable[[int, int], None] | None = None,
) -> pd.DataFrame:
    """The radius the guarantee needs at each step l, beside the theta in force.

    Args:
        cases: As `error_distributions` returns them (errors, banks, theta and l are read).
        beta: 1 - confidence of the radius, in (0, 1).
        draws: i.i.d. draws of a bank per case for the quantile.
        seed: Seed of the draws.
        progress: Called with (done, total) after each case, or None.

    Returns:
        One row per l: l, n_s, pairs (cases with a full bank and more than N_s errors),
        errors_median (errors per case), iid_radius_m (median over the cases of the i.i.d.
        radius) and iid_radius_max_m, bank_radius_m (the 1 - beta quantile of W1(P_l, bank_k)
        over every full bank of every case) and bank_radius_median_m, theta_m (median theta
        in force with those banks) [m].
    """
    if not 0.0 < beta < 1.0:
        raise ValueError(f"beta must lie in (0, 1), got {beta}")
    if draws < 1:
        raise ValueError(f"draws must be >= 1, got {draws}")
    rng = np.random.default_rng(seed)
    rows: dict[int, dict[str, list]] = {}
    for done, case in enumerate(cases, start=1):
        banks, errors = case["banks"], case["errors"]
        if len(banks) and len(errors) > banks.shape[1]:
            row = rows.setdefault(case["l"], {"n_s": [], "m": [], "iid": [], "bank": [], "th": []})
            row["n_s"].append(banks.shape[1])
            row["m"].append(len(errors))
            row["iid"].append(_iid_quantile(errors, banks.shape[1], beta, draws, rng))
            row["bank"].extend(wasserstein1(bank, errors) for bank in banks)
            row["th"].extend(case["theta"])
        if progress is not None:
            progress(done, len(cases))
    if not rows:
        raise ValueError("no neighbour with a full error bank and more than N_s errors")
    return pd.DataFrame(
        [
            {
                "l": l,
                "n_s": int(np.max(r["n_s"])),
                "pairs": len(r["iid"]),
                "errors_median": float(np.median(r["m"])),
                "iid_radius_m": float(np.median(r["iid"])),
                "iid_radius_max_m": float(np.max(r["iid"])),
                "bank_radius_m": float(np.quantile(r["bank"], 1.0 - beta)),
                "bank_radius_median_m": float(np.median(r["bank"])),
                "theta_m": float(np.median(r["th"])),
            }
            for l, r in sorted(rows.items())
        ]
    )
