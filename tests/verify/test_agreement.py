"""The generated C against the independent Python reference (cfgen/oracle/reference.py)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from conftest import ROOT, build

from cfgen import family
from cfgen.oracle import twins
from cfgen.oracle.reference import NumpyTwin
from cfgen.oracle.simulation import simulate_continuous, simulate_sampled
from cfgen.verify import verify
from cfgen.verify.binding import CController

POINTWISE = ["paper", "varying_gain", "order1", "order3", "order5"]


class _Libs(dict):
    """generated/NAME compiled and loaded on first use (the tests are spread over the xdist workers)."""

    def __init__(self, work):
        super().__init__()
        self.work = work

    def __missing__(self, name: str) -> CController:
        self[name] = CController(ROOT / "generated" / name, workdir=self.work)
        return self[name]


@pytest.fixture(scope="module")
def controllers(tmp_path_factory):
    return _Libs(tmp_path_factory.mktemp("libs"))


@pytest.mark.slow
@pytest.mark.parametrize("name", POINTWISE)
def test_pointwise_double(controllers, name):
    c = controllers[name]
    err = verify.pointwise(c, twins.of(c.spec), count=1000, seed=1)
    assert max(err.values()) < 1e-12, err


@pytest.mark.slow
def test_pointwise_float(controllers):
    c = controllers["paper_float"]
    err = verify.pointwise(c, NumpyTwin(c.spec), count=300, seed=2)
    assert max(err.values()) < verify.TOLERANCE["float"][0], err
    assert max(err.values()) > 1e-9  # it really is single precision


@pytest.mark.slow
def test_nonconstant_gain_is_used(controllers):
    """varying_gain differs from paper only by g: the outputs must differ (g is not ignored)."""
    s = np.full(9, 0.1)
    x = np.array([0.7, -0.3])
    a = controllers["paper"].output(s, x, 0.2)
    b = controllers["varying_gain"].output(s, x, 0.2)
    assert abs(a - b) > 1e-3


@pytest.mark.slow
def test_closed_loop_paper_20s(controllers, paper_sampled_20s):
    loop, ref, c = verify.closed_loop(controllers["paper"], 20.0, paper_sampled_20s)
    assert not ref.diverged and len(ref.t) == 20001
    assert max(loop.values()) < 1e-9, loop
    # and the run is a real one: the output tracks sin(t)
    assert np.max(np.abs(ref.x[:, 0])) > 0.5


@pytest.mark.slow
def test_sampled_c_approaches_continuous_as_dt_shrinks(tmp_path, paper_spec):
    """Euler + zero-order hold: the error against the continuous loop falls about linearly with dt."""
    T = 5.0
    grid = np.arange(0, int(round(T / 0.004)) + 1) * 0.004
    cont = simulate_continuous(paper_spec, T, t_eval=grid)
    errors = []
    for dt in (0.004, 0.002, 0.001, 0.0005):
        sp = paper_spec.renamed(f"p{int(dt * 1e5)}").with_codegen(dt=dt)
        c = CController(build(sp, tmp_path), workdir=tmp_path)
        tr = simulate_sampled(sp, T, controller=c, plant=c.plant)
        every = int(round(0.004 / dt))
        errors.append(float(np.max(np.abs(tr.x[::every, 0] - cont.x[:, 0]))))
    print("max |x1 - x1_continuous| for dt = 4, 2, 1, 0.5 ms:", errors)
    for coarse, fine in itertools.pairwise(errors):
        assert 1.6 < coarse / fine < 2.5, errors  # first order
    assert errors[-1] < 5e-3


@pytest.mark.slow
@pytest.mark.parametrize("n", [1, 2, 3])
def test_family_tracks_for_orders_1_to_3(n):
    """The built-in family's per-order defaults keep the loop bounded and tracking (continuous time).
    BDF at the default tolerances (rtol 1e-10, atol 1e-12): the loop is stiff, and on order 2 LSODA
    takes ~290k evaluations where BDF takes ~9k; the two solutions agree to ~1e-8 in x. The solution
    is read on a 10 ms grid (the solver's steps do not depend on it; u at every point costs)."""
    tr = simulate_continuous(family.spec(n), 20.0, t_eval=np.linspace(0.0, 20.0, 2001), method="BDF")
    assert not tr.diverged, n
    half = tr.t >= 10.0
    err = np.abs(tr.x[half, 0] - np.sin(tr.t[half]))
    assert err.max() < 0.2, (n, err.max())
    assert np.max(np.abs(tr.x)) < 50, (n, np.max(np.abs(tr.x)))
