"""`cfgen tune` with network = "weights" and a per-coordinate [rbf] range and width: the parametric loop
agrees with a generated build and with the reference at a point other than the one it was compiled for,
the weights design is an arm of the search, and a tuned file keeps the network and the per-coordinate lists."""

from __future__ import annotations

import copy
import tomllib
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
import tomli_w
from conftest import ROOT, build, compile_c

from cfgen import spec as specmod
from cfgen.app import cli
from cfgen.oracle.simulation import simulate_sampled
from cfgen.tune import parametric
from cfgen.tune import search as tune
from cfgen.verify.binding import CController


@pytest.fixture
def small() -> dict:
    """The paper's example, 6 RBF nodes (fast to compile), b = 0 (the paper's b = 3 diverges with weights)."""
    with open(ROOT / "examples" / "paper.toml", "rb") as fh:
        d = tomllib.load(fh)
    d["name"], d["rbf"]["nodes"], d["compensation"]["b"] = "small", 6, 0.0
    return d


def _weights(d: dict) -> dict:
    d = copy.deepcopy(d)
    d["design"], d["control"]["h"] = {"network": "weights"}, [10, 1]
    d["initial"].pop("theta", None)
    return d


def _per_coordinate(d: dict) -> dict:
    d = copy.deepcopy(d)
    d["rbf"].update(nodes=7, range=[[-2, 3], [-5, 1]], width=[2.0, 4.5])
    return d


def _other(d: dict) -> dict:
    """Another parameter point: gains, and the RBF width and range, per coordinate when the spec has them so."""
    d = copy.deepcopy(d)
    d["filter"]["beta"], d["control"]["k"], d["control"]["h"], d["control"]["sigma"] = [80, 60], [6, 25], [4, 2], 0.3
    per = isinstance(d["rbf"]["width"], list)
    d["rbf"]["width"] = [2.5, 3.5] if per else 2.5
    d["rbf"]["range"] = [[-1.5, 2.5], [-4, 2]] if per else [-2.5, 3]
    return d


def _agree(loop: parametric.Loop, other: specmod.Spec, traj, duration: float = 0.5) -> None:
    r = loop.run(loop.layout.values(other), duration, trajectory=True)
    assert r.completed and not traj.diverged and r.samples == len(traj.t)
    assert np.max(np.abs(r.traj[:, :2] - traj.x)) < 1e-9
    assert np.max(np.abs(r.traj[:, 2] - traj.u)) < 1e-9 * max(1.0, np.max(np.abs(traj.u)))
    late = traj.t >= duration / 2
    assert abs(r.rms - np.sqrt(np.mean((traj.y - traj.y_r)[late] ** 2))) < 1e-9


@pytest.mark.slow
def test_weights_loop_agrees_with_a_generated_build(small, tmp_path):
    """Compiled for the spec's own parameters, run at another point: the normal build of that point (its C)."""
    base = specmod.from_dict(_weights(small))
    other = specmod.from_dict(_other(_weights(small)))
    loop = parametric.Loop(base, "euler")
    assert loop.state_layout.block("theta").cols == 7 and len(loop.s0) == loop.state_layout.size
    assert 'network =\n * "weights"' in loop.source
    assert not np.array_equal(loop.layout.values(other), loop.layout.values(base))
    c = CController(build(other, tmp_path), tmp_path)
    _agree(loop, other, simulate_sampled(other, 0.5, controller=c, start="init_at"))


@pytest.mark.slow
def test_the_tune_loop_is_the_product_s_step_with_the_projection(small, tmp_path):
    """Issue 18.1: with theta_max the product's step projects the estimates after the whole step
    (discretize.step_function); the tune loop is that step, so it agrees with the generated C and the
    reference while the bound acts, and diverges where they do (it reported "completed" without it)."""
    d = _weights(small)
    d["control"]["theta_max"] = 0.05
    sp = specmod.from_dict(d)
    loop = parametric.Loop(sp, "euler")
    traj = simulate_sampled(sp, 1.0, controller=CController(build(sp, tmp_path), tmp_path), start="init_at")
    th = traj.state[:, loop.state_layout.slice("theta")].reshape(len(traj.t), sp.n, -1)
    assert np.max(np.linalg.norm(th, axis=2)) >= 0.05 * (1 - 1e-12)  # the projection acts within this run
    _agree(loop, sp, traj, 1.0)
    _agree(loop, sp, simulate_sampled(sp, 1.0, start="init_at"), 1.0)
    long_run, ref = loop.run(loop.layout.values(sp), 2.0), simulate_sampled(sp, 2.0, start="init_at")
    assert ref.diverged and long_run.what == "diverged" and abs(long_run.samples - len(ref.t)) <= 1


@pytest.mark.parametrize("network", ["norm", "weights"])
def test_per_coordinate_loop_agrees_with_the_reference(small, network):
    """A per-coordinate range and width: one width and one (lo, hi) per coordinate in p, mapped to the
    centers per coordinate; against the NumPy reference at another point."""
    d = _per_coordinate(small if network == "norm" else _weights(small))
    base, other = specmod.from_dict(d), specmod.from_dict(_other(d))
    loop = parametric.Loop(base, "euler")
    lay = loop.layout
    assert lay.index("rbf.width") == [lay.size - 6, lay.size - 5] and len(lay.range_pairs()) == 2
    _agree(loop, other, simulate_sampled(other, 0.5, start="init_at"))
    # the layout writes the spec's structure back: per-coordinate lists, the same spec
    rbf = lay.spec_dict(other, lay.values(other))["rbf"]
    assert rbf["width"] == [2.5, 3.5] and rbf["range"] == [[-1.5, 2.5], [-4.0, 2.0]]
    assert lay.apply(base, lay.values(other)) == other


def test_design_choices_include_the_weights_arm(small):
    norm = specmod.from_dict(small)
    labels = [name for name, _ in tune.design_choices(norm, False)]
    assert labels == ["paper/filter", "paper/exact", "standard/filter", "standard/exact", "none/filter",
                      "none/exact", "paper/filter/weights"]
    arm = dict(tune.design_choices(norm, False))["paper/filter/weights"]
    assert arm.design.network == "weights" and np.shape(arm.initial.theta) == (2, 7)
    assert arm.control.theta_max == (specmod.THETA_MAX_WEIGHTS,) * 2  # the weights' default, not norm's
    assert tune.design_choices(norm, True) == [("paper/filter", norm)]
    w = specmod.from_dict(_weights(small))
    choices = dict(tune.design_choices(w, False))
    assert list(choices)[0] == "paper/filter/weights" and len(choices) == 7
    back = choices["paper/filter"]  # the norm arms of a weights spec: scalar estimates, norm's default bound
    assert back.design.network == "norm" and back.initial.theta == (0.0, 0.0)
    assert back.control.theta_max == (specmod.THETA_MAX_NORM,) * 2
    assert [n for n, _ in tune.design_choices(w, True)] == ["paper/filter/weights"]
    assert "control.eps[1]" in tune.unused(w) and "control.eps[1]" not in tune.unused(norm)


@pytest.mark.slow
def test_tune_of_a_per_coordinate_weights_spec_writes_a_spec_that_builds(small, tmp_path):
    src, out_path = tmp_path / "pcw.toml", tmp_path / "tuned.toml"
    src.write_text(tomli_w.dumps(_per_coordinate(_weights(small))))
    out, conf, prob = tune.tune_file(src, out_path, 15.0, evaluations=16, starts=1, duration=1.0, keep_design=True,
                                     jobs=1, log=lambda s: None)
    assert out.designs == ("paper/filter/weights",) and conf.design == "paper/filter/weights"
    assert out.best.cost < out.own.cost
    text = out_path.read_text()
    assert "design paper/filter/weights" in text and 'network = "weights"' in text
    tuned = specmod.load(out_path)
    assert tuned.design.network == "weights" and tuned.rbf.per_coordinate and not np.any(tuned.initial.theta)
    assert "theta =" not in text  # zeros: left out
    raw = tomllib.loads(text)["rbf"]
    assert isinstance(raw["width"], list) and len(raw["width"]) == 2 and all(len(r) == 2 for r in raw["range"])
    assert np.array_equal(prob.loop.layout.values(tuned), conf.evaluation.p)
    assert abs(conf.reference["rms_error_2nd_half"] - conf.evaluation.run.rms) < 1e-9  # euler: the same loop
    assert cli.main(["simulate", str(out_path), "--duration", "1", "--no-plots", "--out", str(tmp_path / "s")]) == 0
    folder = build(tuned, tmp_path)
    compile_c(["-std=c99", "-c", str(folder / "small.c"), "-o", str(tmp_path / "small.o")])


@pytest.mark.slow
def test_the_weights_arm_of_a_norm_spec_confirms_and_writes_its_network(small):
    """The weights arm searched from a norm spec (no bound on u): its own point confirmed by the reference
    and written with [design] network = "weights" and no [initial] theta."""
    norm = specmod.from_dict(small)
    out, problems = tune.search(norm, 0.5, None, evaluations=8, starts=1, jobs=1, log=lambda s: None)
    prob = problems["paper/filter/weights"]
    with ThreadPoolExecutor(1) as pool:
        ev = prob.evaluate_many([prob.loop.layout.values(prob.spec)], pool)[0]
    assert ev.feasible, ev.reason
    conf = tune.confirm(prob, ev, "paper/filter/weights")
    assert isinstance(conf, tune.Confirmation), conf
    text = tune.render("small.toml", prob, out, conf)
    d = tomllib.loads(text)
    assert d["design"]["network"] == "weights" and "theta" not in d["initial"]
    assert specmod.from_dict(d).design.network == "weights"


@pytest.mark.parametrize("reference", ["filter", "exact"])
def test_the_tune_loop_checks_its_inputs_and_u_with_the_product_s_guard_text(paper_dict, reference):
    """Issue #19: the tune loop's input and output checks are NAME.c's (templates/guard.c.j2), the same C
    with the prefix tune_ in place of NAME's: plausibility limits, the gain floor and |u| <= u_abs_max."""
    import re

    from cfgen import generate

    d = {**paper_dict, "guard": {"u_abs_max": 100, "x_min": -5, "x_max": [4, 6]},
         "design": {"compensation": "standard", "reference": reference}}
    sp = specmod.from_dict(d)
    product = generate.generate(sp).rendered.files["paper.c"]
    product = product if isinstance(product, str) else product.decode()
    tune_src = parametric.Loop(sp, "rk4").source

    def checks(src: str, p: str) -> list[str]:
        found = [m.group(0) for m in re.finditer(rf"static {p}_status {p}_check_(inputs|u)\(.*?\n}}\n", src, re.S)]
        return [f.replace(f"{p.upper()}_", "@_").replace(f"{p}_", "@_") for f in found]

    assert len(checks(product, "paper")) == 2 and checks(tune_src, "tune") == checks(product, "paper")
