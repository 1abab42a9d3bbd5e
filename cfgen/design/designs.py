"""Designs: the controller variants cfgen generates, by name (the spec's `[design] name`).

A design is assembled from one strategy per [design] option (cfgen.design.options: the spec's
compensation, reference and network). A `Variant` is a named design that replaces some of them
(`overrides`: option -> strategy class), with the state layout when it differs from its options'
(registered with the plan, `cfgen.plan.plan.register_layout`), how it is assembled
(`controller.build` unless its state differs) and where its equations are documented. Its
independent NumPy twin is registered in the oracle (`cfgen.oracle.twins`), written from those
equations, never from here:

    designs.register(designs.Variant("mine", {"compensation": MyPaper}, doc="docs/mine.md"))
    twins.register("mine", MyTwin)

"paper" (H. Li 2025, the README's equations) is the default and the only built-in design.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields

from cfgen.core.errors import SpecError
from cfgen.core.registry import Registry
from cfgen.design import controller, model, options
from cfgen.plan import plan
from cfgen.plan.layout import StateLayout
from cfgen.spec import Spec

DEFAULT = "paper"


@dataclass(frozen=True)
class Variant:
    name: str
    overrides: Mapping[str, type] = field(default_factory=dict)  # option -> the strategy class replacing the spec's
    layout: Callable[[int], StateLayout] = StateLayout  # n -> the state layout
    doc: str = "README.md#the-equations"  # where its equations are written down (in this project)
    assemble: Callable[..., controller.Controller] = controller.build  # (model, strategies, layout, center_map)


_REGISTRY: Registry[Variant] = Registry("design")


def register(variant: Variant) -> Variant:
    """Add a design (its name must be new); returns it. A layout of its own is registered with the plan."""
    _REGISTRY.add(variant.name, variant)
    if variant.layout is not StateLayout:
        plan.register_layout(variant.name, variant.layout)
    return variant


def unregister(name: str) -> None:
    """Remove a design added by `register` (for tests); "paper" stays."""
    if _REGISTRY.get(name).layout is not StateLayout:
        plan.unregister_layout(name)
    _REGISTRY.remove(name)


def names() -> tuple[str, ...]:
    """The registered designs, "paper" first."""
    return _REGISTRY.names()


def variant(spec: Spec) -> Variant:
    """The spec's design, or a SpecError naming [design] name."""
    try:
        return _REGISTRY.get(spec.design.name)
    except KeyError:
        where = f"{spec.source}: design.name" if spec.source else "design.name"
        raise SpecError(where, f"unknown design {spec.design.name!r} (expected one of: {', '.join(names())})") from None


def strategies_of(spec: Spec) -> controller.Strategies:
    """The strategy classes of the spec's design: its [design] options', with the design's overrides."""
    chosen = variant(spec).overrides
    return controller.Strategies(**{f.name: chosen.get(f.name) or options.strategy(spec, f.name)
                                    for f in fields(controller.Strategies)})


def build_controller(spec: Spec, mdl: model.Model | None = None,
                     center_map: Callable | None = None) -> controller.Controller:
    """The spec's symbolic controller (`mdl`: its model, when already built; `center_map`: the RBF
    centers' SX values, as cfgen.tune.parametric maps them)."""
    return variant(spec).assemble(mdl or model.build(spec), strategies_of(spec), plan.layout_of(spec), center_map)


register(Variant(DEFAULT))
_REGISTRY.seal()
