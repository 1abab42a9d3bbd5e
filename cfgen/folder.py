"""A generated folder read back: the spec it was made from, from its spec.json.

Everything that works on a folder after it is written (the binding, `cfgen verify`, the
harnesses, the targets' size report and firmware) takes its facts (name, order, real type,
dt) from here, never from the C text.
"""

from __future__ import annotations

import json
from pathlib import Path

from .errors import SpecError
from .spec import Spec, from_dict

SPEC_FILE = "spec.json"


def load_spec(folder: Path | str) -> Spec:
    """The spec of a generated folder (SpecError when it has no readable spec.json)."""
    path = Path(folder) / SPEC_FILE
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise SpecError(str(path), f"not a cfgen generated folder ({exc})") from None
    return from_dict(data, source=str(path))
