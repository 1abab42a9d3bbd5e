"""FMI 2.0 co-simulation FMUs of a generated folder: the controller, and the closed loop (docs/fmu.md).

    fmus = fmu.build(folder)                 # {"NAME.fmu": bytes, "NAME_loop.fmu": bytes}
    written = fmu.write(folder, out, force)  # `cfgen fmu DIR --out OUT`, `cfgen build ... --fmu OUT`

NAME.fmu is the controller: inputs the plant state x_1..x_n (named as the spec's states) and the
reference (y_r, or y_r and dy_r with [design] reference = "exact"), outputs u, status and refused.
NAME_loop.fmu is the closed loop of `cfgen simulate --c`: the controller against the spec's plant,
which it integrates itself (templates/plant_rk4.c.j2, the same C as that loop's), outputs x, y_r,
u, status and refused. Each holds modelDescription.xml, binaries/linux64/ID.so compiled by the host
C compiler from the folder's C with the project's strict warnings (-Werror), and sources/ (the C and
the FMI 2 headers, for any other platform). The zip is the same bytes for the same folder and
compiler: entries sorted, stored (no compression: no zlib version in the bytes), fixed time stamps
and permissions. The FMUs are written as one folder by cfgen.core.output's rules.
"""

from __future__ import annotations

import hashlib
import io
import platform
import tempfile
import uuid
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from xml.sax.saxutils import escape

from cfgen import __version__
from cfgen.core import output
from cfgen.core.errors import SpecError
from cfgen.core.templating import environment, template_bytes
from cfgen.core.toolchain import compile_shared
from cfgen.plan import plan
from cfgen.spec import folder
from cfgen.spec.schema import Spec
from cfgen.verify import harness
from cfgen.verify.binding import CFLAGS

KINDS = ("controller", "loop")
PLATFORM = "linux64"  # FMI 2.0's name for the binaries of Linux on x86-64
FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")  # templates/fmu/, from FMPy
SUBSTEPS = 10  # RK4 sub-steps of the plant per sample in the closed loop: simulation.simulate_sampled's
# The project's strict warnings (tests/conftest.py STRICT, STRICT_FLOAT for float): the build fails on any.
WARNINGS = ("-Wall", "-Wextra", "-pedantic", "-Werror", "-Wshadow", "-Wstrict-prototypes", "-Wmissing-prototypes",
            "-Wcast-qual", "-Wundef")
FLOAT_WARNINGS = ("-Wdouble-promotion", "-Wconversion", "-Wfloat-conversion")
FIXED_TIME = (1980, 1, 1, 0, 0, 0)  # the zip's time stamps: the earliest it can hold
DEFAULT_ROOT = Path("fmu")  # cfgen fmu writes fmu/NAME unless told


@dataclass(frozen=True)
class Variable:
    """One ScalarVariable of modelDescription.xml and where the instance keeps it (`c`, a C lvalue)."""
    name: str
    vr: int
    type: str  # "Real" or "Integer"
    causality: str  # "input" or "output"
    variability: str  # "continuous" or "discrete"
    description: str
    c: str
    unit: str | None = None
    start: str | None = None  # inputs only


def identifier(spec: Spec, kind: str) -> str:
    """The FMU's modelIdentifier: its library's and its file's name."""
    return spec.name if kind == "controller" else f"{spec.name}_loop"


def _nr(spec: Spec) -> int:
    return plan.of(spec).nr  # NAME_NR: r = (y_r, y_r')


def _unit(spec: Spec, i: int | None) -> str | None:
    """The unit of state i (None: the input u's), if the spec gives one."""
    if i is None:
        return spec.plant.input_unit
    return spec.plant.units[i] if spec.plant.units else None


def _references(spec: Spec) -> list[tuple[str, str, str | None]]:
    """(name, description, unit) of the reference inputs: y_r, and with reference = exact y_r'."""
    refs = [("y_r", "the reference y_r(t) that y = x_1 tracks", _unit(spec, 0))]
    if _nr(spec) > 1:
        refs.append(("dy_r", "y_r'(t), the reference's time derivative ([design] reference = exact)", None))
    return refs


def variables(spec: Spec, kind: str) -> list[Variable]:
    """The FMU's variables in modelDescription.xml's order; value references 0, 1, ... in that order."""
    rows: list[tuple] = []
    states = list(enumerate(spec.plant.states))
    if kind == "controller":
        rows += [(s, "Real", "input", "continuous", f"x_{i + 1}, the measured plant state (eq. 1)", f"c->in[{i}]",
                  _unit(spec, i), repr(float(spec.initial.x[i]))) for i, s in states]
        rows += [(name, "Real", "input", "continuous", what, f"c->in[{spec.n + j}]", unit, "0.0")
                 for j, (name, what, unit) in enumerate(_references(spec))]
    else:
        rows += [(s, "Real", "output", "continuous", f"x_{i + 1}, the plant state (eq. 1)", f"c->x[{i}]",
                  _unit(spec, i)) for i, s in states]
        name, what, unit = _references(spec)[0]
        rows.append((name, "Real", "output", "continuous", what, "c->r[0]", unit))
    rows.append(("u", "Real", "output", "discrete", "the control input u of the last sample (eq. 19)", "c->u",
                 _unit(spec, None)))
    rows.append(("status", "Integer", "output", "discrete",
                 "status of the last sample: 0 good, 1 saturated, 2 4 8 16 refused (the controller's header)",
                 "c->status"))
    rows.append(("refused", "Integer", "output", "discrete", "samples the controller refused since the start",
                 "c->refused"))
    out = [Variable(r[0], vr, *r[1:]) for vr, r in enumerate(rows)]
    _check_names(spec, out)
    return out


def _check_names(spec: Spec, variables: list[Variable]) -> None:
    """A state named like one of the FMU's own variables (u, y_r, status, ...) is a user error."""
    names = [v.name for v in variables]
    clash = next((s for s in spec.plant.states if names.count(s) > 1), None)
    if clash is not None:
        ours = sorted(set(names) - set(spec.plant.states)) + [clash]
        raise SpecError("plant.states", f"the state '{clash}' has the name of one of the FMU's own variables "
                                        f"({', '.join(sorted(ours))}); rename the state to export an FMU")


def guid(spec: Spec, kind: str) -> str:
    """The FMU's guid: a UUID from the spec's hash, the kind and the cfgen version (the same on every build)."""
    digest = hashlib.sha256(f"cfgen {__version__} fmu {kind} {folder.spec_hash(spec)}".encode()).digest()
    return "{" + str(uuid.UUID(bytes=digest[:16], version=5)) + "}"


def _c_files(spec: Spec, kind: str) -> list[str]:
    plant = [f"{spec.name}_plant.c"] if kind == "loop" else []
    return [f"{spec.name}.c", *plant, f"{identifier(spec, kind)}{'_fmu' if kind == 'controller' else ''}.c"]


def _wrapper_name(spec: Spec, kind: str) -> str:
    return _c_files(spec, kind)[-1]


def _attr(value: str) -> str:
    """Text for an XML attribute (the spec's text is already restricted to safe characters; this is the
    second line of defence)."""
    return escape(value, {'"': "&quot;"})


def model_description(spec: Spec, kind: str) -> str:
    """modelDescription.xml of one FMU."""
    vs = variables(spec, kind)
    esc = [replace(v, name=_attr(v.name), description=_attr(v.description), unit=v.unit and _attr(v.unit))
           for v in vs]
    what = ("the adaptive command-filtered backstepping controller" if kind == "controller"
            else "the closed loop of the controller and the plant")
    return environment().get_template("fmu/modelDescription.xml.j2").render(
        version=__version__, p=spec.name, spec_hash=folder.spec_hash(spec), identifier=identifier(spec, kind),
        guid=guid(spec, kind), description=_attr(f"{what} '{spec.name}' (H. Li 2025), plant order {spec.n}, "
                                                 f"{spec.codegen.real}, dt = {spec.codegen.dt:g} s"),
        c_files=_c_files(spec, kind), units=sorted({v.unit for v in esc if v.unit}),
        dt=repr(float(spec.codegen.dt)), variables=esc,
        outputs=[i + 1 for i, v in enumerate(esc) if v.causality == "output"])


def wrapper_source(spec: Spec, kind: str) -> str:
    """The C of the FMI 2 functions of one FMU (templates/fmu/controller.c.j2 or loop.c.j2)."""
    q = identifier(spec, kind) + ("_fmu" if kind == "controller" else "")
    vs = variables(spec, kind)
    common = dict(file=_wrapper_name(spec, kind), version=__version__, p=spec.name, P=spec.name.upper(), q=q,
                  Q=q.upper(), spec_hash=folder.spec_hash(spec), guid=guid(spec, kind), variables=vs,
                  dt=repr(float(spec.codegen.dt)), nr=_nr(spec))
    if kind == "controller":
        return environment().get_template("fmu/controller.c.j2").render(
            what=f"the controller \"{spec.name}\"", starts=", ".join(v.start or "0.0" for v in vs
                                                                        if v.causality == "input"), **common)
    return environment().get_template("fmu/loop.c.j2").render(
        what=f"the closed loop of the controller \"{spec.name}\" and its plant", substeps=SUBSTEPS,
        x0=", ".join(repr(float(v)) for v in spec.initial.x),
        reference=harness.reference_source(spec, f"{q}_reference"), **common)


def sources(folder_path: Path, spec: Spec, kind: str) -> dict[str, bytes]:
    """sources/ of one FMU: the folder's C it needs, the wrapper and the FMI 2 headers."""
    names = [f"{spec.name}.h", f"{spec.name}.c"]
    if kind == "loop":
        names += [f"{spec.name}_plant.h", f"{spec.name}_plant.c"]
    files = {n: (folder_path / n).read_bytes() for n in names}
    files[_wrapper_name(spec, kind)] = wrapper_source(spec, kind).encode()
    files.update({h: template_bytes(f"fmu/{h}") for h in FMI_HEADERS})
    return files


def host_platform() -> str:
    """The FMI 2 platform folder of this host's binaries: linux64, or a user error elsewhere."""
    system, machine = platform.system(), platform.machine().lower()
    if system != "Linux" or machine not in ("x86_64", "amd64"):
        raise SpecError("cfgen fmu", f"builds binaries for {PLATFORM} (Linux on x86-64) only; this host is "
                                     f"{system} {machine}")
    return PLATFORM


def compile_binary(files: Mapping[str, bytes], spec: Spec, kind: str, workdir: Path) -> bytes:
    """The FMU's shared library, compiled from `files` in `workdir` (relative names, so no path of this
    machine is in the binary) with the strict warnings as errors; only the fmi2 functions are exported."""
    for name, data in files.items():
        (workdir / name).write_bytes(data)
    warnings = WARNINGS + (FLOAT_WARNINGS if spec.codegen.real == "float" else ())
    lib = compile_shared([Path(f) for f in _c_files(spec, kind)], [*CFLAGS, "-fvisibility=hidden", *warnings, "-I."],
                         headers=tuple(Path(n) for n in sorted(files) if n.endswith(".h")), cwd=workdir,
                         what=f"cfgen fmu {spec.name}")
    return lib.read_bytes()


def archive(files: Mapping[str, bytes]) -> bytes:
    """A zip of `files` that is the same bytes for the same files: sorted, stored, fixed time and modes."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED) as zf:
        for name in sorted(files):
            info = zipfile.ZipInfo(name, date_time=FIXED_TIME)
            info.create_system = 3  # Unix, whatever the host: the modes below are Unix modes
            info.external_attr = (0o755 if name.endswith(".so") else 0o644) << 16
            info.compress_type = zipfile.ZIP_STORED
            zf.writestr(info, files[name])
    return buf.getvalue()


def fmu_file(folder_path: Path, spec: Spec, kind: str, workdir: Path) -> bytes:
    """One FMU, as the bytes of its zip."""
    src = sources(folder_path, spec, kind)
    plat = host_platform()
    build = workdir / kind
    build.mkdir()
    lib = compile_binary(src, spec, kind, build)
    files = {"modelDescription.xml": model_description(spec, kind).encode(),
             f"binaries/{plat}/{identifier(spec, kind)}.so": lib}
    files.update({f"sources/{name}": data for name, data in src.items()})
    return archive(files)


def build(folder_path: Path | str) -> dict[str, bytes]:
    """Both FMUs of a generated folder (SpecError, one line, for a folder that is not cfgen's, stale or edited)."""
    folder_path = Path(folder_path)
    folder.check_fresh(folder_path)
    spec = folder.load_spec(folder_path)
    with tempfile.TemporaryDirectory(prefix="cfgen-fmu-") as tmp:
        return {f"{identifier(spec, kind)}.fmu": fmu_file(folder_path, spec, kind, Path(tmp)) for kind in KINDS}


def default_out(name: str) -> Path:
    return DEFAULT_ROOT / name


def write(folder_path: Path | str, out: Path | str | None = None, force: bool = False) -> output.Written:
    """Build both FMUs of the folder and write them as the folder `out` (default fmu/NAME), whole, never over
    a folder that is not cfgen's (cfgen.core.output)."""
    folder_path = Path(folder_path)
    folder.check_fresh(folder_path)
    target = Path(out) if out is not None else default_out(folder.load_spec(folder_path).name)
    output.prepare(target, force)  # refuse the target before any work
    return output.write_folder(build(folder_path), target, force)
