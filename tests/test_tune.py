"""`cfgen tune`: the parametric C loop agrees with a generated build; tune improves its cost within u_max,
is reproducible, and writes a spec that loads and builds."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ROOT, build, compile_c

from cfgen import cli, parametric, tune
from cfgen import spec as specmod
from cfgen.binding import CController
from cfgen.errors import SpecError
from cfgen.simulation import simulate_sampled

PAPER = ROOT / "examples" / "paper.toml"


def test_parametric_loop_agrees_with_a_generated_build(paper_dict, tmp_path):
    """One compile of the parametric loop, run with other parameters, against the normal build of those."""
    base = specmod.from_dict(paper_dict)
    d = paper_dict
    d["filter"]["beta"], d["compensation"]["b"], d["control"]["k"] = [80, 60], 0.5, [6, 25]
    d["control"]["h"], d["rbf"]["width"], d["rbf"]["range"] = [15, 30], 2.5, [-2.5, 3]
    other = specmod.from_dict(d)
    loop = parametric.Loop(base, "euler")  # compiled for the paper; the parameters are inputs
    p = loop.layout.values(other)
    assert not np.array_equal(p, loop.layout.values(base))
    r = loop.run(p, 5.0, trajectory=True)
    ctrl = CController(build(other, tmp_path), tmp_path)
    traj = simulate_sampled(other, 5.0, controller=ctrl)
    assert r.completed and not traj.diverged and r.samples == len(traj.t)
    assert np.max(np.abs(r.traj[:, :2] - traj.x)) < 1e-9
    assert np.max(np.abs(r.traj[:, 2] - traj.u)) < 1e-9 * max(1.0, np.max(np.abs(traj.u)))
    late = traj.t >= 2.5
    rms = np.sqrt(np.mean((traj.y - traj.y_r)[late] ** 2))
    assert abs(r.rms - rms) < 1e-9 and abs(r.peak_u - np.max(np.abs(traj.u))) < 1e-9


def test_screen_rejects_an_unstable_dt_and_loop(paper_spec):
    prob = tune.problem(paper_spec, 2.0, 15.0)
    lay = prob.loop.layout
    p = lay.values(paper_spec)
    fast = p.copy()
    fast[lay.index("filter.beta")] = 5000.0  # Euler at 1 ms is unstable on this filter
    ev = prob.screen(fast)
    assert ev is not None and not ev.feasible and "dt" in ev.reason
    assert prob.screen(p) is not None and prob.screen(p).feasible  # passes on to the C loop


def test_tune_improves_its_cost_within_u_max_and_is_reproducible(tmp_path):
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    args = ["--u-max", "15", "--evaluations", "40", "--duration", "5", "--seed", "3", "--jobs", "1"]
    out, conf, prob = tune.tune_file(PAPER, a, 15.0, evaluations=40, duration=5.0, seed=3, jobs=1,
                                     log=lambda s: None)
    assert out.stopped_by.startswith("the evaluation budget")
    # the cost it states improves on the spec's own, measured the same way
    assert out.own.feasible and conf.evaluation.cost < out.own.cost
    # |u| <= 15 in the tuned run: the C loop (commanded u) and the reference
    r = conf.evaluation.run
    assert r.completed and -15 <= r.u_min and r.u_max <= 15
    assert conf.reference["peak_abs_u"] <= 15 and not conf.reference["diverged"]
    assert abs(conf.reference["rms_error_2nd_half"] - r.rms) < 1e-9  # euler: the same loop in C and in Python
    # reproducible: the same seed and evaluation budget give the same file (here through the command line)
    assert cli.main(["tune", str(PAPER), "--out", str(b), *args]) == 0
    assert a.read_bytes() == b.read_bytes()
    text = a.read_text()
    assert "# cost = rms_2nd_half + 0.001 * peak|u| / 15" in text and "seed 3, 40 evaluations" in text
    # the tuned file loads, holds the chosen values and builds
    tuned = specmod.load(a)
    assert np.array_equal(prob.loop.layout.values(tuned), conf.evaluation.p)
    folder = build(tuned, tmp_path)
    compile_c(["-std=c99", "-c", str(folder / "paper.c"), "-o", str(tmp_path / "paper.o")])
    # and it is refused as --out without --force, untouched
    before = a.read_bytes()
    assert cli.main(["tune", str(PAPER), "--out", str(a), *args]) == 2
    assert a.read_bytes() == before


@pytest.mark.parametrize("bad", [["--u-max", "-1"], ["--evaluations", "1"], ["--duration", "0"]])
def test_bad_arguments_are_user_errors(tmp_path, bad, capsys):
    assert cli.main(["tune", str(PAPER), "--out", str(tmp_path / "t.toml"), *bad]) == 2
    assert capsys.readouterr().err.count("\n") == 1 and not (tmp_path / "t.toml").exists()


def test_tune_refuses_a_design_it_cannot_search(paper_dict):
    """The parametric loop builds the paper's blocks: another [design] is refused, not mis-tuned."""
    paper_dict["design"] = {"compensation": "standard"}
    with pytest.raises(SpecError, match="paper's design only"):
        tune.search(specmod.from_dict(paper_dict), evaluations=2, starts=1)
