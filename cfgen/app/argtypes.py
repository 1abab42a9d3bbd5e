"""argparse types for numbers within a range: a bad value is argparse's one-line error (exit 2).

    ap.add_argument("--samples", type=ranged(int, 1, 10_000_000, "a whole number"))
"""

from __future__ import annotations

import argparse
from collections.abc import Callable


def ranged(convert: Callable[[str], float], lo: float, hi: float, what: str, *, open_low: bool = False,
           open_high: bool = False) -> Callable[[str], float]:
    """A type that converts a value with `convert` and accepts lo <= value <= hi (< where open)."""

    def parse(v: str):
        try:
            x = convert(v)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {v[:40]!r}") from None
        low_ok = x > lo if open_low else x >= lo
        high_ok = x < hi if open_high else x <= hi
        if not (low_ok and high_ok):
            raise argparse.ArgumentTypeError(f"expected {what} in {'(' if open_low else '['}{lo:g}, {hi:g}"
                                             f"{')' if open_high else ']'}, got {v[:40]}")
        return x

    return parse


def fraction(v: str) -> float:
    """A rate: a fraction (0.95) or a percentage (95%), within [0, 1]."""
    text = v.strip()
    scale = 100.0 if text.endswith("%") else 1.0
    return ranged(lambda s: float(s.rstrip("%")) / scale, 0.0, 1.0, "a fraction or a percentage")(text)
