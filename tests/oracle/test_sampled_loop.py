"""The compiled sampled loop (CController.sampled_loop, the binding shim's cfgen_shim_loop) is the
per-sample loop of simulate_sampled, bit for bit: the tests' and `cfgen verify`'s closed loops run
in it whenever the controller is a CController driving its own plant."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from conftest import ROOT

from cfgen import generate
from cfgen import spec as specmod
from cfgen.oracle import twins
from cfgen.oracle.simulation import simulate_sampled
from cfgen.verify.binding import CController

FIELDS = ("t", "x", "state", "u", "y_r", "status")


def per_sample(c: CController, duration: float, substeps: int = 10):
    """The loop one ctypes call per step and per plant evaluation (a plant other than c.plant)."""
    calls = []

    def plant(x, u):
        calls.append(1)
        return c.plant(x, u)

    tr = simulate_sampled(c.spec, duration, controller=c, plant=plant, substeps=substeps)
    assert calls  # it did take the per-sample path
    return tr


def assert_same(a, b) -> None:
    for key in FIELDS:
        assert np.array_equal(getattr(a, key), getattr(b, key), equal_nan=True), key
    assert (a.diverged, a.message) == (b.diverged, b.message)


def folder_of(d: dict, tmp_path, name: str):
    d = copy.deepcopy(d)
    d["name"] = name
    out = tmp_path / name
    generate.build(specmod.from_dict(d, source=f"{name}.toml"), out)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper", "paper_float", "order3", "compressor"])
def test_compiled_loop_is_the_per_sample_loop(tmp_path, name):
    """compressor's default loop is refused and stops early: the truncation and message agree too."""
    c = CController(ROOT / "generated" / name, workdir=tmp_path)
    fast = simulate_sampled(c.spec, 0.5, controller=c, plant=c.plant)
    assert_same(fast, per_sample(c, 0.5))
    assert len(fast.t) > 1 and np.any(fast.u != 0)
    ref = twins.of(c.spec)  # the reference input per sample: y_r, or (y_r, y_r') with reference = exact
    r = np.array([np.atleast_1d(np.asarray(ref.reference_input(t), dtype=float)) for t in fast.t])
    X, S, U, st = c.sampled_loop(fast.x[0], fast.state[0], r, c.dt, 10, 1e6, 1e6)
    assert np.array_equal(X, fast.x) and np.array_equal(U, fast.u) and np.array_equal(st, fast.status)


@pytest.mark.slow
def test_compiled_loop_with_refused_samples_exact_reference_and_substeps(tmp_path, paper_dict):
    """A guard that refuses samples (x1 > 0.5, the safe u held), r = (y_r, y_r') and 3 sub-steps."""
    d = copy.deepcopy(paper_dict)
    d["guard"] = {"x_max": [0.5, 20], "safe_u": "hold"}
    d["design"] = {"compensation": "standard", "reference": "exact"}
    c = CController(folder_of(d, tmp_path, "lp"), workdir=tmp_path)
    fast = simulate_sampled(c.spec, 1.5, controller=c, plant=c.plant, substeps=3)
    assert fast.refused and fast.diverged and "refused" in fast.message
    assert_same(fast, per_sample(c, 1.5, substeps=3))


def test_compiled_loop_stops_where_the_plant_escapes(tmp_path, paper_dict):
    """x' = x^3 + u from x = 10 escapes in a few ms: both loops stop at the same sample."""
    d = copy.deepcopy(paper_dict)
    d["plant"] = {"order": 1, "g": ["1"], "f": ["x1^3"]}
    d["control"] = {"k": [1], "eps": 1, "sigma": 0.1, "h": 20}
    d["filter"] = {"beta": 50, "gamma": 2}
    d["initial"] = {"x": [10]}
    d.pop("guard", None)
    c = CController(folder_of(d, tmp_path, "esc"), workdir=tmp_path)
    fast = simulate_sampled(c.spec, 0.5, controller=c, plant=c.plant)
    assert fast.diverged and len(fast.t) < 100
    assert_same(fast, per_sample(c, 0.5))
