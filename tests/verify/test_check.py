"""`cfgen check`: linearized stability at the initial state, sample-time limit, verdicts, and
the warning of `cfgen build`."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT

from cfgen import family
from cfgen import spec as specmod
from cfgen.spec import overrides
from cfgen.verify import check


def chain(n: int, beta: float, k: float):
    """A chain of integrators (f = 0, g = 1) with the paper's other parameters."""
    d = family.member(n)
    d["name"] = f"chain{n}"
    d["plant"]["f"] = ["0"] * n
    d["filter"] = {"beta": beta, "gamma": 2}
    d["control"] = {"k": k, "eps": 1, "sigma": 0.1, "h": 20}
    d["initial"] = {"x": [0.0] * n}
    d.pop("design")  # the paper's design, which these measurements are about
    d["codegen"]["integrator"] = "euler"
    return specmod.from_dict(d)


def chain_toml(n: int, beta: float, k: float) -> str:
    return f"""name = "chain{n}"
[plant]
order = {n}
g = {["1"] * n}
f = {["0"] * n}
[reference]
y_r = "sin(t)"
[filter]
beta = {beta}
gamma = 2
[compensation]
a = 3
b = 3
c = 5
[control]
k = {k}
eps = 1
sigma = 0.1
h = 20
[rbf]
nodes = 30
width = 3
range = [-3, 3]
""".replace("'", '"')


def cfgen(*args, cwd):
    return subprocess.run([sys.executable, "-m", "cfgen", *map(str, args)], capture_output=True, text=True, cwd=cwd)


def test_chain_of_integrators_measurements():
    """Unstable at rest: n = 3 with beta = 50, k = 5; n = 6 for every beta in {50, 200, 1000}, k in {5, 20}.
    Stable: n = 2 (the paper's filter) and n = 3 with beta = 100."""
    assert check.linearize(chain(3, 50, 5)).unstable
    for beta in (50, 200, 1000):
        for k in (5, 20):
            lin = check.linearize(chain(6, beta, k))
            assert lin.unstable and lin.worst.real > 1.0, (beta, k, lin.worst)
    for n, beta in ((2, 50), (3, 100)):
        assert check.linearize(chain(n, beta, 5)).stable


def test_linearization_by_hand_n1():
    """n = 1, x' = u, f = 0, g = 1, theta = 0: the 5x5 Jacobian written out from the equations."""
    d = family.member(1)
    d.pop("design")  # the paper's design
    d["initial"] = {"x": [0.0]}
    d["control"] = {"k": 4, "eps": 1, "sigma": 0.1, "h": 20}
    d["plant"]["f"] = ["0"]
    d["filter"] = {"beta": 40, "gamma": 1.5}
    d["compensation"] = {"a": 2, "b": 3, "c": 7}
    d["control"]["k"] = 4
    lin = check.linearize(specmod.from_dict(d))
    beta, gamma, a, b, c, k = 40, 1.5, 2, 3, 7, 4
    # w = [x, z11, z12, phi1, phi2]; S = x - z11 - phi1; dphi1 = a phi2 + b z11 - c phi1 (y_r held at 0)
    # u = -(k + 1/2) S + beta z12 + dphi1
    ks = k + 0.5
    A = np.array([
        [-ks, ks + b, beta, ks - c, a],       # x' = u
        [0, 0, beta, 0, 0],                   # z11' = beta z12
        [0, -beta, -2 * gamma * beta, 0, 0],  # z12' = -2 gamma beta z12 - beta (z11 - y_r)
        [0, b, 0, -c, a],                     # phi1'
        [0, 0, 0, -a, -c],                    # phi2' = -c phi2 - a phi1
    ])
    assert np.allclose(lin.A, A, rtol=0, atol=1e-12)
    assert lin.variables == ("x1", "z1,1", "z1,2", "phi1", "phi2")
    assert np.allclose(np.sort_complex(lin.eigenvalues), np.sort_complex(np.linalg.eigvals(A)))


def test_sampled_loop_sees_the_euler_limit(paper_spec):
    """Forward Euler on the paper's filter: stable below dt = 10.7 ms, unstable above."""
    for dt, stable in ((0.010, True), (0.012, False)):
        sp = paper_spec.with_codegen(dt=dt, allow_unstable_dt=True)
        lin = check.linearize_sampled(sp)
        assert lin.stable is stable and (abs(lin.worst) > 1) is not stable, (dt, lin.worst)
    assert check.linearize_sampled(paper_spec.with_codegen(dt=0.012, integrator="zoh-euler")).stable


@pytest.mark.slow
def test_paper_is_ok(paper_spec):
    rep = check.check(paper_spec)  # the derived window: 2 x the period of sin(t)
    assert rep.ok and rep.verdict == "verdict: OK", rep.text()
    assert rep.duration == pytest.approx(4 * np.pi, rel=2e-3) and rep.sim["amplitude_y_r"] == pytest.approx(1.0)
    assert rep.linear.stable and rep.linear.worst.real == pytest.approx(-1.987477, abs=1e-5)
    text = rep.text()
    assert "limit of euler on the linear blocks 0.01072 s" in text and text.endswith("verdict: OK")


def test_compressor_needs_the_sign_of_g_in_a():
    """g_1 = -1: the shipped a = -3 is stable; the paper's a = +3 with k = [5, 10] is not."""
    sp = specmod.load(ROOT / "examples" / "compressor.toml")
    assert check.linearize(sp).stable and check.linearize_sampled(sp).stable
    bad = overrides.apply(sp, ["a=3 k=[5,10]"])
    assert check.linearize(bad).unstable


@pytest.mark.slow
def test_cli_verdicts_and_exit_status(tmp_path):
    # one period of y_r (on a shorter window the amplitude of sin(t), half its peak-to-peak, is below 1)
    res = cfgen("check", ROOT / "examples" / "paper.toml", "--duration", 6.3, cwd=tmp_path)
    assert res.returncode == 0 and res.stdout.rstrip().endswith("verdict: OK"), res.stdout + res.stderr
    p = tmp_path / "chain3.toml"
    p.write_text(chain_toml(3, 50, 5))
    res = cfgen("check", p, "--duration", 1, cwd=tmp_path)
    assert res.returncode == 1, res.stdout + res.stderr
    last = res.stdout.strip().splitlines()[-1]
    assert last.startswith("  verdict: UNSTABLE: the continuous loop linearized at the initial state is unstable")
    assert "rightmost eigenvalue 0.161+4.025j" in last
    # --set makes it stable
    res = cfgen("check", p, "--duration", 6.3, "--set", "beta=100", cwd=tmp_path)
    assert res.returncode == 0 and "verdict: OK" in res.stdout, res.stdout
    res = cfgen("check", p, "--duration", 0, cwd=tmp_path)
    assert res.returncode == 2 and res.stderr.startswith("cfgen: error: --duration: must be > 0")


@pytest.mark.slow
def test_build_warns_when_the_linearized_loop_is_unstable(tmp_path):
    p = tmp_path / "chain3.toml"
    p.write_text(chain_toml(3, 50, 5))
    res = cfgen("build", "--spec", p, "--out", tmp_path / "c3", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    warnings = [line for line in res.stderr.splitlines() if line.startswith("cfgen: warning:")]
    assert len(warnings) == 1 and "linearized at the initial state is unstable" in warnings[0]
    assert (tmp_path / "c3" / "chain3.c").is_file()
    res = cfgen("build", "--spec", ROOT / "examples" / "paper.toml", "--out", tmp_path / "p", cwd=tmp_path)
    assert res.returncode == 0 and "warning" not in res.stderr


def test_sample_time_is_not_ok_beside_an_unstable_sampled_loop():
    """zoh-euler has no dt limit on the linear blocks, but at dt = 0.1 s the sampled loop of this spec
    is unstable (spectral radius 1.012): before the fix the sample-time line said "ok" beside it."""
    d = family.member(2)
    d.pop("design")
    d["plant"]["f"] = ["-x1", "-x2"]
    d["filter"] = {"beta": 50, "gamma": 2}
    d["control"] = {"k": [5, 20], "eps": 1, "sigma": 0.1, "h": 20}
    d.pop("actuator")
    d["initial"] = {"x": [0.0, 0.0]}
    d["codegen"] = {"dt": 0.1, "integrator": "zoh-euler"}
    rep = check.check(specmod.from_dict(d), duration=0.5)
    line = next(line for line in rep.text().splitlines() if line.startswith("  sample time:"))
    assert rep.sampled.unstable and abs(rep.sampled.worst) == pytest.approx(1.01234, abs=1e-5)
    assert line.endswith("UNSTABLE: the sampled loop at this dt has spectral radius 1.01234 (eigenvalue -1.012), "
                         "where the continuous loop is stable: dt is too large for this loop"), line
    assert not line.endswith(": ok")


def test_reference_period_and_the_derived_window(paper_spec):
    """The period of y_r's slowest component from its spectrum; none for a constant y_r; a transient
    or a slow y_r is beyond the horizon; the window is 2 x the larger of period and settling time."""
    def with_yr(y_r: str, dt: float = 0.001):
        d = specmod.load(ROOT / "examples" / "paper.toml").to_dict()
        d["reference"] = {"y_r": y_r}
        d["codegen"]["dt"] = dt
        return specmod.from_dict(d)

    for y_r, period in (("sin(t)", 2 * np.pi), ("10 + 2*sin(3*t)", 2 * np.pi / 3),
                        ("sin(2*t) + 0.5*sin(0.5*t)", 4 * np.pi)):
        got, said = check.reference_period(with_yr(y_r), 100.0)
        assert got == pytest.approx(period, rel=2e-3) and said == f"y_r's period {got:.4g} s", (y_r, got)
    assert check.reference_period(with_yr("0.5"), 100.0) == (None, "y_r is constant")
    assert check.reference_period(with_yr("1 - exp(-t/40)"), 100.0)[0] == np.inf
    lin = check.linearize(paper_spec)
    assert check.settling_time(lin) == pytest.approx(check.SETTLE / 1.987477, rel=1e-5)
    win = check.window(paper_spec, 5.0, lin)
    assert win.duration == pytest.approx(4 * np.pi, rel=2e-3) and win.why.startswith("2 x the larger of y_r's period")
    assert check.window(paper_spec, 20.0, lin).why.startswith("the default; y_r's period 6.2")
    slow = with_yr("sin(0.01*t)")  # a period of 628 s at dt = 1 ms: beyond the 50,000-sample cap
    capped = check.window(slow, 5.0, check.linearize(slow))
    assert capped.duration == pytest.approx(50.0) and capped.why.startswith("capped at 50,000 samples; y_r varies")
    fine = with_yr("sin(0.01*t)", dt=1e-5)  # the cap, 0.5 s, is below the default: the default stays
    kept = check.window(fine, 5.0, lin)
    assert kept.duration == 5.0 and kept.why.startswith("the default: 2 x the larger of y_r's period"), kept
