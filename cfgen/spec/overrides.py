"""`--set key=value`: change a spec's parameters from the command line.

One `--set` argument is a *group* of assignments separated by spaces, applied in order:

    --set k=[5,30]                  one assignment
    --set "k=[5,30] beta=100"       two, in one group
    --set control.k[2]=30           one entry of a per-step list (1-based)

A key is `section.key` as in the TOML file (`control.k`, `rbf.nodes`, `codegen.dt`,
`reference.y_r`), or the bare key when exactly one section has it (`k`, `nodes`, `dt`, `y_r`),
or `name`. A value is a TOML value (`5`, `[5, 30]`, `"rk4"`, `true`); a value that is not
valid TOML and does not start with `[`, `{` or a quote is taken as a string, so
`integrator=rk4` and `y_r=0.5*sin(t)` need no quotes. The changed spec is validated like a
file; a bad key or value raises `SpecError` with one line naming the `--set` argument.
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass, fields
from typing import Any

from cfgen.core.errors import SpecError
from cfgen.core.text import check_nesting, show
from cfgen.spec import schema as specmod

_KEY = re.compile(r"(?P<key>[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)?)(?:\[(?P<index>\d+)\])?\Z")
_SPLIT = re.compile(r"\s+(?=[A-Za-z_][A-Za-z0-9_.]*(?:\[\d+\])?\s*=)")


def sections() -> dict[str, tuple[str, ...]]:
    """Section -> its keys, read from the Spec dataclasses (so a key added to the spec is settable)."""
    out: dict[str, tuple[str, ...]] = {"reference": ("y_r",)}
    for f in fields(specmod.Spec):
        cls = getattr(specmod, str(f.type), None)
        if isinstance(cls, type) and hasattr(cls, "__dataclass_fields__"):
            out[f.name] = tuple(g.name for g in fields(cls))
    return out


@dataclass(frozen=True)
class Assignment:
    text: str  # as the user wrote it, for messages
    section: str | None  # None for the top-level `name`
    key: str
    index: int | None  # 1-based entry of a list, or None for the whole value
    value: Any

    @property
    def path(self) -> str:
        full = self.key if self.section is None else f"{self.section}.{self.key}"
        return full if self.index is None else f"{full}[{self.index}]"


def resolve(key: str, where: str) -> tuple[str | None, str]:
    """`section.key` or a bare key -> (section, key); unknown or ambiguous keys raise SpecError."""
    table = sections()
    if key == "name":
        return None, "name"
    if "." in key:
        sec, k = key.split(".", 1)
        if sec not in table:
            raise SpecError(where, f"unknown section '{sec}' (expected one of: {', '.join(table)})")
        if k not in table[sec]:
            raise SpecError(where, f"unknown key '{k}' in [{sec}] (expected one of: {', '.join(table[sec])})")
        return sec, k
    owners = [sec for sec, keys in table.items() if key in keys]
    if not owners:
        raise SpecError(where, f"unknown key '{key}' (use section.key; sections: {', '.join(table)})")
    if len(owners) > 1:
        raise SpecError(where, f"'{key}' is ambiguous: write {' or '.join(f'{s}.{key}' for s in owners)}")
    return owners[0], key


def parse_value(text: str, where: str) -> Any:
    """A TOML value, or the text itself when it is not TOML and does not look like a list or string."""
    text = text.strip()
    if not text:
        raise SpecError(where, "missing value after '='")
    try:
        return tomllib.loads(check_nesting(f"v = {text}", where))["v"]
    except tomllib.TOMLDecodeError as exc:
        if text[0] in "[{\"'":
            raise SpecError(where, f"invalid value {show(text)} ({exc})") from None
        return text


def parse_group(group: str) -> list[Assignment]:
    """One --set argument: assignments separated by spaces."""
    items = [s for s in _SPLIT.split(group.strip()) if s]
    if not items:
        raise SpecError("--set", "empty assignment (expected key=value)")
    out = []
    for item in items:
        where = f"--set {item}"
        key, eq, value = item.partition("=")
        m = _KEY.match(key.strip())
        if not eq or m is None:
            raise SpecError(where, "expected key=value, e.g. k=[5,30] or control.beta=100")
        section, k = resolve(m["key"], where)
        index = int(m["index"]) if m["index"] is not None else None
        if index is not None and (index < 1 or section is None):
            raise SpecError(where, "an index is 1-based and applies to a list-valued key")
        out.append(Assignment(item, section, k, index, parse_value(value, where)))
    return out


def _assign(d: dict, a: Assignment) -> None:
    where = f"--set {a.text}"
    if a.section is None:
        d["name"] = a.value
        return
    table = d.setdefault(a.section, {})
    if a.section == "rbf" and a.key in ("range", "centers"):  # one replaces the other
        table.pop("centers" if a.key == "range" else "range", None)
    if a.index is None:
        table[a.key] = a.value
        return
    current = table.get(a.key)
    if not isinstance(current, list):
        raise SpecError(where, f"{a.section}.{a.key} is not a list")
    if a.index > len(current):
        raise SpecError(where, f"index {a.index} out of range: {a.section}.{a.key} has {len(current)} entries")
    current[a.index - 1] = a.value


def apply(sp: specmod.Spec, groups: list[str] | tuple[str, ...]) -> specmod.Spec:
    """The spec with every group's assignments applied in order, validated (SpecError on a bad value)."""
    if not groups:
        return sp
    d = sp.to_dict()
    for group in groups:
        for a in parse_group(group):
            _assign(d, a)
    return specmod.from_dict(d, source="--set " + " ".join(groups))


def label(groups: list[str] | tuple[str, ...]) -> str:
    """A short legend label for a variant: its assignments, as written."""
    return " ".join(a.text for g in groups for a in parse_group(g))
