"""The design stage's strategy for each value of each [design] option, by name (docs/designs.md).

    reference     filter | exact            cfgen.design.command
    compensation  paper | standard | none   cfgen.design.compensation
    network       norm | weights            cfgen.design.network

A new value is one strategy class (a subclass of one of these, say) and three registrations under its
name: what the plan decides from it (`cfgen.plan.plan.register_option`: its state blocks; this also
makes the spec accept the name), its SX strategy here (`register`), and its NumPy twin in the oracle
(`cfgen.oracle.twins.register_option`), written from its documented equations:

    plan.register_option("compensation", "mine", plan.Choice(lambda spec: (layout.PHI,)))
    options.register("compensation", "mine", MyCompensation)
    twins.register_option("compensation", "mine", MyCompensationTwin)

tests/design/test_strategies.py adds a toy compensation and a toy network this way.
"""

from __future__ import annotations

from cfgen.core.errors import SpecError
from cfgen.core.registry import Registry
from cfgen.design import command, compensation, network

OPTIONS = ("reference", "compensation", "network")  # in layout order: filters, compensation, estimates
_STRATEGIES: dict[str, Registry[type]] = {o: Registry(f"{o} strategy") for o in OPTIONS}


def register(option: str, name: str, cls: type) -> type:
    """The SX strategy class of the value `name` of `option` (a new name); returns it."""
    return _STRATEGIES[option].add(name, cls)


def unregister(option: str, name: str) -> None:
    """Remove a strategy added by `register` (for tests); the built-ins stay."""
    _STRATEGIES[option].remove(name)


def strategy(spec, option: str) -> type:
    """The strategy class of the spec's value of `option`, or a SpecError naming [design] OPTION."""
    name = getattr(spec.design, option)
    try:
        return _STRATEGIES[option].get(name)
    except KeyError:
        where = f"{spec.source}: design.{option}" if spec.source else f"design.{option}"
        raise SpecError(where, f"no SX strategy for {name!r} (registered: {', '.join(_STRATEGIES[option].names())})")\
            from None


for _option, _name, _cls in (("reference", "filter", command.Filter), ("reference", "exact", command.Exact),
                             ("compensation", "paper", compensation.Paper),
                             ("compensation", "standard", compensation.Standard),
                             ("compensation", "none", compensation.NoCompensation),
                             ("network", "norm", network.Norm), ("network", "weights", network.Weights)):
    register(_option, _name, _cls)
for _registry in _STRATEGIES.values():
    _registry.seal()
