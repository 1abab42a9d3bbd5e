"""The pipeline: spec -> validated model -> symbolic controller -> kernels -> rendered files."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from . import controller, kernels, model, render
from .spec import Spec


@dataclass(frozen=True)
class Generated:
    spec: Spec
    rendered: render.Rendered
    operations: dict[str, int]

    @property
    def state_size(self) -> int:
        return 4 * self.spec.n + 1


def generate(spec: Spec) -> Generated:
    """Everything for one spec, in memory (nothing is written)."""
    ctrl = controller.build(model.build(spec))
    cg = spec.codegen
    ks = kernels.build(ctrl, spec.name, cg.real, cg.dt, cg.integrator)
    ops = {k: getattr(ks, k).operations for k in ("output", "derivative", "step", "plant")}
    return Generated(spec, render.render(spec, ks), ops)


def build(spec: Spec, out_dir: Path) -> tuple[Generated, list[Path]]:
    """Generate and write the folder for `spec` into out_dir."""
    gen = generate(spec)
    return gen, render.write(gen.rendered, Path(out_dir))
