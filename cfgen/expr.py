"""Safe arithmetic expressions: parsed, never evaluated as code.

An expression string from a spec is parsed with Python's `ast` module into a
syntax tree, every node of which is checked against a small grammar: numbers,
known names, + - * / ** ^, unary minus and plus, parentheses and calls to a
fixed list of functions. The checked tree is then *lowered* onto a function
library: CasADi SX for the symbolic controller, NumPy for the reference and
the plant simulation. Lowering builds a tree of closures, so nothing the user
wrote is ever run as Python.

`^` means power, as in MATLAB (it is replaced by `**` before parsing, with
columns in error messages mapped back to the user's text).
"""

from __future__ import annotations

import ast
import math
from dataclasses import dataclass, field
from typing import Any, Callable

import casadi as ca
import numpy as np

from .errors import SpecError

MAX_LENGTH = 4000

# name -> (number of arguments, CasADi implementation, NumPy implementation)
FUNCTIONS: dict[str, tuple[int, Callable[..., Any], Callable[..., Any]]] = {
    "sin": (1, ca.sin, np.sin),
    "cos": (1, ca.cos, np.cos),
    "tan": (1, ca.tan, np.tan),
    "asin": (1, ca.asin, np.arcsin),
    "acos": (1, ca.acos, np.arccos),
    "atan": (1, ca.atan, np.arctan),
    "sinh": (1, ca.sinh, np.sinh),
    "cosh": (1, ca.cosh, np.cosh),
    "tanh": (1, ca.tanh, np.tanh),
    "exp": (1, ca.exp, np.exp),
    "log": (1, ca.log, np.log),
    "sqrt": (1, ca.sqrt, np.sqrt),
    "abs": (1, ca.fabs, np.abs),
    "sign": (1, ca.sign, np.sign),
    "atan2": (2, ca.atan2, np.arctan2),
    "min": (2, ca.fmin, np.minimum),
    "max": (2, ca.fmax, np.maximum),
    "pow": (2, lambda a, b: a**b, np.power),
}
CONSTANTS: dict[str, float] = {"pi": math.pi}
RESERVED = frozenset(FUNCTIONS) | frozenset(CONSTANTS) | {"t"}

_BINOPS: dict[type, Callable[[Any, Any], Any]] = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
    ast.Pow: lambda a, b: a**b,
}


@dataclass(frozen=True)
class Expr:
    """A checked expression: its text, its tree and the names it uses."""

    text: str
    tree: ast.expr = field(compare=False, repr=False)
    names: frozenset[str] = field(compare=False)

    def lower(self, env: dict[str, Any], library: str = "sx") -> Any:
        """Value of the expression with names bound by `env`, on library 'sx' or 'np'."""
        return _lower(self.tree, env, 1 if library == "sx" else 2)

    def numpy(self, order: list[str]) -> Callable[..., Any]:
        """A NumPy callable taking the names in `order` as positional arguments."""
        fn = _closure(self.tree, {n: i for i, n in enumerate(order)})
        return lambda *args: fn(args)


def parse(text: object, names: set[str] | frozenset[str], where: str) -> Expr:
    """Parse `text`, allowing the variables in `names`; SpecError names `where` on failure."""
    if isinstance(text, bool) or not isinstance(text, (str, int, float)):
        raise SpecError(where, f"expected an expression string, got {type(text).__name__}")
    src = str(text) if not isinstance(text, str) else text
    if not src.strip():
        raise SpecError(where, "empty expression")
    if len(src) > MAX_LENGTH:
        raise SpecError(where, f"expression longer than {MAX_LENGTH} characters")
    if "\n" in src or "\r" in src:
        raise SpecError(where, f"expression '{_short(src)}' spans several lines")
    py = src.replace("^", "**")

    def fail(node_col: int, what: str) -> SpecError:
        return SpecError(where, f"in '{_short(src)}' at column {_src_col(src, node_col)}: {what}")

    try:
        tree = ast.parse(py, mode="eval").body
    except SyntaxError as exc:
        if not exc.offset or exc.offset > len(py):
            raise fail(len(py), "unexpected end of expression (expected a number, a name or '(')") from None
        what = "invalid syntax" if exc.msg == "invalid syntax" else f"invalid syntax ({exc.msg})"
        raise fail(exc.offset - 1, what) from None
    except (RecursionError, MemoryError, ValueError):
        raise SpecError(where, f"expression '{_short(src)}' is nested too deeply") from None
    used: set[str] = set()
    try:
        _check(tree, names, used, fail)
    except RecursionError:
        raise SpecError(where, f"expression '{_short(src)}' is nested too deeply") from None
    return Expr(src, tree, frozenset(used))


def _src_col(src: str, pycol: int) -> int:
    """Map a 0-based column of the '^' -> '**' text back to a 1-based column of `src`."""
    i = j = 0  # i walks src, j walks the translated text
    while i < len(src) and j < pycol:
        j += 2 if src[i] == "^" else 1
        i += 1
    return i + 1


def _short(s: str, n: int = 60) -> str:
    return s if len(s) <= n else s[: n - 3] + "..."


def _check(node: ast.AST, names, used: set[str], fail) -> None:
    c = getattr(node, "col_offset", 0)
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
            raise fail(c, f"expected a number, a name or a function call, found {node.value!r}")
        if not math.isfinite(float(node.value)):
            raise fail(c, "number is not finite")
    elif isinstance(node, ast.Name):
        if node.id in names or node.id in CONSTANTS:
            used.add(node.id)
        elif node.id in FUNCTIONS:
            raise fail(c, f"'{node.id}' is a function: expected '{node.id}(...)'")
        else:
            allowed = ", ".join(sorted(set(names) | set(CONSTANTS)))
            raise fail(c, f"unknown name '{node.id}' (expected one of: {allowed})")
    elif isinstance(node, ast.BinOp):
        if type(node.op) not in _BINOPS:
            raise fail(c, "unsupported operator (expected + - * / ** or ^)")
        _check(node.left, names, used, fail)
        _check(node.right, names, used, fail)
    elif isinstance(node, ast.UnaryOp):
        if not isinstance(node.op, (ast.USub, ast.UAdd)):
            raise fail(c, "unsupported unary operator (expected - or +)")
        _check(node.operand, names, used, fail)
    elif isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
            known = ", ".join(sorted(FUNCTIONS))
            got = node.func.id if isinstance(node.func, ast.Name) else "expression"
            raise fail(c, f"unknown function '{got}' (expected one of: {known})")
        if node.keywords:
            raise fail(c, f"'{node.func.id}' takes positional arguments only")
        arity = FUNCTIONS[node.func.id][0]
        if len(node.args) != arity or any(isinstance(a, ast.Starred) for a in node.args):
            raise fail(c, f"'{node.func.id}' takes {arity} argument{'s' if arity > 1 else ''}, got {len(node.args)}")
        for a in node.args:
            _check(a, names, used, fail)
    else:
        raise fail(c, f"unsupported syntax ({type(node).__name__}); expected arithmetic")


def _lower(node: ast.AST, env: dict[str, Any], lib: int) -> Any:
    if isinstance(node, ast.Constant):
        return float(node.value)
    if isinstance(node, ast.Name):
        return CONSTANTS[node.id] if node.id in CONSTANTS else env[node.id]
    if isinstance(node, ast.BinOp):
        return _BINOPS[type(node.op)](_lower(node.left, env, lib), _lower(node.right, env, lib))
    if isinstance(node, ast.UnaryOp):
        v = _lower(node.operand, env, lib)
        return -v if isinstance(node.op, ast.USub) else v
    assert isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
    fn = FUNCTIONS[node.func.id][lib]
    return fn(*(_lower(a, env, lib) for a in node.args))


def _closure(node: ast.AST, index: dict[str, int]) -> Callable[[tuple], Any]:
    """Compile a checked tree to nested closures over NumPy (fast repeated evaluation)."""
    if isinstance(node, ast.Constant):
        v = float(node.value)
        return lambda a: v
    if isinstance(node, ast.Name):
        if node.id in CONSTANTS:
            v = CONSTANTS[node.id]
            return lambda a: v
        k = index[node.id]
        return lambda a: a[k]
    if isinstance(node, ast.BinOp):
        op, lf, rf = _BINOPS[type(node.op)], _closure(node.left, index), _closure(node.right, index)
        return lambda a: op(lf(a), rf(a))
    if isinstance(node, ast.UnaryOp):
        f = _closure(node.operand, index)
        return (lambda a: -f(a)) if isinstance(node.op, ast.USub) else f
    assert isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
    fn = FUNCTIONS[node.func.id][2]
    args = [_closure(x, index) for x in node.args]
    if len(args) == 1:
        (g,) = args
        return lambda a: fn(g(a))
    return lambda a: fn(*(g(a) for g in args))
