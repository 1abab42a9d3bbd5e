"""The pipeline: spec -> validated model -> symbolic controller -> kernels -> rendered files.

With a target (a name of `registry.names()`: the modules of cfgen/targets/), the rendered C is also
cross-compiled and the size figures (flash, RAM, stack) go into the generated README.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

from cfgen.codegen import cprint, discretize, kernels, render
from cfgen.codegen.printed import Kernels
from cfgen.core import output
from cfgen.core.errors import SpecError
from cfgen.design import designs, model
from cfgen.design.controller import Controller
from cfgen.spec.schema import Spec
from cfgen.targets import registry
from cfgen.targets.sizes import SizeReport
from cfgen.targets.stepcost import StepCost


@dataclass(frozen=True)
class Generated:
    spec: Spec
    kernels: Kernels
    rendered: render.Rendered
    sizes: SizeReport | None = None  # when built for a target
    warnings: tuple[str, ...] = ()
    controller: Controller | None = None  # the symbolic controller, for the checks of the same command
    cost: StepCost | None = None  # when built for a target with an emulator: NAME_step's instructions

    @property
    def state_size(self) -> int:
        return self.kernels.layout.size

    @property
    def operations(self) -> dict[str, int]:
        return {k: getattr(self.kernels, k).operations for k in ("output", "derivative", "step", "plant")}


def generate(spec: Spec, target: str | None = None, clock_hz: float | None = None) -> Generated:
    """Everything for one spec, in memory (nothing is written to the output folder). With a target,
    the sizes and the step's cost (at clock_hz, by default the target's) go into the README."""
    try:
        return _generate(spec, target, clock_hz)
    except cprint.LiteralError as exc:  # e.g. a parameter of 1e39 or 1e-50 in a float build
        key = blame(spec, exc.value)
        what = "" if key != "codegen.real" else " (derived from the spec's numbers)"
        raise located(spec, SpecError(key, f"{exc}{what}: a {spec.codegen.real} build needs every non-zero constant "
                        f"between {cprint.smallest_normal(spec.codegen.real):.6g} and "
                        f"{cprint.largest(spec.codegen.real):.6g} in magnitude")) from None
    except SpecError as exc:
        raise located(spec, exc) from None


def located(spec: Spec, exc: SpecError) -> SpecError:
    """The error with the spec's file in front of its key (the checks after spec.py know only the key)."""
    src = spec.source
    if not src or exc.where == src or exc.where.startswith(f"{src}: "):
        return exc
    return SpecError(f"{src}: {exc.where}" if exc.where else src, exc.message)


_NUMBER = re.compile(r"(?<![\w.])(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
_EXPRESSIONS = ("plant.f[", "plant.g[", "plant.f_model[", "reference.y_r")


def spec_numbers(spec: Spec):
    """(key, value) of every number the spec gives, including the literals in its expressions."""

    def walk(node, key: str):
        if isinstance(node, dict):
            for k, v in node.items():
                yield from walk(v, f"{key}.{k}" if key else k)
        elif isinstance(node, list):
            for i, v in enumerate(node):
                yield from walk(v, f"{key}[{i + 1}]")
        elif isinstance(node, (int, float)) and not isinstance(node, bool):
            yield key, float(node)
        elif isinstance(node, str) and key.startswith(_EXPRESSIONS):
            for tok in _NUMBER.findall(node):
                try:
                    yield key, float(tok)
                except OverflowError:  # pragma: no cover - refused by the parser
                    pass

    yield from walk(spec.to_dict(), "")


def blame(spec: Spec, value: float) -> str:
    """The spec key holding `value` (a number, or a literal in an expression), else codegen.real."""
    return next((k for k, v in spec_numbers(spec) if abs(v) == abs(value)), "codegen.real")


def check_numbers(spec: Spec) -> None:
    """Every number the spec gives must be a C literal of its real type (LiteralError if not)."""
    for _, v in spec_numbers(spec):
        if math.isfinite(v):
            cprint.literal(v, spec.codegen.real)


def _generate(spec: Spec, target: str | None, clock_hz: float | None = None, compare: bool = True) -> Generated:
    check_numbers(spec)  # the spec's own numbers first, so the error names their key
    mdl = model.build(spec)  # refuses a g_i that is zero; warns where it cannot decide
    ctrl = designs.build_controller(spec, mdl)  # the spec's [design]
    warning = discretize.check_dt(ctrl)  # refuses an unstable dt unless the spec allows it
    warnings = mdl.warnings + ((warning,) if warning else ())
    cg = spec.codegen
    ks = kernels.build(ctrl, spec.name, cg.real, cg.dt, cg.integrator)
    tgt = registry.get(target or registry.DEFAULT)  # whose flags the build files name
    rendered = render.render(spec, ks, tgt)
    if target is None:
        return Generated(spec, ks, rendered, None, warnings, ctrl)
    with tempfile.TemporaryDirectory(prefix="cfgen-size-") as tmp:
        output.write_files(rendered.files, Path(tmp))
        sizes = tgt.measure(Path(tmp), Path(tmp))
        cost = tgt.step_cost(Path(tmp), Path(tmp) / "cost", ks.reference.text, clock_hz)
    if cost is not None and compare and cg.real == "double" and tgt.fpu == "single":
        cost = _with_float_figure(spec, target, clock_hz, cost)
    return Generated(spec, ks, render.render(spec, ks, tgt, sizes, cost), sizes, warnings, ctrl, cost=cost)


def _with_float_figure(spec: Spec, target: str, clock_hz: float | None, cost: StepCost) -> StepCost:
    """A double build's cost with the float build's worst step beside it (a single-precision FPU)."""
    try:
        other = _generate(spec.with_codegen(real="float"), target, clock_hz, compare=False).cost
    except (SpecError, cprint.LiteralError) as exc:  # e.g. a constant a float cannot hold
        return dataclasses.replace(cost, float_note=str(exc))
    return dataclasses.replace(cost, float_worst=None if other is None else other.worst)


def build(spec: Spec, out_dir: Path | str, target: str | None = None,
          force: bool = False, clock_hz: float | None = None) -> tuple[Generated, output.Written]:
    """Generate the folder for `spec` and put it at out_dir, whole (the rules: cfgen.core.output).

    A folder at out_dir that cfgen did not make, or that was changed since, is refused
    (SpecError) before any work, unless force: then it is moved aside and kept."""
    notes = output.prepare(out_dir, force)
    gen = generate(spec, target, clock_hz)
    written = output.write_folder(gen.rendered.files, out_dir, force)
    written.notes[:0] = notes
    return gen, written
