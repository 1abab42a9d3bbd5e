"""The plan of a spec: every fact that the later stages (design, oracle, codegen, verify, tune,
campaign) read from the spec's options, decided here once.

    p = plan.of(spec)
    p.exact, p.nr          # [design] reference = "exact": r = (y_r, y_r'), NAME_NR = 2; else y_r, 1
    p.layout               # the controller state's layout (plan.layout.StateLayout)
    p.compensation, p.network

Each value of a [design] option (compensation, reference, network) is registered here once
(`register_option`) with what the plan decides from it (`Choice`: the state blocks it adds, the reals
of the reference input); that registration also makes the spec accept the name (cfgen.spec.options).
Its SX strategy registers in the design stage (cfgen.design.options) and its NumPy twin in the oracle
(cfgen.oracle.options), each under the same name. A named design whose state differs from its options'
registers its layout here (`register_layout`), under its [design] name.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from cfgen.core.options import DESIGN_OPTIONS, Options
from cfgen.core.registry import Registry
from cfgen.plan import layout
from cfgen.plan.layout import Block, StateLayout
from cfgen.spec import options
from cfgen.spec.schema import Spec

REFERENCE_NAMES = {1: ("y_r",), 2: ("y_r", "dy_r")}  # the reals of the reference input, by NAME_NR

_LAYOUTS: Registry[Callable[[int], StateLayout]] = Registry("design layout")


@dataclass(frozen=True)
class Choice:
    """What the plan decides from one value of a [design] option."""

    blocks: Callable[[Spec], tuple[Block, ...]] = lambda spec: ()  # the state blocks it adds, in layout order
    nr: int = 1  # reference option: the reals of the reference input (2: r = (y_r, y_r'))


_CHOICES: Options[Choice] = Options("plan choice", {
    "reference": {"filter": Choice(lambda spec: (layout.FILTERS,)),  # exact: no filter 1 (and no z at n = 1: C99)
                  "exact": Choice(lambda spec: (layout.EXACT_FILTERS,) if spec.n > 1 else (), nr=2)},
    "compensation": {"paper": Choice(lambda spec: (layout.PHI,)), "standard": Choice(lambda spec: (layout.XI,)),
                     "none": Choice()},
    "network": {"norm": Choice(lambda spec: (layout.THETA,)),
                "weights": Choice(lambda spec: (layout.weights_block(spec.rbf.nodes),))}})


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
        return self.nr > 1

    @property
    def nr(self) -> int:
        """NAME_NR: the reals of the reference input of NAME_step (r[0] = y_r, r[1] = y_r' when exact)."""
        return choice(self.spec, "reference").nr

    @property
    def vector_estimates(self) -> bool:
        """Each step's estimate is a weight vector (network = "weights"; cfgen.spec.options.Value.vector)."""
        return options.get("network", self.spec.design.network).vector

    @property
    def reference_names(self) -> tuple[str, ...]:
        return REFERENCE_NAMES[self.nr]


def register_option(option: str, name: str, chosen: Choice, value: options.Value | None = None) -> Choice:
    """A new value `name` of the [design] option `option`: what the plan decides from it, and what the spec
    reads of it (`value`, default: nothing special); the spec accepts the name from now on. Returns `chosen`."""
    options.add(option, value or options.Value(name))
    return _CHOICES.register(option, name, chosen)


def unregister_option(option: str, name: str) -> None:
    """Remove a value added by `register_option` (for tests); the built-ins stay."""
    _CHOICES.unregister(option, name)
    options.remove(option, name)


def choice(spec: Spec, option: str) -> Choice:
    """The plan's facts of the spec's value of `option`."""
    return _CHOICES.of(spec, option)


def register_layout(name: str, factory: Callable[[int], StateLayout]) -> None:
    """The state layout (n -> StateLayout) of a design named `name` whose state differs from the options'."""
    _LAYOUTS.add(name, factory)


def unregister_layout(name: str) -> None:
    """Remove a layout added by `register_layout` (for tests)."""
    _LAYOUTS.remove(name)


def layout_of(spec: Spec) -> StateLayout:
    """The state layout of the spec's design: its registered one, or the blocks its [design] options add
    (reference, compensation, network, in this order: docs/designs.md, "State layout")."""
    if spec.design.name in _LAYOUTS.names():
        return _LAYOUTS.get(spec.design.name)(spec.n)
    return StateLayout(spec.n, tuple(b for o in DESIGN_OPTIONS for b in choice(spec, o).blocks(spec)))


def of(spec: Spec) -> Plan:
    """The spec's plan."""
    return Plan(spec, layout_of(spec))
