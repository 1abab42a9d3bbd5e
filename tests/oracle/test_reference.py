"""Tests of the NumPy reference controller and of the closed-loop simulations.

Expected values are written out by hand from the controller's equations
(H. Li 2025, eq. 3, 14, 16, 19, 23), not computed by the module under test.
"""

import copy
import itertools
import math

import numpy as np
import pytest
from conftest import prefix, shared
from scipy.linalg import expm

from cfgen import spec as specmod
from cfgen.oracle.reference import NumpyTwin
from cfgen.oracle.simulation import Trajectory, simulate_continuous, simulate_sampled

PAPER = "examples/paper.toml"


def make(**over):
    """A spec dict for n = 1 with simple numbers; sections replaced by `over`."""
    d = {
        "name": "t1",
        "plant": {"order": 1, "g": ["2 + x1"], "f": ["x1^3"]},
        "reference": {"y_r": "sin(t)"},
        "filter": {"beta": 40, "gamma": 1.5},
        "compensation": {"a": 3, "b": 2, "c": 5},
        "control": {"k": 4, "eps": 0.5, "sigma": 0.3, "h": 7},
        "rbf": {"nodes": 2, "width": 2, "centers": [-1, 1]},
    }
    d.update(over)
    return specmod.from_dict(d)


def paper_spec(**codegen):
    sp = specmod.load(PAPER)
    return sp.with_codegen(**codegen) if codegen else sp


# -- layout ------------------------------------------------------------------------------------
def test_state_layout_and_initial_state():
    d = specmod.load(PAPER).to_dict()
    d["initial"] = {"x": [0, 0], "z": [[1, 2], [3, 4]], "phi": [5, 6, 7], "theta": [8, 9]}
    ref = NumpyTwin(specmod.from_dict(d))
    s = ref.initial_state()
    assert s.dtype == np.float64 and s.shape == (9,)
    assert s.tolist() == [1, 2, 3, 4, 5, 6, 7, 8, 9]
    # paper: all zero
    assert NumpyTwin(paper_spec()).initial_state().tolist() == [0.0] * 9
    # derivative places each entry where the state has it: z_{i,1}' = beta_i z_{i,2}
    ds = ref.derivative(s, [0.1, 0.2], 0.0)
    assert ds[0] == 50 * 2 and ds[2] == 50 * 4
    sig = ref.signals(s, [0.1, 0.2], 0.0)
    assert np.array_equal(ds[4:7], sig["dphi"])
    # theta' = h S^2 Psi / (2 eps^2) - sigma theta, eps = 1, h = 20, sigma = 0.1
    assert np.allclose(ds[7:9], 20 * sig["S"] ** 2 * sig["Psi"] / 2 - 0.1 * np.array([8, 9]), rtol=1e-14)


# -- hand evaluations --------------------------------------------------------------------------
def test_hand_evaluation_n1():
    ref = NumpyTwin(make())
    state = [0.3, -0.2, 0.1, 0.05, 0.7]  # z11, z12, phi1, phi2, theta1
    x, yr = [0.5], 0.2
    sig = ref.signals(state, x, yr)
    psi = math.exp(-2 * 1.5**2 / 2**2) + math.exp(-2 * 0.5**2 / 2**2)
    dphi1 = 3 * 0.05 + 2 * (0.3 - 0.2) - 5 * 0.1          # a phi2 + b (z11 - y_r) - c phi1
    dphi2 = -5 * 0.05 - 3 * 0.1                             # -c phi2 - a phi1
    S1 = 0.5 - 0.3 - 0.1
    g1 = 2 + 0.5
    alpha1 = (-4 * S1 - S1 * 0.7 * psi / (2 * 0.5**2) - S1 / 2 + 40 * (-0.2) + dphi1) / g1
    assert sig["v"].tolist() == [0.2]
    assert sig["dphi"] == pytest.approx([dphi1, dphi2], rel=1e-14, abs=1e-15)
    assert sig["S"] == pytest.approx([S1], rel=1e-14)
    assert sig["e"] == pytest.approx([0.5 - 0.3], rel=1e-14)
    assert sig["Psi"] == pytest.approx([psi], rel=1e-14)
    assert sig["g"] == pytest.approx([g1], rel=1e-15)
    assert sig["alpha"] == pytest.approx([alpha1], rel=1e-13)
    assert ref.output(state, x, yr) == pytest.approx(alpha1, rel=1e-13)
    expected = [
        40 * (-0.2),                                   # z11' = beta z12
        -2 * 1.5 * 40 * (-0.2) - 40 * (0.3 - 0.2),     # z12' = -2 gamma beta z12 - beta (z11 - v1)
        dphi1,
        dphi2,
        7 * S1**2 * psi / (2 * 0.5**2) - 0.3 * 0.7,    # theta' (eq. 16)
    ]
    assert ref.derivative(state, x, yr) == pytest.approx(expected, rel=1e-13)
    # plant: x1' = g1 u + f1
    assert ref.plant(x, 1.5)[0] == pytest.approx(2.5 * 1.5 + 0.5**3, rel=1e-15)
    assert ref.reference(1.0) == pytest.approx(math.sin(1.0), rel=1e-15)


def test_hand_evaluation_n2_chain():
    """n = 2: v_2 = alpha_1, the -a phi_{i-1} term, 2-D centers, g depending on xbar_i."""
    sp = specmod.from_dict({
        "name": "t2",
        "plant": {"order": 2, "g": ["1 + x1^2", "3 + x1*x2"], "f": ["x1*x2", "sin(x1)"]},
        "reference": {"y_r": "0.4"},
        "filter": {"beta": [10, 20], "gamma": [1, 2]},
        "compensation": {"a": 1, "b": 2, "c": 3},
        "control": {"k": [1, 2], "eps": [1, 2], "sigma": [0, 0.5], "h": [1, 4]},
        "rbf": {"nodes": 2, "width": 1, "centers": [[0, 1], [1, -1]]},
    })
    ref = NumpyTwin(sp)
    state = [0.1, 0.2, 0.3, -0.4, 0.05, -0.1, 0.2, 1.0, 2.0]
    x, yr = [0.5, -0.5], 0.4
    g1, g2 = 1 + 0.5**2, 3 + 0.5 * (-0.5)
    dphi1 = 1 * (-0.1) + 2 * (0.1 - 0.4) - 3 * 0.05
    S1 = 0.5 - 0.1 - 0.05
    psi1 = math.exp(-2 * (0.5 - 0) ** 2) + math.exp(-2 * (0.5 - 1) ** 2)
    alpha1 = (-1 * S1 - S1 * 1.0 * psi1 / (2 * 1**2) - S1 / 2 + 10 * 0.2 + dphi1) / g1
    dphi2 = 1 * 0.2 + 2 * (0.3 - alpha1) - 1 * 0.05 - 3 * (-0.1)
    S2 = -0.5 - 0.3 - (-0.1)
    psi2 = math.exp(-2 * ((0.5 - 0) ** 2 + (-0.5 - 1) ** 2)) + math.exp(-2 * ((0.5 - 1) ** 2 + (-0.5 + 1) ** 2))
    alpha2 = (-2 * S2 - S2 * 2.0 * psi2 / (2 * 2**2) - S2 / 2 + 20 * (-0.4) + dphi2) / g2
    dphi3 = -3 * 0.2 - 1 * (-0.1)
    sig = ref.signals(state, x, yr)
    assert sig["v"] == pytest.approx([0.4, alpha1], rel=1e-14)
    assert sig["Psi"] == pytest.approx([psi1, psi2], rel=1e-14)
    assert sig["S"] == pytest.approx([S1, S2], rel=1e-14)
    assert sig["dphi"] == pytest.approx([dphi1, dphi2, dphi3], rel=1e-13)
    assert sig["alpha"] == pytest.approx([alpha1, alpha2], rel=1e-13)
    assert sig["g"] == pytest.approx([g1, g2], rel=1e-15)
    assert float(sig["u"]) == pytest.approx(alpha2, rel=1e-13)
    expected = [
        10 * 0.2, -2 * 1 * 10 * 0.2 - 10 * (0.1 - 0.4),
        20 * (-0.4), -2 * 2 * 20 * (-0.4) - 20 * (0.3 - alpha1),
        dphi1, dphi2, dphi3,
        1 * S1**2 * psi1 / 2 - 0 * 1.0,
        4 * S2**2 * psi2 / (2 * 4) - 0.5 * 2.0,
    ]
    assert ref.derivative(state, x, yr) == pytest.approx(expected, rel=1e-13)
    u = 0.7
    assert ref.plant(x, u) == pytest.approx([g1 * (-0.5) + 0.5 * (-0.5), g2 * u + math.sin(0.5)], rel=1e-15)


def test_default_centers_paper():
    """Paper: 30 centers evenly on [-3, 3], same value in every coordinate, width 3."""
    ref = NumpyTwin(paper_spec())
    x = [0.3, -0.2]
    cs = [-3 + 6 * j / 29 for j in range(30)]
    psi1 = sum(math.exp(-2 * (0.3 - c) ** 2 / 9) for c in cs)
    psi2 = sum(math.exp(-2 * ((0.3 - c) ** 2 + (-0.2 - c) ** 2) / 9) for c in cs)
    assert ref.signals(np.zeros(9), x, 0.0)["Psi"] == pytest.approx([psi1, psi2], rel=1e-13)


# -- adaptive law ------------------------------------------------------------------------------
def test_theta_law_by_hand():
    # one node at x: Psi = 1 exactly; eps negative (only eps^2 counts)
    sp = make(control={"k": 4, "eps": -2, "sigma": 0.25, "h": 3},
              rbf={"nodes": 1, "width": 1, "centers": [0.8]})
    ref = NumpyTwin(sp)
    state = [0.1, 0.0, 0.2, 0.0, 1.5]
    S = 0.8 - 0.1 - 0.2
    assert ref.derivative(state, [0.8], 0.0)[4] == pytest.approx(3 * S**2 / (2 * 4) - 0.25 * 1.5, rel=1e-14)


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_theta_decay_at_equilibrium(integrator):
    """z = (y_r, 0), phi = 0, x = y_r: everything is at rest except theta' = -sigma theta."""
    sp = make(control={"k": 4, "eps": 0.5, "sigma": 0.3, "h": 7}, codegen={"dt": 0.01, "integrator": integrator})
    ref = NumpyTwin(sp)
    yr, s = 0.6, np.array([0.6, 0.0, 0.0, 0.0, 2.0])
    for _ in range(1000):
        u, s = ref.step(s, [yr], yr)
    assert s[:4].tolist() == [0.6, 0.0, 0.0, 0.0]
    exact = 2.0 * (1 - 0.3 * 0.01) ** 1000 if integrator == "euler" else 2.0 * math.exp(-0.3 * 10)
    assert s[4] == pytest.approx(exact, rel=1e-9)


# -- integrators on the linear block -----------------------------------------------------------
def _linear_block_n1(beta, gamma, a, b, c, yr):
    """(z11, z12, phi1, phi2, 1)' = M (z11, z12, phi1, phi2, 1), written from eq. 3 and 23."""
    return np.array([
        [0, beta, 0, 0, 0],
        [-beta, -2 * gamma * beta, 0, 0, beta * yr],
        [b, 0, -c, a, -b * yr],
        [0, 0, -a, -c, 0],
        [0, 0, 0, 0, 0],
    ], dtype=float)


def test_euler_and_rk4_step_on_linear_filter_block():
    # n = 1: the filter and compensation block does not depend on theta; h tiny keeps theta ~ 0
    base = dict(filter={"beta": 40, "gamma": 1.5}, compensation={"a": 3, "b": 2, "c": 5},
                control={"k": 4, "eps": 0.5, "sigma": 0.0, "h": 1e-12})
    M = _linear_block_n1(40, 1.5, 3, 2, 5, 0.2)
    s0 = np.array([0.3, -0.2, 0.1, 0.05, 0.0])
    w0 = np.append(s0[:4], 1.0)
    errs = {}
    for integrator in ("euler", "rk4"):
        for dt in (0.004, 0.002):
            ref = NumpyTwin(make(codegen={"dt": dt, "integrator": integrator}, **base))
            u, s1 = ref.step(s0, [0.5], 0.2)
            assert u == ref.output(s0, [0.5], 0.2)
            assert abs(s1[4]) < 1e-14
            A = M * dt
            if integrator == "euler":
                poly = np.eye(5) + A
            else:  # classic RK4 on a linear system is its degree-4 Taylor polynomial
                poly = np.eye(5) + A + A @ A / 2 + A @ A @ A / 6 + A @ A @ A @ A / 24
            assert s1[:4] == pytest.approx((poly @ w0)[:4], rel=1e-12, abs=1e-14)
            errs[integrator, dt] = np.abs(s1[:4] - (expm(A) @ w0)[:4]).max()
    # local error O(dt^2) for Euler, O(dt^5) for RK4
    assert 3.5 < errs["euler", 0.004] / errs["euler", 0.002] < 4.5
    assert 26 < errs["rk4", 0.004] / errs["rk4", 0.002] < 38
    assert errs["rk4", 0.002] < 1e-3 * errs["euler", 0.002]


def test_rk4_step_n2_holds_x_and_yr_across_stages():
    """n = 2 with theta frozen: the block is affine, so RK4 must equal its Taylor polynomial,
    which holds only if alpha_1 (= v_2) is recomputed at each stage with x and y_r held."""
    d = paper_spec().to_dict()
    d["control"].update(h=[1e-12, 1e-12], sigma=[0, 0])  # the least h a spec accepts: theta moves by ~1e-14
    d["initial"]["theta"] = [0.8, 1.3]
    d["codegen"].update(dt=0.004, integrator="rk4")
    ref = NumpyTwin(specmod.from_dict(d))
    x, yr = np.array([0.4, -0.3]), 0.25
    s0 = ref.initial_state() + np.array([0.1, -0.2, 0.05, 0.3, 0.02, -0.04, 0.01, 0, 0])
    f = lambda s: ref.derivative(s, x, yr)
    c0 = f(np.append(np.zeros(7), s0[7:]))
    A = np.column_stack([f(np.append(np.eye(7)[j], s0[7:])) - c0 for j in range(7)])[:7]
    M = np.zeros((8, 8))
    M[:7, :7], M[:7, 7] = A, c0[:7]
    T = M * ref.dt
    poly = np.eye(8) + T + T @ T / 2 + T @ T @ T / 6 + T @ T @ T @ T / 24
    _, s1 = ref.step(s0, x, yr)
    assert s1[:7] == pytest.approx((poly @ np.append(s0[:7], 1))[:7], rel=1e-9, abs=1e-12)
    assert s1[7:] == pytest.approx(s0[7:], rel=0, abs=1e-12)


# -- sampled simulation ------------------------------------------------------------------------
class Wrapped:
    """A controller given from outside (as the C binding will be): same step/output protocol."""

    def __init__(self, spec):
        self.inner, self.calls = NumpyTwin(spec), 0

    def step(self, state, x, y_r):
        self.calls += 1
        return self.inner.step(list(state), list(x), y_r)

    def output(self, state, x, y_r):
        return self.inner.output(state, x, y_r)


def test_sampled_protocol_and_bookkeeping():
    sp = paper_spec()
    ref = NumpyTwin(sp)
    tr = simulate_sampled(sp, 0.0504)
    K = 50
    assert isinstance(tr, Trajectory) and not tr.diverged
    assert tr.t.shape == (K + 1,) and tr.x.shape == (K + 1, 2) and tr.state.shape == (K + 1, 9)
    assert tr.u.shape == tr.y_r.shape == (K + 1,)
    assert np.array_equal(tr.t, np.arange(K + 1) * 0.001)
    for k in range(K):
        u, s_next = ref.step(tr.state[k], tr.x[k], tr.y_r[k])
        assert tr.u[k] == u and np.array_equal(tr.state[k + 1], s_next)
        assert tr.y_r[k] == math.sin(tr.t[k])
    assert tr.u[K] == ref.output(tr.state[K], tr.x[K], tr.y_r[K])
    # x_{k+1}: RK4 over the sample with u_k held (10 sub-steps), checked against a fine solution
    k = 30
    h, xk = 0.001 / 1000, tr.x[k].copy()
    for _ in range(1000):
        xk = xk + h * ref.plant(xk + 0.5 * h * ref.plant(xk, tr.u[k]), tr.u[k])  # midpoint, fine
    assert tr.x[k + 1] == pytest.approx(xk, rel=1e-9, abs=1e-12)
    # an outside controller and plant give the same run
    w = Wrapped(sp)
    tr2 = simulate_sampled(sp, 0.0504, controller=w, plant=lambda x, u: ref.plant(x, u))
    assert w.calls == K
    assert np.allclose(tr2.x, tr.x, rtol=1e-12, atol=1e-14) and np.allclose(tr2.u, tr.u, rtol=1e-12)


def test_sampled_dt_argument_and_mismatch():
    sp = paper_spec()
    tr = simulate_sampled(sp, 0.02, dt=0.002)
    assert len(tr.t) == 11 and tr.t[-1] == 10 * 0.002
    ref2 = NumpyTwin(sp.with_codegen(dt=0.002))
    assert np.array_equal(tr.state[1], ref2.step(tr.state[0], tr.x[0], tr.y_r[0])[1])
    with pytest.raises(ValueError):
        simulate_sampled(sp, 0.02, controller=NumpyTwin(sp), dt=0.002)


@pytest.mark.slow
@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_sampled_converges_to_continuous(integrator):
    """Zero-order hold and Euler are first order: the error roughly halves with dt."""
    cont = simulate_continuous(paper_spec(), 3.0)
    assert not cont.diverged and len(cont.t) == 3001
    errs = []
    for dt in (0.004, 0.002, 0.001):
        tr = simulate_sampled(paper_spec(integrator=integrator), 3.0, dt=dt)
        m = int(round(dt / 0.001))
        assert np.allclose(tr.t, cont.t[::m], rtol=0, atol=1e-12)
        errs.append(np.abs(tr.x - cont.x[::m]).max())
    assert errs[2] < 0.02
    for e1, e2 in itertools.pairwise(errs):
        assert 1.7 < e1 / e2 < 2.4


# -- the paper's example -----------------------------------------------------------------------
@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    return shared(tmp_path_factory, "paper_continuous_20s", lambda: simulate_continuous(paper_spec(), 20.0))


@pytest.mark.slow
def test_paper_example_continuous_20s(paper_run):
    tr = paper_run
    assert not tr.diverged and len(tr.t) == 20001 and tr.t[-1] == pytest.approx(20.0)
    assert np.abs(tr.x).max() < 5 and np.all(np.isfinite(tr.state))
    late = tr.t >= 10 - 1e-9
    err = tr.x[late, 0] - tr.y_r[late]
    assert np.abs(err).max() == pytest.approx(0.149, abs=0.002)          # measured 0.1487
    assert np.sqrt(np.mean(err**2)) == pytest.approx(0.099, abs=0.002)   # measured 0.0989
    assert np.abs(tr.u).max() == pytest.approx(14.7, abs=0.1)            # measured 14.71
    # u is alpha_2 of the stored solution
    k = 12345
    assert tr.u[k] == NumpyTwin(paper_spec()).output(tr.state[k], tr.x[k], math.sin(tr.t[k]))


@pytest.mark.slow
def test_paper_example_sampled_20s_matches_continuous(paper_run, paper_sampled_20s):
    tr = paper_sampled_20s
    assert not tr.diverged and len(tr.t) == 20001
    assert np.abs(tr.x - paper_run.x).max() < 0.02
    late = tr.t >= 10 - 1e-9
    assert np.abs(tr.x[late, 0] - tr.y_r[late]).max() == pytest.approx(0.149, abs=0.002)


@pytest.mark.slow
def test_a_prefix_of_the_shared_run_is_the_shorter_run(paper_sampled_20s):
    """What tests that slice paper_sampled_20s (conftest.prefix) rely on: bit for bit the run of that length."""
    short = simulate_sampled(paper_spec(), 0.3)
    part = prefix(paper_sampled_20s, 0.3)
    for key in ("t", "x", "state", "u", "y_r", "status"):
        assert np.array_equal(getattr(part, key), getattr(short, key)), key
    assert not short.diverged and short.message == part.message == ""


# -- divergence --------------------------------------------------------------------------------
@pytest.mark.slow
def test_divergence_sampled_truncates():
    sp = make()
    tr = simulate_sampled(sp, 3.0, plant=lambda x, u: x**2 + 1)  # x = tan(t): escapes at pi/2
    assert tr.diverged and tr.message
    assert len(tr.t) < 3001 and tr.t[-1] == pytest.approx(math.pi / 2, abs=0.01)
    last = tr.x[-1]
    assert not np.all(np.isfinite(last)) or np.abs(last).max() > 1e6
    assert np.all(np.isfinite(tr.x[:-1])) and np.abs(tr.x[:-1]).max() <= 1e6
    assert len(tr.x) == len(tr.state) == len(tr.u) == len(tr.y_r) == len(tr.t)


def test_divergence_continuous_and_sampled_finite_escape():
    # x' = x^3 + u from x = 10: the control cannot keep up, finite escape in ~5 ms
    d = copy.deepcopy(make().to_dict())
    d["plant"].update(g=["1"], f=["x1^3"])
    d["control"]["k"] = [1]
    d["initial"]["x"] = [10]
    sp = specmod.from_dict(d)
    tr = simulate_continuous(sp, 1.0)
    assert tr.diverged and len(tr.t) < 1001 and tr.t[-1] < 0.01
    assert np.abs(tr.x[-1]).max() == pytest.approx(1e6, rel=1e-3)
    ts = simulate_sampled(sp, 1.0, dt=0.0005)
    assert ts.diverged and len(ts.t) < 2001 and ts.t[-1] < 0.01
    assert not simulate_sampled(paper_spec(), 0.1).diverged



@pytest.mark.slow
def test_continuous_run_stops_when_only_the_controller_state_explodes():
    """The compressor example with a = +3 (wrong sign for g_1 = -1) diverges in its controller
    state while |x| stays near 1e3: the run must end with diverged set, not crawl for minutes.
    Measured deterministically: the solver stops at t = 3.47 s after ~10^4 right-hand side
    evaluations (without the controller-state event it crawls on for millions)."""
    from pathlib import Path

    from cfgen import spec as _spec
    from cfgen.oracle.simulation import simulate_continuous as _sim

    d = _spec.load(Path(__file__).resolve().parents[2] / "examples" / "compressor.toml").to_dict()
    d["compensation"]["a"] = 3
    d["control"]["k"] = [5, 10]
    tr = _sim(_spec.from_dict(d), 20.0)
    assert tr.diverged and "controller state" in tr.message, tr.message
    assert tr.t[-1] < 5.0 and np.abs(tr.x[-1]).max() < 1e6
    assert 0 < tr.evaluations < 50_000, tr.evaluations
