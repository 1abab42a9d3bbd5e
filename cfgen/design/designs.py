"""Designs: the controller variants cfgen generates, by name (the spec's `[design] name`).

A `Variant` is what the design stage makes of one: the symbolic blocks (`controller.Design`),
the state layout when it differs from the [design] options' (registered with the plan,
`cfgen.plan.plan.register_layout`), how the blocks are assembled (`controller.build` unless the
variant's state differs) and where its equations are documented. Its independent NumPy twin is
registered in the oracle (`cfgen.oracle.twins`), written from those equations, never from here:

    designs.register(designs.Variant("mine", controller.Design(compensation_rate=my_rate), doc="docs/mine.md"))
    twins.register("mine", MyReference)

"paper" (H. Li 2025, the README's equations) is the default and the only built-in design.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

from cfgen.core.errors import SpecError
from cfgen.core.registry import Registry
from cfgen.design import controller, model
from cfgen.plan import plan
from cfgen.plan.layout import StateLayout
from cfgen.spec import Spec

DEFAULT = "paper"


@dataclass(frozen=True)
class Variant:
    name: str
    design: controller.Design = field(default_factory=controller.Design)
    layout: Callable[[int], StateLayout] = StateLayout  # n -> the state layout
    doc: str = "README.md#the-equations"  # where its equations are written down (in this project)
    assemble: Callable[..., controller.Controller] = controller.build  # (model, design, layout)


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
    return _REGISTRY.names()


def variant(spec: Spec) -> Variant:
    """The spec's design, or a SpecError naming [design] name."""
    try:
        return _REGISTRY.get(spec.design.name)
    except KeyError:
        where = f"{spec.source}: design.name" if spec.source else "design.name"
        raise SpecError(where, f"unknown design {spec.design.name!r} (expected one of: {', '.join(names())})") from None


def blocks_of(spec: Spec) -> controller.Design:
    """The symbolic blocks of the spec's design, with its [design] options."""
    return replace(variant(spec).design, compensation=spec.design.compensation, reference=spec.design.reference)


def build_controller(spec: Spec, mdl: model.Model | None = None,
                     design: controller.Design | None = None) -> controller.Controller:
    """The spec's symbolic controller (`mdl`: its model, when already built; `design`: its blocks, when
    changed, as cfgen.tune.parametric maps the RBF centers)."""
    return variant(spec).assemble(mdl or model.build(spec), design or blocks_of(spec), plan.layout_of(spec))


register(Variant(DEFAULT))
_REGISTRY.seal()
