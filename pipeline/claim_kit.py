"""What every claim judge shares, apart from `pipeline.claims` (which gathers the judges), so that judges kept in
their own modules (`pipeline.claims_ablate`, `pipeline.claims_shaping`) import no cycle."""

from __future__ import annotations

import numpy as np


def mean_se(x: np.ndarray) -> tuple[float, float]:
    """Mean and standard error over the finite values (NaN, NaN when there are none; se 0 for one value)."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if len(x) == 0:
        return float("nan"), float("nan")
    return float(x.mean()), float(x.std(ddof=1) / np.sqrt(len(x))) if len(x) > 1 else 0.0


def welch(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """(mean(a) - mean(b), its Welch standard error sqrt(se_a² + se_b²)) over the finite values."""
    (ma, sa), (mb, sb) = mean_se(a), mean_se(b)
    return ma - mb, float(np.hypot(sa, sb))
