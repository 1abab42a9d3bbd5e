"""A generated folder read back: the spec it was made from, from its spec.json.

Everything that works on a folder after it is written (the binding, `cfgen verify`, the
harnesses, the targets' size report and firmware) takes its facts (name, order, real type,
dt) from here, never from the C text.

spec.json is the normalized spec (`Spec.to_dict`) plus `spec_hash`, the first 16 hex digits of
the SHA-256 of that normalized spec as canonical JSON; the header carries the same hash as
NAME_SPEC_HASH. `check_fresh` tells a folder that is stale or was edited by hand.
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

from cfgen.core import output, text
from cfgen.core.errors import SpecError
from cfgen.spec.schema import Spec, from_dict

SPEC_FILE = "spec.json"
HASH_KEY = "spec_hash"  # the top-level key of spec.json that holds the hash (not a spec key)


def spec_hash(spec: Spec) -> str:
    """16 hex digits: SHA-256 over the normalized spec as canonical JSON (sorted keys, no spaces)."""
    canonical = json.dumps(spec.to_dict(), sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(canonical.encode()).hexdigest()[:16]


def spec_file(spec: Spec) -> bytes:
    """The content of a folder's spec.json: the normalized spec and its hash."""
    return (json.dumps({**spec.to_dict(), HASH_KEY: spec_hash(spec)}, indent=2, sort_keys=True) + "\n").encode()


def _read(folder: Path | str) -> tuple[dict, Path]:
    path = Path(folder) / SPEC_FILE
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise SpecError(str(path), f"not a cfgen generated folder ({exc})") from None
    if not isinstance(data, dict):
        raise SpecError(str(path), "not a cfgen generated folder (not a JSON object)")
    return data, path


def load_spec(folder: Path | str) -> Spec:
    """The spec of a generated folder (SpecError when it has no readable spec.json)."""
    data, path = _read(folder)
    data.pop(HASH_KEY, None)
    return from_dict(data, source=str(path))


def check_fresh(folder: Path | str, spec: Spec | None = None) -> str:
    """The folder's spec hash, after checking that the folder is as cfgen wrote it and consistent:
    every file matches the manifest (none edited, added or removed), spec.json's hash is that of
    its content, the header's NAME_SPEC_HASH is the same, and (when `spec` is given, the spec the
    folder should have been made from) that spec has the same hash. SpecError (one line) if not."""
    folder = Path(folder)
    data, path = _read(folder)
    recorded = data.pop(HASH_KEY, None)
    kind, why = output.inspect(folder)
    if kind != "cfgen":
        raise SpecError(str(folder), f"edited by hand or not cfgen's: {why or 'no files'}; regenerate it")
    missing = output.missing(folder)
    if missing:
        raise SpecError(str(folder), f"edited by hand: {missing} is missing; regenerate it")
    have = spec_hash(from_dict(data, source=str(path)))
    if recorded != have:
        raise SpecError(str(path), f"stale: records spec hash {text.show(recorded)}, its content hashes to "
                                   f"{have}; regenerate the folder")
    name = str(data.get("name", ""))
    header = folder / f"{name}.h"
    found = re.search(rf'#define {re.escape(text.macro_prefix(name))}_SPEC_HASH "([0-9a-f]*)"',
                      header.read_text() if header.is_file() else "")
    if found is None or found.group(1) != have:
        raise SpecError(str(header), f"stale: its {text.macro_prefix(name)}_SPEC_HASH is not {have}, "
                                     "the hash of spec.json; regenerate the folder")
    if spec is not None and spec_hash(spec) != have:
        raise SpecError(str(folder), f"stale: made from a spec with hash {have}, the given spec hashes to "
                                     f"{spec_hash(spec)}; regenerate the folder")
    return have


def sibling_names(target: Path | str) -> tuple[str, ...]:
    """The spec names of the generated folders beside `target` (not `target` itself): controllers a
    firmware is likely to link along with it (text.check_macro_name)."""
    target = Path(target)
    parent = target.parent if target.parent != Path("") else Path(".")
    names = []
    try:
        entries = sorted(p for p in parent.iterdir() if p.is_dir() and not p.is_symlink() and p.name != target.name)
    except OSError:
        return ()
    for p in entries:
        try:
            data = json.loads((p / SPEC_FILE).read_text())
        except (OSError, ValueError):
            continue
        if isinstance(data, dict) and HASH_KEY in data and isinstance(data.get("name"), str):
            names.append(data["name"])
    return tuple(names)
