"""Figures to files: one write per format, atomic."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

from matplotlib.figure import Figure

__all__ = ["save_figure"]


def save_figure(
    fig: Figure,
    path_without_suffix: str | os.PathLike[str],
    formats: Sequence[str] = ("png", "svg"),
) -> list[Path]:
    """Write `fig` once per format, atomically, creating parent folders.

    Each file is rendered to a temporary file in the target folder and then renamed, so a
    crash never leaves a truncated figure behind.

    Args:
        fig: The figure to save.
        path_without_suffix: Target path; ".<format>" is appended (an existing dot in the
            name is kept, e.g. "fig.alpha0.1" -> "fig.alpha0.1.png").
        formats: File formats understood by matplotlib, e.g. "png", "svg", "pdf".

    Returns:
        The written paths, in the order of `formats`.
    """
    if isinstance(formats, str) or len(formats) == 0:
        raise ValueError(f"formats must be a non-empty sequence of format names, got {formats!r}")
    supported = fig.canvas.get_supported_filetypes()
    unknown = [f for f in formats if f not in supported]
    if unknown:
        raise ValueError(f"formats {unknown} are not supported; allowed: {sorted(supported)}")
    base = Path(path_without_suffix)
    base.parent.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for fmt in formats:
        target = base.parent / f"{base.name}.{fmt}"
        handle, temporary = tempfile.mkstemp(
            prefix=f".{base.name}.", suffix=f".{fmt}", dir=base.parent
        )
        try:
            os.fchmod(handle, 0o644)  # mkstemp's 0600 would hide figures from other users
            with os.fdopen(handle, "wb") as stream:
                fig.savefig(stream, format=fmt)
                stream.flush()
                os.fsync(stream.fileno())
            os.replace(temporary, target)
        except BaseException:
            Path(temporary).unlink(missing_ok=True)
            raise
        written.append(target)
    return written
