"""The statistics of a campaign: the success rate's Wilson interval and the percentiles.

    lo, hi = wilson(successes, n)                  # 95 % by default (z = 1.959964)
    percentiles(values, (50, 90, 99))              # NumPy's linear interpolation, plus the max
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

Z95 = 1.959963984540054  # the 97.5 % quantile of the standard normal


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (Wilson 1927): it stays inside [0, 1] and
    is honest at 0 or n successes, where the normal interval collapses to a point."""
    if n <= 0:
        return 0.0, 1.0
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def percentiles(values: Sequence[float] | np.ndarray, qs: Sequence[float] = (50, 90, 99)) -> dict[str, float]:
    """p50, p90, p99 (NumPy's default, linear interpolation) and max of the values; a diverged run
    counts as +inf, so a percentile beyond the share of finite runs is inf."""
    a = np.asarray(values, dtype=np.float64)
    # inf - inf is NaN where NumPy interpolates between two diverged runs: that percentile is inf
    with np.errstate(invalid="ignore"):
        out = ({f"p{q:g}": float(np.nan_to_num(np.percentile(a, q), nan=math.inf)) for q in qs} if a.size
               else {f"p{q:g}": math.nan for q in qs})
    out["max"] = float(a.max()) if a.size else math.nan
    return out
