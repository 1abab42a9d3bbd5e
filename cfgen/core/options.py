"""The registries of the [design] options' values (cfgen.core.registry, one per option): each stage that
makes something of a value (the plan's facts, the design stage's SX strategy, the oracle's NumPy twin)
keeps one `Options`, and refuses a spec's value it lacks with one line naming [design] OPTION."""

from __future__ import annotations

from typing import Any, Generic, TypeVar

from cfgen.core.errors import SpecError
from cfgen.core.registry import Registry

T = TypeVar("T")


DESIGN_OPTIONS = ("reference", "compensation", "network")  # the [design] options, in the state layout's order


class Options(Generic[T]):
    """One registry per [design] option (reference, compensation, network), mapping each value's name to
    what one stage makes of it (the plan's facts, the design stage's SX strategy, the oracle's NumPy twin)."""

    def __init__(self, what: str, builtins: dict[str, dict[str, T]]):
        """`builtins`: option -> {value name: entry}, registered and sealed (a value added later is removable)."""
        self.what = what
        self._by_option = {o: Registry[T](f"{o} {what}") for o in DESIGN_OPTIONS}
        for option, entries in builtins.items():
            for name, item in entries.items():
                self.register(option, name, item)
        self.seal()

    def register(self, option: str, name: str, item: T) -> T:
        """Register `item` for the value `name` of `option` (a new name); returns it."""
        return self._by_option[option].add(name, item)

    def unregister(self, option: str, name: str) -> None:
        """Remove an entry added at run time (for tests); the built-ins stay."""
        self._by_option[option].remove(name)

    def names(self, option: str) -> tuple[str, ...]:
        return self._by_option[option].names()

    def of(self, spec: Any, option: str) -> T:
        """The entry of the spec's value of `option`, or a SpecError naming [design] OPTION."""
        name = getattr(spec.design, option)
        try:
            return self._by_option[option].get(name)
        except KeyError:
            where = f"{spec.source}: design.{option}" if spec.source else f"design.{option}"
            raise SpecError(where, f"no {self.what} for {name!r} (registered: {', '.join(self.names(option))})") \
                from None

    def seal(self) -> None:
        """Mark the entries so far as built in."""
        for registry in self._by_option.values():
            registry.seal()
