"""The expression language end to end: every function in one spec, compiled and verified in
double and float; and how a new function plugs in (a toy `cube`, registered for one test)."""

from __future__ import annotations

import ast
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from conftest import STRICT, STRICT_FLOAT, compile_c, prefix

from cfgen import generate
from cfgen import spec as specmod
from cfgen.core.errors import SpecError
from cfgen.design import model
from cfgen.oracle.reference import NumpyTwin
from cfgen.oracle.simulation import simulate_sampled
from cfgen.spec import expr
from cfgen.verify import verify
from cfgen.verify.binding import CController, load_spec

ALL = Path(__file__).resolve().parents[1] / "data" / "all_functions.toml"


def used(e: expr.Expr) -> set[str]:
    """Functions, constants and operators an expression uses."""
    out = set()
    for node in ast.walk(e.tree):
        if isinstance(node, ast.Call):
            out.add(node.func.id)
        elif isinstance(node, ast.Name) and node.id in expr.CONSTANTS:
            out.add(node.id)
        elif isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
            out.add("^")
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            out.add("unary -")
    return out


def test_the_all_functions_spec_uses_every_function_in_f_g_and_y_r():
    sp = specmod.load(ALL)
    f, g = set().union(*map(used, sp.plant.f)), set().union(*map(used, sp.plant.g))
    y_r = used(sp.y_r)
    assert f | g | y_r >= set(expr.FUNCTIONS) | set(expr.CONSTANTS) | {"^", "unary -"}
    assert min(len(f), len(g), len(y_r)) >= 6


def check_folder(out: Path, real: str, tmp: Path, points: int = 300, duration: float = 0.5) -> dict[str, float]:
    """Strict compile of the folder's C, then the binding against the reference: pointwise,
    guard statuses and a short closed loop, each within cfgen verify's tolerance."""
    p = load_spec(out).name
    compile_c([*(STRICT_FLOAT if real == "float" else STRICT), "-c", f"{p}.c", f"{p}_sim.c", f"{p}_plant.c",
               "example/main.c",
               "-I."], cwd=out)
    c = CController(out, workdir=tmp)
    ref = NumpyTwin(c.spec)
    tol_point, tol_loop = verify.TOLERANCE[real]
    run = simulate_sampled(c.spec, verify.DOMAIN_RUN)  # the run both draw their points from (as cfgen verify)
    err = verify.pointwise(c, ref, points, run=run)
    assert max(err.values()) < tol_point, err
    assert verify.statuses(c, ref, points, run=run) == 0
    loop, _, _ = verify.closed_loop(c, duration, prefix(run, duration))  # the run's start: bit for bit
    assert max(loop.values()) < tol_loop, loop
    return {**err, **{f"loop {k}": v for k, v in loop.items()}}


@pytest.mark.slow
@pytest.mark.parametrize("real", ["double", "float"])
def test_the_all_functions_spec_is_generated_compiled_and_verified(tmp_path, real):
    sp = specmod.load(ALL).with_codegen(real=real).renamed(f"allfn_{real}")
    generate.build(sp, tmp_path / sp.name)
    print(real, check_folder(tmp_path / sp.name, real, tmp_path))


# -- a new function: how it plugs in ---------------------------------------------------------
@pytest.fixture
def cube(monkeypatch):
    """`cube(a)` = a^3 in the expression language for one test (restored afterwards)."""
    for name in ("FUNCTIONS", "_MATH"):
        monkeypatch.setattr(expr, name, dict(getattr(expr, name)))
    monkeypatch.setattr(expr, "RESERVED", expr.RESERVED)
    expr.register_function("cube", 1, sx=lambda a: a * a * a, numpy=lambda a: np.power(a, 3), fold=lambda a: a**3)
    yield "cube"


@pytest.mark.slow
def test_a_registered_function_parses_lowers_prints_and_compiles(cube, tmp_path, paper_dict):
    e = expr.parse("cube(x1 - 1) + cube(2)", {"x1"}, "test")
    assert e.canonical == "cube(x1 - 1) + cube(2)"
    assert e.numpy(["x1"])(3.0) == 16.0
    x = ca.SX.sym("x1")
    assert float(ca.Function("f", [x], [e.lower({"x1": x})])(3.0)) == 16.0
    with pytest.raises(SpecError, match="overflows"):
        expr.parse("cube(1e200)", set(), "test")
    assert "cube" in expr.RESERVED
    with pytest.raises(ValueError):
        expr.register_function("cube", 1, sx=abs, numpy=abs, fold=abs)
    # in a spec: the plant's f and g, and y_r; printed in C and checked against the reference
    paper_dict["plant"]["f"] = ["cube(x1)/10 - x1", "x1 + cube(sin(x2))"]
    paper_dict["plant"]["g"] = ["1", "2 + tanh(cube(x1))"]
    paper_dict["reference"]["y_r"] = "cube(sin(t))"
    paper_dict["rbf"]["nodes"] = 5
    for real in ("double", "float"):
        sp = specmod.from_dict(paper_dict).with_codegen(real=real).renamed(f"cube_{real}")
        model.build(sp)
        generate.build(sp, tmp_path / sp.name)
        assert "cube(x1)" in (tmp_path / sp.name / f"{sp.name}.h").read_text()  # the header shows the gains
        check_folder(tmp_path / sp.name, real, tmp_path, points=100, duration=0.2)


# -- what an expression computes: the same in the C and the reference (docs/expressions.md) ------
def c_and_reference(paper_dict, tmp_path: Path, g2: str, name: str) -> tuple[CController, NumpyTwin]:
    paper_dict["plant"]["g"] = ["1", g2]
    paper_dict["rbf"]["nodes"] = 5
    sp = specmod.from_dict(paper_dict).renamed(name)
    generate.build(sp, tmp_path / name)
    c = CController(tmp_path / name, workdir=tmp_path)
    return c, NumpyTwin(c.spec)


def agree_at(c: CController, ref: NumpyTwin, x: list[float]) -> tuple[float, float]:
    """u of the C and of the reference at x (controller state zero, y_r = 0.5); their statuses must agree."""
    s = np.zeros(c.nw)
    with np.errstate(invalid="ignore"):  # sqrt(x1 < 0) is NaN in the reference, as meant
        u_c, u_r = c.output(s, x, 0.5), ref.output(s, x, 0.5)
    assert c.status == ref.status, (x, c.status, ref.status)
    return u_c, u_r


def test_min_and_max_ignore_a_nan_argument_in_the_c_and_the_reference(paper_dict, tmp_path):
    """C99 fmin/fmax on both sides: max(0.5, sqrt(x1)) is 0.5 where sqrt(x1) is NaN (x1 < 0), in the C
    and in the reference alike (the reference's np.maximum made it NaN, and verify failed)."""
    e = expr.parse("max(0.5, sqrt(x1)) + min(sqrt(x1), 2)", {"x1"}, "test")
    with np.errstate(invalid="ignore"):
        assert e.numpy(["x1"])(np.float64(-1.0)) == 2.5
    c, ref = c_and_reference(paper_dict, tmp_path, "max(0.5, sqrt(x1))", "nanmax")
    for x in ([-1.0, 0.2], [-0.01, -1.0], [0.81, 0.0], [4.0, 1.0]):
        u_c, u_r = agree_at(c, ref, x)
        assert np.isfinite(u_r) and abs(u_c - u_r) <= 1e-12 * max(1.0, abs(u_r)), (x, u_c, u_r)


def test_an_expression_that_casadi_would_simplify_where_it_has_no_value_is_refused(paper_dict, tmp_path):
    """x2/x2 is NaN at x2 = 0 in the reference, but CasADi simplified it to 1 in the C, which then accepted a
    sample the reference refuses. Such an expression is refused in one line naming its key; the
    rewrites that keep the value (x + 0, 2*x, x^2) are not."""
    for key, changes in (("plant.g[2]", {"g": ["1", "1 + x2/x2"]}), ("plant.f[1]", {"f": ["x1 + 0*x1^2", "x2"]}),
                         ("plant.f[2]", {"f": ["x1", "sqrt(x2^2) + x1*(1/x1)"]})):
        d = {**paper_dict, "plant": {**paper_dict["plant"], **changes}}
        with pytest.raises(SpecError) as info:
            model.build(specmod.from_dict(d))
        assert info.value.where == key and "\n" not in str(info.value), str(info.value)
    d = {**paper_dict, "plant": {**paper_dict["plant"], "f": ["2*x1^2 + 0 + x1*1", "x1^0.5 + x2/2 - (-x2)"]}}
    model.build(specmod.from_dict(d))
