"""Rendering: templates + kernels -> the files of a generated folder, and writing them.

Every file is rendered whole from a Jinja2 template (StrictUndefined: a missing
value is an error, never an empty string). All files are rendered in memory
before any is written, and each is written atomically (temporary file, then
rename), so an error never leaves a half-written folder.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import jinja2

from . import __version__, cprint
from .kernels import Kernels, state_field
from .spec import Spec

TEMPLATES = {
    "{p}.h": "controller.h.j2",
    "{p}.c": "controller.c.j2",
    "{p}_plant.h": "plant.h.j2",
    "{p}_plant.c": "plant.c.j2",
    "README.md": "README.md.j2",
}


def template_dir() -> Path:
    """The templates: beside the package in a source tree, else the installed copy."""
    here = Path(__file__).resolve().parent.parent / "templates"
    if here.is_dir():
        return here
    return Path(str(resources.files("cfgen.templates")))


def environment() -> jinja2.Environment:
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
        "kernels": {k: getattr(kernels, k).text for k in ("output", "derivative", "step", "plant")},
        "ops": {k: getattr(kernels, k).operations for k in ("output", "derivative", "step", "plant")},
        "init": init,
        "sizes": sizes,
    }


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
        fd, tmp = tempfile.mkstemp(dir=out_dir, prefix=f".{name}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
            os.replace(tmp, target)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        written.append(target)
    return written
