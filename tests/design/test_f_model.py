"""[plant] f_model, the part of each f_i the controller knows (docs/designs.md, issue #20 item 3): alpha_i
subtracts f_model_i(xbar_i) before dividing by g_i in every design, the C agrees with the independent
NumPy reference (pointwise 1e-12, closed loop 1e-9), check's linearizations and tune's parametric loop
see it, and a maglev-style plant with gravity in f_model tracks with no steady offset on a smaller
network (benchmarks/f_model.py makes the table of docs/designs.md with the same helpers)."""

from __future__ import annotations

import copy

import f_model as bench
import numpy as np
import pytest
from conftest import ROOT, build

from cfgen import generate
from cfgen import spec as specmod
from cfgen.core.errors import SpecError
from cfgen.core.numbers import relative_error
from cfgen.oracle import twins
from cfgen.plan import plan
from cfgen.tune import parametric
from cfgen.verify import check, verify
from cfgen.verify.binding import CController

DESIGNS = [("paper", "filter", "norm"), ("paper", "exact", "norm"), ("standard", "filter", "norm"),
           ("standard", "exact", "norm"), ("none", "filter", "norm"), ("none", "exact", "norm"),
           ("paper", "filter", "weights")]
G0, KM = 9.81, 2.0  # tests/data/maglev.toml's nominal gravity and gain


def _design(d: dict, comp: str, ref: str, net: str) -> dict:
    d = copy.deepcopy(d)
    d["design"] = {"compensation": comp, "reference": ref, "network": net}
    d["name"] += f"_{comp[0]}{ref[0]}{net[0]}"
    return d


def _order3(comp: str, ref: str, net: str) -> specmod.Spec:
    """An order-3 plant whose f_model is a wrong guess of f in every step (state-dependent, with a named
    parameter), non-constant gains (one negative) and actuator limits."""
    d = {"name": "fm3", "plant": {"order": 3, "states": ["p", "v", "w"],
                                  "g": ["-(1.5 + 0.5*sin(p))", "1 + 0.2*cos(v)", "2"],
                                  "f": ["0.1*p^2", "-0.5*v", "sin(w) - p"],
                                  "f_model": ["c*p^2", "-0.4*v + p", "sin(w) + cos(p*v)"],
                                  "parameters": {"c": {"nominal": 0.2}}},
         "reference": {"y_r": "0.5*sin(t) + 0.2*cos(2*t)"}, "filter": {"beta": 50, "gamma": 2},
         "compensation": {"a": 3, "b": 3, "c": 5}, "control": {"k": [5, 8, 10], "eps": 1, "sigma": 0.1, "h": 5},
         "rbf": {"nodes": 5, "width": 2, "range": [-2, 2]}, "initial": {"x": [0.1, 0, 0]},
         "actuator": {"u_min": -40.0, "u_max": 40.0}}
    return specmod.from_dict(_design(d, comp, ref, net))


def _maglev(known: bool, **changes) -> specmod.Spec:
    d = bench.maglev(known, 5)
    for key, v in changes.items():
        section, name = key.split("__")
        d[section][name] = v
    return specmod.from_dict(d)


# -- the spec ---------------------------------------------------------------------------------
def test_f_model_is_read_bound_and_written_back():
    sp = specmod.load(bench.SPEC)
    assert [e.text for e in sp.plant.f_model] == ["0", "-g0"]  # the text keeps the parameter's name
    assert sp.plant.f_model[1].canonical == "-9.81"  # the tree, and so the C, holds its nominal value
    assert sp.to_dict()["plant"]["f_model"] == ["0", "-g0"]
    assert specmod.from_dict(sp.to_dict()) == sp
    free = _maglev(False)
    assert free.plant.f_model is None and "f_model" not in free.to_dict()["plant"]  # default 0: left out


def test_a_literal_of_f_model_that_float_cannot_hold_is_blamed_on_its_key():
    sp = _maglev(True, plant__f_model=["1e-45*p", "-g0"], codegen__real="float")
    with pytest.raises(SpecError, match="1e-45 is too small for float") as exc:
        generate.generate(sp)
    assert exc.value.where == "plant.f_model[1]"  # not codegen.real: the key holding the literal


# -- the law, in the reference and the C ---------------------------------------------------------
@pytest.mark.parametrize("comp,ref,net", DESIGNS)
def test_known_gravity_adds_g0_over_km_to_u_in_every_design(comp, ref, net):
    """f_model_1 = 0 leaves alpha_1 (and so every filter input) as it was: u = alpha_2 moves by
    -f_model_2 / g_2 = g0 / km exactly, at any state."""
    known, free = (specmod.from_dict(_design(bench.maglev(k, 5), comp, ref, net)) for k in (True, False))
    rk, rf = twins.of(known), twins.of(free)
    rng = np.random.default_rng(5)
    for _ in range(20):
        s, x = rng.normal(size=rk.size), rng.normal(size=2) + [0.5, 0.0]
        r = rk.reference_input(rng.uniform(0, 10))
        assert rk.evaluate(s, x, r)["alpha"][1] - rf.evaluate(s, x, r)["alpha"][1] == pytest.approx(G0 / KM, 1e-12)
        assert rk.evaluate(s, x, r)["alpha"][0] == rf.evaluate(s, x, r)["alpha"][0]


@pytest.mark.slow
@pytest.mark.parametrize("comp,ref,net", DESIGNS)
def test_c_agrees_with_the_reference(comp, ref, net, tmp_path):
    c = CController(build(_order3(comp, ref, net), tmp_path), workdir=tmp_path)
    rf = twins.of(c.spec)
    err = verify.pointwise(c, rf, count=100, seed=1)
    states, xs, rs, _ = verify.random_points(c.spec, 50, seed=2)
    for s, x, r in zip(states, xs, rs, strict=True):
        c.reset(), rf.reset()
        (uc, sc), (ur, sr) = c.step(s, x, r), rf.step(s, x, r)
        assert c.status == rf.status
        err["step"] = max(err.get("step", 0.0), relative_error(np.r_[uc, sc], np.r_[ur, sr], per="value"))
    assert max(err.values()) < 1e-12, err
    rng = np.random.default_rng(7)
    for _ in range(8):  # NAME_init_at: filter i + 1 starts at alpha_i, the law with f_model_i subtracted
        x, r = rng.uniform(-1.5, 1.5, 3), rf.reference_input(rng.uniform(0, 10))
        s_c, s_r = c.init_at(x, r), rf.init_at(x, r)
        assert c.status == rf.status == 0 and relative_error(s_c, s_r, per="value") < 1e-12
        z1 = s_r[plan.layout_of(c.spec).slice("z", 0)]
        assert np.allclose(z1[-2:], rf.evaluate(s_r, x, r)["alpha"][:2], rtol=1e-12, atol=1e-12)
    loop, rt, ct = verify.closed_loop(c, 0.3)
    assert not rt.diverged and not ct.diverged
    assert max(loop.values()) < 1e-9, loop


@pytest.mark.slow
def test_the_c_output_moves_by_the_known_part(tmp_path):
    """The C of the maglev with and without gravity in f_model: u differs by g0 / km at every point."""
    cs = [CController(build(_maglev(k), tmp_path), workdir=tmp_path) for k in (True, False)]
    states, xs, rs, _ = verify.random_points(cs[0].spec, 50, seed=4)
    for s, x, r in zip(states, xs, rs, strict=True):
        assert cs[0].output(s, x, r) - cs[1].output(s, x, r) == pytest.approx(G0 / KM, 1e-12)


def test_the_header_states_the_known_part(tmp_path):
    header = (build(_maglev(True), tmp_path) / "mag_k5.h").read_text()
    assert " *   f_model_2 = -9.81\n" in header and "f_i - f_model_i, is unknown" in header
    free = (build(_maglev(False), tmp_path) / "mag_f5.h").read_text()
    assert "f_model" not in free and "The f_i are unknown to the controller" in free


# -- check and tune ------------------------------------------------------------------------------
def _cancelled(f2: str) -> tuple[specmod.Spec, specmod.Spec, specmod.Spec]:
    """(f_2 = f2 known in f_model, the plant without f_2 and no f_model, f_2 = f2 unknown)."""
    return (_maglev(True, plant__f=["0", f2], plant__f_model=["0", f2]),
            _maglev(False, plant__f=["0", "0"]), _maglev(False, plant__f=["0", f2]))


def test_check_linearizes_through_the_known_part():
    """A state-dependent f_2 in f_model cancels in the continuous loop: its eigenvalues are those of
    the plant without f_2; left unknown they are not. Sampled (u held over dt), a constant f_2 cancels."""
    known, free, unknown = (check.linearize(sp).eigenvalues for sp in _cancelled("25*p - g0"))
    assert np.abs(known - free).max() < 1e-9 * np.abs(free).max()
    assert np.abs(unknown - free).max() > 0.1
    known, free, unknown = (check.linearize_sampled(sp).eigenvalues for sp in _cancelled("-g0"))
    assert np.abs(known - free).max() < 1e-12
    assert check.linearize_sampled(_maglev(True)).stable


@pytest.mark.slow
def test_tune_loop_runs_the_known_part():
    """cfgen tune's parametric closed loop (the product's step) with gravity known tracks as the plant
    without gravity; left unknown, it tracks three times worse (the network dominates it)."""
    runs = []
    for sp in _cancelled("-g0"):
        lp = parametric.Loop(sp, "euler")
        runs.append(lp.run(lp.layout.values(sp), 10.0))
    known, free, unknown = runs
    assert known.completed and free.completed and unknown.completed
    assert known.rms == pytest.approx(free.rms, rel=1e-9) and known.peak == pytest.approx(free.peak, rel=1e-9)
    assert unknown.rms > 3 * known.rms


# -- the maglev: no steady offset, fewer nodes --------------------------------------------------
@pytest.mark.slow
def test_maglev_with_gravity_in_f_model_tracks_with_no_offset_on_a_smaller_network(tmp_path):
    """benchmarks/f_model.py's rows on 20 s: gravity in f_model with 5 RBF nodes against the paper's
    design (f_model left out) with its 30 nodes. Measured (40 s): y_r = 0.5, offset 8e-14 against
    -0.012; y_r = 0.5 + 0.1 sin(t), offset (over whole periods) 4e-7 against -0.012, peak 0.013 against
    0.025."""
    out = {}
    for y_r, period in bench.REFERENCES.values():
        for known, nodes in ((True, 5), (False, 30)):
            d = bench.maglev(known, nodes, y_r)
            d["name"] += f"_{len(y_r)}"
            traj = bench.c_loop(d, tmp_path, 20.0)
            assert not traj.diverged and traj.refused == 0
            out[y_r, known] = bench.second_half(traj, period)
    (k_off, k_peak, _), (f_off, f_peak, _) = out["0.5", True], out["0.5", False]
    assert abs(k_off) < 1e-9 and k_peak < 1e-9 and abs(f_off) > 5e-3
    (k_off, k_peak, _), (f_off, f_peak, _) = out["0.5 + 0.1*sin(t)", True], out["0.5 + 0.1*sin(t)", False]
    assert abs(k_off) < 1e-5 and abs(f_off) > 5e-3 and k_peak < 0.6 * f_peak


def test_the_benchmark_table_is_in_the_designs_page():
    table = (ROOT / "benchmarks" / "results" / "f_model.md").read_text()
    assert f"<!-- benchmarks/results/f_model.md -->\n{table}<!-- end -->" in (ROOT / "docs" / "designs.md").read_text()
