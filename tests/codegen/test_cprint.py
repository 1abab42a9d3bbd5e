"""cprint, the C printer: literals, every CasADi operation it maps (compiled and run), comments.

Each operation is printed from a tiny SX function, compiled with the strict flags in double
and in float, run at random points, and compared with CasADi's own evaluation: to 1e-15
relative in double, to a few float roundings in float (the reference evaluated in double at
the same float inputs).
"""

from __future__ import annotations

import math
import re
import subprocess

import casadi as ca
import numpy as np
import pytest
from conftest import STRICT, STRICT_FLOAT, compile_c

from cfgen.codegen import cprint

# -- literals ---------------------------------------------------------------------------------
LITERALS = [  # value, double literal, float literal
    (1.5, "1.5", "1.5f"), (3, "3.0", "3.0f"), (0.0, "0.0", "0.0f"), (-0.0, "-0.0", "-0.0f"),
    (-2.0, "-2.0", "-2.0f"), (0.1, "0.1", "0.1f"), (1e-3, "0.001", "0.001f"), (1e20, "1e+20", "1e+20f"),
    (1e-7, "1e-07", "1e-07f"), (123456789.0, "123456789.0", "1.2345679e+08f"), (1 / 3, "0.3333333333333333",
                                                                                  "0.33333334f"),
    (2.5e-300, "2.5e-300", None), (1.7976931348623157e308, "1.7976931348623157e+308", None),
]


@pytest.mark.parametrize("value,double,single", LITERALS, ids=[repr(v[0]) for v in LITERALS])
def test_literal_is_the_shortest_exact_spelling(value, double, single):
    assert cprint.literal(value, "double") == double
    assert float(double) == value and math.copysign(1, float(double)) == math.copysign(1, value)
    if single is None:
        with pytest.raises(cprint.LiteralError):
            cprint.literal(value, "float")
    else:
        assert cprint.literal(value, "float") == single
        assert np.float32(single[:-1]) == np.float32(value)


@pytest.mark.parametrize("value,real,why", [
    (math.inf, "double", "is not finite"), (math.nan, "float", "is not finite"), (-math.inf, "float", "not finite"),
    (1e39, "float", "overflows float"), (-3.5e38, "float", "overflows float"),
    (1e-310, "double", "too small for double"), (5e-324, "double", "subnormal"),
    (1e-40, "float", "too small for float"), (-1e-39, "float", "subnormal"),
])
def test_literal_refuses_what_the_type_cannot_hold(value, real, why):
    with pytest.raises(cprint.LiteralError) as info:
        cprint.literal(value, real)
    assert why in str(info.value) and info.value.real == real


def test_literal_accepts_the_extremes_of_each_type():
    for real in ("double", "float"):
        for v in (cprint.smallest_normal(real), cprint.largest(real), -cprint.largest(real)):
            cprint.literal(v, real)
    assert cprint.smallest_normal("float") == np.finfo(np.float32).tiny
    assert cprint.largest("double") == np.finfo(np.float64).max


def test_literals_read_back_exactly_in_c(tmp_path):
    """Random values over the whole exponent range, printed, compiled and printed back by C (%a)."""
    rng = np.random.default_rng(7)
    values = [float(m * 10.0**e) for m, e in zip(rng.uniform(-10, 10, 200), rng.integers(-300, 300, 200),
                                                   strict=True)]
    values += [0.1, -0.0, 1 / 3, 2.0**-1022, 2.0**-126]
    singles = [v for v in values if v == 0 or cprint.smallest_normal("float") <= abs(v) <= cprint.largest("float")]
    src = ["#include <stdio.h>", "static const double D[] = {" + ", ".join(cprint.literal(v, "double") for v in values)
           + "};", "static const float F[] = {" + ", ".join(cprint.literal(v, "float") for v in singles) + "};",
           "int main(void)", "{", "    unsigned i;",
           "    for (i = 0; i < sizeof D / sizeof D[0]; i++) printf(\"%a\\n\", D[i]);",
           "    for (i = 0; i < sizeof F / sizeof F[0]; i++) printf(\"%a\\n\", (double)F[i]);",
           "    return 0;", "}", ""]
    (tmp_path / "lit.c").write_text("\n".join(src))
    compile_c([*STRICT_FLOAT, "lit.c", "-o", "lit"], cwd=tmp_path)
    out = [float.fromhex(s) for s in subprocess.run([str(tmp_path / "lit")], capture_output=True, text=True,
                                                     check=True).stdout.split()]
    assert out[:len(values)] == values
    assert out[len(values):] == [float(np.float32(v)) for v in singles]
    assert math.copysign(1, out[len(values) - 4]) == -1  # -0.0 stays negative


# -- every operation, compiled ----------------------------------------------------------------
V = ca.SX.sym("v", 2)
X, Y = V[0], V[1]
BITS = (0.0, 1.0, -2.5, 0.5)  # truth values for AND, OR, NOT, IF_ELSE_ZERO


def grid(lo: float, hi: float, lo2: float | None = None, hi2: float | None = None):
    return (lo, hi, lo if lo2 is None else lo2, hi if hi2 is None else hi2)


# name -> (expression, input box (x_lo, x_hi, y_lo, y_hi) or a list of values for both)
CASES = {
    "EXP": (ca.exp(X), grid(-20, 20)), "LOG": (ca.log(X), grid(1e-3, 1e3)), "SQRT": (ca.sqrt(X), grid(0, 1e3)),
    "SIN": (ca.sin(X), grid(-3, 3)), "COS": (ca.cos(X), grid(-3, 3)), "TAN": (ca.tan(X), grid(-1.5, 1.5)),
    "ASIN": (ca.asin(X), grid(-1, 1)), "ACOS": (ca.acos(X), grid(-1, 1)), "ATAN": (ca.atan(X), grid(-10, 10)),
    "SINH": (ca.sinh(X), grid(-10, 10)), "COSH": (ca.cosh(X), grid(-10, 10)), "TANH": (ca.tanh(X), grid(-5, 5)),
    "ASINH": (ca.asinh(X), grid(-10, 10)), "ACOSH": (ca.acosh(X), grid(1, 10)),
    "ATANH": (ca.atanh(X), grid(-0.99, 0.99)), "FABS": (ca.fabs(X), grid(-10, 10)),
    "FLOOR": (ca.floor(X), grid(-10, 10)), "CEIL": (ca.ceil(X), grid(-10, 10)), "ERF": (ca.erf(X), grid(-3, 3)),
    "LOG1P": (ca.log1p(X), grid(-0.9, 10)), "EXPM1": (ca.expm1(X), grid(-5, 5)),
    "POW": (X**Y, grid(0.1, 10, -3, 3)), "CONSTPOW": (X**2.5, grid(0, 10)), "ATAN2": (ca.atan2(Y, X), grid(-5, 5)),
    "FMIN": (ca.fmin(X, Y), grid(-5, 5)), "FMAX": (ca.fmax(X, Y), grid(-5, 5)),
    "FMOD": (ca.fmod(X, Y), grid(-10, 10, 0.5, 3)), "HYPOT": (ca.hypot(X, Y), grid(-5, 5)),
    "COPYSIGN": (ca.copysign(X, Y), grid(-5, 5)),
    "ADD": (X + Y, grid(-10, 10)), "SUB": (X - Y, grid(-10, 10)), "MUL": (X * Y, grid(-10, 10)),
    "DIV": (X / Y, grid(-10, 10, 0.5, 5)), "NEG": (-X, grid(-10, 10)), "SQ": (X**2, grid(-10, 10)),
    "TWICE": (X + X, grid(-10, 10)), "INV": (1 / X, grid(0.1, 10)), "SIGN": (ca.sign(X), [-2.0, 0.0, 3.0, -0.0]),
    "LT": (X < Y, [-1.0, 0.0, 1.0]), "LE": (X <= Y, [-1.0, 0.0, 1.0]), "EQ": (X == Y, [-1.0, 0.0, 1.0]),
    "NE": (X != Y, [-1.0, 0.0, 1.0]), "AND": (ca.logic_and(X, Y), BITS), "OR": (ca.logic_or(X, Y), BITS),
    "NOT": (ca.logic_not(X), BITS), "IF_ELSE_ZERO": (ca.SX.binary(ca.OP_IF_ELSE_ZERO, X, Y), BITS),
}
UNREACHABLE = {"ASSIGN"}  # CasADi folds SX.unary(OP_ASSIGN, x) to x: no SX function holds it
POINTS = 40
TOLERANCE = {"double": 1e-15, "float": 2.0**-22}  # relative; float: two roundings of 2^-24


def ops_of(fn: ca.Function) -> set[str]:
    return {cprint._OPS.get(fn.instruction_id(k), "?") for k in range(fn.n_instructions())}


def test_the_cases_cover_every_operation_the_printer_maps():
    assert set(CASES) | UNREACHABLE == cprint.SUPPORTED
    for op, (e, _) in CASES.items():
        assert op in ops_of(ca.Function("f", [V], [e])), op
    x = ca.SX.sym("x")
    assert ops_of(ca.Function("f", [x], [ca.SX.unary(ca.OP_ASSIGN, x)])) == {"INPUT", "OUTPUT"}


def points(box, rng: np.random.Generator) -> np.ndarray:
    if isinstance(box, list):  # every pair of the values
        return np.array([(a, b) for a in box for b in box])
    return np.column_stack([rng.uniform(box[0], box[1], POINTS), rng.uniform(box[2], box[3], POINTS)])


def program(real: str, inputs: dict[str, np.ndarray]) -> str:
    ctype = "float" if real == "float" else "double"
    lines = ["#include <math.h>", "#include <stdio.h>", ""]
    for op, (e, _) in CASES.items():
        fn = ca.Function(op, [V], [e])
        lines.append(cprint.print_function(fn, f"k_{op}", f"const {ctype} *in, {ctype} *out", ctype, real,
                                           [lambda k: f"in[{k}]"], [lambda k: "*out"], None, ("in",)).text)
        data = ", ".join(f"{{{cprint.literal(a, real)}, {cprint.literal(b, real)}}}" for a, b in inputs[op])
        lines.append(f"static const {ctype} in_{op}[{len(inputs[op])}][2] = {{{data}}};\n")
    lines += ["int main(void)", "{", f"    {ctype} out;", "    unsigned i;"]
    for op in CASES:
        lines += [f"    for (i = 0; i < sizeof in_{op} / sizeof in_{op}[0]; i++) {{",
                  f"        k_{op}(in_{op}[i], &out);", f'        printf("{op} %a\\n", (double)out);', "    }"]
    return "\n".join(lines + ["    return 0;", "}", ""])


@pytest.mark.parametrize("real", ["double", "float"])
def test_every_operation_compiles_strictly_and_agrees_with_casadi(tmp_path, real):
    rng = np.random.default_rng(3)
    inputs = {op: points(box, rng) for op, (_, box) in CASES.items()}
    if real == "float":  # the inputs the float C sees, exactly
        inputs = {op: v.astype(np.float32).astype(np.float64) for op, v in inputs.items()}
    (tmp_path / "ops.c").write_text(program(real, inputs))
    compile_c([*(STRICT_FLOAT if real == "float" else STRICT), "-O2", "ops.c", "-lm", "-o", "ops"], cwd=tmp_path)
    got: dict[str, list[float]] = {op: [] for op in CASES}
    for line in subprocess.run([str(tmp_path / "ops")], capture_output=True, text=True, check=True).stdout.split("\n"):
        if line:
            op, value = line.split()
            got[op].append(float.fromhex(value))
    worst = {}
    for op, (e, _) in CASES.items():
        fn = ca.Function(op, [V], [e])
        want = np.array([float(fn(p)) for p in inputs[op]])
        c = np.array(got[op])
        assert c.shape == want.shape, op
        assert np.array_equal(c == 0, want == 0), (op, inputs[op][(c == 0) != (want == 0)])
        nz = want != 0
        worst[op] = float(np.max(np.abs(c[nz] - want[nz]) / np.abs(want[nz]), initial=0.0))
    bad = {op: err for op, err in worst.items() if err > TOLERANCE[real]}
    print(real, "largest relative error:", max(worst.values()), max(worst, key=worst.get))
    assert not bad, bad


# -- comments, unused inputs, errors ----------------------------------------------------------
def test_output_comments_unused_inputs_and_the_operation_count():
    u = ca.SX.sym("u")
    fn = ca.Function("f", [V, u], [ca.vertcat(ca.sin(X) * Y, X + 2.0)])
    k = cprint.print_function(fn, "f_kernel", "const double *v, double u, double *out", "double", "double",
                              [lambda k: f"v[{k}]", lambda k: "u"], [lambda k: f"out[{k}]"],
                              [lambda k: "first" if k == 0 else ""], ("v", "u"))
    lines = k.text.splitlines()
    assert lines[0] == "static void f_kernel(const double *v, double u, double *out)"
    assert "    (void)u;" in lines  # never read: cast to void for -Wunused-parameter
    first = next(ln for ln in lines if ln.lstrip().startswith("out[0] ="))
    assert first.endswith(" /* first */") and first.index("/*") == 4 + 41  # code padded to 40 columns
    assert not any(ln.lstrip().startswith("out[1] =") and "/*" in ln for ln in lines)  # an empty note: none
    assert " = 2.0;" in k.text and k.operations == 3  # sin, *, + (INPUT, OUTPUT and CONST are not counted)
    f32 = cprint.print_function(fn, "f_kernel", "...", "float", "float", [lambda k: "v", lambda k: "u"],
                                [lambda k: "o"], None, ("v", "u"))
    assert "sinf(" in f32.text and "2.0f" in f32.text and "/*" not in f32.text


def test_one_declaration_per_line():
    v = ca.SX.sym("v", 40)  # every input stays live until the last output: 40 locals
    fn = ca.Function("f", [v], [ca.vertcat(*[ca.sin(v[i]) * v[39 - i] for i in range(40)])])
    k = cprint.print_function(fn, "big", "const double *in, double *out", "double", "double",
                              [lambda k: f"in[{k}]"], [lambda k: f"out[{k}]"])
    decl = [ln for ln in k.text.splitlines() if ln.startswith("    double w")]
    assert all(re.fullmatch(r"    double w\d+;", ln) for ln in decl), decl  # MISRA: one declarator each
    assert [ln.strip()[len("double "):-1] for ln in decl] == [f"w{i}" for i in range(len(decl))]
    assert len(decl) >= 40


def test_marks_comment_the_line_that_computes_a_signal():
    a, b = ca.SX.sym("a"), ca.SX.sym("b")
    fn = ca.Function("f", [a, b], [ca.sin(a * b) + b])
    mul = next(k for k in range(fn.n_instructions()) if fn.instruction_id(k) == ca.OP_MUL)
    k = cprint.print_function(fn, "f_kernel", "double a, double b, double *o", "double", "double",
                              [lambda k: "a", lambda k: "b"], [lambda k: "*o"], marks={mul: "S_1 (sec. 3)"})
    line = next(ln for ln in k.text.splitlines() if "/* S_1 (sec. 3) */" in ln)
    assert " * " in line and line.strip().startswith("w")


def test_refusals():
    with pytest.raises(TypeError):
        cprint.print_function(ca.Function("m", [ca.MX.sym("m")], [ca.MX.sym("m") * 0 + 1]), "m", "void", "double",
                              "double", [], [])
    erfinv = ca.Function("e", [V], [ca.erfinv(X)])
    with pytest.raises(ValueError, match="CasADi operation ERFINV is not supported by the C printer"):
        cprint.print_function(erfinv, "e", "const double *in, double *out", "double", "double",
                              [lambda k: f"in[{k}]"], [lambda k: "*out"])
    tiny = ca.Function("t", [V], [X * 1e-320])
    with pytest.raises(cprint.LiteralError, match="too small for double"):
        cprint.print_function(tiny, "t", "const double *in, double *out", "double", "double",
                              [lambda k: f"in[{k}]"], [lambda k: "*out"])
    big = ca.Function("b", [V], [X * 1e39])
    cprint.print_function(big, "b", "...", "double", "double", [lambda k: "x"], [lambda k: "y"])
    with pytest.raises(cprint.LiteralError, match="overflows float"):
        cprint.print_function(big, "b", "...", "float", "float", [lambda k: "x"], [lambda k: "y"])


