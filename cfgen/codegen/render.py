"""Rendering: templates + kernels -> the files of a generated folder (as bytes).

Every file is rendered whole from a Jinja2 template (StrictUndefined: a missing
value is an error, never an empty string), in memory; cfgen.core.output writes them.
The templates are the package cfgen.templates (templates/ in the source tree,
cfgen/templates/ in a wheel), read through importlib, installed or editable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from cfgen import __version__
from cfgen.codegen import cprint
from cfgen.codegen.printed import Kernels
from cfgen.core import status, text
from cfgen.core.numbers import fmt
from cfgen.core.templating import environment
from cfgen.design import controller, designs
from cfgen.plan import plan
from cfgen.plan.layout import StateLayout
from cfgen.spec.folder import spec_file, spec_hash
from cfgen.spec.schema import Spec
from cfgen.targets.base import Target
from cfgen.targets.sizes import SizeReport
from cfgen.targets.stepcost import StepCost, target_json

TEMPLATES = {  # file in the generated folder (p: the prefix) -> template
    "{p}.h": "controller.h.j2",
    "{p}.c": "controller.c.j2",
    "{p}_sim.h": "sim.h.j2",
    "{p}_sim.c": "sim.c.j2",
    "{p}_plant.h": "plant.h.j2",
    "{p}_plant.c": "plant.c.j2",
    "CMakeLists.txt": "CMakeLists.txt.j2",
    "{p}.mk": "NAME.mk.j2",
    "example/main.c": "example_main.c.j2",
    "README.md": "README.md.j2",
}
KERNELS = ("output", "derivative", "step", "gains", "plant", "reference", "start")


def per_step_text(vals) -> str:
    """A per-step parameter as the comments show it: one number when all are equal, else a list."""
    vals = list(vals)
    return fmt(vals[0]) if len(set(vals)) == 1 else "[" + ", ".join(fmt(v) for v in vals) + "]"


def context(spec: Spec, kernels: Kernels, target: Target, sizes: SizeReport | None = None,
            cost: StepCost | None = None) -> dict:
    """The templates' variables; `target`: the build's target, whose flags the build files name."""
    real = spec.codegen.real
    P = text.macro_prefix(spec.name)
    u_zero = min(max(0.0, spec.actuator.u_min), spec.actuator.u_max)  # 0, or the limit nearest to it
    return {
        "p": spec.name,
        "P": P,
        "spec_hash": spec_hash(spec),
        "n": spec.n,
        "real": real,
        "version": __version__,
        "dt_literal": cprint.literal(spec.codegen.dt, real),
        **_state(spec, kernels.layout, P),
        **_plant(spec),
        "params": _params(spec),
        "network": _network(spec),
        "kernels": {k: getattr(kernels, k).text for k in KERNELS},
        "rbf": kernels.rbf,
        "ops": {k: getattr(kernels, k).operations for k in KERNELS},
        "sizes": sizes,
        "cost": cost,
        "status": status.STATUS,
        "status_notes": list(status.NOTES.items()),
        "err_mask": status.ERR_MASK,
        "zero": cprint.literal(0.0, real),
        "u_zero": cprint.literal(u_zero, real),
        "u_zero_text": fmt(u_zero),
        "guard": guard_context(spec, u_zero),
        "actuator": _actuator(spec),
        "rate_hz": _rate(spec.codegen.dt),
        **_clock(spec),
        "cpu_flags": " ".join(target.cpu_flags),
        "target": target,
        "rin": reference_input(spec),
        "design": {"compensation": spec.design.compensation, "reference": spec.design.reference},
        "equations": equations(spec),
    }


def _state(spec: Spec, lay: StateLayout, P: str) -> dict:
    """The controller state as the templates declare and start it: its struct's fields and comments,
    NAME_init's assignments, and its size."""
    real, initial = spec.codegen.real, lay.initial(spec)
    return {
        "nw": lay.size,
        "state": {"fields": lay.c_fields(P), "doc": lay.c_doc(), "finite": lay.c_finite_loops(P, "s"),
                  "names": ", ".join(b.name for b in lay.blocks), "formula": lay.size_formula},
        "init": [f"{lay.lvalue(k, 's')} = {cprint.literal(v, real)};" for k, v in enumerate(initial)],
        "init_zero": all(v == 0.0 for v in initial),  # the paper's initial state
        "state_words": _state_words(spec, lay.size),
        "state_bytes": _state_words(spec, lay.size) * (4 if real == "float" else 8),
    }


def _plant(spec: Spec) -> dict:
    """The plant and the reference as the comments state them, printed from the trees (never the user's text)."""
    pl = spec.plant
    return {
        "states": list(pl.states),
        "gains": [e.canonical for e in pl.g],
        "f": [e.canonical for e in pl.f],
        "f_model": [e.canonical for e in pl.f_model] if pl.f_model is not None else None,
        "sensors": [f"x[{i}] = {s}" + (f" ({pl.units[i]})" if pl.units else "") for i, s in enumerate(pl.states)],
        "input_unit": pl.input_unit,
        "y_r": spec.y_r.canonical,
    }


def _params(spec: Spec) -> dict:
    """The parameters as the generated comments state them."""
    fp, cp, kp, rb = spec.filter, spec.compensation, spec.control, spec.rbf
    if rb.range is not None and isinstance(rb.range[0], tuple):
        centers = "evenly spaced on " + ", ".join(f"[{fmt(lo)}, {fmt(hi)}]" for lo, hi in rb.range) + " per state"
    elif rb.range is not None:
        centers = f"evenly spaced on [{fmt(rb.range[0])}, {fmt(rb.range[1])}] in every coordinate"
    else:
        centers = "as given in the spec"
    return {
        "beta": per_step_text(fp.beta), "gamma": per_step_text(fp.gamma),
        "a": fmt(cp.a), "b": fmt(cp.b), "c": fmt(cp.c),
        "k": per_step_text(kp.k), "eps": per_step_text(kp.eps), "h": per_step_text(kp.h),
        "sigma": per_step_text(kp.sigma),
        "nodes": rb.nodes, "width": fmt(rb.width) if rb.widths is None else per_step_text(rb.widths) + " per state",
        "centers": centers,
        "dt": fmt(spec.codegen.dt), "integrator": spec.codegen.integrator,
    }


def equations(spec: Spec) -> dict:
    """The comment text of the spec's design, from its strategy classes (cfgen.design: each value documents
    its own equations), and whether it is the paper's design as printed (the paper's compensation with the
    command filter, which the comments show in the paper's own notation)."""
    st = designs.strategies_of(spec)
    ref: Any = st.reference  # a strategy class of cfgen.design.command
    comp: Any = st.compensation  # of cfgen.design.compensation
    printed = (ref, comp) == (controller.PAPER.reference, controller.PAPER.compensation)  # either network
    return {"printed": printed, "commands": ref.commands_doc, "start_reference": ref.start_doc,
            "chain": comp.chain_doc, "rates": comp.rates_doc, "start_compensation": comp.start_doc,
            "saturation": comp.saturation_doc}


def reference_input(spec: Spec) -> dict:
    """How the generated functions take the reference: `NAME_real y_r`, or with reference = exact
    `const NAME_real r[NAME_NR]` (r[0] = y_r, r[1] = y_r'; docs/designs.md)."""
    p, P = spec.name, text.macro_prefix(spec.name)
    if plan.of(spec).exact:
        return {"exact": True, "decl": f"const {p}_real r[{P}_NR]", "arg": "r", "text": "r",
                "nonfinite": "(isfinite(r[0]) == 0) || (isfinite(r[1]) == 0)", "local": f"r[{P}_NR]", "y": "r[0]"}
    return {"exact": False, "decl": f"{p}_real y_r", "arg": "y_r", "text": "y_r", "nonfinite": "isfinite(y_r) == 0",
            "y": "y_r", "local": "y_r"}


def _network(spec: Spec) -> dict:
    """The network term and the projection of the estimates, for the comments (docs/designs.md)."""
    weights = plan.of(spec).vector_estimates
    bounds = spec.control.theta_bounds(spec.n)
    finite = any(math.isfinite(b) for b in bounds)
    return {"weights": weights,
            "theta_max": per_step_text(bounds) if finite else None,
            "projection": "theta_i scaled into the ball |theta_i| <= theta_max_i" if weights
            else "theta_i <- min(theta_i, theta_max_i)"}


def _actuator(spec: Spec) -> dict:
    """The actuator limits as C literals (None: no limit on that side) and as text."""
    act, real = spec.actuator, spec.codegen.real
    lo, hi = (cprint.literal(v, real) if math.isfinite(v) else None for v in (act.u_min, act.u_max))
    text = f"{'[' + fmt(act.u_min) if lo else '(-inf'}, {fmt(act.u_max) + ']' if hi else '+inf)'}"
    return {"limited": act.limited, "u_min": lo, "u_max": hi, "range": text}


def _state_words(spec: Spec, nw: int) -> int:
    """sizeof(NAME_state) in reals: the NW reals, u_last, the restart's counter and the stale check's
    x_last[N], y_r_last and counter (each counter a real's size: no padding)."""
    gd = spec.guard
    return nw + 1 + (1 if gd.restart_after else 0) + (spec.n + 2 if gd.stale_after else 0)


def guard_context(spec: Spec, u_zero: float = 0.0) -> dict:
    """The guard settings: the floor literal and how the safe u (u_zero with safe_u = "zero") reads in C and in
    comments (templates/guard.c.j2 reads them too, for NAME.c and the tune loop)."""
    gd, real, p = spec.guard, spec.codegen.real, spec.name
    hold = gd.safe_u == "hold"
    if hold:
        doc = f'u_last, the u of the last good sample of {p}_step (safe_u = "hold")'
    elif u_zero == 0.0:
        doc = '0 (safe_u = "zero")'
    else:
        doc = f'{fmt(u_zero)}, the actuator limit nearest to 0 (safe_u = "zero"; 0 is outside the limits)'
    limits = {}
    for key in ("x_min", "x_max"):
        vals = getattr(gd, key)
        limits[key] = None if vals is None else {"c": ", ".join(cprint.literal(v, real) for v in vals),
                                                 "text": per_step_text(vals)}
    u_abs = gd.u_abs_max
    return {"floor": cprint.literal(gd.g_floor, real), "floor_text": fmt(gd.g_floor), "hold": hold,
            "safe_c": "s->u_last" if hold else cprint.literal(u_zero, real),
            "safe_short": "s->u_last" if hold else fmt(u_zero), "safe_doc": doc,
            "safe_name": "the last good u (hold)" if hold else fmt(u_zero),
            "x_min": limits["x_min"], "x_max": limits["x_max"], "x_limited": gd.x_limited,
            "u_abs_max": cprint.literal(u_abs, real) if math.isfinite(u_abs) else None,
            "u_abs_max_text": fmt(u_abs) if math.isfinite(u_abs) else None,
            "restart_after": gd.restart_after or None,  # [guard] restart_after (None: off)
            "stale_after": gd.stale_after or None,  # [guard] stale_after (None: off)
            "counter": "uint32_t" if real == "float" else "uint64_t"}  # its counter in the state: no padding


def _clock(spec: Spec) -> dict:
    """example/main.c keeps time as (blocks, ticks within a block): a block is one second when
    1/dt is a whole number of Hz, else 1000 samples."""
    dt = spec.codegen.dt
    ticks = _rate(dt) or 1000
    block = 1.0 if _rate(dt) else ticks * dt
    years = 2.0 ** 32 * block / 3.15576e7
    return {"block_ticks": ticks, "block_s": fmt(block), "block_literal": cprint.literal(block, spec.codegen.real),
            "wrap_text": f"{years:.3g} years"}


def _rate(dt: float) -> int | None:
    """1/dt in Hz when it is a whole number, else None."""
    hz = 1.0 / dt
    return int(round(hz)) if abs(hz - round(hz)) < 1e-9 * hz else None


@dataclass(frozen=True)
class Rendered:
    files: dict[str, bytes]  # file name -> content, in a fixed order


def render(spec: Spec, kernels: Kernels, target: Target, sizes: SizeReport | None = None,
           cost: StepCost | None = None) -> Rendered:
    """All files of the folder for `target` (its flags in the build files); `sizes` (its size report)
    and `cost` (its step cost) add the measured figures to the README and target.json."""
    env = environment()
    ctx = context(spec, kernels, target, sizes, cost)
    files = {}
    for pattern, tpl in TEMPLATES.items():
        files[pattern.format(p=spec.name)] = env.get_template(tpl).render(ctx).encode()
    files["spec.json"] = spec_file(spec)
    if sizes is not None:
        files["target.json"] = target_json(sizes, cost)
    return Rendered(files)
