"""Two small facts about numbers that several stages share: how one is written, and how far two
signals are apart.

- `fmt`: a number as the user would write it (30, 0.5, 1e-320, inf), for error messages and
  the generated comments and README.
- `relative_error`: the largest |a - b| relative to max(1, |b|), the one metric of `cfgen
  verify`, of the firmware runs against the host and the reference, and of the tests.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike


def fmt(v: float) -> str:
    """A number as the user would write it: 30, 0.5, 1e-320 (an int as given, a float by repr)."""
    if isinstance(v, int):
        return repr(v)
    f = float(v)
    return str(int(f)) if f.is_integer() and abs(f) < 1e15 else repr(f)


def relative_error(a: ArrayLike, b: ArrayLike, per: str = "signal") -> float:
    """The largest |a - b| relative to max(1, |b|); inf when `a` has a non-finite value.

    per="signal": rows are samples and each column (or a 1-D array as a whole) is one signal,
    scaled by its peak max(1, max |b|) (a closed-loop run against a reference run).
    per="value": each entry scaled by max(1, |b|) on its own (one evaluation against another).
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if not np.all(np.isfinite(a)):
        return math.inf
    if b.size == 0:
        return 0.0
    mag = np.abs(b)
    if per == "signal" and b.ndim > 0:
        mag = np.max(mag, axis=0)
    elif per != "value" and per != "signal":
        raise ValueError(f"per must be 'signal' or 'value', got {per!r}")
    return float(np.max(np.abs(a - b) / np.maximum(1.0, mag)))
