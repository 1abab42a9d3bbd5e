"""What the codegen stage hands the templates: one controller's kernels printed as C (`Kernels`,
made by `kernels.build`) and the facts of its RBF helper NAME_rbf (`Helper`, made by `rbf.helper`).

Records only, below the modules that build them, so that `render` (and whatever reads a build)
takes them without the design stage the builders read.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from cfgen.codegen.cprint import Kernel
from cfgen.plan.layout import StateLayout


@dataclass(frozen=True)
class Helper:
    """What templates/rbf.c.j2 needs to write NAME_rbf."""

    kind: str  # "grid" (the recurrence) | "table" (direct sum over static tables) | "unrolled"
    weights: bool  # psi holds the nodes (n rows of N), else Psi_1..Psi_n
    size: str  # C size of psi
    nodes: int
    exp: str  # exp or expf
    zero: str
    one: str
    half: str
    two: str
    block: int = 0  # grid: restart every `block` nodes
    shared: bool = False  # grid: both first ratios of an inner peak from one exp (every exp(A_i) is safe)
    tables: dict[str, str] = field(default_factory=dict)  # static const name -> C initializer
    rows: tuple[str, ...] = ()  # table: the centers, one initializer per node
    text: str = ""  # unrolled: the printed function
    exps: str = ""  # exp calls per call, for the comment


@dataclass(frozen=True)
class Kernels:
    """The printed kernels of one controller, as the templates take them."""

    output: Kernel
    derivative: Kernel
    step: Kernel
    gains: Kernel
    plant: Kernel
    reference: Kernel
    start: Kernel  # the consistent start of NAME_init_at (docs/designs.md), psi as an input
    layout: StateLayout  # the state the kernels read and write
    rbf: Helper  # NAME_rbf(x, psi): the RBF features that output, derivative and step take as psi
