"""[design] compensation x reference (docs/designs.md): each combination's generated C against the
independent NumPy reference (pointwise 1e-12 relative, closed loop 1e-9), the exact reference's
API and derivative, a strict float build, and the standard compensation's anti-windup in a C loop."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from conftest import STRICT, STRICT_FLOAT, compile_c, prefix

from cfgen import generate
from cfgen import spec as specmod
from cfgen.core.errors import SpecError
from cfgen.core.numbers import relative_error
from cfgen.design import designs
from cfgen.oracle import twins
from cfgen.oracle.simulation import simulate_sampled
from cfgen.plan import plan
from cfgen.spec import expr, overrides
from cfgen.verify import harness, verify
from cfgen.verify.binding import CController

COMBOS = [(c, r) for c in ("paper", "standard", "none") for r in ("filter", "exact")]


def _with(d: dict, comp: str, ref: str, **changes) -> specmod.Spec:
    d = copy.deepcopy(d)
    d["design"] = {"compensation": comp, "reference": ref}
    for key, val in changes.items():
        d[key] = val
    return specmod.from_dict(d, source="t.toml")


def _order3(paper_dict: dict) -> dict:
    """An order-3 plant with non-constant gains (one negative), actuator limits, a small network."""
    d = copy.deepcopy(paper_dict)
    d["name"] = "o3"
    d["plant"] = {"order": 3, "states": ["p", "v", "w"], "g": ["-(1.5 + 0.5*sin(p))", "1 + 0.2*cos(v)", "2"],
                  "f": ["0.1*p^2", "-0.5*v", "sin(w) - p"]}
    d["reference"] = {"y_r": "0.5*sin(t) + 0.2*cos(2*t)"}
    d["control"] = {"k": [5, 8, 10], "eps": 1, "sigma": 0.1, "h": 5}
    d["rbf"] = {"nodes": 5, "width": 2, "range": [-2, 2]}
    d["initial"] = {"x": [0.1, 0, 0]}
    d["actuator"] = {"u_min": -40.0, "u_max": 40.0}
    return d


def _points(spec: specmod.Spec, count: int, run=None):
    states, xs, rs, _ = verify.random_points(spec, count, seed=3, run=run)
    return zip(states, xs, rs, strict=True)


def _agree(folder, tmp_path, duration: float) -> None:
    c = CController(folder, workdir=tmp_path)
    ref = twins.of(c.spec)
    assert c.nw == ref.size == plan.layout_of(c.spec).size
    run = simulate_sampled(c.spec, verify.DOMAIN_RUN)  # the points' domain, and the closed loop's start
    for s, x, r in _points(c.spec, 12, run):
        assert relative_error(c.output(s, x, r), ref.output(s, x, r), per="value") < 1e-12
        assert c.status == ref.status
        assert relative_error(c.derivative(s, x, r), ref.derivative(s, x, r), per="value") < 1e-12
        c.reset(), ref.reset()
        (uc, sc), (ur, sr) = c.step(s, x, r), ref.step(s, x, r)
        assert c.status == ref.status
        assert relative_error(uc, ur, per="value") < 1e-12 and relative_error(sc, sr, per="value") < 1e-12
    errs, rt, ct = verify.closed_loop(c, duration, None if run.diverged else prefix(run, duration))
    assert not rt.diverged and not ct.diverged
    assert max(errs.values()) < 1e-9, errs


@pytest.mark.slow
@pytest.mark.parametrize("comp,ref", COMBOS)
def test_paper_example_c_agrees_with_reference(paper_dict, tmp_path, comp, ref):
    sp = _with(paper_dict, comp, ref)
    generate.build(sp, tmp_path / "paper")
    _agree(tmp_path / "paper", tmp_path, 0.3)


@pytest.mark.slow
@pytest.mark.parametrize("comp,ref", COMBOS)
def test_order3_negative_gain_c_agrees_with_reference(paper_dict, tmp_path, comp, ref):
    sp = _with(_order3(paper_dict), comp, ref)
    generate.build(sp, tmp_path / "o3")
    _agree(tmp_path / "o3", tmp_path, 0.2)


def test_defaults_are_the_paper_and_left_out_of_spec_json(paper_spec, paper_dict):
    assert paper_spec.design == specmod.Design()
    assert "design" not in paper_spec.to_dict()
    sp = _with(paper_dict, "standard", "exact")
    assert sp.to_dict()["design"] == {"compensation": "standard", "reference": "exact"}
    assert specmod.from_dict(sp.to_dict()) == sp
    for key, bad in (("compensation", "farrell"), ("reference", 1), ("network", "weights2")):
        with pytest.raises(SpecError, match=f"design.{key}"):
            specmod.from_dict({**paper_spec.to_dict(), "design": {key: bad}})


def test_design_options_can_be_set(paper_spec):
    sp = overrides.apply(paper_spec, ['compensation="standard"', 'design.reference="exact"'])
    assert (sp.design.compensation, sp.design.reference) == ("standard", "exact")


def test_layouts(paper_dict):
    lay = plan.layout_of(_with(paper_dict, "standard", "exact"))
    assert [b.name for b in lay.blocks] == ["z", "xi", "theta"] and lay.size == 2 + 2 + 2
    assert lay.labels()[:2] == ["z_{2,1}", "z_{2,2}"]  # row 0 of z is filter 2
    assert [b.name for b in plan.layout_of(_with(paper_dict, "none", "filter")).blocks] == ["z", "theta"]
    d = copy.deepcopy(paper_dict)
    d["plant"] = {"order": 1, "states": ["x1"], "g": ["1"], "f": ["x1"]}
    d["control"] = {"k": 5, "eps": 1, "sigma": 0.1, "h": 20}
    d["initial"] = {"x": [0]}
    one = _with(d, "none", "exact")
    assert [b.name for b in plan.layout_of(one).blocks] == ["theta"]  # no z at all for n = 1


@pytest.mark.slow
def test_order1_exact_none_builds_and_agrees(paper_dict, tmp_path):
    d = copy.deepcopy(paper_dict)
    d["plant"] = {"order": 1, "states": ["x1"], "g": ["1"], "f": ["x1"]}
    d["control"] = {"k": 5, "eps": 1, "sigma": 0.1, "h": 20}
    d["initial"] = {"x": [0]}
    d["rbf"] = {"nodes": 5, "width": 3, "range": [-3, 3]}
    d["codegen"] = {"integrator": "zoh-rk4", "dt": 0.001}
    generate.build(_with(d, "none", "exact"), tmp_path / "one")
    assert "z[" not in (tmp_path / "one" / "paper.h").read_text()
    _agree(tmp_path / "one", tmp_path, 0.2)


@pytest.mark.slow
def test_exact_api_header_and_example(paper_dict, tmp_path):
    folder = tmp_path / "paper"
    generate.build(_with(paper_dict, "standard", "exact"), folder)
    h = (folder / "paper.h").read_text()
    assert "#define PAPER_NR 2" in h and "r[1] = y_r'(t)" in h
    assert ("paper_status paper_step(paper_state *s, const paper_real x[PAPER_N], const paper_real r[PAPER_NR], "
            "paper_real *u);") in h
    assert "xi[PAPER_N]" in h and "phi[" not in h and "z[PAPER_N - 1][2]" in h
    main = (folder / "example" / "main.c").read_text()
    assert "reference_kernel(" in main and "r[1] = " in main  # the example computes y_r and y_r'
    compile_c([*STRICT, f"-I{folder}", "-c", str(folder / "paper.c"), str(folder / "example" / "main.c")], cwd=tmp_path)
    # the guard checks both entries of r
    c = CController(folder, workdir=tmp_path)
    s, x = c.initial_state(), np.zeros(2)
    for r in ([math.nan, 0.0], [0.0, math.inf]):
        c.output(s, x, r)
        assert c.status == 2


def test_filter_design_keeps_the_old_api(paper_dict, tmp_path):
    folder = tmp_path / "paper"
    generate.build(_with(paper_dict, "standard", "filter"), folder)
    h = (folder / "paper.h").read_text()
    assert "PAPER_NR" not in h and "paper_real y_r, paper_real *u);" in h


@pytest.mark.slow
def test_float_build_strict_and_verifies(paper_dict, tmp_path):
    d = copy.deepcopy(paper_dict)
    d["codegen"] = {"real": "float", "dt": 0.001, "integrator": "euler"}
    folder = tmp_path / "paper"
    generate.build(_with(d, "standard", "exact"), folder)
    compile_c([*STRICT_FLOAT, f"-I{folder}", "-c", str(folder / "paper.c"), str(folder / "example" / "main.c")],
              cwd=tmp_path)
    rep = verify.verify(folder, points=30, duration=0.3)
    assert rep.ok, rep.table()


@pytest.mark.slow
def test_standard_absorbs_saturation_where_paper_winds_up(paper_dict, tmp_path):
    """The paper example with |u| <= 8, run in the compiled C loop for 20 s (measured: the paper's
    design escapes at t = 2.8 s with theta_2 ~ 1e4; standard saturates 341 samples, stays within
    |x| < 2.9 and tracks to 0.10)."""
    out = {}
    for comp in ("paper", "standard"):
        folder = tmp_path / comp
        generate.build(_with(paper_dict, comp, "filter", actuator={"u_min": -8.0, "u_max": 8.0}), folder)
        out[comp] = harness.run(harness.compile_loop(folder, tmp_path, name=f"loop_{comp}"), steps=20000)
    assert not out["paper"].bounded, out["paper"].values  # winds up while u is clamped, the loop escapes
    st = out["standard"]
    assert st.bounded and st.max_x < 5 and st.tail_max < 0.2, st.values
    assert st.saturated > 0  # the limit is really hit, and xi_n absorbs u - u0


def test_saturation_term_is_u_minus_u0(paper_dict):
    sp = _with(paper_dict, "standard", "filter", actuator={"u_min": -1.0, "u_max": 1.0})
    ref = twins.of(sp)
    lay = ref.layout
    s = np.zeros(lay.size)
    s[lay.slice("xi")] = [0.1, 0.2]
    x, y = np.array([0.5, -0.3]), 0.2
    sig = ref.evaluate(s, x, y)
    u0 = sig["alpha"][-1]
    assert abs(u0) > 1  # clamped
    k2 = sp.control.k[1]
    rate = ref.derivative(s, x, y)[lay.index("xi", 1)]
    assert rate == pytest.approx(-k2 * 0.2 + 1.0 * (np.clip(u0, -1, 1) - u0), rel=1e-14)


FUNCS = ["sin(2*t)", "cos(t)^3", "tan(0.3*t)", "asin(0.5*sin(t))", "acos(0.4*cos(t))", "atan(t)", "sinh(0.5*t)",
         "cosh(0.5*t)", "tanh(t)", "exp(-t)", "log(2 + sin(t))", "sqrt(2 + cos(t))", "abs(sin(t))",
         "sign(sin(t))*t", "atan2(sin(t), 2 + cos(t))", "min(sin(t), cos(t))", "max(sin(t), 0.3*t)",
         "pow(2 + sin(t), 1.5)", "(2 + sin(t))^cos(t)", "2^t", "t^3/(1 + t^2)", "-t + 3*t*t - 1/(t + 5)", "pi*t"]


@pytest.mark.parametrize("text", FUNCS)
def test_derivative_against_central_differences(text):
    e = expr.parse(text, {"t"}, "reference.y_r")
    f, df = e.numpy(["t"]), e.derivative("t").numpy(["t"])
    rng = np.random.default_rng(7)
    h = 1e-6
    for t in rng.uniform(0.1, 3.0, 25):
        fd = (f(np.float64(t + h)) - f(np.float64(t - h))) / (2 * h)
        assert abs(float(df(np.float64(t))) - fd) <= 1e-5 * (1 + abs(fd)), (text, t)


def test_exact_reference_derivative_matches_casadi(paper_dict):
    sp = _with(paper_dict, "paper", "exact", reference={"y_r": "0.5*sin(t) + 0.2*cos(2*t)^2 + exp(-t)"})
    ctrl, ref = designs.build_controller(sp), twins.of(sp)
    for t in (0.0, 0.7, 3.1, 11.0):
        cas = np.array(ctrl.reference_input(t)).ravel()
        assert relative_error(cas, ref.reference_input(t), per="value") < 1e-14


@pytest.mark.slow
def test_closed_loop_tracks_better_with_exact_reference(paper_dict, tmp_path):
    """The exact reference removes filter 1's lag (compiled C loop, 20 s, RMS error on [10, 20] s;
    measured 0.0547 against 0.0755; benchmarks/results/designs.md)."""
    rms = {}
    for ref in ("filter", "exact"):
        folder = tmp_path / ref
        generate.build(_with(paper_dict, "standard", ref), folder)
        res = harness.run(harness.compile_loop(folder, tmp_path, name=f"loop_{ref}"), steps=20000, tail=0.5)
        assert res.bounded
        rms[ref] = res.tail_rms
    assert rms["exact"] < 0.9 * rms["filter"]


@pytest.mark.slow
@pytest.mark.parametrize("comp,ref", [("standard", "exact"), ("none", "filter")])
def test_theta_max_projection_with_other_designs(paper_dict, tmp_path, comp, ref):
    """[control] theta_max (norm projection) works with every compensation and reference: the C
    agrees with the reference, and the C loop keeps each estimate at or below its bound."""
    d = copy.deepcopy(paper_dict)
    d["control"] = {**d["control"], "theta_max": 0.5, "h": 20}
    sp = _with(d, comp, ref)
    folder = tmp_path / "pj"
    generate.build(sp, folder)
    _agree(folder, tmp_path, 0.3)
    r = harness.run(harness.compile_loop(folder, tmp_path), steps=20000)
    assert r.bounded and r.max_theta1 <= 0.5 * (1 + 1e-12) and r.max_theta1 > 0.45


@pytest.mark.parametrize("comp,ref", [("standard", "filter"), ("paper", "exact")])
def test_weights_network_needs_the_paper_compensation_and_filter(paper_dict, comp, ref):
    d = copy.deepcopy(paper_dict)
    d["design"] = {"compensation": comp, "reference": ref, "network": "weights"}
    with pytest.raises(SpecError) as exc:
        specmod.from_dict(d, source="t.toml")
    assert exc.value.where == "t.toml: design.network" and "only" in str(exc.value)
