"""The oracle's twin of each design: the NumPy reference class that a [design] name runs, registered
here apart from the design stage's symbolic blocks (cfgen.design.designs). A design that changes the
equations registers both, each written from its documented equations:

    designs.register(designs.Variant("mine", controller.Design(...)))   # the SX blocks
    twins.register("mine", MyReference)                                 # its reference (a Reference)

A design without a twin of its own runs `Reference`, the equations of the [design] options.
"""

from __future__ import annotations

from cfgen.core.registry import Registry
from cfgen.oracle.reference import Reference
from cfgen.plan import plan
from cfgen.spec import Spec

_TWINS: Registry[type[Reference]] = Registry("reference of design")


def register(name: str, cls: type[Reference]) -> type[Reference]:
    """The reference class of the design named `name` (a new name); returns it."""
    return _TWINS.add(name, cls)


def unregister(name: str) -> None:
    _TWINS.remove(name)


def of(spec: Spec) -> Reference:
    """The spec's independent NumPy reference, on the plan's state layout."""
    name = spec.design.name
    cls = _TWINS.get(name) if name in _TWINS.names() else Reference
    return cls(spec, plan.of(spec).layout)
