"""`cfgen tune`: the parametric C loop agrees with a generated build and, for every design, with the
reference; tune (designs searched or kept) improves its cost within u_max, is reproducible, and writes a
spec that loads, simulates, verifies and builds."""

from __future__ import annotations

import copy
import inspect
import math
import re
import tomllib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace

import numpy as np
import pytest
import tomli_w
from conftest import ROOT, build, compile_c

from cfgen import spec as specmod
from cfgen.app import cli
from cfgen.core.errors import SpecError
from cfgen.oracle.simulation import simulate_sampled
from cfgen.tune import parameters, parametric
from cfgen.tune import search as tune
from cfgen.verify.binding import CController

PAPER = ROOT / "examples" / "paper.toml"
# Two tanks in cascade (levels in cm, pump in V): the standard compensation tracks within 0.02 cm with the pump
# at its limits, its commanded u reaching 79 at start-up (xi_2 absorbs the clamp).
TANK = {"name": "tank",
        "plant": {"order": 2, "states": ["h1", "h2"], "units": ["cm", "cm"], "input_unit": "V", "g": ["0.5", "0.8"],
                  "f": ["-0.1*sqrt(abs(h1) + 0.01)", "-0.5*h2"]},
        "reference": {"y_r": "10 + sin(0.2*t)"}, "filter": {"beta": 50, "gamma": 1},
        "compensation": {"a": 3, "b": 3, "c": 5}, "control": {"k": [5, 10], "eps": 0.3, "sigma": 0.1, "h": 20},
        "rbf": {"nodes": 7, "width": 5, "range": [0, 20]}, "actuator": {"u_min": 0, "u_max": 1.5},
        "initial": {"x": [9.8, 0.6], "z": [[10, 0], [0, 0]]}, "design": {"compensation": "standard"},
        "codegen": {"dt": 0.01}}


def _other(d: dict) -> dict:
    """A fixed parameter point away from the paper's."""
    d["filter"]["beta"], d["compensation"]["b"], d["control"]["k"] = [80, 60], 0.5, [6, 25]
    d["control"]["h"], d["rbf"]["width"], d["rbf"]["range"] = [15, 30], 2.5, [-2.5, 3]
    return d


@pytest.mark.slow
@pytest.mark.parametrize("integrator", ["euler", "zoh-rk4", "zoh-euler"])
def test_parametric_loop_agrees_with_a_generated_build(paper_dict, tmp_path, integrator):
    """One compile of the parametric loop, run with other parameters, against the normal build of those:
    the product's own step, the zoh forms included (their ZOH matrices computed per candidate; the tune
    loop used rk4 for zoh-rk4 before, so its candidates were not the product's)."""
    paper_dict["codegen"] = {**paper_dict["codegen"], "integrator": integrator}
    base = specmod.from_dict(paper_dict)
    other = specmod.from_dict(_other(paper_dict))
    loop = parametric.Loop(base)  # the spec's integrator, compiled for the paper; the parameters are inputs
    assert len(loop.zoh_taus) == {"euler": 0, "zoh-euler": 1, "zoh-rk4": 2}[integrator]
    p = loop.layout.values(other)
    assert not np.array_equal(p, loop.layout.values(base))
    r = loop.run(p, 5.0, trajectory=True)
    ctrl = CController(build(other, tmp_path), tmp_path)
    # the whole loop in C, one call; both started as a firmware starts (NAME_init_at)
    traj = simulate_sampled(other, 5.0, controller=ctrl, plant=ctrl.plant, start="init_at")
    assert r.completed and not traj.diverged and r.samples == len(traj.t)
    assert np.max(np.abs(r.traj[:, :2] - traj.x)) < 1e-9
    assert np.max(np.abs(r.traj[:, 2] - traj.u)) < 1e-9 * max(1.0, np.max(np.abs(traj.u)))
    late = traj.t >= 2.5
    rms = np.sqrt(np.mean((traj.y - traj.y_r)[late] ** 2))
    assert abs(r.rms - rms) < 1e-9 and abs(r.peak_u - np.max(np.abs(traj.u))) < 1e-9


@pytest.mark.parametrize("design", [(c, r) for c in ("paper", "standard", "none") for r in ("filter", "exact")
                                    if (c, r) != ("paper", "filter")])
def test_parametric_loop_agrees_with_the_reference_for_each_design(paper_dict, design):
    """The parametric loop of each design (its blocks, layout and reference input), compiled for the spec's
    own parameters and run at another point, against the NumPy reference's sampled loop at that point."""
    paper_dict["design"] = {"compensation": design[0], "reference": design[1]}
    paper_dict["actuator"] = {"u_min": -6, "u_max": 6}  # the standard design's sat(u0) - u0 term acts
    base = specmod.from_dict(paper_dict)
    other = specmod.from_dict(_other(paper_dict))
    loop = parametric.Loop(base, "euler")
    assert loop.state_layout.size == len(loop.s0) and f"compensation = \"{design[0]}\"" in loop.source
    r = loop.run(loop.layout.values(other), 0.5, trajectory=True)
    traj = simulate_sampled(other, 0.5, start="init_at")
    assert r.completed and not traj.diverged and r.samples == len(traj.t)
    assert np.max(np.abs(r.traj[:, :2] - traj.x)) < 1e-9
    assert np.max(np.abs(r.traj[:, 2] - traj.u)) < 1e-9 * max(1.0, np.max(np.abs(traj.u)))
    if design[0] == "standard":
        assert r.saturated > 0  # the clamp was reached, so the saturation term was compared too


def test_screen_rejects_an_unstable_dt_and_loop(paper_spec):
    prob = tune.problem(paper_spec, 2.0, 15.0)
    lay = prob.loop.layout
    p = lay.values(paper_spec)
    fast = p.copy()
    fast[lay.index("filter.beta")] = 5000.0  # Euler at 1 ms is unstable on this filter
    ev = prob.screen(fast)
    assert ev is not None and not ev.feasible and "dt" in ev.reason
    assert prob.screen(p) is not None and prob.screen(p).feasible  # passes on to the C loop


@pytest.mark.slow
def test_tune_searches_the_designs_improves_its_cost_within_u_max_and_is_reproducible(tmp_path):
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    args = ["--u-max", "15", "--evaluations", "80", "--starts", "1", "--duration", "2", "--seed", "3", "--jobs", "1",
            "--nominal"]
    out, conf, prob = tune.tune_file(PAPER, a, 15.0, evaluations=80, starts=1, duration=2.0, seed=3, jobs=1,
                                     log=lambda s: None, robust=False)
    assert out.stopped_by.startswith("the evaluation budget") and out.evaluations == 80
    assert len(out.designs) == 7 and out.designs[0] == "paper/filter" and out.design == conf.design
    assert out.designs[-1] == "paper/filter/weights"
    # the cost it states improves on the spec's own, measured the same way
    assert out.own.feasible and conf.evaluation.cost < out.own.cost
    # |u| <= 15 in the tuned run: the C loop (commanded u) and the reference of the winning design
    r = conf.evaluation.run
    assert r.completed and -15 <= r.u_min and r.u_max <= 15
    assert conf.reference["peak_abs_u"] <= 15 and not conf.reference["diverged"]
    assert abs(conf.reference["rms_error_2nd_half"] - r.rms) < 1e-9  # euler: the same loop in C and in Python
    # reproducible: the same seed and evaluation budget give the same file (here through the command line)
    assert cli.main(["tune", str(PAPER), "--out", str(b), *args]) == 0
    assert a.read_bytes() == b.read_bytes()
    text = a.read_text()
    assert "# cost = rms_2nd_half + 0.001 * peak|u| / 15" in text and "seed 3, 80 evaluations, 1 starts x 7" in text
    # the tuned file states its design, loads with the chosen values, simulates, verifies and builds
    tuned = specmod.load(a)
    assert "\n[design]\n" in text and tune.label(tuned) == conf.design
    assert np.array_equal(prob.loop.layout.values(tuned), conf.evaluation.p)
    assert cli.main(["simulate", str(a), "--duration", "2", "--no-plots", "--out", str(tmp_path / "sim")]) == 0
    folder = build(tuned, tmp_path)
    assert cli.main(["verify", str(folder), "--points", "50", "--duration", "0.5"]) == 0
    compile_c(["-std=c99", "-c", str(folder / "paper.c"), "-o", str(tmp_path / "paper.o")])
    # and it is refused as --out without --force, untouched
    before = a.read_bytes()
    assert cli.main(["tune", str(PAPER), "--out", str(a), *args]) == 2
    assert a.read_bytes() == before


@pytest.mark.slow
def test_keep_design_tunes_the_numbers_of_the_spec_s_design(paper_dict):
    paper_dict["design"] = {"compensation": "standard", "reference": "exact"}
    own = specmod.from_dict(paper_dict)
    out, problems = tune.search(own, 2.0, 15.0, evaluations=30, starts=1, keep_design=True, jobs=1, robust=False,
                                log=lambda s: None)
    assert out.designs == ("standard/exact",) and out.design == "standard/exact" and list(problems) == [out.design]
    tuned = problems[out.design].loop.layout.apply(problems[out.design].spec, out.best.p)
    assert (tuned.design.compensation, tuned.design.reference) == ("standard", "exact")
    assert tuned.compensation == own.compensation  # a, b, c: not read by this design, not moved
    assert (tuned.filter.beta[0], tuned.filter.gamma[0]) == (own.filter.beta[0], own.filter.gamma[0])  # no filter 1
    assert out.best.cost < out.own.cost and tuned.control != own.control


@pytest.mark.parametrize("bad", [["--u-max", "-1"], ["--evaluations", "1"], ["--duration", "0"]])
def test_bad_arguments_are_user_errors(tmp_path, bad, capsys):
    assert cli.main(["tune", str(PAPER), "--out", str(tmp_path / "t.toml"), *bad]) == 2
    assert capsys.readouterr().err.count("\n") == 1 and not (tmp_path / "t.toml").exists()


def test_tune_refuses_another_registered_design(paper_spec):
    """A design other than the built-in one: a one-line SpecError, not mis-tuned (the parametric loop
    maps the built-in blocks only)."""
    sp = replace(paper_spec, design=replace(paper_spec.design, name="mine"))
    with pytest.raises(SpecError) as exc:
        tune.search(sp, evaluations=2, starts=1)
    assert "cfgen tune" in str(exc.value) and "\n" not in str(exc.value)


@pytest.mark.parametrize("integrator", ["euler", "zoh-euler", "rk4", "zoh-rk4"])
def test_the_search_runs_the_spec_s_own_integrator(paper_spec, integrator):
    """Issue #19: the tune loop is the product's step, the zoh forms too (they were searched with the explicit
    method of the same order, whose best candidates could exploit it and fail under the spec's own)."""
    prob = tune.problem(paper_spec.with_codegen(integrator=integrator), 2.0, None)
    assert prob.loop.integrator == integrator and prob.integrators == (integrator,)


def test_confirmation_tries_the_best_then_further_down_the_ranking():
    assert tune.confirmation_ranks(0) == []
    assert tune.confirmation_ranks(2) == [0, 1]
    assert tune.confirmation_ranks(5) == [0, 1, 2, 4]
    assert tune.confirmation_ranks(40) == [0, 1, 2, 4, 8, 16, 32, 39]


def _own(prob: tune.TuneProblem) -> tune.Evaluation:
    """The spec's own parameters evaluated as the search evaluates a candidate."""
    with ThreadPoolExecutor(1) as pool:
        return prob.evaluate_many([prob.loop.layout.values(prob.spec)], pool)[0]


def test_the_bound_is_on_the_applied_u_when_the_design_absorbs_the_clamp():
    """Issue 18.2: the standard compensation absorbs the actuator clamp, so its commanded u may leave the limits
    (the two tanks' own design was infeasible, cost 519, before); the applied u stays bounded, also by a tighter
    --u-max, and a design without the saturation term is still held to its commanded u."""
    sp = specmod.from_dict(copy.deepcopy(TANK))
    own = _own(tune.problem(sp, 20.0, None))
    assert own.feasible, own.reason
    r = own.run
    assert r.u_max > 10 * 1.5 and r.saturated > 0 and 0 <= r.applied_min and r.applied_max <= 1.5 and r.rms < 0.02
    tighter = _own(tune.problem(sp, 20.0, 1.0))
    assert not tighter.feasible and "applied" in tighter.reason
    paper = replace(sp, design=replace(sp.design, compensation="paper"))
    held = _own(tune.problem(paper, 20.0, None))
    assert not held.feasible and "u beyond" in held.reason  # commanded, far beyond: the run was stopped


@pytest.mark.slow
def test_a_loop_that_tracks_worse_never_replaces_the_spec_s_own(paper_spec):
    """Issue 18.2: with a heavy weight on u the least cost can come from a loop that tracks worse; it is not
    chosen, and when no candidate tracks better the spec's own parameters are kept and said to be."""
    out, problems = tune.search(paper_spec, 2.0, None, evaluations=24, starts=1, keep_design=True, w_u=1.0, jobs=1,
                                robust=False,
                                log=lambda s: None)
    rms = out.own.run.rms
    worse = [c for c in out.feasible if c[0] < out.own.cost and c[2].run.rms > rms]
    assert worse  # the cost alone would have chosen one of these
    conf = tune.confirm_best(problems, out)
    assert conf.evaluation.run.rms <= rms and "tracks better than the spec's own" in tune.verdict(out, conf)
    only_worse = replace(out, feasible=[c for c in out.feasible if c[1] == 0 or c in worse])
    kept = tune.confirm_best(problems, only_worse)
    assert kept.own and kept.evaluation is out.own
    text = tune.render("paper.toml", problems[kept.design], only_worse, kept)
    assert "# Verdict: the spec's own parameters and design (paper/filter) track best" in text
    assert f"# The spec's own (paper/filter): cost {out.own.cost:.6g}; rms_2nd_half {rms:.6g}" in text
    assert np.array_equal(parameters.layout_of(paper_spec).values(specmod.from_dict(tomllib.loads(text))),
                          out.own.p)


@pytest.mark.slow
def test_tune_states_when_the_tuned_design_changes_the_c_api(paper_spec):
    """Issue 18.3: reference = "exact" makes NAME_step take r[NAME_NR], another compensation or network changes
    NAME_state's fields; the tuned file (and the command's output, the same notes) says so."""
    out, problems = tune.search(paper_spec, 0.5, 15.0, evaluations=4, starts=1, jobs=1, log=lambda s: None)
    texts = {}
    for name in ("paper/filter", "paper/exact", "standard/filter"):
        conf = tune.confirm(problems[name], _own(problems[name]), name)
        assert isinstance(conf, tune.Confirmation), conf
        texts[name] = tune.render("paper.toml", problems[name], out, conf)
    assert "C API" not in texts["paper/filter"]
    assert ("# The C API changes: paper_step and paper_output take `const paper_real r[PAPER_NR]` in place of "
            "`paper_real y_r`") in texts["paper/exact"]
    assert ("# The C API changes: paper_state holds z[PAPER_N][2], xi[PAPER_N], theta[PAPER_N] in place of "
            "z[PAPER_N][2], phi[PAPER_N + 1], theta[PAPER_N].") in texts["standard/filter"]


def test_a_newline_in_the_spec_s_path_cannot_inject_keys_into_the_tuned_file(paper_dict, tmp_path):
    """Issue 18.4: the path is escaped in the file's comment."""
    paper_dict["rbf"]["nodes"] = 6
    folder = tmp_path / "a\nrogue = 1\n#"
    folder.mkdir()
    src, dst = folder / "p.toml", tmp_path / "t.toml"
    src.write_text(tomli_w.dumps(paper_dict))
    tune.tune_file(src, dst, 15.0, evaluations=2, starts=1, duration=0.5, keep_design=True, jobs=1,
                   log=lambda s: None)
    text = dst.read_text()
    assert "rogue" not in tomllib.loads(text) and specmod.load(dst).name == "paper"
    assert text.startswith(f"# Tuned by cfgen tune from {tmp_path}/a\\nrogue = 1\\n#/p.toml: seed 1, 2 evaluations")
    assert tune.comment_text("a\\b\r\x7f\u2028c") == "a\\\\b\\r\\u007F\\u2028c"


@pytest.mark.slow
def test_the_tuned_file_leaves_out_or_marks_what_its_design_does_not_read(paper_dict, tmp_path):
    """Issue 18.5: [initial] phi is left out without the paper's compensation; a, b, c and beta_1, gamma_1 (which
    the format requires) are marked as not read."""
    paper_dict["rbf"]["nodes"], paper_dict["design"] = 6, {"compensation": "standard", "reference": "exact"}
    src, dst = tmp_path / "p.toml", tmp_path / "t.toml"
    src.write_text(tomli_w.dumps(paper_dict))
    tune.tune_file(src, dst, 15.0, evaluations=2, starts=1, duration=0.5, keep_design=True, jobs=1,
                   log=lambda s: None)
    text = dst.read_text()
    assert "phi" not in tomllib.loads(text)["initial"]
    assert ('# Not read by design standard/exact (kept: the spec requires them): [compensation] a, b, c '
            '(compensation = "standard"); [filter] beta_1, gamma_1 (reference = "exact")') in text


def test_tune_has_no_default_time_limit():
    """Issue 18.6: the evaluations decide, so the default always finishes them (120 s stopped an n = 3 tune at
    1,440 of 1,500 on a 2-core machine); --budget is a limit the user asks for."""
    assert cli._parser().parse_args(["tune", "s.toml", "--out", "t.toml"]).budget is None
    for fn in (tune.search, tune.tune_file):
        assert inspect.signature(fn).parameters["seconds"].default is None


def test_the_tuning_doc_states_what_works_and_what_was_measured():
    """Issue 18.7 and 18.6: per-coordinate RBF ranges and widths work (docs/designs.md); the time of the defaults
    quoted is the measured one (benchmarks/results/tune_time.md)."""
    doc = (ROOT / "docs" / "tuning.md").read_text()
    assert "planned" not in doc and "not in this version" not in doc and "well under two minutes" not in doc
    assert "width = [w_1, ..., w_n]" in doc.split("## Scaling and units")[1]
    rows = re.findall(r"^\| (.+?) \| (\d+) s \| (\d+) s \| (.+?) \|", (ROOT / "benchmarks" / "results" /
                                                                      "tune_time.md").read_text(), re.M)
    # the default budget: 1500 evaluations, or fewer when --max-work's default allows fewer (it says so)
    assert len(rows) == 2 and all(re.search(r"the evaluation budget \((\d+) evaluations\)", r[3])
                                  and int(r[3].split()[0]) <= 1500 for r in rows)
    for spec, wall, _, _ in rows:
        assert f"{spec}: {wall} s" in doc


# -- robust tuning (issue #20, item 2) ----------------------------------------------------------
def test_the_tune_loop_runs_a_scenario_as_cfgen_robust_does(paper_spec, tmp_path):
    """One compile of the parametric loop, given a scenario's row (f scale, noise, delay, offsets), tracks the
    same as the campaign library of a generated build on the same row: the same plant and the same noise draws
    (templates/noise.c.j2), within rounding."""
    from cfgen.campaign import loop as campaign_loop
    from cfgen.campaign import worker
    from cfgen.spec.uncertainty import Scenario, corners

    sp = replace(paper_spec, uncertainty=replace(paper_spec.uncertainty, x0_offset=(0.05, 0.0)))
    lib = campaign_loop.build(build(sp, tmp_path), tmp_path / "campaign")
    loop = parametric.Loop(sp, "euler")
    p = loop.layout.values(sp)
    chosen = [s for s in corners(sp.uncertainty, ()) if s.label in ("f x 2", "noise (seed 2)", "delay 1",
                                                                     "x0 +offset")]
    assert len(chosen) == 4
    for sc in [*chosen, Scenario("all", 0.5, (0.01, 0.01), 7, 1, (0.05, 0.0))]:
        row = loop.row(sc)
        r = loop.run(p, 2.0, substeps=campaign_loop.SUBSTEPS, row=row)
        c = worker.run_rows(str(lib.path), row, 2001, 1000)[0]  # peak, rms, peak|u| applied, refused, ...
        assert r.completed and c[3] == 0 and c[5] == 0, sc.label
        assert abs(r.peak - c[0]) < 1e-9 and abs(r.rms - c[1]) < 1e-9, (sc.label, r.peak, c[0])
    nominal = loop.run(p, 2.0, substeps=campaign_loop.SUBSTEPS)
    assert nominal.rms != r.rms  # the scenario reached the loop


def _robust_tune(tmp_path, **kw):
    logs: list[str] = []
    got = tune.tune_file(PAPER, tmp_path / "r.toml", 15.0, evaluations=30, starts=2, duration=5.0, keep_design=True,
                         jobs=1, log=logs.append, **kw)
    return (*got, logs)


@pytest.mark.slow
def test_a_robust_tune_improves_the_worst_case_it_states_and_bounds_u_in_every_scenario(tmp_path):
    out, conf, prob, logs = _robust_tune(tmp_path)
    labels = prob.scen.labels
    assert labels[0] == "nominal" and {"f x 0.5", "f x 2", "noise (seed 1)", "delay 1"} <= set(labels)
    ev = conf.evaluation
    assert ev.feasible and len(ev.runs) == len(labels)
    # the cost it states is the worst case over the scenarios, measured again here run by run
    costs = []
    for row, r in zip(prob.rows, ev.runs, strict=True):
        again = prob.loop.run(ev.p, 5.0, prob.substeps, x_bound=prob.x_bound, row=row)
        assert again == r and r.completed and -15 <= r.u_min and r.u_max <= 15  # |u| <= 15 in every scenario
        costs.append(r.rms + prob.w_u * r.peak_u / prob.u_ref)
    assert ev.cost == max(costs) and ev.worst == labels[int(np.argmax(costs))]
    # it improves on the spec's own worst case (which breaks |u| <= 15 under f x 2), and says so in the file
    assert not out.own.feasible and "f x 2: u beyond" in out.own.reason and ev.cost < out.own.cost
    text = (tmp_path / "r.toml").read_text()
    assert f"# cost = the worst over {len(labels)} scenarios ({', '.join(labels)}) of rms_2nd_half" in text
    assert f"# Tuned: cost {ev.cost:.6g}; rms_2nd_half {ev.rms:.6g}" in text
    assert "# Robust verdict: the tuned loop tracks within 0.2 x the amplitude" in text
    assert any("from the design rule" in line for line in logs)  # the second start is cfgen's rule


def test_the_design_rule_start_is_the_family_s_rule_scaled_to_the_spec(paper_spec):
    from cfgen import family
    from cfgen.tune import space as tunespace

    lay = parameters.layout_of(paper_spec)
    p = tunespace.rule_point(paper_spec, lay, family.design(2), 10.0, 2.0)  # y_r about 10 +- 2: the range follows it
    rule = family.design(2)
    got = dict(zip([f"{k}[{i}]" for k, i in lay.keys], p, strict=True))
    assert got["filter.beta[1]"] == rule["filter"]["beta"] and got["control.k[0]"] == rule["control"]["k"]
    assert got["rbf.width[0]"] == rule["rbf"]["width"] * 2.0
    assert (got["rbf.range[0]"], got["rbf.range[1]"]) == (10.0 - 6.0, 10.0 + 6.0)


@pytest.mark.slow
def test_a_tune_that_cannot_meet_the_verdict_exits_with_its_own_status(paper_dict, tmp_path, capsys):
    paper_dict["uncertainty"] = {"tolerance": 1e-6}  # no loop tracks within 1e-6 x the amplitude
    src = tmp_path / "strict.toml"
    src.write_text(tomli_w.dumps(paper_dict))
    args = ["tune", str(src), "--u-max", "15", "--evaluations", "6", "--starts", "1", "--duration", "2",
            "--keep-design", "--jobs", "1"]
    assert cli.main([*args, "--out", str(tmp_path / "a.toml")]) == tune.NOT_TRACKED == 3
    printed = capsys.readouterr().out
    assert "Robust verdict: the tuned loop does NOT track within 1e-06 x the amplitude" in printed
    assert "best worst-case figures: worst peak" in printed
    assert "# Robust verdict: the tuned loop does NOT track" in (tmp_path / "a.toml").read_text()
    assert cli.main([*args, "--out", str(tmp_path / "b.toml"), "--nominal"]) == 0  # today's tune: no verdict
    assert "Robust verdict" not in (tmp_path / "b.toml").read_text()


@pytest.mark.slow
def test_tune_scores_over_cfgen_robusts_window_by_default(tmp_path, capsys):
    """Without --duration a tune runs each closed loop over cfgen robust's window (cfgen verify's: the
    compressor's y_r = 0.5 sin(0.1 t) over 2 periods, 125.7 s, not 20 s) and says so; --duration still wins."""
    from cfgen.verify.check import duration_of

    src = ROOT / "examples" / "compressor.toml"
    want, why = duration_of(specmod.load(src))
    assert want == pytest.approx(4 * math.pi / 0.1, rel=2e-3) and tune.scoring_window(specmod.load(src)) == (want, why)
    args = ["tune", str(src), "--evaluations", "2", "--starts", "1", "--keep-design", "--nominal", "--jobs", "1"]
    assert cli.main([*args, "--out", str(tmp_path / "a.toml")]) == 0
    printed = capsys.readouterr().out
    assert f"cfgen tune: each closed loop over {why}" in printed and "period" in why
    assert f"of a {want:g} s run" in printed
    assert cli.main([*args, "--duration", "20", "--out", str(tmp_path / "b.toml")]) == 0
    printed = capsys.readouterr().out
    assert "each closed loop over" not in printed and "of a 20 s run" in printed
