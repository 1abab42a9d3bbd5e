"""network = "weights", the projection of the estimates and per-coordinate RBF (docs/designs.md):
the generated C against the independent NumPy reference, and what the designs do in a C loop."""

from __future__ import annotations

import copy
import tomllib

import numpy as np
import pytest
from conftest import ROOT, STRICT_FLOAT, build, compile_c

from cfgen import family
from cfgen import spec as specmod
from cfgen.core.errors import SpecError
from cfgen.oracle import twins
from cfgen.oracle.simulation import simulate_sampled
from cfgen.plan import plan
from cfgen.verify import harness, verify
from cfgen.verify.binding import CController

# one worker runs the whole module: its module fixture is built once, not once per worker
pytestmark = pytest.mark.xdist_group("designs_net")


def _weights(d: dict, **control) -> dict:
    d = copy.deepcopy(d)
    d["design"] = {"network": "weights"}
    d["initial"].pop("theta", None)
    d["control"].update(control)
    return d


def paper_weights(paper: dict) -> dict:
    """The paper's example with weights, b = 0 (the paper's b = 3 compensation diverges with weights:
    benchmarks/results/network.md) and a 10-node network (fast to build)."""
    d = _weights(paper, h=[10, 1])
    d["name"], d["compensation"]["b"] = "pw", 0.0
    d["rbf"]["nodes"] = 10
    return d


def order3_weights() -> dict:
    d = _weights(family.member(3), h=[5, 1, 0.5])
    d["name"], d["rbf"]["nodes"] = "o3w", 8
    d.setdefault("initial", {})
    return d


def per_coordinate(paper: dict, network: str) -> dict:
    d = copy.deepcopy(paper) if network == "norm" else _weights(paper, h=[5, 1])
    d["name"] = f"pc_{network}"
    d["rbf"].update(nodes=9, range=[[-2, 3], [-5, 1]], width=[2.0, 4.5])
    return d


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    with open(ROOT / "examples" / "paper.toml", "rb") as fh:
        paper = tomllib.load(fh)
    work = tmp_path_factory.mktemp("net")
    pw = paper_weights(paper)
    pwf = copy.deepcopy(pw)
    pwf["name"], pwf["codegen"]["real"] = "pwf", "float"
    specs = {"pw": pw, "pwf": pwf, "o3w": order3_weights(),
             "pc_norm": per_coordinate(paper, "norm"), "pc_weights": per_coordinate(paper, "weights")}
    return {k: build(specmod.from_dict(v), work) for k, v in specs.items()}, work, paper


def _step_error(c: CController, count: int, seed: int) -> float:
    ref = twins.of(c.spec)
    states, xs, yrs, _ = verify.random_points(c.spec, count, seed)
    err = 0.0
    for s, x, yr in zip(states, xs, yrs, strict=True):
        c.reset()
        ref.reset()
        uc, nc = c.step(s, x, yr)
        ur, nr = ref.step(s, x, yr)
        assert c.status == ref.status
        err = max(err, verify.relative_error(np.r_[uc, nc], np.r_[ur, nr], per="value"))
    return err


@pytest.mark.slow
@pytest.mark.parametrize("name", ["pw", "o3w", "pc_norm", "pc_weights"])
def test_pointwise_double(folders, name):
    c = CController(folders[0][name], workdir=folders[1])
    err = verify.pointwise(c, twins.of(c.spec), count=200, seed=1)
    err["step"] = _step_error(c, 200, 2)
    assert max(err.values()) < 1e-12, err


@pytest.mark.slow
def test_projection_step_agrees(folders, tmp_path):
    """A small theta_max: the random states' weights are projected in every step, C as the reference."""
    d = paper_weights(folders[2])
    d["name"], d["control"]["theta_max"] = "pwp", [3.0, 0.5]
    c = CController(build(specmod.from_dict(d), tmp_path), workdir=tmp_path)
    assert _step_error(c, 200, 3) < 1e-12
    s = np.full(c.nw, 2.0)
    _, nxt = c.step(s, np.array([0.1, 0.2]), 0.3)
    lay = plan.layout_of(c.spec)
    rows = nxt[lay.slice("theta")].reshape(2, -1)
    assert np.linalg.norm(rows, axis=1) == pytest.approx([3.0, 0.5], rel=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["pw", "o3w"])
def test_closed_loop_double(folders, name):
    c = CController(folders[0][name], workdir=folders[1])
    loop, ref, _ = verify.closed_loop(c, 0.5)
    assert not ref.diverged
    assert max(loop.values()) < 1e-9, loop


@pytest.mark.slow
def test_float_strict_and_verified(folders, tmp_path):
    folder = folders[0]["pwf"]
    compile_c([*STRICT_FLOAT, "-c", str(folder / "pwf.c"), "-o", str(tmp_path / "pwf.o")])
    c = CController(folder, workdir=folders[1])
    tol = verify.TOLERANCE["float"]
    err = verify.pointwise(c, twins.of(c.spec), count=100, seed=4)
    assert max(err.values()) < tol[0], err
    loop, _, _ = verify.closed_loop(c, 0.5)
    assert max(loop.values()) < tol[1], loop


@pytest.mark.slow
def test_projection_bounds_weights_over_a_million_steps(folders, tmp_path):
    d = paper_weights(folders[2])
    d["name"], d["control"]["h"], d["control"]["theta_max"] = "pwh", [1e4, 1e3], [4.0, 2.0]
    exe = harness.compile_loop(build(specmod.from_dict(d), tmp_path), tmp_path)
    r = harness.run(exe, steps=10**6, noise=0.05)
    assert r.steps == 10**6
    for i, bound in enumerate((4.0, 2.0)):
        top = r.values[f"max_theta{i + 1}"]
        assert top <= bound * (1 + 1e-12)
        assert top > 0.99 * bound  # the aggressive h does reach the bound


@pytest.mark.slow
def test_projection_bounds_norm(folders, tmp_path):
    d = copy.deepcopy(folders[2])
    d["name"], d["control"]["theta_max"] = "pnp", 2.0  # the paper's theta_1 reaches 3.45 unbounded
    exe = harness.compile_loop(build(specmod.from_dict(d), tmp_path), tmp_path)
    r = harness.run(exe, steps=20000)
    assert r.bounded and r.max_theta1 == pytest.approx(2.0, rel=1e-12)


def _gravity(paper: dict, network: str) -> dict:
    d = copy.deepcopy(paper) if network == "norm" else _weights(paper, h=[10, 2])
    d["name"] = f"grav_{network}"
    d["plant"]["f"] = ["0", "-9.81"]  # a constant unknown: gravity on the second state
    d["reference"]["y_r"] = "0.5"
    d["compensation"]["b"], d["control"]["sigma"] = 0.0, 0.01  # sigma theta/h: the leak's own offset
    d["rbf"]["nodes"] = 10
    return d


@pytest.mark.slow
def test_bias_node_removes_the_steady_offset(folders, tmp_path):
    """With weights the bias weight learns -9.81 and the error vanishes; the norm design's
    nonlinear damping only shrinks it (measured: see benchmarks/results/network.md)."""
    tails = {}
    for net in ("norm", "weights"):
        exe = harness.compile_loop(build(specmod.from_dict(_gravity(folders[2], net)), tmp_path), tmp_path)
        r = harness.run(exe, steps=60000, tail=0.1)
        assert r.bounded
        tails[net] = r.tail_max
    # measured: 3.7e-5 (weights) and 0.0137 (norm) on [54, 60] s
    assert tails["weights"] < 1e-3 and tails["norm"] > 1e-2, tails


def test_spec_json_unchanged_for_scalar_forms(paper_spec):
    d = paper_spec.to_dict()
    assert "design" not in d
    assert d["control"]["theta_max"] == [specmod.THETA_MAX_NORM] * 2  # the default projection (docs/limits.md)
    assert d["rbf"] == {"nodes": 30, "width": 3.0, "range": [-3.0, 3.0]}


@pytest.mark.slow
def test_weights_spec_round_trip(folders):
    sp = specmod.from_dict(per_coordinate(folders[2], "weights"))
    assert specmod.from_dict(sp.to_dict()) == sp
    assert sp.control.theta_max == (1000.0, 1000.0)
    assert len(sp.initial.theta) == 2 and len(sp.initial.theta[0]) == 10
    assert plan.layout_of(sp).size == 2 * 2 + 3 + 2 * 10  # z, phi, theta


@pytest.mark.parametrize("change, where", [
    ({"design": {"network": "mlp"}}, "design.network"),
    ({"initial": {"theta": [0, 0]}}, "initial.theta"),
    ({"control": {"theta_max": 0}}, "control.theta_max"),
    ({"rbf": {"range": [[-1, 1]]}}, "rbf.range"),
])
def test_bad_network_keys(folders, change, where):
    d = _weights(folders[2])
    for sec, vals in change.items():
        d.setdefault(sec, {}).update(vals)
    with pytest.raises(SpecError) as exc:
        specmod.from_dict(d)
    assert where in exc.value.where


def test_reference_trajectory_is_the_reference_module(folders):
    """simulate_sampled runs the weights design through the reference (layout and projection)."""
    sp = specmod.from_dict(paper_weights(folders[2]))
    t = simulate_sampled(sp, 0.5)
    assert not t.diverged and t.state.shape[1] == plan.layout_of(sp).size
