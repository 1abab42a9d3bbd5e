"""Stage 6, family: the built-in order-N plants behind `cfgen build --order N` and their design rule
(`rule`). Above the oracle: the high-order members' consistent start is computed by the NumPy
reference at t = 0.
"""

from cfgen.family.rule import (
    DESIGN,
    HIGH,
    HIGH_ORDER,
    ROBUST,
    ROBUST_TRACKS,
    SERIES_TERMS,
    TRACKS,
    caveat,
    consistent_start,
    design,
    member,
    offset,
    plant_f,
    slow_start,
    spec,
    start,
    with_changes,
)

__all__ = ["DESIGN", "HIGH", "HIGH_ORDER", "ROBUST", "ROBUST_TRACKS", "SERIES_TERMS", "TRACKS", "caveat",
           "consistent_start", "design", "member", "offset", "plant_f", "slow_start", "spec", "start", "with_changes"]
