"""Error measures over time windows, for comparing runs whose trajectories drift apart."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["max_abs_difference", "windowed_rms"]


def windowed_rms(time: np.ndarray, values: np.ndarray, windows: Sequence[tuple[float, float]]) -> np.ndarray:
    """RMS of ``values`` (N,) or (N, m) over each window [start, end) in s: shape (len(windows), ...)."""
    out = []
    for start, end in windows:
        inside = (time >= start) & (time < end)
        if not inside.any():
            raise ValueError(f"no samples in the window [{start}, {end}) s")
        out.append(np.sqrt(np.mean(np.square(values[inside]), axis=0)))
    return np.array(out)


def max_abs_difference(time_a: np.ndarray, a: np.ndarray, time_b: np.ndarray, b: np.ndarray,
                       until: float) -> float:
    """max |a - b| over the common sample times t <= until (runs at different steps share every
    sample of the coarser one)."""
    common, ia, ib = np.intersect1d(np.round(time_a, 9), np.round(time_b, 9), return_indices=True)
    keep = common <= until
    return float(np.max(np.abs(a[ia[keep]] - b[ib[keep]])))
