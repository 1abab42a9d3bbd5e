"""The design stage's strategy for each value of each [design] option, by name (docs/designs.md).

    reference     filter | exact            cfgen.design.command
    compensation  paper | standard | none   cfgen.design.compensation
    network       norm | weights            cfgen.design.network

A new value is one strategy class (a subclass of one of these, say) and three registrations under its
name: what the plan decides from it (`cfgen.plan.plan.register_option`: its state blocks; this also
makes the spec accept the name), its SX strategy here (`register`), and its NumPy twin in the oracle
(`cfgen.oracle.options.register`), written from its documented equations:

    plan.register_option("compensation", "mine", plan.Choice(lambda spec: (layout.PHI,)))
    options.register("compensation", "mine", MyCompensation)
    oracle_options.register("compensation", "mine", MyCompensationTwin)   # cfgen.oracle.options

tests/design/test_strategies.py adds a toy compensation and a toy network this way.
"""

from __future__ import annotations

from cfgen.core.options import DESIGN_OPTIONS, Options
from cfgen.design import command, compensation, network

OPTIONS = DESIGN_OPTIONS  # in layout order: filters, compensation, estimates
STRATEGIES: Options[type] = Options("SX strategy", {
    "reference": {"filter": command.Filter, "exact": command.Exact},
    "compensation": {"paper": compensation.Paper, "standard": compensation.Standard,
                     "none": compensation.NoCompensation},
    "network": {"norm": network.Norm, "weights": network.Weights}})
register, unregister, strategy = STRATEGIES.register, STRATEGIES.unregister, STRATEGIES.of
