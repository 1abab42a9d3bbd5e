"""The plan of a spec: every fact that the later stages (design, oracle, codegen, verify, tune,
campaign) read from the spec's options, decided here once.

    p = plan.of(spec)
    p.exact, p.nr          # [design] reference = "exact": r = (y_r, y_r'), NAME_NR = 2; else y_r, 1
    p.layout               # the controller state's layout (plan.layout.StateLayout)
    p.compensation, p.network

A design option that brings its own state layout registers it here (`register_layout`), under its
[design] name; its symbolic blocks register in the design stage and its NumPy twin in the oracle.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from cfgen.core.registry import Registry
from cfgen.plan.layout import StateLayout, design_blocks
from cfgen.spec.schema import Spec

REFERENCE_NAMES = {1: ("y_r",), 2: ("y_r", "dy_r")}  # the reals of the reference input, by NAME_NR

_LAYOUTS: Registry[Callable[[int], StateLayout]] = Registry("design layout")


@dataclass(frozen=True)
class Plan:
    spec: Spec
    layout: StateLayout

    @property
    def compensation(self) -> str:  # "paper" | "standard" | "none"
        return self.spec.design.compensation

    @property
    def network(self) -> str:  # "norm" | "weights"
        return self.spec.design.network

    @property
    def exact(self) -> bool:
        """reference = "exact": step 1 takes y_r and y_r' directly (no filter 1; docs/designs.md)."""
        return self.spec.design.reference == "exact"

    @property
    def nr(self) -> int:
        """NAME_NR: the reals of the reference input of NAME_step (r[0] = y_r, r[1] = y_r' when exact)."""
        return 2 if self.exact else 1

    @property
    def reference_names(self) -> tuple[str, ...]:
        return REFERENCE_NAMES[self.nr]


def register_layout(name: str, factory: Callable[[int], StateLayout]) -> None:
    """The state layout (n -> StateLayout) of a design named `name` whose state differs from the options'."""
    _LAYOUTS.add(name, factory)


def unregister_layout(name: str) -> None:
    _LAYOUTS.remove(name)


def layout_of(spec: Spec) -> StateLayout:
    """The state layout of the spec's design: its registered one, or that of its [design] options; with
    network = "weights" each step's estimate is a weight vector."""
    d = spec.design
    if d.name in _LAYOUTS.names():
        lay = _LAYOUTS.get(d.name)(spec.n)
    else:
        lay = StateLayout(spec.n, design_blocks(spec.n, d.compensation, d.reference))
    return lay.with_weights(spec.rbf.nodes) if d.network == "weights" else lay


def of(spec: Spec) -> Plan:
    """The spec's plan."""
    return Plan(spec, layout_of(spec))
