"""The registry of targets: every module of cfgen/targets/ with a module-level TARGET, found on first use.

    registry.names()            # ("cortex-m4",): what `cfgen build --target` accepts
    registry.get("cortex-m4")   # its base.Target
"""

from __future__ import annotations

import importlib
import pkgutil

from cfgen import targets as package
from cfgen.targets.base import Target

DEFAULT = "cortex-m4"
_registry: dict[str, Target] = {}
_discovered = False


def register(target: Target) -> Target:
    """Add a target (ValueError if another one has its name); returns it."""
    old = _registry.get(target.name)
    if old is not None and old != target:
        raise ValueError(f"two targets are named {target.name!r}")
    _registry[target.name] = target
    return target


def _discover() -> None:
    global _discovered
    if _discovered:
        return
    for info in sorted(pkgutil.iter_modules(package.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{package.__name__}.{info.name}")
        found = getattr(module, "TARGET", None)
        if isinstance(found, Target):
            register(found)
    _discovered = True


def names() -> tuple[str, ...]:
    """The names of every target, sorted."""
    _discover()
    return tuple(sorted(_registry))


def get(name: str) -> Target:
    """The target called `name` (KeyError naming the known ones if there is none)."""
    _discover()
    try:
        return _registry[name]
    except KeyError:
        raise KeyError(f"no target {name!r} (known: {', '.join(names())})") from None


def reset() -> None:
    """Forget every target, so that the next use finds them again (for tests that add one)."""
    global _discovered
    _registry.clear()
    _discovered = False
