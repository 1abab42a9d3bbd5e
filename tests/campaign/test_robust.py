"""`cfgen robust`: Monte-Carlo campaigns (cfgen.campaign): statistics, reproducibility over threads and
a real Dask LocalCluster, the worst case alone, --require, refused folders, and a small campaign of
every shipped example."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT

from cfgen.app import shipped
from cfgen.campaign import loop, report, run, stats, worker
from cfgen.oracle import twins
from cfgen.spec import uncertainty
from cfgen.spec.folder import load_spec
from cfgen.verify import check

PAPER = ROOT / "generated" / "paper"


def robust(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cfgen", "robust", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=600)


# -- statistics --------------------------------------------------------------------------------
def test_wilson_interval_against_a_hand_computed_case():
    # 8 of 10, z = 1.959964: p = 0.8, denominator 1 + z^2/n = 1.3841459, centre (p + z^2/2n) / that
    # = 0.716745, half-width z sqrt(p(1-p)/n + z^2/(4n^2)) / denominator = 1.959964 x 0.1600114 /
    # 1.3841459 = 0.226578: (0.4902, 0.9433), the textbook interval of 8 of 10
    lo, hi = stats.wilson(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-4) and hi == pytest.approx(0.9433, abs=1e-4)
    # none of 20: the upper end is z^2 / (n + z^2) = 3.841459 / 23.841459
    assert stats.wilson(0, 20)[0] == 0.0 and stats.wilson(0, 20)[1] == pytest.approx(0.161125, abs=1e-6)
    assert stats.wilson(20, 20)[1] == 1.0 and stats.wilson(20, 20)[0] == pytest.approx(0.838875, abs=1e-6)


def test_percentiles_are_numpys_and_diverged_runs_count_as_infinite():
    rng = np.random.default_rng(3)
    v = rng.lognormal(size=999)
    p = stats.percentiles(v)
    assert p == {"p50": np.percentile(v, 50), "p90": np.percentile(v, 90), "p99": np.percentile(v, 99),
                 "max": v.max()}
    w = np.concatenate([v[:90], [math.inf] * 10])
    q = stats.percentiles(w)
    assert math.isfinite(q["p50"]) and q["p99"] == math.inf and q["max"] == math.inf


# -- the campaign ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def small(tmp_path_factory):
    work = tmp_path_factory.mktemp("robust")
    return run.campaign(PAPER, 48, 5, work, jobs=1, duration=4.0), work


@pytest.mark.slow
def test_summary_percentiles_and_counts_come_from_the_raw_results(small):
    c, _ = small
    s = report.summary(c, "cfgen robust generated/paper")
    r = c.results
    assert s["samples"] == 48 and s["seed"] == 5
    for key, col in (("peak_error", 0), ("rms_error", 1), ("peak_u", 2)):
        finite = np.isfinite(r[:, col]).all()
        if finite:
            assert s[key]["p90"] == pytest.approx(np.percentile(r[:, col], 90), rel=1e-5)
            assert s[key]["max"] == pytest.approx(r[:, col].max(), rel=1e-5)
    ok = c.success()
    assert s["success"]["count"] == int(ok.sum())
    lo, hi = stats.wilson(int(ok.sum()), 48)
    assert s["success"]["wilson95"] == [pytest.approx(lo, rel=1e-5), pytest.approx(hi, rel=1e-5)]
    assert s["refused"]["samples"] == int(r[:, 3].sum()) and s["saturated"]["samples"] == int(r[:, 4].sum())
    assert len(s["worst"]) == 5 and s["worst"][0]["peak_error"] == pytest.approx(r[:, 0].max(), rel=1e-5)


@pytest.mark.slow
def test_the_worst_case_alone_gives_the_reported_figures(small):
    c, work = small
    s = report.summary(c, "x")
    w = s["worst"][0]
    alone = run.case(PAPER, c.seed, w["case"], work, c.duration)
    assert alone.figures["peak_error"] == pytest.approx(w["peak_error"], rel=1e-5)
    assert alone.figures["peak_u"] == pytest.approx(w["peak_u"], rel=1e-5)
    # and bit for bit the campaign's row, whichever batch ran it
    assert np.array_equal(np.array(list(alone.figures.values())), c.results[w["case"]])
    # the trace agrees with the figures it comes with
    tr = alone.trace
    assert tr is not None and tr.shape == (c.steps, 4)
    assert np.abs(tr[c.tail_from:, 1] - tr[c.tail_from:, 2]).max() == pytest.approx(w["peak_error"], rel=1e-5)


@pytest.mark.slow
def test_the_same_seed_gives_the_same_report_on_one_thread_two_and_a_cluster(tmp_path, small):
    c1, work = small
    c2 = run.campaign(PAPER, 48, 5, work, jobs=2, duration=4.0)
    assert np.array_equal(c1.results, c2.results)
    assert report.to_json(report.summary(c1, "x")) == report.to_json(report.summary(c2, "x"))
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        c3 = run.campaign(PAPER, 48, 5, work, scheduler=cluster.scheduler_address, duration=4.0)
    assert np.array_equal(c1.results, c3.results)
    assert report.to_json(report.summary(c1, "x")) == report.to_json(report.summary(c3, "x"))
    assert not np.array_equal(c1.results, run.campaign(PAPER, 48, 6, work, jobs=1, duration=4.0).results)


@pytest.mark.slow
def test_a_worker_needs_only_the_library_bytes(small, tmp_path):
    c, work = small
    lib = loop.build(PAPER, work)
    rows = np.array([loop.row(c.spec, s) for s in c.scenarios[:4]])
    assert np.array_equal(worker.run_batch(lib.path.read_bytes(), rows, c.steps, c.tail_from), c.results[:4])


@pytest.mark.slow
def test_drawn_values_reach_the_plant(tmp_path):
    """f x 2 and noise change the loop; the nominal row is the nominal plant (the folder's own plant
    model, compiled as it ships, gives the same trajectory over the first samples)."""
    spec = load_spec(PAPER)
    lib = loop.build(PAPER, tmp_path)
    steps, tail = 2001, 1000
    rows = np.array([loop.row(spec, s) for s in (uncertainty.Scenario("n"), uncertainty.Scenario("f", f_scale=2.0),
                                                 uncertainty.Scenario("d", delay=3))])
    out = worker.run_rows(str(lib.path), rows, steps, tail)
    assert out[0, 0] != out[1, 0] and out[0, 0] != out[2, 0]
    from cfgen.oracle import simulation
    from cfgen.verify import binding

    c = binding.CController(PAPER)
    tr = simulation.simulate_sampled(spec, 2.0, controller=c, plant=c.plant)
    _, mine = worker.trace_row(str(lib.path), rows[0], steps, tail)
    assert np.allclose(mine[:2000, 1], tr.x[:2000, 0], rtol=1e-9, atol=1e-12)


def test_a_campaign_starts_from_the_first_measurement(tmp_path):
    """Each plant's controller starts as a firmware does, NAME_init_at from the first (offset) measurement
    and y_r(0) (example/main.c), not from [initial]: the first samples' u are the reference's after its
    init_at at x(0) + offset, and differ from a start by NAME_init."""

    spec = load_spec(PAPER)
    lib = loop.build(PAPER, tmp_path)
    off = (0.3, -0.2)
    row = np.array(loop.row(spec, uncertainty.Scenario("x0", x0_offset=off)))
    _, tr = worker.trace_row(str(lib.path), row, 3, 1)
    x = np.array(spec.initial.x) + off
    ref = twins.of(spec)
    s = ref.init_at(x, ref.reference_input(0.0))
    u0, _ = ref.step(s, x, ref.reference_input(0.0))
    assert tr[0, 3] == pytest.approx(u0, rel=1e-12, abs=1e-12)
    ref2 = twins.of(spec)
    u_init, _ = ref2.step(ref2.initial_state(), x, ref2.reference_input(0.0))
    assert abs(u_init - u0) > 1e-3  # the start matters: NAME_init would give another u


# -- the command -------------------------------------------------------------------------------
@pytest.mark.slow
def test_require_sets_the_exit_status_and_the_report_is_written(tmp_path):
    ok = robust(str(PAPER), "--samples", "16", "--duration", "2", "--require", "0%", "--no-plots",
                "--out", str(tmp_path / "a"))
    assert ok.returncode == 0, ok.stderr
    s = json.loads((tmp_path / "a" / "report.json").read_text())
    assert s["samples"] == 16 and "tracks" in ok.stdout and "reproduce: cfgen robust" in ok.stdout
    rate = s["success"]["rate"]
    if rate < 1.0:
        bad = robust(str(PAPER), "--samples", "16", "--duration", "2", "--require", "100%", "--no-plots",
                     "--out", str(tmp_path / "b"))
        assert bad.returncode == 1 and "below the required" in bad.stderr
    # the case line re-runs one plant
    one = robust(str(PAPER), "--duration", "2", "--case", str(s["worst"][0]["case"]))
    assert one.returncode == 0 and "peak_error = " in one.stdout


@pytest.mark.slow
def test_a_hand_edited_folder_is_refused(tmp_path):
    d = tmp_path / "paper"
    shutil.copytree(PAPER, d)
    c = d / "paper.c"
    c.write_text(c.read_text().replace("/*", "/* edited", 1))
    res = robust(str(d), "--samples", "4", "--duration", "1", "--no-plots", "--out", str(tmp_path / "r"))
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert "edited by hand" in res.stderr and not (tmp_path / "r").exists()


@pytest.mark.slow
@pytest.mark.parametrize("bad", [["--samples", "0"], ["--require", "1.5"], ["--duration", "-1"], ["--case", "-5"],
                                 ["--samples", "1000000", "--max-work", "1e9"]])
def test_bad_arguments_are_one_line(bad, tmp_path):
    res = robust(str(PAPER), *bad, "--out", str(tmp_path / "r"))
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr


@pytest.mark.slow
def test_a_spec_is_built_and_its_figures_written(tmp_path):
    res = robust(str(ROOT / "examples" / "paper.toml"), "--samples", "8", "--duration", "2", "--out",
                 str(tmp_path / "r"), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    for name in ("report.json", "report.txt", "robust-hist.png", "robust-worst.png", "robust-drivers.png"):
        assert (tmp_path / "r" / name).stat().st_size > 0, name
    assert (tmp_path / "r" / "report.txt").read_text() in res.stdout


@pytest.mark.slow
@pytest.mark.parametrize("folder", sorted(shipped.SHIPPED))
def test_small_campaign_of_each_shipped_example(folder, tmp_path):
    c = run.campaign(ROOT / "generated" / folder, 64, 1, tmp_path, jobs=2)
    s = report.summary(c, "x")
    assert s["samples"] == 64 and 0 <= s["success"]["count"] <= 64
    assert c.results.shape == (64, len(run.RESULT))
    assert not np.isnan(c.results).any()


@pytest.mark.slow
def test_throughput_benchmark_quick(tmp_path):
    res = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "campaign.py"), "--quick", "--out",
                          str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    rs = json.loads((tmp_path / "campaign.json").read_text())
    assert [r["folder"] for r in rs] == ["paper", "order3"]
    for r in rs:
        assert r["instructions_per_loop"] > 1000 * r["steps"] and 0 < r["step_share"] < 1
        assert r["bound_loops_per_s"] == pytest.approx(r["instruction_rate"] / r["instructions_per_loop"])
        assert r["loops_per_s_1_thread"] > 0 and r["loops_per_s_per_core_2_threads"] > 0
    assert "| paper | 2,001 |" in (tmp_path / "campaign.md").read_text()


def test_committed_campaigns_table_row(small):
    """benchmarks/campaigns.py's row of a campaign (the table the README shows) quotes its summary."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("campaigns", ROOT / "benchmarks" / "campaigns.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    c, _ = small
    s = report.summary(c, "x")
    line = mod.row("paper", s)
    assert line.startswith(f"| paper | {s['success']['count']} of 48 | **{100 * s['success']['rate']:.1f}%** |")


def test_f_scale_scales_only_what_the_controller_does_not_know(tmp_path):
    """With [plant] f_model, the drawn plant is f_model + f_scale (f - f_model): f x 2 of a plant whose
    f is all known is the nominal plant."""
    import casadi as ca

    from cfgen import spec as specmod

    d = {"name": "known", "plant": {"order": 1, "g": ["1"], "f": ["-9.81 + 0.5*x1"], "f_model": ["-9.81"]},
         "reference": {"y_r": "sin(t)"}, "filter": {"beta": 50, "gamma": 2},
         "compensation": {"a": 3, "b": 3, "c": 5}, "control": {"k": 5, "eps": 1, "sigma": 0.1, "h": 20},
         "rbf": {"nodes": 3, "width": 3}}
    fn = loop.plant_function(specmod.from_dict(d))
    dx = float(fn(ca.DM([2.0]), 0.0, 0.0, ca.DM(0, 1), 2.0, 0.0))
    assert dx == pytest.approx(-9.81 + 2 * 0.5 * 2.0)  # the known -9.81 once, the unknown 0.5 x1 doubled


@pytest.mark.parametrize("folder", sorted(shipped.SHIPPED))
def test_committed_campaign_is_of_the_shipped_controller(folder):
    """benchmarks/results/campaigns/NAME.json ran the NAME.c that generated/ ships (a change of the C
    makes it stale: re-run benchmarks/campaigns.py), 10,000 plants, and campaigns.md quotes it."""
    import hashlib
    import importlib.util

    s = json.loads((ROOT / "benchmarks" / "results" / "campaigns" / f"{folder}.json").read_text())
    c = (ROOT / "generated" / folder / f"{folder}.c").read_bytes()
    assert s["controller_sha256"] == hashlib.sha256(c).hexdigest(), "stale: run benchmarks/campaigns.py"
    assert s["samples"] == 10_000 and s["seed"] == 1
    assert s["duration_s"] == pytest.approx(check.duration_of(load_spec(ROOT / "generated" / folder))[0], rel=1e-9)
    spec = importlib.util.spec_from_file_location("campaigns", ROOT / "benchmarks" / "campaigns.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.row(folder, s) in (ROOT / "benchmarks" / "results" / "campaigns.md").read_text()


def test_a_slow_reference_is_scored_over_whole_periods():
    """Without --duration a plant runs over cfgen verify's window: the compressor's y_r = 0.5 sin(0.1 t)
    over 125.7 s (2 periods), not 20 s, whose second half is a sixth of a period (an amplitude of 0.04)."""
    d, why = check.duration_of(load_spec(ROOT / "generated" / "compressor"))
    assert d == pytest.approx(4 * 3.14159 / 0.1, rel=2e-3) and "period" in why
    _, _, amp = run.window(load_spec(ROOT / "generated" / "compressor"), d)
    assert amp == pytest.approx(0.5, rel=0.01)
    assert check.duration_of(load_spec(PAPER))[0] == 20.0
