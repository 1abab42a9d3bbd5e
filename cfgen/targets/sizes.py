"""The size report of a cross-compiled controller: flash, RAM, worst-case stack, undefined symbols.

The readers work on objects a target's toolchain made (`section_sizes` with its `size -A`,
`undefined_symbols` and `symbol_size` with its `nm`, `worst_stack` on GCC's
`-fcallgraph-info=su` output); `cfgen.targets.base.Target.measure` puts them together into a
`SizeReport`. `double_precision_symbols` picks, from undefined symbols, those that reveal
double precision (software double routines, double libm functions); `format_size_report`
is the text `cfgen build --target` prints.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from cfgen.core.toolchain import ToolError, run

# C99 <math.h> functions in their double form (the float forms end in 'f').
_DOUBLE_LIBM = frozenset("""
    acos asin atan atan2 cos sin tan acosh asinh atanh cosh sinh tanh
    exp exp2 expm1 frexp ldexp log log10 log1p log2 logb ilogb modf scalbn scalbln
    cbrt fabs hypot pow sqrt erf erfc lgamma tgamma ceil floor nearbyint rint lrint
    llrint round lround llround trunc fmod remainder remquo copysign nan nextafter
    nexttoward fdim fmax fmin fma
""".split())
# Software double routines: ARM EABI names (__aeabi_dadd, __aeabi_f2d, __aeabi_i2d, ...)
# and the generic libgcc names (__adddf3, __extendsfdf2, __floatsidf, __fixdfsi, ...).
_DOUBLE_RUNTIME = re.compile(r"^__aeabi_(d\w+|\w+2d)$|^__[a-z]+df[a-z0-9]*$")


@dataclass(frozen=True)
class SizeReport:
    """Sizes of a controller built for a target, in bytes."""

    name: str
    real: str                     # "float" or "double", from the folder's spec.json
    text: int                     # controller object (NAME.o)
    rodata: int
    data: int
    bss: int
    state: int                    # sizeof(NAME_state) on the target
    stack: int                    # worst-case stack of NAME_step over the code of NAME.c
    stack_path: tuple[str, ...]   # the call chain giving it, NAME_step first
    stack_bounded: bool           # False: dynamic stack, recursion or an indirect call
    external_calls: tuple[str, ...]  # called from NAME_step, not in NAME.c: stack not included
    undefined: tuple[str, ...]    # nm -u NAME.o
    plant_flash: int              # NAME_plant.o text + rodata (simulation only)
    plant_undefined: tuple[str, ...]
    compiler: str                 # the cross compiler's `--version`, first line: the figures depend on it
    target: str                   # the target's name (cortex-m4), as `--target` takes it
    title: str                    # the target as the README names it (Cortex-M4F)
    command: str                  # the compiler and the flags that matter, as the README shows them

    @property
    def flash(self) -> int:
        return self.text + self.rodata

    @property
    def ram(self) -> int:
        return self.state + self.data + self.bss


def section_sizes(obj: Path, size_tool: str) -> dict[str, int]:
    """{"text", "rodata", "data", "bss"} sizes of an object, from `size -A`."""
    out = run([size_tool, "-A", str(obj)])
    sizes = dict.fromkeys(("text", "rodata", "data", "bss"), 0)
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[0].startswith(".") and parts[1].isdigit():
            kind = parts[0][1:].split(".")[0]
            if kind in sizes:
                sizes[kind] += int(parts[1])
    return sizes


def undefined_symbols(obj: Path, nm_tool: str) -> tuple[str, ...]:
    out = run([nm_tool, "-u", str(obj)])
    return tuple(sorted({line.split()[-1] for line in out.splitlines() if line.strip()}))


def symbol_size(obj: Path, symbol: str, nm_tool: str) -> int:
    """The size of a data object defined in `obj` (from `nm -S`)."""
    nm = run([nm_tool, "-S", str(obj)])
    m = re.search(rf"^[0-9a-f]+ ([0-9a-f]+) [BbCD] {re.escape(symbol)}$", nm, re.M)
    if m is None:
        raise ToolError(f"cannot read the size of {symbol} from:\n{nm}")
    return int(m.group(1), 16)


_CI_NODE = re.compile(r'node:\s*\{\s*title:\s*"([^"]*)"\s*label:\s*"([^"]*)"')
_CI_EDGE = re.compile(r'edge:\s*\{\s*sourcename:\s*"([^"]*)"\s*targetname:\s*"([^"]*)"')
_CI_STACK = re.compile(r"\\n(\d+) bytes \(([a-z,]+)\)")


def worst_stack(ci_text: str, root: str) -> tuple[int, tuple[str, ...], bool, tuple[str, ...]]:
    """Worst-case stack of `root` from a GCC `-fcallgraph-info=su` (.ci) file.

    Each function of the translation unit has its own frame size (the same
    number as in the .su file: locals, saved registers and return address);
    the worst case of f is its frame plus the largest worst case among the
    functions it calls. Static functions GCC did not inline appear as their
    own nodes, so a call chain step -> helper is summed. Returns (bytes,
    chain, bounded, external callees); external callees (libm, ...) have no
    frame size here and are not included; a dynamic frame, a recursion or an
    indirect call makes the result unbounded (bounded=False).
    """
    graph = _CallGraph.parse(ci_text)
    root_title = next((t for t in graph.frames if graph.labels[t] == root), None)
    if root_title is None:
        raise ToolError(f"{root} not found in the call graph")
    walk = _StackWalk(graph)
    total, chain = walk.visit(root_title, frozenset({root_title}))
    return total, chain, walk.bounded, tuple(sorted(walk.external))


@dataclass(frozen=True)
class _CallGraph:
    """A .ci file's call graph: node title -> (frame bytes, kind: "static", "dynamic", ...), its
    function's name, and the titles it calls."""

    frames: dict[str, tuple[int, str]]
    labels: dict[str, str]
    calls: dict[str, list[str]]

    @staticmethod
    def parse(ci_text: str) -> _CallGraph:
        frames: dict[str, tuple[int, str]] = {}
        labels: dict[str, str] = {}
        for title, label in _CI_NODE.findall(ci_text):
            labels[title] = label.split("\\n")[0]
            m = _CI_STACK.search(label)
            if m:
                frames[title] = (int(m.group(1)), m.group(2))
        calls: dict[str, list[str]] = {}
        for src, dst in _CI_EDGE.findall(ci_text):
            calls.setdefault(src, []).append(dst)
        return _CallGraph(frames, labels, calls)


class _StackWalk:
    """The worst case of each function of a call graph, memoized, and what makes it unbounded on the way
    (`bounded` False) or lies outside the graph (`external`)."""

    def __init__(self, graph: _CallGraph):
        self.graph = graph
        self.bounded = True
        self.external: set[str] = set()
        self.memo: dict[str, tuple[int, tuple[str, ...]]] = {}

    def visit(self, title: str, active: frozenset[str]) -> tuple[int, tuple[str, ...]]:
        """(bytes, chain of function names) of the worst case from `title`; `active`: the titles on the way."""
        if title in self.memo:
            return self.memo[title]
        g = self.graph
        size, kind = g.frames[title]
        if kind != "static":
            self.bounded = False     # "dynamic" or "dynamic,bounded": alloca or a VLA
        best: tuple[int, tuple[str, ...]] = (0, ())
        for callee in g.calls.get(title, []):
            if callee in active:
                self.bounded = False  # recursion
            elif callee in g.frames:
                best = max(best, self.visit(callee, active | {callee}))
            else:
                if callee == "__indirect_call":
                    self.bounded = False
                self.external.add(g.labels.get(callee, callee))
        self.memo[title] = (size + best[0], (g.labels[title],) + best[1])
        return self.memo[title]


def double_precision_symbols(undefined: Iterable[str]) -> list[str]:
    """The undefined symbols that reveal double precision: software double
    arithmetic and conversions (__aeabi_dmul, __aeabi_f2d, __adddf3, ...) and
    double libm functions (exp, sqrt, cos, ...; expf, sqrtf, cosf are fine)."""
    return sorted(s for s in set(undefined) if s in _DOUBLE_LIBM or _DOUBLE_RUNTIME.match(s))


def format_size_report(r: SizeReport) -> str:
    """The size report as printed by the CLI."""
    stack = f"{r.stack} B" + ("" if r.stack_bounded else " (UNBOUNDED)")
    lines = [
        f"{r.name} for {r.target} ({r.real}):",
        f"  flash  {r.flash:6d} B   (text {r.text} + rodata {r.rodata}; plant model not included)",
        f"  RAM    {r.ram:6d} B   (sizeof({r.name}_state) {r.state} + data {r.data} + bss {r.bss})",
        f"  stack  {stack:>8s}   ({r.name}_step worst case: {' -> '.join(r.stack_path)})",
    ]
    if r.external_calls:
        lines.append(f"         plus the stack of {', '.join(r.external_calls)}")
    dbl = double_precision_symbols(r.undefined)
    lines.append(f"  double-precision symbols: {', '.join(dbl) if dbl else 'none'}")
    return "\n".join(lines)
