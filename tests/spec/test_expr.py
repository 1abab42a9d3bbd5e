"""The expression parser: what it accepts, what it computes, and what it refuses."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from cfgen.core.errors import SpecError
from cfgen.spec import expr


@pytest.mark.parametrize("text,value", [
    ("2*x^2", 2 * 1.5**2),
    ("-x^2", -(1.5**2)),
    ("2^3^2", 2.0**9),  # right-associative, as in mathematics
    ("x**2 + 1", 1.5**2 + 1),
    ("atan2(y, x) + max(x, y) - min(x, y)", math.atan2(-0.5, 1.5) + 2.0),
    ("abs(y) + sqrt(x) + exp(-x) + log(x) + tanh(y)",
     0.5 + math.sqrt(1.5) + math.exp(-1.5) + math.log(1.5) + math.tanh(-0.5)),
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
    ("lambda: 1", "at column 7: character ':' is not allowed"),
    ("x[0]", "at column 2: character '[' is not allowed"),
    ("'abc'", "at column 1: character \"'\" is not allowed"),
    ("sin", "'sin' is a function: expected 'sin(...)'"),
    ("sin(x=1)", "at column 6: character '=' is not allowed"),
    ("x % 2", "at column 3: character '%' is not allowed"),
    ("x < 2", "at column 3: character '<' is not allowed"),
    ("open(x)", "unknown function 'open'"),
    ("x if x else 1", "unsupported syntax (IfExp)"),
    ("x, 1", "unsupported syntax (Tuple)"),
    ("sin(x)(1)", "only a function's name can be called"),
    ("1e400", "number is not finite"),
    ("1" * 400, "at column 1: number is too large"),
    ("2*x # */ evil /*", "at column 5: '#' is not allowed (an expression has no comments)"),
    ("np.cos(x)", "at column 3: attribute access ('np.') is not allowed"),
    ("x.real", "at column 2: attribute access ('x.') is not allowed"),
    ("(x).real", "at column 4: character"),
    ("0x10", "at column 1: malformed number '0x10'"),
    ("1_000", "at column 1: malformed number '1_000'"),
    ("x + 1j", "at column 5: malformed number '1j'"),
    ("0o17", "malformed number '0o17'"),
    ("0b101", "malformed number '0b101'"),
    ("1.5.2", "malformed number '1.5.2'"),
    ("\uff58", "at column 1: character U+FF58 is not allowed"),  # fullwidth x, NFKC-normalized to x by ast
    ("\uff53\uff49\uff4e(x)", "at column 1: character U+FF53"),  # fullwidth sin
    ("x\u00b2", "at column 2: character U+00B2"),  # superscript two
    ("\u0661 + x", "character U+0661"),  # Arabic-Indic digit one
    ("x\t+ 1", "character U+0009"),
    ("exp(1000)", "at column 1: the constant 'exp(1000)' overflows"),
    ("sqrt(-1) + x", "the constant 'sqrt(-1)' has no real value"),
    ("log(0)*x", "the constant 'log(0)' has no real value"),
    ("9^9^9^9", "at column 3: the constant '9^9^9' overflows"),
    ("x + 10.0**400", "the constant '10^400' overflows"),
    ("1/0", "'1/0' divides by zero"),
    ("x/(1 - 1)", "'x/(1 - 1)' divides by zero"),
    ("0^-1", "the constant '0^(-1)' divides by zero"),
    ("(-8)^(1/3)", "the constant '(-8)^(1/3)' has no real value"),
    ("pow(-8, 1/3)", "the constant 'pow(-8, 1/3)' has no real value"),
    ("1e308*10 + x", "folds to a non-finite value (inf)"),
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


@pytest.mark.parametrize("text,printed", [
    ("2*x1^2", "2*x1^2"),
    ("2 * x1 ** 2", "2*x1^2"),
    ("((x1))+(2)", "x1 + 2"),
    ("x1 - (x2 - 1)", "x1 - (x2 - 1)"),
    ("(x1 - x2) - 1", "x1 - x2 - 1"),
    ("x1 + (x2 + 1)", "x1 + (x2 + 1)"),  # floats are not associative: the tree is kept
    ("x1/(x2*3)", "x1/(x2*3)"),
    ("(x1/x2)*3", "x1/x2*3"),
    ("2^3^2", "2^3^2"),
    ("(2^3)^2", "(2^3)^2"),
    ("-x1^2", "-x1^2"),
    ("(-x1)^2", "(-x1)^2"),
    ("x1^-2", "x1^(-2)"),
    ("- -x1", "-(-x1)"),
    ("+x1 - -x2", "+x1 - -x2"),
    ("-(x1 + x2)", "-(x1 + x2)"),
    ("x1*-x2", "x1*-x2"),
    ("1.50", "1.5"),
    ("1e-3 + 2E5 + .5 + 3.", "0.001 + 200000 + 0.5 + 3"),
    ("1e20*x1", "1e+20*x1"),
    ("atan2( x1,x2 ) + max(0,x1)", "atan2(x1, x2) + max(0, x1)"),
    ("sin(pi*x1)", "sin(pi*x1)"),
])
def test_canonical_form(text, printed):
    names = {"x1", "x2"}
    e = expr.parse(text, names, "w")
    assert e.canonical == printed
    again = expr.parse(printed, names, "w")
    assert again.canonical == printed
    f, g = e.numpy(["x1", "x2"]), again.numpy(["x1", "x2"])
    assert f(0.7, -1.3) == g(0.7, -1.3)  # same tree, same float operations


def test_canonical_refuses_unchecked_trees():
    import ast
    with pytest.raises(ValueError):
        expr.canonical(ast.Name(id="x */ system"))
    with pytest.raises(ValueError):
        expr.canonical(ast.Constant(value=float("nan")))


@pytest.mark.slow
def test_numpy_function_is_the_tree_walked_bit_for_bit():
    """numpy_function (straight-line Python compiled from the tree) against Expr.lower on NumPy (a
    walk of the same tree, one node at a time): the same doubles for random expressions of every
    function and operator, NaN and infinity included, single and tuple forms."""
    import fuzzing
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    names = ["x1", "x2"]

    @settings(max_examples=400, deadline=None, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck))
    @given(st.lists(fuzzing.expressions(tuple(names)), min_size=1, max_size=3),
           st.tuples(st.floats(allow_nan=True, allow_infinity=True), st.floats(-1e3, 1e3)))
    def prop(texts, xs):
        try:
            es = [expr.parse(t, set(names), "w") for t in texts]
        except SpecError:
            return
        args = [np.float64(v) for v in xs]
        with np.errstate(all="ignore"):
            walked = [np.float64(e.lower(dict(zip(names, args, strict=True)), "np")) for e in es]
            single = [np.float64(e.numpy(names)(*args)) for e in es]
            together = [np.float64(v) for v in expr.numpy_function(es, names)(*args)]
        assert np.array_equal(walked, single, equal_nan=True) and np.array_equal(walked, together, equal_nan=True)

    prop()


def nested_min_max(depth: int) -> str:
    """min(max(min(...sin(t)..., 0.1*t), 0.2*t), ...): each level holds the one below once."""
    e = "sin(t)"
    for i in range(depth):
        e = f"{'max' if i % 2 else 'min'}({e}, {0.1 * (i + 1):g}*t)"
    return e


def distinct_nodes(tree) -> int:
    seen, stack = set(), [tree]
    while stack:
        n = stack.pop()
        if id(n) not in seen:
            seen.add(id(n))
            stack.extend(expr.operands(n))
    return len(seen)


def test_the_derivative_of_nested_min_max_shares_its_subexpressions():
    """The derivative of min/max uses each argument and its derivative twice: copied, it doubled at each
    level (a 121-character y_r took 11 s and 743 MB in cfgen check, with reference = "exact"). Shared, it
    is linear in the expression's size, and it equals CasADi's derivative away from the kinks."""
    text = nested_min_max(12)
    e = expr.parse(text, {"t"}, "reference.y_r")
    d = e.derivative("t")
    f = d.numpy(["t"])
    # one temporary per operation computed: copied, over 2^12 of them
    assert len(f.__code__.co_varnames) < 20 * distinct_nodes(e.tree)
    t = ca.SX.sym("t")
    jac = ca.Function("dy", [t], [ca.jacobian(e.lower({"t": t}), t)])
    for tk in np.linspace(0.05, 12.0, 97):
        assert f(np.float64(tk)) == pytest.approx(float(jac(tk)), rel=1e-12, abs=1e-12), tk
    assert d.names == {"t"} and "d/dt" in d.text
