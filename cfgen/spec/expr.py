"""Safe arithmetic expressions: parsed, never evaluated as code.

An expression string from a spec is parsed with Python's `ast` module into a
syntax tree, every node of which is checked against a small grammar: numbers,
known names, + - * / ** ^, unary minus and plus, parentheses and calls to a
fixed list of functions. The checked tree is then *lowered* onto a function
library: CasADi SX for the symbolic controller, NumPy for the reference and
the plant simulation. The NumPy lowering prints the tree as straight-line Python
over generated names only (`numpy_function`), so nothing the user wrote is ever
run, or even printed, as Python.

`^` means power, as in MATLAB (it is replaced by `**` before parsing, with
columns in error messages mapped back to the user's text).

Before `ast` sees it, the text is scanned character by character: only ASCII
letters, digits, `_`, spaces and `. + - * / ^ ( ) ,` are allowed, numbers must
be plain decimals (`12`, `1.5`, `.5`, `2e-3`), and a `.` outside a number is
refused as attribute access. So `#` (which `ast` would drop as a comment),
Python-only literals (`0x10`, `1_000`, `1j`) and Unicode look-alikes (`ｘ1`,
which `ast` would NFKC-normalize to `x1`) never reach it. Every constant
subexpression is folded at parse time in floats, and one that overflows,
divides by zero or has no real value is refused with the expression's key.

`Expr.canonical` prints the checked tree back in one canonical form (minimal
parentheses, `^` for power, numbers as Python's shortest repr): that text, not
the user's, is what generated files carry. See docs/expressions.md.
"""

from __future__ import annotations

import ast
import copy
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from cfgen.core.errors import SpecError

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
    "min": (2, ca.fmin, np.fmin),  # C99 fmin/fmax on both sides: one NaN argument gives the other
    "max": (2, ca.fmax, np.fmax),
    "pow": (2, lambda a, b: a**b, np.power),
}
BUILTIN = frozenset(FUNCTIONS)  # each a single CasADi operation (pow: a**b); a registered one is not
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

    @property
    def canonical(self) -> str:
        """The expression printed from its tree (what generated files show; never the user's text)."""
        return canonical(self.tree)

    def lower(self, env: dict[str, Any], library: str = "sx") -> Any:
        """Value of the expression with names bound by `env`, on library 'sx' or 'np'."""
        return _lower(self.tree, env, 1 if library == "sx" else 2)

    def numpy(self, order: list[str]) -> Callable[..., Any]:
        """A NumPy callable taking the names in `order` as positional arguments."""
        return numpy_function([self], order, single=True)

    def derivative(self, name: str) -> Expr:
        """d/d(name) of the expression, as a new Expr (symbolic, over the checked tree; rules for
        every function of the language; min, max, abs and sign piecewise, sign' = 0). Used by the
        NumPy reference for y_r'(t), independently of CasADi. Its tree is a DAG (subtrees shared,
        `_Derivative`): `numpy` computes each shared node once; its text names it, and `canonical`
        would print the shared subtrees in full."""
        tree = _d(self.tree, _Derivative(name))
        return Expr(f"d/d{name} ({self.text})", tree, frozenset(n for n in _names(tree) if n not in CONSTANTS))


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
    _scan(src, lambda col, what: SpecError(where, f"in '{_short(src)}' at column {col + 1}: {what}"))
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
        _fold(tree, fail)
    except RecursionError:
        raise SpecError(where, f"expression '{_short(src)}' is nested too deeply") from None
    return Expr(src, tree, frozenset(used))


_NUMBER = re.compile(r"([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?")
_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_PUNCT = frozenset(" +-*/^(),")
_WORD_CHARS = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_.")


def _scan(src: str, fail: Callable[[int, str], SpecError]) -> None:
    """Refuse any character or token outside the expression language, naming its 0-based column."""
    i = 0
    while i < len(src):
        c = src[i]
        if c in _PUNCT:
            i += 1
        elif m := _NUMBER.match(src, i):
            j = m.end()
            if j < len(src) and src[j] in _WORD_CHARS:
                k = j
                while k < len(src) and src[k] in _WORD_CHARS:
                    k += 1
                raise fail(i, f"malformed number '{src[i:k]}' (numbers are decimal: 12, 1.5, .5, 2e-3)")
            i = j
        elif m := _WORD.match(src, i):
            i = m.end()
            if i < len(src) and src[i] == ".":
                raise fail(i, f"attribute access ('{m.group()}.') is not allowed: call a function by its "
                              "name alone, as in cos(x)")
        elif c == "#":
            raise fail(i, "'#' is not allowed (an expression has no comments)")
        else:
            shown = repr(c) if " " < c < "\x7f" else f"U+{ord(c):04X}"
            raise fail(i, f"character {shown} is not allowed (only ASCII letters, digits, _, spaces "
                          "and . + - * / ^ ( ) ,)")


def _value(node: ast.Constant) -> float:
    """A checked number's value (the checker admits only int and float constants)."""
    assert isinstance(node.value, (int, float))
    return float(node.value)


def _fold(node: ast.AST, fail) -> float | None:
    """The value of a constant subtree in floats (None if it depends on a variable).

    Raises `fail` where a constant part overflows, divides by zero or has no real value,
    and on division by a constant zero: lowering does the same float arithmetic, which
    would otherwise raise OverflowError or ZeroDivisionError or give a complex number.
    """
    if isinstance(node, ast.Constant):
        return _value(node)
    if isinstance(node, ast.Name):
        return CONSTANTS.get(node.id)
    if isinstance(node, ast.UnaryOp):
        v = _fold(node.operand, fail)
        return None if v is None else (-v if isinstance(node.op, ast.USub) else v)
    if isinstance(node, ast.BinOp):
        args = [_fold(node.left, fail), _fold(node.right, fail)]
        if isinstance(node.op, ast.Div) and args[1] == 0.0:
            raise fail(node.col_offset, f"'{canonical(node)}' divides by zero")
        fn: Callable[..., Any] = _BINOPS[type(node.op)]
    else:
        assert isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
        args = [_fold(a, fail) for a in node.args]
        fn = _MATH[node.func.id]
    if any(a is None for a in args):
        return None
    try:
        v = fn(*args)
    except (OverflowError, ZeroDivisionError, ValueError) as exc:
        why = "overflows" if isinstance(exc, OverflowError) else \
            "divides by zero" if isinstance(exc, ZeroDivisionError) else "has no real value"
        raise fail(node.col_offset, f"the constant '{canonical(node)}' {why}") from None
    if isinstance(v, complex):
        raise fail(node.col_offset, f"the constant '{canonical(node)}' has no real value")
    if not math.isfinite(v):
        raise fail(node.col_offset, f"the constant '{canonical(node)}' folds to a non-finite value ({v!r})")
    return float(v)


_MATH: dict[str, Callable[..., Any]] = {  # the FUNCTIONS on Python floats, for constant folding
    "sin": math.sin, "cos": math.cos, "tan": math.tan, "asin": math.asin, "acos": math.acos,
    "atan": math.atan, "sinh": math.sinh, "cosh": math.cosh, "tanh": math.tanh, "exp": math.exp,
    "log": math.log, "sqrt": math.sqrt, "abs": abs, "sign": lambda a: float((a > 0) - (a < 0)),
    "atan2": math.atan2, "min": min, "max": max, "pow": lambda a, b: a**b,
}
assert set(_MATH) == set(FUNCTIONS)

# canonical printing: precedence of each node kind (higher binds tighter)
_PREC = {ast.Add: 1, ast.Sub: 1, ast.Mult: 2, ast.Div: 2, ast.Pow: 4}
_SYMBOL = {ast.Add: " + ", ast.Sub: " - ", ast.Mult: "*", ast.Div: "/", ast.Pow: "^"}
_IDENT = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")


def number(v: float) -> str:
    """A number as the canonical printer writes it: an integer if whole and small, else repr."""
    v = float(v)
    if not math.isfinite(v):
        raise ValueError(f"not a finite number: {v!r}")
    return str(int(v)) if v.is_integer() and abs(v) < 1e15 else repr(v)


def _prec(node: ast.AST) -> int:
    if isinstance(node, ast.BinOp):
        return _PREC[type(node.op)]
    return 3 if isinstance(node, ast.UnaryOp) else 5


def canonical(node: ast.AST) -> str:
    """Print a checked tree: minimal parentheses (and around a signed exponent), `^` for power.

    Only what the checker admits is printed (numbers, identifiers, the operators and
    the FUNCTIONS), so the result never holds a character outside the expression
    language, nor a comment marker: it is safe in a C comment and parses back to
    the same tree.
    """
    if isinstance(node, ast.Constant) and not isinstance(node.value, bool) and isinstance(node.value, (int, float)):
        return number(node.value)
    if isinstance(node, ast.Name) and _IDENT.match(node.id):
        return node.id
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        inner = canonical(node.operand)
        sign = "-" if isinstance(node.op, ast.USub) else "+"
        return sign + (f"({inner})" if _prec(node.operand) <= 3 else inner)
    if isinstance(node, ast.BinOp) and type(node.op) in _PREC:
        p = _PREC[type(node.op)]
        left, right = canonical(node.left), canonical(node.right)
        if _prec(node.left) < p or (p == 4 and _prec(node.left) <= p):  # ^ is right-associative
            left = f"({left})"
        if _prec(node.right) < p or (p < 4 and _prec(node.right) <= p) or (p == 4 and _prec(node.right) == 3):
            right = f"({right})"
        return left + _SYMBOL[type(node.op)] + right
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in FUNCTIONS:
        return node.func.id + "(" + ", ".join(canonical(a) for a in node.args) + ")"
    raise ValueError(f"not a checked expression node: {type(node).__name__}")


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
        if isinstance(node.value, int) and abs(node.value) > 10**308:
            raise fail(c, "number is too large (beyond the range of a double)")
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
        known = ", ".join(sorted(FUNCTIONS))
        if isinstance(node.func, ast.Attribute):
            raise fail(c, f"attribute access is not allowed (expected one of: {known})")
        if not isinstance(node.func, ast.Name):
            raise fail(c, f"only a function's name can be called (expected one of: {known})")
        if node.func.id not in FUNCTIONS:
            raise fail(c, f"unknown function '{node.func.id}' (expected one of: {known})")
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
        return _value(node)
    if isinstance(node, ast.Name):
        return CONSTANTS[node.id] if node.id in CONSTANTS else env[node.id]
    return apply(node, [_lower(a, env, lib) for a in operands(node)], lib)


def operands(node: ast.AST) -> list[ast.expr]:
    """The operands of an operation node of a checked tree (none for a number or a name)."""
    if isinstance(node, ast.BinOp):
        return [node.left, node.right]
    if isinstance(node, ast.UnaryOp):
        return [node.operand]
    return list(node.args) if isinstance(node, ast.Call) else []


def apply(node: ast.AST, args: list[Any], lib: int = 1) -> Any:
    """The operation of `node` (an operation of a checked tree) on the values `args` of its operands,
    on CasADi SX (lib 1) or NumPy (lib 2)."""
    if isinstance(node, ast.BinOp):
        return _BINOPS[type(node.op)](args[0], args[1])
    if isinstance(node, ast.UnaryOp):
        return -args[0] if isinstance(node.op, ast.USub) else args[0]
    assert isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
    fn = FUNCTIONS[node.func.id][1 if lib == 1 else 2]
    assert callable(fn)
    return fn(*args)


def operations(e: Expr) -> list[ast.expr]:
    """The operation nodes of an expression's tree, operands before the operation (post-order)."""
    out: list[ast.expr] = []

    def walk(node: ast.expr) -> None:
        for a in operands(node):
            walk(a)
        if operands(node):
            out.append(node)

    walk(e.tree)
    return out


def affine(a: Expr, w: str, b: Expr) -> Expr:
    """The expression a * w + b, w a name: one component of the plant, x_i' = g_i w + f_i (w is
    x_{i+1} or u), for `numpy_function` (the reference's plant in one compiled function)."""
    tree = ast.BinOp(ast.BinOp(a.tree, ast.Mult(), ast.Name(w, ast.Load())), ast.Add(), b.tree)
    return Expr(canonical(tree), tree, a.names | b.names | {w})


def numpy_function(exprs: list[Expr], order: list[str], single: bool = False) -> Callable[..., Any]:
    """One callable of the names in `order` (positional) returning the tuple of the expressions'
    values on NumPy (the bare value if `single`): the checked trees printed as straight-line Python,
    one statement per operation, and compiled once. Only generated names appear in that source:
    arguments `_a<k>`, temporaries `_t<k>`, and each constant and function bound by name (`_c<k>`,
    `_f<k>`), so nothing of the user's text is printed, let alone run. The operations, their order
    and their operand types are those of the tree (np.float64 in, IEEE inf and NaN out)."""
    index = {name: f"_a{k}" for k, name in enumerate(order)}
    lines: list[str] = []
    bound: dict[str, Any] = {}
    ops = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}

    def bind(prefix: str, value: Any) -> str:
        name = f"{prefix}{len(bound)}"
        bound[name] = value
        return name

    done: dict[int, tuple[ast.AST, str]] = {}  # a node shared in a DAG (Expr.derivative) is computed once

    def emit(node: ast.AST) -> str:
        if id(node) not in done:
            done[id(node)] = (node, emit_once(node))
        return done[id(node)][1]

    def emit_once(node: ast.AST) -> str:
        if isinstance(node, ast.Constant):
            return bind("_c", _value(node))
        if isinstance(node, ast.Name):
            return bind("_c", CONSTANTS[node.id]) if node.id in CONSTANTS else index[node.id]
        if isinstance(node, ast.UnaryOp):
            v = emit(node.operand)
            if not isinstance(node.op, ast.USub):
                return v
            code = f"-{v}"
        elif isinstance(node, ast.BinOp):
            code = f"{emit(node.left)} {ops[type(node.op)]} {emit(node.right)}"
        else:
            assert isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
            fn = bind("_f", FUNCTIONS[node.func.id][2])
            code = f"{fn}({', '.join(emit(a) for a in node.args)})"
        lines.append(f"    _t{len(lines)} = {code}")
        return f"_t{len(lines) - 1}"

    results = [emit(e.tree) for e in exprs]
    ret = results[0] if single else "(" + "".join(f"{r}, " for r in results) + ")"
    src = f"def _fn({', '.join(index.values())}):\n" + "\n".join(lines + [f"    return {ret}"]) + "\n"
    namespace = dict(bound)
    exec(compile(src, "<cfgen.spec.expr.numpy_function>", "exec"), namespace)  # noqa: S102  (generated names only)
    return namespace["_fn"]


def register_function(name: str, arity: int, sx: Callable[..., Any], numpy: Callable[..., Any],
                      fold: Callable[..., Any]) -> None:
    """Add `name(...)` with `arity` arguments to the expression language.

    `sx` lowers it onto CasADi SX for the generated C (it must build only operations the C
    printer knows, `cprint.SUPPORTED`), `numpy` onto NumPy for the reference and the plant
    simulation (an independent implementation), and `fold` computes it on Python floats for
    constant folding (raising OverflowError, ZeroDivisionError or ValueError where it has no
    value). The name becomes reserved: no longer usable as a state name. A built-in function
    is added the same way, in FUNCTIONS and _MATH, and documented in docs/expressions.md.
    """
    global RESERVED
    if not _IDENT.match(name) or name in RESERVED:
        raise ValueError(f"{name!r} is not a new plain identifier")
    if arity not in (1, 2):
        raise ValueError(f"a function takes 1 or 2 arguments, not {arity}")
    FUNCTIONS[name] = (arity, sx, numpy)
    _MATH[name] = fold
    RESERVED = RESERVED | {name}


# -- symbolic derivative (Expr.derivative) ---------------------------------------------------
def _names(node: ast.AST) -> set[str]:
    """The names a tree or DAG uses, each shared node visited once."""
    seen: set[int] = set()
    out: set[str] = set()
    stack = [node]
    while stack:
        n = stack.pop()
        if id(n) in seen:
            continue
        seen.add(id(n))
        if isinstance(n, ast.Name):
            out.add(n.id)
        stack.extend(operands(n))
    return out - set(FUNCTIONS)


@dataclass
class _Derivative:
    """d/d(name) of a tree, built once per node (`_d`): the rules of min, max, products, quotients and
    powers use an operand and its derivative twice, and share them rather than copy them, so the
    derivative is a DAG whose size is linear in the tree's (a copied tree doubles at every min/max)."""

    name: str
    memo: dict[int, tuple[ast.AST, ast.expr]] = field(default_factory=dict)
    uses: dict[int, tuple[ast.AST, bool]] = field(default_factory=dict)

    def depends(self, node: ast.AST) -> bool:
        """Whether the subtree uses `name` (once per node)."""
        key = id(node)
        if key not in self.uses:
            hit = node.id == self.name if isinstance(node, ast.Name) else any(self.depends(a) for a in operands(node))
            self.uses[key] = (node, hit)
        return self.uses[key][1]


def _k(node: ast.AST) -> float | None:
    return float(node.value) if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) else None


def _bin(op: ast.operator, a: ast.expr, b: ast.expr) -> ast.expr:
    ka, kb = _k(a), _k(b)
    if isinstance(op, ast.Add):
        if ka == 0.0:
            return b
        if kb == 0.0:
            return a
    elif isinstance(op, ast.Sub):
        if kb == 0.0:
            return a
        if ka == 0.0:
            return _neg(b)
    elif isinstance(op, ast.Mult):
        if ka == 0.0 or kb == 0.0:
            return ast.Constant(0.0)
        if ka == 1.0:
            return b
        if kb == 1.0:
            return a
    elif isinstance(op, ast.Div):
        if ka == 0.0:
            return ast.Constant(0.0)
        if kb == 1.0:
            return a
    return ast.BinOp(a, op, b)


def _neg(a: ast.expr) -> ast.expr:
    k = _k(a)
    return ast.Constant(0.0) if k == 0.0 else ast.UnaryOp(ast.USub(), a)


def _call(fn: str, *args: ast.expr) -> ast.expr:
    return ast.Call(ast.Name(fn), list(args), [])


def _add(a, b):
    return _bin(ast.Add(), a, b)


def _sub(a, b):
    return _bin(ast.Sub(), a, b)


def _mul(a, b):
    return _bin(ast.Mult(), a, b)


def _div(a, b):
    return _bin(ast.Div(), a, b)


def _pow(a, b):
    return ast.BinOp(a, ast.Pow(), b)


def _d_pow(a: ast.expr, b: ast.expr, ctx: _Derivative) -> ast.expr:
    da, db = _d(a, ctx), _d(b, ctx)
    if not ctx.depends(b):  # b a^(b-1) a'
        return _mul(_mul(b, _pow(a, _sub(b, ast.Constant(1.0)))), da)
    if not ctx.depends(a):  # a^b log(a) b'
        return _mul(_mul(_pow(a, b), _call("log", a)), db)
    return _mul(_pow(a, b), _add(_mul(db, _call("log", a)), _div(_mul(b, da), a)))


def _d(node: ast.AST, ctx: _Derivative) -> ast.expr:
    """The derivative of a checked tree (or DAG) with respect to `ctx.name`, as a DAG: each node's once."""
    key = id(node)
    if key not in ctx.memo:
        ctx.memo[key] = (node, _d_rule(node, ctx))  # the node kept alive: its id stays its own
    return ctx.memo[key][1]


def _d_rule(node: ast.AST, ctx: _Derivative) -> ast.expr:
    """The derivative of one node, its operands' derivatives by `_d`."""
    if isinstance(node, ast.Constant):
        return ast.Constant(0.0)
    if isinstance(node, ast.Name):
        return ast.Constant(1.0 if node.id == ctx.name else 0.0)
    if isinstance(node, ast.UnaryOp):
        d = _d(node.operand, ctx)
        return _neg(d) if isinstance(node.op, ast.USub) else d
    if isinstance(node, ast.BinOp):
        a, b = node.left, node.right
        if isinstance(node.op, (ast.Add, ast.Sub)):
            return _bin(node.op, _d(a, ctx), _d(b, ctx))
        if isinstance(node.op, ast.Mult):
            return _add(_mul(_d(a, ctx), b), _mul(a, _d(b, ctx)))
        if isinstance(node.op, ast.Div):
            return _sub(_div(_d(a, ctx), b), _div(_mul(a, _d(b, ctx)), _pow(b, ast.Constant(2.0))))
        return _d_pow(a, b, ctx)
    assert isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
    fn, args = node.func.id, node.args
    if fn == "pow":
        return _d_pow(args[0], args[1], ctx)
    if fn in ("atan2", "min", "max"):
        a, b = args
        da, db = _d(a, ctx), _d(b, ctx)
        if fn == "atan2":  # atan2(a, b)' = (b a' - a b') / (a^2 + b^2)
            return _div(_sub(_mul(b, da), _mul(a, db)), _add(_pow(a, ast.Constant(2.0)), _pow(b, ast.Constant(2.0))))
        # min/max piecewise: the derivative of the active argument (their mean where a = b)
        half = _div(_add(da, db), ast.Constant(2.0))
        swing = _mul(_call("sign", _sub(a, b)), _div(_sub(da, db), ast.Constant(2.0)))
        return _add(half, swing) if fn == "max" else _sub(half, swing)
    (a,) = args
    da = _d(a, ctx)
    if _k(da) == 0.0 or fn == "sign":
        return ast.Constant(0.0)
    one, two = ast.Constant(1.0), ast.Constant(2.0)
    outer: dict[str, Callable[[], ast.expr]] = {
        "sin": lambda: _call("cos", a),
        "cos": lambda: _neg(_call("sin", a)),
        "tan": lambda: _add(one, _pow(_call("tan", a), two)),
        "asin": lambda: _div(one, _call("sqrt", _sub(one, _pow(a, two)))),
        "acos": lambda: _neg(_div(one, _call("sqrt", _sub(one, _pow(a, two))))),
        "atan": lambda: _div(one, _add(one, _pow(a, two))),
        "sinh": lambda: _call("cosh", a),
        "cosh": lambda: _call("sinh", a),
        "tanh": lambda: _sub(one, _pow(_call("tanh", a), two)),
        "exp": lambda: _call("exp", a),
        "log": lambda: _div(one, a),
        "sqrt": lambda: _div(one, _mul(two, _call("sqrt", a))),
        "abs": lambda: _call("sign", a),
    }
    return _mul(outer[fn](), da)


def bind(e: Expr, values: dict[str, float]) -> Expr:
    """The expression with the names in `values` replaced by those numbers (named plant parameters
    at their nominal values: what the controller is built from). The text stays the user's, so a
    spec written back (Spec.to_dict) keeps the parameter names; the tree, and so everything printed
    or lowered from it, holds the numbers."""
    if not e.names & values.keys():
        return e

    class _Bind(ast.NodeTransformer):
        def visit_Name(self, node: ast.Name) -> ast.AST:
            if node.id not in values:
                return node
            v = float(values[node.id])
            const = ast.copy_location(ast.Constant(abs(v)), node)
            return ast.copy_location(ast.UnaryOp(ast.USub(), const), node) if v < 0 else const

    tree = _Bind().visit(copy.deepcopy(e.tree))
    return Expr(e.text, tree, e.names - values.keys())
