"""A compiled C closed loop of a generated folder, for fault tests, sanitizers and long runs.

    exe = harness.compile_loop(folder, workdir)            # NAME.c + NAME_plant.c + the harness
    r = harness.run(exe, steps=10**6, fault="set", at=5000, len=1, idx=0, val=1e30)
    r.bounded, r.tail_rms, r.counts["err_input"]

The harness (templates/closed_loop.c.j2) runs NAME_step against NAME_plant: the plant in
double by RK4, u held over the sample, with optional model error (f_i scaled), measurement
noise, an input disturbance and one injected sensor fault. It is a test and benchmark tool:
nothing of it goes into a generated folder.
"""

from __future__ import annotations

import subprocess
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from cfgen.codegen import cprint
from cfgen.core.templating import environment
from cfgen.core.toolchain import host_cc
from cfgen.design import model
from cfgen.plan import plan
from cfgen.spec.folder import load_spec
from cfgen.spec.schema import Spec

STATUS_KEYS = ("ok", "saturated", "err_input", "err_gain", "err_nonfinite", "err_u_range")


@dataclass(frozen=True)
class Result:
    values: dict[str, float]

    def __getattr__(self, key: str) -> float:
        try:
            return self.values[key]
        except KeyError:
            raise AttributeError(key) from None

    @property
    def bounded(self) -> bool:
        return bool(self.values["bounded"])

    @property
    def counts(self) -> dict[str, int]:
        return {k: int(self.values[k]) for k in STATUS_KEYS}


def reference_source(spec: Spec, name: str = "reference_kernel") -> str:
    """`static void NAME(double t, double *y_r)` (with reference = exact `double *r`: r[0] = y_r(t),
    r[1] = y_r'(t)): the spec's reference printed in double, whatever its real type."""
    m = model.build(spec)
    exact = plan.of(spec).exact  # the reference kernel gives r = (y_r, y_r')
    ref_fn = ca.Function("reference", [m.t], [ca.vertcat(m.y_r, m.dy_r) if exact else m.y_r], ["t"], ["y_r"],
                         {"cse": True})
    return cprint.print_function(
        ref_fn, name, f"double t, double *{'r' if exact else 'y_r'}", "double", "double",
        [lambda k: "t"], [(lambda k: f"r[{k}]") if exact else (lambda k: "*y_r")],
        [lambda k: "y_r(t)" if k == 0 else "y_r'(t)"], ("t",)).text


def source(folder: str | Path) -> str:
    """The harness C for the folder's spec (its reference y_r(t) printed in double)."""
    spec = load_spec(Path(folder))
    exact = plan.of(spec).exact  # the reference kernel gives r = (y_r, y_r')
    return environment().get_template("closed_loop.c.j2").render(
        p=spec.name, x0=", ".join(repr(float(v)) for v in spec.initial.x),
        dt=repr(float(spec.codegen.dt)), reference=reference_source(spec), exact=exact,
        theta_cols=plan.of(spec).layout.block("theta").cols)


def compile_loop(folder: str | Path, workdir: str | Path, flags: tuple[str, ...] = ("-O2",),
                 cc: str | None = None, name: str | None = None) -> Path:
    """Compile the folder's controller and plant with the harness into an executable."""
    folder, workdir = Path(folder).resolve(), Path(workdir)
    p = load_spec(folder).name
    exe = workdir / (name or f"loop_{p}")
    src = workdir / f"{exe.name}.c"
    src.write_text(source(folder))
    cmd = [cc or host_cc(), "-std=c99", *flags, f"-I{folder}", str(src), str(folder / f"{p}.c"),
           str(folder / f"{p}_plant.c"), "-lm", "-o", str(exe)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"compiling the closed loop of {folder} failed:\n{' '.join(cmd)}\n{res.stderr}")
    return exe


def run(exe: str | Path, prefix: tuple[str, ...] = (), env: dict | None = None, **args: float | str) -> Result:
    """Run the harness with key=value arguments; `prefix` is a wrapper command (valgrind ...)."""
    return run_many(exe, [args], prefix, env)[0]


def run_many(exe: str | Path, runs: list[dict[str, float | str]], prefix: tuple[str, ...] = (),
             env: dict | None = None) -> list[Result]:
    """Several runs in one process (one start of a wrapper such as valgrind), a Result each."""
    groups = [[f"{k}={v}" for k, v in args.items()] for args in runs]
    cmd = [*prefix, str(exe), *[a for i, g in enumerate(groups) for a in (["--"] if i else []) + g]]
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {res.returncode}:\n{res.stdout}\n{res.stderr}")
    lines = res.stdout.strip().splitlines()[-len(runs):]
    return [Result({k: float(v) for k, v in (item.split("=") for item in line.split())}) for line in lines]
