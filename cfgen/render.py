"""Rendering: templates + kernels -> the files of a generated folder, and writing them.

Every file is rendered whole from a Jinja2 template (StrictUndefined: a missing
value is an error, never an empty string). All files are rendered in memory
before any is written, and each is written atomically (temporary file, then
rename), so an error never leaves a half-written folder.
"""

from __future__ import annotations

import functools
import json
import math
import os
import tempfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import jinja2

from . import __version__, cprint
from .kernels import Kernels, state_field
from .spec import Spec
from .target import CPU_FLAGS

TEMPLATES = {  # file in the generated folder (p: the prefix) -> template
    "{p}.h": "controller.h.j2",
    "{p}.c": "controller.c.j2",
    "{p}_plant.h": "plant.h.j2",
    "{p}_plant.c": "plant.c.j2",
    "CMakeLists.txt": "CMakeLists.txt.j2",
    "{p}.mk": "NAME.mk.j2",
    "example/main.c": "example_main.c.j2",
    "README.md": "README.md.j2",
}
KERNELS = ("output", "derivative", "step", "gains", "plant", "reference")
# status codes of NAME_step and NAME_output (NAME_OK, ...; documented in controller.h.j2)
STATUS = {"OK": 0, "SATURATED": 1, "ERR_INPUT": 2, "ERR_GAIN": 4, "ERR_NONFINITE": 8}


def template_dir() -> Path:
    """The templates: beside the package in a source tree, else the installed copy."""
    here = Path(__file__).resolve().parent.parent / "templates"
    if here.is_dir():
        return here
    return Path(str(resources.files("cfgen.templates")))


@functools.lru_cache(maxsize=1)
def environment() -> jinja2.Environment:
    """One environment per process, so its templates are compiled once (it reloads edited files)."""
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(template_dir())),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
        autoescape=False,
    )


def num(v: float) -> str:
    return str(int(v)) if float(v).is_integer() and abs(v) < 1e15 else repr(float(v))


def per_step(vals) -> str:
    vals = list(vals)
    return num(vals[0]) if len(set(vals)) == 1 else "[" + ", ".join(num(v) for v in vals) + "]"


def context(spec: Spec, kernels: Kernels, sizes=None) -> dict:
    n, real = spec.n, spec.codegen.real
    p = spec.name
    u_zero = min(max(0.0, spec.actuator.u_min), spec.actuator.u_max)  # 0, or the limit nearest to it
    fp, cp, kp, rb = spec.filter, spec.compensation, spec.control, spec.rbf
    if rb.range is not None:
        centers = f"evenly spaced on [{num(rb.range[0])}, {num(rb.range[1])}] in every coordinate"
    else:
        centers = "as given in the spec"
    init = []
    flat = [v for pair in spec.initial.z for v in pair] + list(spec.initial.phi) + list(spec.initial.theta)
    for k, v in enumerate(flat):
        init.append(f"{state_field(n, k, 's')} = {cprint.literal(v, real)};")
    return {
        "p": p,
        "n": n,
        "nw": 4 * n + 1,
        "real": real,
        "version": __version__,
        "dt_literal": cprint.literal(spec.codegen.dt, real),
        "states": list(spec.plant.states),
        "gains": [e.text for e in spec.plant.g],
        "f": [e.text for e in spec.plant.f],
        "params": {
            "beta": per_step(fp.beta), "gamma": per_step(fp.gamma),
            "a": num(cp.a), "b": num(cp.b), "c": num(cp.c),
            "k": per_step(kp.k), "eps": per_step(kp.eps), "h": per_step(kp.h), "sigma": per_step(kp.sigma),
            "nodes": rb.nodes, "width": num(rb.width), "centers": centers,
            "dt": num(spec.codegen.dt), "integrator": spec.codegen.integrator,
        },
        "kernels": {k: getattr(kernels, k).text for k in KERNELS},
        "ops": {k: getattr(kernels, k).operations for k in KERNELS},
        "init": init,
        "sizes": sizes,
        "status": STATUS,
        "state_bytes": (4 * n + 2) * (4 if real == "float" else 8),
        "zero": cprint.literal(0.0, real),
        "u_zero": cprint.literal(u_zero, real),
        "u_zero_text": num(u_zero),
        "guard": _guard(spec, u_zero),
        "actuator": _actuator(spec),
        "rate_hz": _rate(spec.codegen.dt),
        "cpu_flags": " ".join(CPU_FLAGS),
        "sensors": [f"x[{i}] = {s}" + (f" ({spec.plant.units[i]})" if spec.plant.units else "")
                    for i, s in enumerate(spec.plant.states)],
        "input_unit": spec.plant.input_unit,
        "y_r": spec.y_r.text,
    }


def _actuator(spec: Spec) -> dict:
    """The actuator limits as C literals (None: no limit on that side) and as text."""
    act, real = spec.actuator, spec.codegen.real
    lo, hi = (cprint.literal(v, real) if math.isfinite(v) else None for v in (act.u_min, act.u_max))
    text = f"{'[' + num(act.u_min) if lo else '(-inf'}, {num(act.u_max) + ']' if hi else '+inf)'}"
    return {"limited": act.limited, "u_min": lo, "u_max": hi, "range": text}


def _guard(spec: Spec, u_zero: float) -> dict:
    """The guard settings: the floor literal and how the safe u reads in C and in comments."""
    gd, real, p = spec.guard, spec.codegen.real, spec.name
    hold = gd.safe_u == "hold"
    if hold:
        doc = f'u_last, the u of the last good sample of {p}_step (safe_u = "hold")'
    elif u_zero == 0.0:
        doc = '0 (safe_u = "zero")'
    else:
        doc = f'{num(u_zero)}, the actuator limit nearest to 0 (safe_u = "zero"; 0 is outside the limits)'
    return {"floor": cprint.literal(gd.g_floor, real), "floor_text": num(gd.g_floor), "hold": hold,
            "safe_c": "s->u_last" if hold else cprint.literal(u_zero, real),
            "safe_short": "s->u_last" if hold else num(u_zero), "safe_doc": doc,
            "safe_name": "the last good u (hold)" if hold else num(u_zero)}


def _rate(dt: float) -> int | None:
    """1/dt in Hz when it is a whole number, else None."""
    hz = 1.0 / dt
    return int(round(hz)) if abs(hz - round(hz)) < 1e-9 * hz else None


@dataclass(frozen=True)
class Rendered:
    files: dict[str, bytes]  # file name -> content, in a fixed order


def render(spec: Spec, kernels: Kernels, sizes=None) -> Rendered:
    """All files of the folder; `sizes` (a target.SizeReport) adds the target figures to the README."""
    env = environment()
    ctx = context(spec, kernels, sizes)
    files = {}
    for pattern, tpl in TEMPLATES.items():
        files[pattern.format(p=spec.name)] = env.get_template(tpl).render(ctx).encode()
    files["spec.json"] = (json.dumps(spec.to_dict(), indent=2, sort_keys=True) + "\n").encode()
    return Rendered(files)


def write(rendered: Rendered, out_dir: Path) -> list[Path]:
    """Write every file atomically into out_dir (created if needed); other files are left alone."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, data in rendered.files.items():
        target = out_dir / name
        target.parent.mkdir(parents=True, exist_ok=True)  # example/main.c
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
            os.replace(tmp, target)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        written.append(target)
    return written
