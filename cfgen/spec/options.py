"""The values of the [design] options (compensation, reference, network) the spec accepts, by name,
with the few facts the spec's own reading needs of each (docs/designs.md).

One registry per option. `cfgen.plan.plan.register_option` adds a value here together with its state
layout, so the spec's allowed values and the later stages' strategies come from one registration (the
design stage's SX strategy and the oracle's NumPy twin are then registered under the same name):

    plan.register_option("compensation", "mine", plan.Choice(blocks=...), options.Value("mine"))
"""

from __future__ import annotations

from dataclasses import dataclass, field

from cfgen.core.options import DESIGN_OPTIONS
from cfgen.core.registry import Registry

THETA_MAX_NORM = 40.0  # the default [control] theta_max of a scalar estimate (measured: docs/faults.md)
THETA_MAX_WEIGHTS = 1000.0  # the default [control] theta_max of a weight vector (network = "weights")


@dataclass(frozen=True)
class Value:
    """One value of an option as the spec reads it."""

    name: str
    requires: dict[str, str] = field(default_factory=dict)  # other options' values it is implemented with
    state: str | None = None  # compensation: the [initial] key of the state it alone owns ("xi"), if any
    vector: bool = False  # network: each step's estimate is a weight vector (nodes + 1), not a scalar
    # parameters its design leaves unread, as "section.key" (every entry) or "section.key[i]" (one entry):
    # `cfgen tune` leaves them at the spec's values and its file says so (cfgen.tune.space.unused)
    ignores: tuple[str, ...] = ()
    absorbs_saturation: bool = False  # compensation: its state takes up u beyond the actuator limits

    @property
    def theta_max(self) -> float:
        """The default [control] theta_max of its estimates."""
        return THETA_MAX_WEIGHTS if self.vector else THETA_MAX_NORM


OPTIONS: dict[str, Registry[Value]] = {o: Registry(f"{o} option") for o in DESIGN_OPTIONS}


def add(option: str, value: Value) -> Value:
    """Accept a new value of `option` in the spec (its name must be new); returns it."""
    return OPTIONS[option].add(value.name, value)


def remove(option: str, name: str) -> None:
    """Forget a value added by `add` (for tests); the built-ins stay."""
    OPTIONS[option].remove(name)


def names(option: str) -> tuple[str, ...]:
    """The accepted values of `option`, built-ins first."""
    return OPTIONS[option].names()


def get(option: str, name: str) -> Value:
    """The value `name` of `option` (KeyError if unknown)."""
    return OPTIONS[option].get(name)


_ABC = ("compensation.a", "compensation.b", "compensation.c")  # eq. 23's coupling, the paper's compensation only
for _option, _value in (("compensation", Value("paper")),
                        ("compensation", Value("standard", state="xi", ignores=_ABC, absorbs_saturation=True)),
                        ("compensation", Value("none", ignores=_ABC)), ("reference", Value("filter")),
                        ("reference", Value("exact", ignores=("filter.beta[0]", "filter.gamma[0]"))),
                        ("network", Value("norm")),
                        ("network", Value("weights", requires={"compensation": "paper", "reference": "filter"},
                                          vector=True, ignores=("control.eps",)))):
    add(_option, _value)
for _registry in OPTIONS.values():
    _registry.seal()


def of(spec, option: str) -> Value:
    """The spec's value of `option` (spec.design.OPTION), as registered."""
    return get(option, getattr(spec.design, option))


def ignored(spec) -> tuple[str, ...]:
    """What the spec's three option values leave unread ("section.key" or "section.key[i]"), in option order."""
    return tuple(k for o in DESIGN_OPTIONS for k in of(spec, o).ignores)
