"""The pipeline: spec -> validated model -> symbolic controller -> kernels -> rendered files.

With a target (`cortex-m4`), the rendered C is also cross-compiled and the size
figures (flash, RAM, stack) go into the generated README.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

from . import controller, cprint, discretize, kernels, model, render
from .errors import SpecError
from .spec import Spec

TARGETS = ("cortex-m4",)


@dataclass(frozen=True)
class Generated:
    spec: Spec
    kernels: kernels.Kernels
    rendered: render.Rendered
    sizes: object | None = None  # target.SizeReport when built for a target
    warnings: tuple[str, ...] = ()

    @property
    def state_size(self) -> int:
        return 4 * self.spec.n + 1

    @property
    def operations(self) -> dict[str, int]:
        return {k: getattr(self.kernels, k).operations for k in ("output", "derivative", "step", "plant")}


def generate(spec: Spec, target: str | None = None) -> Generated:
    """Everything for one spec, in memory (nothing is written to the output folder)."""
    try:
        return _generate(spec, target)
    except cprint.LiteralError as exc:  # e.g. a parameter of 1e39 in a float build
        raise located(spec, SpecError("codegen.real", f"{exc}: the spec's numbers must fit in {spec.codegen.real}"))
    except SpecError as exc:
        raise located(spec, exc) from None


def located(spec: Spec, exc: SpecError) -> SpecError:
    """The error with the spec's file in front of its key (the checks after spec.py know only the key)."""
    src = spec.source
    if not src or exc.where == src or exc.where.startswith(f"{src}: "):
        return exc
    return SpecError(f"{src}: {exc.where}" if exc.where else src, exc.message)


def _generate(spec: Spec, target: str | None) -> Generated:
    ctrl = controller.build(model.build(spec))
    warning = discretize.check_dt(ctrl)  # refuses an unstable dt unless the spec allows it
    warnings = (warning,) if warning else ()
    cg = spec.codegen
    ks = kernels.build(ctrl, spec.name, cg.real, cg.dt, cg.integrator)
    rendered = render.render(spec, ks)
    if target is None:
        return Generated(spec, ks, rendered, None, warnings)
    from . import target as tgt  # the cross toolchain is needed only here

    with tempfile.TemporaryDirectory(prefix="cfgen-size-") as tmp:
        render.write(rendered, Path(tmp))
        sizes = tgt.cross_compile(Path(tmp), spec.name, Path(tmp))
    return Generated(spec, ks, render.render(spec, ks, sizes), sizes, warnings)


def build(spec: Spec, out_dir: Path, target: str | None = None) -> tuple[Generated, list[Path]]:
    """Generate and write the folder for `spec` into out_dir."""
    gen = generate(spec, target)
    return gen, render.write(gen.rendered, Path(out_dir))
