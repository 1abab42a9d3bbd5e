"""A named registry of extension points (designs, integrators): built-ins fixed, others added at run time."""

from __future__ import annotations

from typing import Generic, TypeVar

T = TypeVar("T")


class Registry(Generic[T]):
    def __init__(self, what: str):
        self.what = what
        self._items: dict[str, T] = {}
        self._builtin: tuple[str, ...] = ()

    def add(self, name: str, item: T) -> T:
        """Register `item` under a new name; returns it."""
        if name in self._items:
            raise ValueError(f"{self.what} {name!r} is already registered")
        self._items[name] = item
        return item

    def remove(self, name: str) -> None:
        """Remove an entry added at run time (for tests); the built-ins stay."""
        if name in self._builtin:
            raise ValueError(f"{self.what} {name!r} is built in")
        del self._items[name]

    def get(self, name: str) -> T:
        """The entry, or KeyError."""
        return self._items[name]

    def names(self) -> tuple[str, ...]:
        return tuple(self._items)

    def seal(self) -> tuple[str, ...]:
        """Mark the entries so far as built in; returns their names."""
        self._builtin = self.names()
        return self._builtin

