"""`cfgen simulate`: every example runs bounded, the metrics have every field, the figures are
real pictures, and the generated C follows the reference in the same sampled-data loop."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT, prefix
from matplotlib.image import imread

from cfgen import spec as specmod
from cfgen.app import plots, simulate
from cfgen.core.numbers import relative_error
from cfgen.oracle import metrics, twins
from cfgen.plan import plan

# example -> (seconds to run in the test, bound on max |x_i| for "bounded")
EXAMPLES = {"paper": (4.0, 5.0), "varying_gain": (4.0, 5.0), "arm": (4.0, 5.0), "compressor": (30.0, 5.0)}


def test_every_example_is_listed():
    assert {p.stem for p in (ROOT / "examples").glob("*.toml")} == set(EXAMPLES)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_example_runs_bounded_and_metrics_have_every_field(tmp_path, name):
    duration, bound = EXAMPLES[name]
    sp = specmod.load(ROOT / "examples" / f"{name}.toml")
    res = simulate.simulate(sp, duration, tmp_path, plots=False)
    data = json.loads((tmp_path / "metrics.json").read_text())
    assert data["spec"] == name and data["duration"] == duration and len(data["runs"]) == 1
    m = data["runs"][0]["metrics"]
    assert set(m) == set(metrics.FIELDS)
    assert m["diverged"] is False and m["t_end"] == pytest.approx(duration)
    for key in ("peak_filter_error", "final_theta", "peak_abs_x"):
        assert len(m[key]) == sp.n and all(isinstance(v, float) for v in m[key])
    assert 0 < m["largest_abs_x"] < bound and m["largest_abs_x"] == max(m["peak_abs_x"])
    assert 0 < m["rms_error_2nd_half"] <= m["peak_abs_error_2nd_half"] <= m["peak_abs_error"]
    assert np.isfinite(m["peak_abs_u"]) and not list(tmp_path.glob("*.png"))
    # the numbers are those of the trajectory
    traj = res.runs[0].traj
    assert m["peak_abs_u"] == pytest.approx(np.max(np.abs(traj.u)))
    assert m["peak_abs_error"] == pytest.approx(np.max(np.abs(traj.y - traj.y_r)))


def test_metrics_by_hand(paper_spec):
    """A trajectory with known numbers: the metrics are what the definitions say."""
    from cfgen.oracle.simulation import Trajectory

    t = np.linspace(0.0, 2.0, 5)  # second half: t >= 1, the last three points
    n = paper_spec.n
    x = np.array([[0.0, 1.0], [0.5, -3.0], [0.1, 0.0], [-0.2, 0.0], [0.3, 0.0]])
    state = np.zeros((5, 4 * n + 1))
    state[:, 0] = [0.0, 0.1, 0.2, 0.3, 0.4]  # z_{1,1}
    state[-1, 3 * n + 1:] = [1.5, 2.5]  # final theta
    traj = Trajectory(t, x, state, np.array([1.0, -4.0, 2.0, 0.0, 0.0]), np.zeros(5))
    m = metrics.compute(paper_spec, traj, 2.0)
    assert m["peak_abs_error"] == 0.5 and m["peak_abs_error_2nd_half"] == pytest.approx(0.3)
    assert m["rms_error_2nd_half"] == pytest.approx(np.sqrt((0.01 + 0.04 + 0.09) / 3))
    assert m["peak_abs_u"] == 4.0 and m["final_theta"] == [1.5, 2.5]
    assert m["peak_abs_x"] == [0.5, 3.0] and m["largest_abs_x"] == 3.0
    assert m["peak_filter_error"][0] == pytest.approx(0.4)  # z_{1,1} - y_r, y_r = 0


def _image_is_a_picture(path):
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = imread(path)
    assert img.ndim == 3 and img.shape[0] >= 300 and img.shape[1] >= 600
    rgb = img[..., :3].reshape(-1, 3)
    colours = np.unique(np.round(rgb * 255).astype(np.uint8), axis=0)
    assert len(colours) > 50, f"{path.name}: {len(colours)} colours"
    white = np.all(rgb > 0.98, axis=1).mean()
    assert 0.3 < white < 0.995, f"{path.name}: white fraction {white}"  # mostly background, not blank
    assert rgb.std() > 0.05


@pytest.mark.slow
def test_cli_compare_with_c_writes_figures_and_metrics(tmp_path):
    """--c --compare --set: both variants, reference and C each, on one figure set."""
    out = tmp_path / "sim"
    res = subprocess.run([sys.executable, "-m", "cfgen", "simulate", str(ROOT / "examples" / "paper.toml"),
                          "--duration", "1.5", "--c", "--compare", "--set", "k=[5,30] beta=100", "--out", str(out)],
                         capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    data = json.loads((out / "metrics.json").read_text())
    runs = {r["label"]: r for r in data["runs"]}
    assert list(runs) == ["base, reference", "base, C, dt = 0.001", "k=[5,30] beta=100, reference",
                          "k=[5,30] beta=100, C, dt = 0.001"]
    variant = runs["k=[5,30] beta=100, reference"]["spec"]
    assert variant["control"]["k"] == [5.0, 30.0] and variant["filter"]["beta"] == [100.0, 100.0]
    assert runs["base, reference"]["spec"]["control"]["k"] == [5.0, 20.0]
    for label in runs:
        assert label in res.stdout and runs[label]["metrics"]["diverged"] is False
    # the C loop at 1 kHz and the continuous reference are close (the difference is the sampling)
    for v in ("base", "k=[5,30] beta=100"):
        a, b = runs[f"{v}, reference"]["metrics"], runs[f"{v}, C, dt = 0.001"]["metrics"]
        assert b["peak_abs_error"] == pytest.approx(a["peak_abs_error"], rel=0.02)
    for name in plots.FILES:
        assert f"wrote {out / name}" in res.stdout
        _image_is_a_picture(out / name)


@pytest.mark.slow
def test_sets_without_compare_are_applied_together(tmp_path, paper_spec):
    res = simulate.simulate(paper_spec, 0.5, tmp_path, ["k=[5,30]", "beta=100 b=0"], plots=False)
    (run,) = res.runs
    assert run.spec.control.k == (5.0, 30.0) and run.spec.filter.beta == (100.0, 100.0)
    assert run.spec.compensation.b == 0.0 and run.variant == "k=[5,30] beta=100 b=0"
    assert np.all(run.traj.state[:, 2 * 2:3 * 2 + 1] == 0.0)  # b = 0, phi(0) = 0: no compensation


@pytest.mark.slow
def test_c_and_reference_agree_in_the_sampled_loop(paper_spec, paper_sampled_20s):
    """The C run of `cfgen simulate --c` against the reference controller in the same loop: 1e-9."""
    duration = 5.0
    c = simulate.c_run(paper_spec, duration)
    ref = prefix(paper_sampled_20s, duration)  # = simulate_sampled(paper_spec, duration), bit for bit
    assert not c.traj.diverged and len(c.traj.t) == len(ref.t) == 5001
    for key in ("x", "u", "state"):
        assert relative_error(getattr(c.traj, key), getattr(ref, key)) < 1e-9, key
    # and the sampled loop is near the continuous reference (1 kHz: a small sampling error)
    cont = simulate.reference_run(paper_spec, duration)
    assert np.max(np.abs(np.interp(c.traj.t, cont.traj.t, cont.traj.y) - c.traj.y)) < 0.01


@pytest.mark.slow
def test_figures_overlay_runs_and_are_deterministic(tmp_path, paper_spec):
    run = simulate.reference_run(paper_spec, 1.0)
    a, b = plots.render([run], "paper"), plots.render([run], "paper")
    assert list(a) == list(plots.FILES) and a == b
    (tmp_path / "fig1.png").write_bytes(a["fig1_tracking.png"])
    _image_is_a_picture(tmp_path / "fig1.png")


@pytest.mark.slow
@pytest.mark.parametrize("name", ["arm", "compressor"])
def test_shipped_example_c_matches_the_reference(name):
    """generated/NAME (committed, in sync: test_codegen) against the reference, as `cfgen verify` does."""
    from cfgen.verify import verify

    rep = verify.verify(ROOT / "generated" / name, points=200, duration=2.0)
    assert rep.ok, rep.table()
    assert rep.spec == specmod.load(ROOT / "examples" / f"{name}.toml")


@pytest.mark.parametrize("name", sorted(EXAMPLES) + ["hostile"])
def test_the_plant_s_rk4_on_scalars_is_rk4_on_arrays_bit_for_bit(paper_dict, name):
    """simulation.plant_rk4 (the sampled loop's: RK4 on np.float64 scalars, compiled from printed Python)
    through NumpyTwin.rhs and through an array plant (`on_scalars(NumpyTwin.plant)`) gives the doubles of
    integrators.explicit_rk's RK4 on arrays through NumpyTwin.plant, NaN and infinity included."""
    from cfgen.numerics.integrators import RK4, explicit_rk
    from cfgen.oracle.simulation import on_scalars, plant_rk4

    def on_arrays(x, u, dt, substeps):
        h, u = dt / substeps, np.float64(u)
        for _ in range(substeps):
            x = explicit_rk(lambda c, q: np.asarray(ref.plant(q, u), dtype=float), x, h, RK4)
        return x

    if name == "hostile":  # divisions by a state, roots of negatives, overflow; a state named u
        paper_dict["plant"] = {"order": 2, "states": ["u", "u_"], "g": ["1/u", "exp(u_)"],
                               "f": ["u^0.5 - u_/u", "log(u) + 10^u_"]}
        sp = specmod.from_dict(paper_dict, source="t.toml")
    else:
        sp = specmod.load(ROOT / "examples" / f"{name}.toml")
    ref = twins.of(sp)
    rng = np.random.default_rng(5)
    with np.errstate(all="ignore"):
        for _ in range(200):
            x = rng.standard_normal(sp.n) * 10.0 ** rng.uniform(-3, 3, sp.n)
            x[rng.random(sp.n) < 0.1] = 0.0
            u = float(rng.standard_normal() * 10.0 ** rng.uniform(-2, 3))
            a, b = on_arrays(x, u, 1e-3, 10), plant_rk4(ref.rhs, x, u, 1e-3, 10)
            assert np.array_equal(a, b, equal_nan=True), (x, u, a, b)
            assert np.array_equal(a, plant_rk4(on_scalars(ref.plant), x, u, 1e-3, 10), equal_nan=True), (x, u)


# ---------------------------------------------------------------- every design, every text, every write

PAPER = str(ROOT / "examples" / "paper.toml")
HOSTILE = r"k=[5,30] # $\x$ ^ _{ $a^$ \ % é"  # a valid --set: a TOML comment full of mathtext


def test_exact_reference_filter_metrics_are_numbered_by_filter(paper_spec):
    """reference = exact: filter 1 does not exist; the filter metric of filter 2 is entry 2 (table: [2])."""
    from cfgen.spec import overrides

    run = simulate.reference_run(overrides.apply(paper_spec, ["design.reference=exact"]), 0.5)
    m, lay = run.metrics, plan.layout_of(run.spec)
    z21 = run.traj.state[:, lay.index("z", 0, 0)]  # row 0 of z is filter 2
    assert m["peak_filter_error"][0] is None
    assert m["peak_filter_error"][1] == pytest.approx(np.max(np.abs(z21 - run.v[:, 0])))
    rows = dict(metrics.rows(m))
    assert rows["peak_filter_error[1]"] == "-" and rows["peak_filter_error[2]"] == f"{m['peak_filter_error'][1]:.4g}"


def _shown(text: str) -> str:
    """The characters matplotlib's mathtext draws for `text` (in order, spaces included)."""
    from matplotlib.mathtext import MathTextParser

    return "".join(chr(g[2]) for g in MathTextParser("path").parse(text).glyphs)


@pytest.mark.slow
def test_set_text_reaches_the_figures_as_written(tmp_path, capsys):
    """--set text full of mathtext ($, \\, ^, _, {) is shown verbatim in titles and legends, not parsed."""
    from cfgen.app import cli

    out = tmp_path / "sim"
    assert cli.main(["simulate", PAPER, "--duration", "0.2", "--set", HOSTILE, "--out", str(out)]) == 0, \
        capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == sorted(("metrics.json", ".cfgen-manifest.json") + plots.FILES)
    res = simulate.simulate(specmod.load(PAPER), 0.2, tmp_path / "again", [HOSTILE], compare=True, plots=False)
    seen = 0
    for fig in plots.figures(res.runs, f"paper, {HOSTILE}"):
        for t in fig.findobj(match=lambda a: hasattr(a, "get_text")):
            if plots.tex(HOSTILE) in t.get_text():
                assert HOSTILE in _shown(t.get_text()), t.get_text()
                seen += 1
    assert seen >= 5 + 10  # every title, and the variant's legend entries


@pytest.mark.slow
def test_a_figure_that_fails_leaves_nothing_written(tmp_path, paper_spec, monkeypatch):
    """Fault injection: the last figure raises. The output folder is as it was (absent, or the last run's)."""
    out = tmp_path / "sim"
    simulate.simulate(paper_spec, 0.1, out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def broken(*args, **kwargs):
        raise RuntimeError("figure 5 failed")

    monkeypatch.setattr(plots, "estimates", broken)
    for target in (out, tmp_path / "fresh"):
        with pytest.raises(RuntimeError, match="figure 5 failed"):
            simulate.simulate(paper_spec, 0.2, target)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sim"]  # no fresh folder, no temporary one


def _simulate_cli(out, capsys, *extra):
    from cfgen.app import cli

    code = cli.main(["simulate", PAPER, "--duration", "0.1", "--no-plots", "--out", str(out), *extra])
    return code, capsys.readouterr()


@pytest.mark.slow
def test_out_through_a_planted_link_is_refused(tmp_path, capsys):
    """--out a symbolic link, or a folder with a link planted where metrics.json goes: refused, one line,
    exit 2, and what the links point at is untouched."""
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "metrics.json").write_text("the user's own\n")
    link = tmp_path / "link"
    link.symlink_to(victim)
    code, cap = _simulate_cli(link, capsys)
    assert code == 2 and cap.err.count("\n") == 1 and "symbolic link" in cap.err, cap.err
    planted = tmp_path / "planted"  # a folder of an earlier run, its metrics.json swapped for a link
    assert _simulate_cli(planted, capsys)[0] == 0
    (planted / "metrics.json").unlink()
    (planted / "metrics.json").symlink_to(victim / "metrics.json")
    code, cap = _simulate_cli(planted, capsys)
    assert code == 2 and cap.err.count("\n") == 1 and "metrics.json is a symbolic link" in cap.err, cap.err
    assert (victim / "metrics.json").read_text() == "the user's own\n" and os.listdir(victim) == ["metrics.json"]
    assert (planted / "metrics.json").is_symlink()


def test_out_over_a_foreign_file_is_refused_or_moved_aside_whole(tmp_path, capsys):
    out = tmp_path / "sim"
    out.mkdir()
    (out / "metrics.json").write_text("the user's own\n")
    code, cap = _simulate_cli(out, capsys)
    assert code == 2 and cap.err.count("\n") == 1 and "not a folder cfgen made" in cap.err, cap.err
    assert (out / "metrics.json").read_text() == "the user's own\n" and os.listdir(out) == ["metrics.json"]
    code, cap = _simulate_cli(out, capsys, "--force")
    assert code == 0 and f"moved the folder that was at {out} aside" in cap.err, cap.err
    assert (tmp_path / "sim.cfgen-kept-1" / "metrics.json").read_text() == "the user's own\n"
    assert json.loads((out / "metrics.json").read_text())["spec"] == "paper"
    code, cap = _simulate_cli(out, capsys)  # its own folder, unchanged: replaced
    assert code == 0 and cap.err == "", cap.err
    (out / "metrics.json").write_text("edited\n")
    code, cap = _simulate_cli(out, capsys)
    assert code == 2 and "metrics.json was changed after cfgen wrote it" in cap.err, cap.err


def test_a_loop_that_becomes_non_finite_diverges_where_it_did(paper_spec):
    """f_1 = log(x1) from x1 = 0.1: the state turns NaN at t = 0.033 s. The run stops there (that row
    included), diverged, instead of crashing the solver's event search (it did: a jump of the event
    function)."""
    from cfgen.spec import overrides

    sp = overrides.apply(paper_spec, ['f=["log(x1)","x1"] initial.x=[0.1,0]'])
    run = simulate.reference_run(sp, 1.0)
    tr = run.traj
    assert tr.diverged and tr.message == f"non-finite value at t = {tr.t[-1]:g}" and 0 < tr.t[-1] < 0.1
    assert not np.all(np.isfinite(tr.state[-1])) and np.all(np.isfinite(tr.x[:-1]))
    assert run.metrics["diverged"] is True
