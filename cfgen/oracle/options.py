"""The oracle's NumPy twin of each value of each [design] option, by name (docs/designs.md), registered
apart from the design stage's SX strategies (cfgen.design.options) and written from the same equations:

    reference     filter | exact            cfgen.oracle.command
    compensation  paper | standard | none   cfgen.oracle.compensation
    network       norm | weights            cfgen.oracle.network

    options.register("compensation", "mine", MyCompensationTwin)   # after plan.register_option(...)
"""

from __future__ import annotations

from cfgen.core.options import Options
from cfgen.oracle.command import ExactTwin, FilterTwin
from cfgen.oracle.compensation import NoneTwin, PaperTwin, StandardTwin
from cfgen.oracle.network import NormTwin, WeightsTwin

TWINS: Options[type] = Options("NumPy twin", {"reference": {"filter": FilterTwin, "exact": ExactTwin},
                                              "compensation": {"paper": PaperTwin, "standard": StandardTwin,
                                                               "none": NoneTwin},
                                              "network": {"norm": NormTwin, "weights": WeightsTwin}})
register, unregister, twin = TWINS.register, TWINS.unregister, TWINS.of
