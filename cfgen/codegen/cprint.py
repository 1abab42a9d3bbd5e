"""A C printer for CasADi SX functions, over the function's instruction list.

CasADi's own code generator writes double literals and double math calls even
with `casadi_real=float`, and leaves unused parameters; this printer writes
exactly the C cfgen wants: one `static` function, locals for the work vector,
literals and math calls in the chosen precision (`1.5f`, `expf`), inputs read
and outputs written through C expressions the caller chooses (`s->z[0][1]`,
`*u`), and a comment on each output naming what it is.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

_OPS = {getattr(ca, k): k[3:] for k in dir(ca) if k.startswith("OP_")}

# CasADi op name -> C template over the operands a, b (double spelling; float adds 'f' to calls)
_UNARY_CALL = {
    "EXP": "exp", "LOG": "log", "SQRT": "sqrt", "SIN": "sin", "COS": "cos", "TAN": "tan",
    "ASIN": "asin", "ACOS": "acos", "ATAN": "atan", "SINH": "sinh", "COSH": "cosh", "TANH": "tanh",
    "ASINH": "asinh", "ACOSH": "acosh", "ATANH": "atanh", "FABS": "fabs", "FLOOR": "floor", "CEIL": "ceil",
    "ERF": "erf", "LOG1P": "log1p", "EXPM1": "expm1",
}
_BINARY_CALL = {"POW": "pow", "CONSTPOW": "pow", "ATAN2": "atan2", "FMIN": "fmin", "FMAX": "fmax",
                "FMOD": "fmod", "HYPOT": "hypot", "COPYSIGN": "copysign"}
_INFIX = {"ADD": "+", "SUB": "-", "MUL": "*", "DIV": "/"}
# the others: C over the operands {A}, {B} and the literals {one}, {zero} of the precision
_TEMPLATE = {
    "ASSIGN": "{A}", "NEG": "-{A}", "SQ": "{A} * {A}", "TWICE": "{A} + {A}", "INV": "{one} / {A}",
    "SIGN": "({A} > {zero} ? {one} : ({A} < {zero} ? -{one} : {A}))",
    **{op: f"({{A}} {c} {{B}} ? {{one}} : {{zero}})" for op, c in (("LT", "<"), ("LE", "<="), ("EQ", "=="),
                                                                   ("NE", "!="))},
    "AND": "(({A} != 0) && ({B} != 0) ? {one} : {zero})", "OR": "(({A} != 0) || ({B} != 0) ? {one} : {zero})",
    "NOT": "({A} == 0 ? {one} : {zero})", "IF_ELSE_ZERO": "({A} != 0 ? {B} : {zero})",
}
# every CasADi operation print_function turns into C, besides INPUT, OUTPUT and CONST
SUPPORTED = frozenset(_UNARY_CALL) | frozenset(_BINARY_CALL) | frozenset(_INFIX) | frozenset(_TEMPLATE)


class LiteralError(ValueError):
    """A constant that the chosen C type cannot hold: not finite, overflowing, or underflowing
    (a non-zero value that would become 0 or a subnormal number)."""

    def __init__(self, value: float, real: str, why: str):
        self.value, self.real, self.why = value, real, why
        super().__init__(f"constant {value!r} {why}")


@dataclass(frozen=True)
class Kernel:
    """A printed function: its C text and how many arithmetic operations it performs."""

    text: str
    operations: int


_FINFO: dict[str, Any] = {"float": np.finfo(np.float32), "double": np.finfo(np.float64)}


def smallest_normal(real: str) -> float:
    """FLT_MIN or DBL_MIN: below this a C literal of `real` loses precision or flushes to 0."""
    return float(_FINFO[real].tiny)


def largest(real: str) -> float:
    """FLT_MAX or DBL_MAX."""
    return float(_FINFO[real].max)


def literal(value: float, real: str) -> str:
    """A C literal of `value` in precision `real` that reads back exactly (shortest form).

    Refuses (LiteralError) a constant that is not finite, that overflows `real`, or that is
    non-zero but below its smallest normal number (FLT_MIN, DBL_MIN): such a constant would
    silently become 0 or a subnormal (flushed to 0 by many FPUs) in the C.
    """
    value = float(value)
    if not math.isfinite(value):
        raise LiteralError(value, real, f"is not finite (no {real} holds it)")
    info = _FINFO[real]
    if abs(value) > float(info.max):
        raise LiteralError(value, real, f"overflows {real} (largest {float(info.max):.6g})")
    if value != 0.0 and abs(value) < float(info.tiny):
        raise LiteralError(value, real, f"is too small for {real}: it would become 0 or a subnormal "
                                        f"(smallest normal {real}: {float(info.tiny):.6g})")
    s = str(np.float32(value)) if real == "float" else repr(value)
    if "e" not in s and "." not in s:
        s += ".0"
    return s + ("f" if real == "float" else "")


def print_function(
    fn: ca.Function,
    c_name: str,
    signature: str,
    real_type: str,
    real: str,
    inputs: list[Callable[[int], str]],
    outputs: list[Callable[[int], str]],
    comments: list[Callable[[int], str]] | None = None,
    input_names: tuple[str, ...] = (),
    marks: Mapping[int, str] | None = None,
) -> Kernel:
    """Print `fn` as `static void c_name(signature)`.

    inputs[i](k) / outputs[i](k) give the C lvalue/rvalue of non-zero k of input / output i;
    comments[i](k) an optional comment for that output; input_names[i] is the C parameter of
    input i, cast to void when the function never reads it; marks[k] a comment on the line of
    instruction k (the named signal its register then holds, kernels.signal_marks).
    """
    if not fn.is_a("SXFunction"):
        raise TypeError("print_function needs an SX Function")
    body = _Body(fn, real, inputs, outputs, comments, marks or {})
    for k in range(fn.n_instructions()):
        body.add(k)
    decl = [f"{real_type} w{i};" for i in sorted(body.used)]  # one declaration per line
    unused = [p for i, p in enumerate(input_names) if i not in body.read]
    lines = ["    " + d for d in decl] + [f"    (void){p};" for p in unused] + ["    " + ln for ln in body.lines]
    text = f"static void {c_name}({signature})\n{{\n" + "\n".join(lines) + "\n}\n"
    return Kernel(text, body.ops)


class _Body:
    """The statements of one printed function, instruction by instruction: `lines`, the registers
    `used`, the inputs `read` and the arithmetic operations counted (`ops`)."""

    def __init__(self, fn: ca.Function, real: str, inputs: list[Callable[[int], str]],
                 outputs: list[Callable[[int], str]], comments: list[Callable[[int], str]] | None,
                 marks: Mapping[int, str]):
        self.fn, self.real, self.inputs, self.outputs, self.comments, self.marks = (
            fn, real, inputs, outputs, comments, marks)
        self.one, self.zero = literal(1.0, real), literal(0.0, real)
        self.lines: list[str] = []
        self.used: set[int] = set()
        self.read: set[int] = set()
        self.ops = 0

    def w(self, i: int) -> str:
        self.used.add(i)
        return f"w{i}"

    def _marked(self, k: int, code: str) -> str:
        return f"{code:<40} /* {self.marks[k]} */" if k in self.marks else code

    def add(self, k: int) -> None:
        """The statement of instruction k: an input read, an output written, a constant or an operation."""
        fn = self.fn
        iid = fn.instruction_id(k)
        op = _OPS[iid] if iid in _OPS else str(iid)
        o, a = fn.instruction_output(k), fn.instruction_input(k)
        if op == "INPUT":
            self.read.add(a[0])
            self.lines.append(self._marked(k, f"{self.w(o[0])} = {self.inputs[a[0]](a[1])};"))
        elif op == "OUTPUT":
            note = self.comments[o[0]](o[1]) if self.comments else ""
            code = f"{self.outputs[o[0]](o[1])} = {self.w(a[0])};"
            self.lines.append(f"{code:<40} /* {note} */" if note else code)
        elif op == "CONST":
            self.lines.append(f"{self.w(o[0])} = {literal(fn.instruction_constant(k), self.real)};")
        else:
            self.ops += 1
            A = self.w(a[0]) if a else ""
            B = self.w(a[1]) if len(a) > 1 else ""
            self.lines.append(self._marked(k, f"{self.w(o[0])} = {self._operation(op, A, B)};"))

    def _operation(self, op: str, A: str, B: str) -> str:
        """The C expression of one arithmetic operation on the registers A and B."""
        suffix = "f" if self.real == "float" else ""
        if op in _INFIX:
            return f"{A} {_INFIX[op]} {B}"
        if op in _UNARY_CALL:
            return f"{_UNARY_CALL[op]}{suffix}({A})"
        if op in _BINARY_CALL:
            return f"{_BINARY_CALL[op]}{suffix}({A}, {B})"
        if op in _TEMPLATE:
            return _TEMPLATE[op].format(A=A, B=B, one=self.one, zero=self.zero)
        raise ValueError(f"CasADi operation {op} is not supported by the C printer")
