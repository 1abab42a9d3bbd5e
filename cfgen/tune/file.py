"""The tuned file of `cfgen tune`, apart from its figures: the keys its design reads, the C API it changes
against the spec as given, the escaping of text in its comments, and the atomic write (docs/tuning.md,
"The result")."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

import numpy as np

from cfgen.codegen.render import reference_input
from cfgen.core import text
from cfgen.core.errors import SpecError
from cfgen.core.options import DESIGN_OPTIONS
from cfgen.plan import plan
from cfgen.spec import options
from cfgen.spec.schema import Spec


def comment_text(s: str) -> str:
    """s on one line of a TOML comment: backslash and every control character (a newline would end the
    comment and start keys) escaped as in a TOML basic string."""
    named = {"\\": "\\\\", "\n": "\\n", "\r": "\\r", "\t": "\\t"}

    def one(c: str) -> str:
        if c in named or c.isprintable():
            return named.get(c, c)
        return f"\\u{ord(c):04X}" if ord(c) < 0x10000 else f"\\U{ord(c):08X}"

    return "".join(one(c) for c in str(s))


def api_changes(own: Spec, tuned: Spec) -> list[str]:
    """How the C API of the tuned spec's build differs from the spec's own: the reference input of NAME_step
    and NAME_output (reference = "exact" takes r[NAME_NR]) and the fields of NAME_state."""
    p, P = tuned.name, text.macro_prefix(tuned.name)
    out = []
    was, now = reference_input(own)["decl"], reference_input(tuned)["decl"]
    if was != now:
        r = "; r[0] = y_r, r[1] = dy_r/dt" if plan.of(tuned).exact else ""
        out.append(f"{p}_step and {p}_output take `{now}` in place of `{was}` (reference = "
                   f"\"{tuned.design.reference}\"{r})")
    fa, fb = plan.layout_of(own).c_fields(P), plan.layout_of(tuned).c_fields(P)
    if fa != fb:
        out.append(f"{p}_state holds {', '.join(fb)} in place of {', '.join(fa)}")
    return out


def unread(spec: Spec) -> list[str]:
    """The keys of the tuned file that its design does not read but the spec format requires, for a note:
    each option value's `ignores` (cfgen.spec.options), as "[compensation] a, b, c (compensation = "none")"."""
    out = []
    for option in (f.name for f in dataclasses.fields(spec.design) if f.name in DESIGN_OPTIONS):  # [design]'s order
        value = options.of(spec, option)
        by_section: dict[str, list[str]] = {}
        for key in value.ignores:
            section, name = key.split(".")
            by_section.setdefault(section, []).append(_entry_name(spec, section, name))
        if by_section:
            keys = " and ".join(f"[{sec}] {', '.join(names)}" for sec, names in by_section.items())
            out.append(f"{keys} ({option} = \"{value.name}\")")
    return out


def _entry_name(spec: Spec, section: str, name: str) -> str:
    """"a" (a scalar), "beta_1" (name[0]), "eps_1..eps_n" (every entry of a per-step key)."""
    if name.endswith("]"):
        key, index = name[:-1].split("[")
        return f"{key}_{int(index) + 1}"
    value = getattr(getattr(spec, section), name)
    return f"{name}_1..{name}_{len(value)}" if isinstance(value, tuple) else name


def tuned_dict(spec: Spec) -> dict[str, Any]:
    """The tuned spec's content with its [design] always stated and the optional keys its design does not
    read left out: [initial] phi without the paper's compensation, the weights' zero [initial] theta."""
    d = spec.to_dict()
    d["design"] = {**d.get("design", {}), "compensation": spec.design.compensation,
                   "reference": spec.design.reference}
    if spec.design.compensation != "paper":
        d["initial"].pop("phi", None)
    if options.of(spec, "network").vector and not np.any(np.asarray(spec.initial.theta)):
        d["initial"].pop("theta", None)  # zeros, the default of the weights (n rows of nodes + 1)
    return d


def check_out(path: Path, force: bool) -> None:
    """Refuse an --out that exists (unless force) or whose folder does not, before any work."""
    if path.exists() and not force:
        raise SpecError(str(path), "exists; cfgen tune overwrites it only with --force")
    if path.is_dir():
        raise SpecError(str(path), "is a folder; --out names the tuned TOML file")
    if not path.parent.is_dir():
        raise SpecError(str(path), f"folder {path.parent} does not exist")


def write_atomic(path: Path, content: str, force: bool) -> None:
    """Write through a temporary file in the same folder and a rename: a reader sees the old file or the new."""
    check_out(path, force)
    tmp = path.with_name(f".{path.name}.cfgen-{os.getpid()}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(content)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
