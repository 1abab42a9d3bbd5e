"""The campaign library of a generated folder: NAME.c with a plant whose uncertainty is runtime data.

    lib = loop.build(folder, workdir)     # renders templates/campaign_loop.c.j2, compiles, caches
    lib.path, lib.row_width, lib.result_width

The plant is printed from the spec's own expressions with its named parameters as inputs
(`plant_function`), never from the generated NAME_plant.c, which holds them at their nominal
values; the controller is the folder's NAME.c as it ships. One library serves every plant of the
uncertainty: a scenario is a row of doubles (see the template's header).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from cfgen.codegen import cprint
from cfgen.core import toolchain
from cfgen.core.templating import environment
from cfgen.design import model
from cfgen.plan import plan
from cfgen.spec import expr
from cfgen.spec.folder import load_spec
from cfgen.spec.limits import MAX_DELAY
from cfgen.spec.schema import Spec
from cfgen.spec.uncertainty import Scenario
from cfgen.verify.harness import reference_source

SUBSTEPS = 4  # RK4 sub-steps per sample, as the harness and the firmware main
FLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-shared")


@dataclass(frozen=True)
class Library:
    path: Path          # the shared library
    n: int
    parameters: tuple[str, ...]
    dt: float

    @property
    def row_width(self) -> int:
        return 4 + 2 * self.n + len(self.parameters)

    @property
    def result_width(self) -> int:
        return 7


def plant_function(spec: Spec) -> ca.Function:
    """dx(x, u, t, p, f_scale, d) = f_model(x; p) + f_scale (f(x; p) - f_model(x; p)) + g(x; p) (x_{i+1} or
    u) + d disturbance(t, x; p), from the spec's text with the parameters as symbols (the plant that is
    drawn, not the model): f_scale scales what the controller does not know, f - f_model (all of f
    without [plant] f_model)."""
    n, states = spec.n, spec.plant.states
    names = [q.name for q in spec.plant.parameters]
    x, u, t = ca.SX.sym("x", n), ca.SX.sym("u"), ca.SX.sym("t")
    p, fscale, dist = ca.SX.sym("p", len(names)), ca.SX.sym("fscale"), ca.SX.sym("dist")
    env = {s: x[i] for i, s in enumerate(states)} | {q: p[j] for j, q in enumerate(names)} | {"t": t}
    allowed = set(env)
    unc = spec.uncertainty
    with model.as_written():
        dx = []
        for i in range(n):
            fi = expr.parse(spec.plant.f[i].text, allowed, f"plant.f[{i + 1}]").lower(env)
            gi = expr.parse(spec.plant.g[i].text, allowed, f"plant.g[{i + 1}]").lower(env)
            known = spec.plant.f_model
            fm = expr.parse(known[i].text, allowed, f"plant.f_model[{i + 1}]").lower(env) if known else 0.0
            d = unc.disturbance[i].lower(env) if unc.disturbance is not None else 0.0
            dx.append(fm + fscale * (fi - fm) + gi * (x[i + 1] if i + 1 < n else u) + dist * d)
        return ca.Function("campaign_plant", [x, u, t, p, fscale, dist], [ca.vertcat(*dx)])


def source(spec: Spec) -> str:
    """The campaign C of the folder whose spec this is."""
    fn = plant_function(spec)
    plant = cprint.print_function(
        fn, "campaign_plant", "const double *x, double u, double t, const double *p, double fscale, "
        "double dist, double *dx", "double", "double",
        [lambda k: f"x[{k}]", lambda k: "u", lambda k: "t", lambda k: f"p[{k}]", lambda k: "fscale",
         lambda k: "dist"], [lambda k: f"dx[{k}]"], None, ("x", "u", "t", "p", "fscale", "dist"))
    return environment().get_template("campaign_loop.c.j2").render(
        p=spec.name, np=len(spec.plant.parameters), np_names=", ".join(q.name for q in spec.plant.parameters)
        or "none", substeps=SUBSTEPS, max_delay=MAX_DELAY, dt=repr(float(spec.codegen.dt)),
        x0=", ".join(repr(float(v)) for v in spec.initial.x), reference=reference_source(spec),
        plant=plant.text, exact=plan.of(spec).exact,
        nominal=[repr(float(q.nominal)) for q in spec.plant.parameters])


def build(folder: Path | str, workdir: Path | str) -> Library:
    """Render and compile the folder's campaign library into workdir (the same sources and flags
    give the same file: a compile is skipped when the library for that content exists)."""
    folder = Path(folder).resolve()
    spec = load_spec(folder)
    src = Path(workdir) / f"{spec.name}_campaign.c"
    src.parent.mkdir(parents=True, exist_ok=True)
    src.write_text(source(spec))
    lib = toolchain.compile_shared([src, folder / f"{spec.name}.c"], [*FLAGS, f"-I{folder}"], Path(workdir),
                                   headers=(folder / f"{spec.name}.h",))
    return Library(lib, spec.n, tuple(q.name for q in spec.plant.parameters), spec.codegen.dt)


def row(spec: Spec, s: Scenario) -> list[float]:
    """A scenario as the library's row of doubles."""
    n, npar = spec.n, len(spec.plant.parameters)
    noise = s.noise or (0.0,) * n
    x0 = s.x0_offset or (0.0,) * n
    params = s.parameters or tuple(q.nominal for q in spec.plant.parameters)
    assert len(noise) == n and len(x0) == n and len(params) == npar
    return [s.f_scale, float(s.noise_seed), float(s.delay), s.disturbance, *noise, *x0, *params]
