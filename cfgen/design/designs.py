"""Designs: the controller variants cfgen generates, by name (the spec's `[design] name`).

A `Variant` is everything that makes one: the symbolic blocks (`controller.Design`), the
state layout (`layout.StateLayout` factory), how the blocks are assembled
(`controller.build` unless the variant's state differs), its independent NumPy reference
(a `reference.Reference` class) and where its equations are documented. Everything that
builds a controller, a reference or a layout for a spec goes through here, so a new design
is one `register` call:

    designs.register(designs.Variant("mine", controller.Design(compensation_rate=my_rate),
                                     reference=MyReference, doc="docs/mine.md"))

"paper" (H. Li 2025, the README's equations) is the default and the only built-in design.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

from cfgen.core.errors import SpecError
from cfgen.core.registry import Registry
from cfgen.design import controller, model
from cfgen.design.layout import StateLayout, design_blocks
from cfgen.oracle.reference import Reference
from cfgen.spec import Spec

DEFAULT = "paper"


@dataclass(frozen=True)
class Variant:
    name: str
    design: controller.Design = field(default_factory=controller.Design)
    layout: Callable[[int], StateLayout] = StateLayout  # n -> the state layout
    reference: type[Reference] = Reference  # called as reference(spec, layout)
    doc: str = "README.md#the-equations"  # where its equations are written down (in this project)
    assemble: Callable[..., controller.Controller] = controller.build  # (model, design, layout)


_REGISTRY: Registry[Variant] = Registry("design")


def register(variant: Variant) -> Variant:
    """Add a design (its name must be new); returns it."""
    return _REGISTRY.add(variant.name, variant)


def unregister(name: str) -> None:
    """Remove a design added by `register` (for tests); "paper" stays."""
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


def layout(spec: Spec) -> StateLayout:
    """The spec's state layout: its design's, with a weight vector per step for network = "weights"."""
    v = variant(spec)
    if v.layout is StateLayout:  # the built-in layouts of the [design] options (docs/designs.md)
        lay = StateLayout(spec.n, design_blocks(spec.n, spec.design.compensation, spec.design.reference))
    else:
        lay = v.layout(spec.n)
    return lay.with_weights(spec.rbf.nodes) if spec.design.network == "weights" else lay


def blocks_of(spec: Spec) -> controller.Design:
    """The symbolic blocks of the spec's design, with its [design] options."""
    return replace(variant(spec).design, compensation=spec.design.compensation, reference=spec.design.reference)


def build_controller(spec: Spec, mdl: model.Model | None = None,
                     design: controller.Design | None = None) -> controller.Controller:
    """The spec's symbolic controller (`mdl`: its model, when already built; `design`: its blocks, when
    changed, as cfgen.tune.parametric maps the RBF centers)."""
    return variant(spec).assemble(mdl or model.build(spec), design or blocks_of(spec), layout(spec))


def reference(spec: Spec) -> Reference:
    """The spec's independent NumPy reference."""
    return variant(spec).reference(spec, layout(spec))


register(Variant(DEFAULT))
_REGISTRY.seal()
