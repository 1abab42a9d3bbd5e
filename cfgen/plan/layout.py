"""The controller state's layout: which reals, in which order, under which C names.

The flat controller state of order n is a list of named blocks, each an array with
n + `extra` rows and `cols` columns (cols = 0: a vector). The paper's design (H. Li 2025):

    z[i][0], z[i][1]  i = 1..n     command filter i          (eq. 3)
    phi[i]            i = 1..n+1   compensation signals      (eq. 23)
    theta[i]          i = 1..n     adaptive estimates         (eq. 16)

4n+1 reals. The layout is API, not equations: the symbolic controller, the C printer and
templates, the Python binding, the NumPy reference, the metrics, plots and reports all take
their offsets, C lvalues (`s->z[1][0]`), labels and initial values from one `StateLayout`.
A design with more state (a weight vector per step, another compensation signal) gives its
own tuple of `Block`s; nothing else in cfgen spells out the layout.

The blocks marked `linear` (the filters and the compensation: one linear system in the
filter inputs v, which the zero-order-hold integrators solve exactly) come first.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Block:
    """One named array of the state, independent of n."""

    name: str  # C struct field, and the stem of its labels
    extra: int  # rows = n + extra
    cols: int  # 0: a vector s->name[i]; else a matrix s->name[i][j], j < cols
    equation: str  # where its rate comes from, for comments: "eq. 3"
    what: str  # for the header's comment: "command filter i"
    note: str = ""  # appended to the header's comment
    linear: bool = False  # part of the linear block (filters and compensation), solved exactly by zoh-*
    initial: str | None = None  # field of spec.initial holding its initial values (None: zeros)
    first: int = 1  # the index i of row 0 in labels and comments (filter r + 2 is row r with reference = exact)
    cols_c: str = ""  # the column count as C text, "{p}" the prefix (default: the number)

    def rows(self, n: int) -> int:
        return n + self.extra

    def size(self, n: int) -> int:
        return self.rows(n) * max(1, self.cols)

    def element(self, r: int | str, c: int | str | None) -> str:
        """`name[r][c]` or `name[r]` (r, c: C indices or index expressions)."""
        return f"{self.name}[{r}]" + (f"[{c}]" if c is not None else "")

    def label(self, r: int, c: int | None, compact: bool = False) -> str:
        """z_{1,2} / phi_1 (compact: z1,2 / phi1), 1-based, for comments, plots and reports."""
        i = r + self.first
        if c is None:
            return f"{self.name}{i}" if compact else f"{self.name}_{i}"
        return f"{self.name}{i},{c + 1}" if compact else f"{self.name}_{{{i},{c + 1}}}"


FILTERS = Block("z", 0, 2, "eq. 3", "command filter i", " (z[i][0] = z_{i,1} tracks its input)", linear=True,
                initial="z")
PHI = Block("phi", 1, 0, "eq. 23", "filtering-error compensation signals", linear=True, initial="phi")
THETA = Block("theta", 0, 0, "eq. 16", "adaptive estimates", initial="theta")
PAPER_BLOCKS: tuple[Block, ...] = (FILTERS, PHI, THETA)
# docs/designs.md: with reference = "exact" filter 1 is absent (row r of z is filter r + 2; no z for n = 1)
EXACT_FILTERS = Block("z", -1, 2, "eq. 3", "command filter i+1", " (z[i][0] tracks alpha_{i}; filter 1 is absent: "
                      "y_r and y_r' are used directly)", linear=True, initial="z", first=2)
XI = Block("xi", 0, 0, "Farrell et al. 2009", "compensation signals (standard)", initial="xi")


def weights_block(nodes: int) -> Block:
    """network = "weights" (docs/designs.md): theta[i][0..nodes-1] the RBF weights of step i,
    theta[i][nodes] its bias node's weight."""
    return Block("theta", 0, nodes + 1, "docs/designs.md", "network weights of step i",
                 f" (j < {nodes}: RBF node j + 1; j = {nodes}: the bias node)", initial="theta",
                 cols_c=f"{p_nodes('{p}')} + 1")


def p_nodes(p: str) -> str:
    """The C macro of the RBF node count."""
    return f"{p}_NODES"


@dataclass(frozen=True)
class Entry:
    """One real of the flat state."""

    block: Block
    row: int
    col: int | None  # None for a vector block

    @property
    def element(self) -> str:
        return self.block.element(self.row, self.col)


@dataclass(frozen=True)
class StateLayout:
    """The flat controller state of order n: blocks in order, row-major within a block."""

    n: int
    blocks: tuple[Block, ...] = PAPER_BLOCKS

    def __post_init__(self) -> None:
        flags = [b.linear for b in self.blocks]
        if flags != sorted(flags, reverse=True):
            raise ValueError("the linear blocks must come first in the layout")
        if len({b.name for b in self.blocks}) != len(self.blocks):
            raise ValueError("block names must differ")

    # -- sizes and offsets -----------------------------------------------------------------
    @property
    def size(self) -> int:
        """Reals in the flat state (the C's NAME_NW)."""
        return sum(b.size(self.n) for b in self.blocks)

    @property
    def linear_size(self) -> int:
        """Reals of the linear block, state[0 : linear_size]."""
        return sum(b.size(self.n) for b in self.blocks if b.linear)

    @property
    def size_formula(self) -> str:
        """The size in n, for comments: '4n+1'."""
        a = sum(max(1, b.cols) for b in self.blocks)
        c = sum(max(1, b.cols) * b.extra for b in self.blocks)
        return f"{a}n" + (f"{c:+d}" if c else "")

    def block(self, name: str) -> Block:
        for b in self.blocks:
            if b.name == name:
                return b
        raise KeyError(name)

    def offset(self, name: str) -> int:
        k = 0
        for b in self.blocks:
            if b.name == name:
                return k
            k += b.size(self.n)
        raise KeyError(name)

    def slice(self, name: str, col: int | None = None) -> slice:
        """The block's entries in the flat state; with col, only that column of a matrix block."""
        b, k = self.block(name), self.offset(name)
        if col is None:
            return slice(k, k + b.size(self.n))
        return slice(k + col, k + b.size(self.n), b.cols)

    def index(self, name: str, row: int, col: int | None = None) -> int:
        """Flat index of name[row] or name[row][col] (0-based C indices)."""
        b = self.block(name)
        if b.cols and col is None:
            raise ValueError(f"{name} is a matrix block: give its column")
        return self.offset(name) + (row * b.cols + (col or 0) if b.cols else row)

    def take(self, s: Any, name: str, col: int | None = None) -> list:
        """The entries of `s` (an SX vector, a NumPy array, ...) of a block (or one column), as a list."""
        sl = self.slice(name, col)
        return [s[k] for k in range(sl.start, sl.stop, sl.step or 1)]

    @property
    def entries(self) -> list[Entry]:
        out = []
        for b in self.blocks:
            for r in range(b.rows(self.n)):
                out += [Entry(b, r, c) for c in range(b.cols)] if b.cols else [Entry(b, r, None)]
        return out

    # -- names -----------------------------------------------------------------------------
    def lvalue(self, k: int, ptr: str) -> str:
        """C lvalue of flat entry k through struct pointer `ptr`: s->z[1][0]."""
        return f"{ptr}->{self.entries[k].element}"

    def labels(self, compact: bool = False) -> list[str]:
        """z_{1,1}, ..., phi_1, ..., theta_1, ... in layout order (compact: z1,1, phi1)."""
        return [e.block.label(e.row, e.col, compact) for e in self.entries]

    def equations(self) -> list[str]:
        """The equation each entry's rate comes from, in layout order."""
        return [e.block.equation for e in self.entries]

    # -- C text for the templates ----------------------------------------------------------
    def _dim(self, b: Block, p: str) -> str:
        return f"{p}_N" + (f" {'+' if b.extra > 0 else '-'} {abs(b.extra)}" if b.extra else "")

    def c_fields(self, p: str) -> list[str]:
        """The struct's declarators, without the type: 'z[NAME_N][2]', 'phi[NAME_N + 1]'."""
        return [f"{b.name}[{self._dim(b, p)}]" + (f"[{b.cols_c.format(p=p) or b.cols}]" if b.cols else "")
                for b in self.blocks]

    def c_doc(self) -> list[str]:
        """One comment line per block: element, index range, what it is and its equation."""
        out = []
        for b in self.blocks:
            elems = (f"{b.name}[i][j]" if b.cols > 4 else ", ".join(f"{b.name}[i][{j}]" for j in range(b.cols))
                     if b.cols else f"{b.name}[i]")
            rng = "i = 1..n" + (f"{b.extra:+d}" if b.extra else "")
            out.append(f"{elems:<16}  {rng:<11}  {b.what}, {b.equation}{b.note}")
        return out

    def c_finite_loops(self, p: str, ptr: str) -> list[tuple[str, str]]:
        """(loop condition on i, disjunction of `(isfinite(..) == 0)`) covering every entry, one loop per row
        count (isfinite returns an int: compared, not negated, for MISRA rule 10.1)."""
        groups: dict[int, list[Block]] = {}
        for b in self.blocks:
            groups.setdefault(b.extra, []).append(b)
        out = []
        for extra, blocks in groups.items():
            bound = f"({p}_N {'+' if extra > 0 else '-'} {abs(extra)})"
            cond = {0: f"i < {p}_N", 1: f"i <= {p}_N"}.get(extra, f"i < {bound}")
            tests = [f"(isfinite({ptr}->{b.element('i', j)}) == 0)" for b in blocks
                     for j in (range(b.cols) if b.cols else [None])]
            out.append((cond, " || ".join(tests)))
        return out

    # -- values ----------------------------------------------------------------------------
    def initial(self, spec: Any) -> list[float]:
        """The spec's initial controller state, flat (blocks without initial values in the spec: 0)."""
        out: list[float] = []
        for b in self.blocks:
            vals: Sequence[Any] | None = getattr(spec.initial, b.initial) if b.initial else None
            if vals is None:
                out += [0.0] * b.size(self.n)
                continue
            for v in list(vals)[len(vals) - b.rows(self.n):]:  # exact reference: filters 2..n of initial.z
                out += [float(e) for e in v] if b.cols else [float(v)]
        return out
