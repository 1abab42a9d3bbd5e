"""The oracle's twin of each named design: the NumPy class that a [design] name runs, registered here
apart from the design stage's strategies (cfgen.design.designs). A named design that changes the
equations registers both, each written from its documented equations:

    designs.register(designs.Variant("mine", {"compensation": MyPaper}))   # the SX strategies
    twins.register("mine", MyTwin)                                        # its NumPy twin (a NumpyTwin)

A design without a twin of its own runs `NumpyTwin`, the equations of the [design] options (whose
values' twins are registered in cfgen.oracle.options).
"""

from __future__ import annotations

from cfgen.core.registry import Registry
from cfgen.oracle.reference import NumpyTwin
from cfgen.plan import plan
from cfgen.spec import Spec

_TWINS: Registry[type[NumpyTwin]] = Registry("twin of design")


def register(name: str, cls: type[NumpyTwin]) -> type[NumpyTwin]:
    """The NumPy twin class of the design named `name` (a new name); returns it."""
    return _TWINS.add(name, cls)


def unregister(name: str) -> None:
    """Remove a twin added by `register` (for tests)."""
    _TWINS.remove(name)


def of(spec: Spec) -> NumpyTwin:
    """The spec's independent NumPy twin, on the plan's state layout."""
    name = spec.design.name
    cls = _TWINS.get(name) if name in _TWINS.names() else NumpyTwin
    return cls(spec, plan.of(spec).layout)
