"""The expression parser: what it accepts, what it computes, and what it refuses."""

from __future__ import annotations

import math

import casadi as ca
import pytest

from cfgen import expr
from cfgen.errors import SpecError


@pytest.mark.parametrize("text,value", [
    ("2*x^2", 2 * 1.5**2),
    ("-x^2", -(1.5**2)),
    ("2^3^2", 2.0**9),  # right-associative, as in mathematics
    ("x**2 + 1", 1.5**2 + 1),
    ("atan2(y, x) + max(x, y) - min(x, y)", math.atan2(-0.5, 1.5) + 2.0),
    ("abs(y) + sqrt(x) + exp(-x) + log(x) + tanh(y)", 0.5 + math.sqrt(1.5) + math.exp(-1.5) + math.log(1.5) + math.tanh(-0.5)),
    ("pi * 1e-3", math.pi * 1e-3),
    ("+x - -y", 1.0),
    ("sign(y) * pow(x, 2.5)", -(1.5**2.5)),
])
def test_values_agree_in_numpy_and_casadi(text, value):
    e = expr.parse(text, {"x", "y"}, "test")
    assert e.numpy(["x", "y"])(1.5, -0.5) == pytest.approx(value, rel=1e-15)
    X, Y = ca.SX.sym("x"), ca.SX.sym("y")
    f = ca.Function("f", [X, Y], [e.lower({"x": X, "y": Y})])
    assert float(f(1.5, -0.5)) == pytest.approx(value, rel=1e-15)


def test_names_used():
    assert expr.parse("x1 + cos(x2) + pi", {"x1", "x2", "x3"}, "w").names == {"x1", "x2", "pi"}


@pytest.mark.parametrize("text,fragment", [
    ("", "empty expression"),
    ("x +", "at column 4: unexpected end of expression"),
    ("x * * 2", "at column 5: invalid syntax"),
    ("sin(x", "'(' was never closed"),
    ("x ^ ", "at column 5: unexpected end of expression"),
    ("lambda: 1", "unsupported syntax"),
    ("x[0]", "unsupported syntax (Subscript)"),
    ("'abc'", "expected a number, a name or a function call"),
    ("sin", "'sin' is a function: expected 'sin(...)'"),
    ("sin(x=1)", "positional arguments only"),
    ("x % 2", "unsupported operator"),
    ("x < 2", "unsupported syntax (Compare)"),
    ("open('f')", "unknown function 'open'"),
    ("1e400", "number is not finite"),
    ("x\n+1", "spans several lines"),
    ("x" * 5000, "longer than"),
])
def test_refused(text, fragment):
    with pytest.raises(SpecError) as info:
        expr.parse(text, {"x"}, "where")
    assert fragment in str(info.value)
    assert str(info.value).startswith("where: ")


def test_column_maps_back_through_caret():
    with pytest.raises(SpecError) as info:
        expr.parse("x^2^2 + q", {"x"}, "w")
    assert "at column 9: unknown name 'q'" in str(info.value)
