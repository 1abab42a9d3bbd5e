"""Honest verdicts (issue 8, point 1): each test here failed before the fix it names.

- `cfgen simulate --c` marks a C run diverged when its controller state leaves a bound or the
  controller refuses samples, counts refused and saturated samples, and exits 1;
- `cfgen check` warns about large tracking error and implausible u or x, and names a g_i that
  vanishes at the initial state;
- `cfgen verify` draws states from the spec's domain (not a fixed box), compares refused samples
  as statuses, fails on a non-finite reference value, and says why a closed loop fails.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import build

from cfgen import check, simulate
from cfgen import spec as specmod

BASE = """name = "{name}"
[plant]
order = 2
g = {g}
f = {f}
[reference]
y_r = "{y_r}"
[filter]
beta = 50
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
[initial]
x = {x0}
[codegen]
dt = {dt}
allow_unstable_dt = true
{extra}
"""


def toml(name: str = "v", g=("1", "1"), f=("-x1", "-x2"), y_r: str = "sin(t)", k=(5, 20), x0=(0, 0),
         dt: float = 0.001, extra: str = "") -> str:
    q = lambda seq: "[" + ", ".join(f'"{e}"' if isinstance(e, str) else repr(e) for e in seq) + "]"
    return BASE.format(name=name, g=q(g), f=q(f), y_r=y_r, k=q(k), x0=q(x0), dt=dt, extra=extra)


def spec(**kw) -> specmod.Spec:
    import tomllib

    return specmod.from_dict(tomllib.loads(toml(**kw)))


def cfgen(*args, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cfgen", *map(str, args)], capture_output=True, text=True, cwd=cwd)


# -- simulate --------------------------------------------------------------------------------

# Euler at dt = 0.03 is beyond its limit (0.0107 s) on the filters: their states grow without
# bound while u stays within the actuator limits and x small. Before the fix the C run went on
# (state to 1e244, then refused samples with u = 0) and was reported "diverged no", exit 0.
OVERFLOW = dict(name="overflow", dt=0.03, extra="[actuator]\nu_min = -10\nu_max = 10")


def test_simulate_c_marks_an_overflowing_loop_diverged_and_exits_1(tmp_path):
    p = tmp_path / "overflow.toml"
    p.write_text(toml(**OVERFLOW))
    res = cfgen("simulate", p, "--c", "--no-plots", "--duration", 2, "--out", tmp_path / "o", cwd=tmp_path)
    assert res.returncode == 1, res.stdout + res.stderr
    assert "DIVERGED: controller state > 1e+06" in res.stdout, res.stdout
    runs = json.loads((tmp_path / "o" / "metrics.json").read_text())["runs"]
    ref, c = (r["metrics"] for r in runs)
    assert not ref["diverged"] and ref["refused_samples"] is None
    assert c["diverged"] and c["saturated_samples"] > 0 and c["t_end"] < 1.0
    assert "saturated_samples" in res.stdout and "refused_samples" in res.stdout


def test_refused_samples_mark_a_c_run_diverged(tmp_path):
    """[guard] u_abs_max = 2 below the loop's |u| (3.5): the C refuses those samples (ERR_U_RANGE)."""
    sp = spec(name="urange", extra="[guard]\nu_abs_max = 2")
    m = simulate.c_run(sp, 0.6).metrics
    assert m["diverged"] and m["refused_samples"] > 0 and m["t_end"] == pytest.approx(0.6), m
    assert "refused" in m["message"] and "ERR_U_RANGE" in m["message"], m["message"]


# -- check -----------------------------------------------------------------------------------


def test_check_warns_about_large_tracking_error_and_implausible_u_and_x():
    """Both loops are stable when linearized and bounded; before the fix both were OK."""
    fast_spec = spec(name="fast", y_r="sin(20*t)")  # filters of beta = 50 lag a 20 rad/s y_r
    fast = check.check(fast_spec, 1.0)
    assert not fast.ok and not fast.unstable and "large tracking error: peak |y - y_r| = " in fast.verdict, fast.text()
    assert "above 0.2 x max |y_r| = 0.2" in fast.verdict
    assert check.simulation_problems(fast_spec, fast.sim, check.Thresholds(error_fraction=10.0)) == []
    assert check.simulation_problems(fast_spec, fast.sim, check.Thresholds(10.0, x_max=0.01)) == [
        f"implausible x: peak |x{i}| = {fast.sim['peak_abs_x'][i - 1]:.4g} above 0.01" for i in (1, 2)]
    weak_spec = spec(name="weak", g=("1", "1e-4"))  # u = 1e4 x that of g_2 = 1
    weak = check.check(weak_spec, 1.0)
    assert "implausible u: peak |u| = 3.545e+04 above 1e+04" in weak.verdict, weak.verdict
    assert check.simulation_problems(weak_spec, weak.sim, check.Thresholds(1.0, u_max=1e5)) == []
    capped = spec(name="capped", extra="[actuator]\nu_min = -0.1\nu_max = 0.1")
    assert check.Thresholds().u_bound(capped) == pytest.approx(1.0)


def test_check_names_a_gain_that_vanishes_at_the_initial_state(tmp_path):
    """Before the fix: "UNSTABLE: ... rightmost eigenvalue nan"."""
    sp = spec(name="zero_gain", g=("1", "x1 - 1"), x0=(1, 0))
    rep = check.check(sp, 0.2)
    first = "g_2 = x1 - 1 is 0 at the initial state (x1 = 1, x2 = 0): the control laws divide by g_2"
    assert rep.verdict.startswith(f"verdict: WARNING: {first}"), rep.verdict
    assert "nan" not in rep.text() and not rep.unstable
    assert check.build_warning(sp) == first
    p = tmp_path / "zero_gain.toml"
    p.write_text(toml(name="zero_gain", g=("1", "x1 - 1"), x0=(1, 0)))
    res = cfgen("build", "--spec", p, "--out", tmp_path / "zg", cwd=tmp_path)
    assert res.returncode == 0 and f"cfgen: warning: {first}" in res.stderr, res.stderr
    res = cfgen("check", p, "--max-x", 0, cwd=tmp_path)
    assert res.returncode == 2 and res.stderr.startswith("cfgen: error: --max-x: must be > 0"), res.stderr


# -- verify ----------------------------------------------------------------------------------


def test_verify_draws_points_from_the_loop_domain(tmp_path):
    """g_2 = sqrt(x1 + 1.2) is NaN for x1 < -1.2, inside the old fixed box [-1.5, 1.5]^2 (where
    the C and the reference both gave NaN: FAIL); the loop itself stays at |x1| < 0.6."""
    from cfgen import verify

    sp = spec(name="sqrtgain", g=("1", "sqrt(x1 + 1.2)"), y_r="0.5*sin(t)")
    folder = build(sp, tmp_path)
    rep = verify.verify(folder, points=200, duration=1.0)
    assert rep.ok, rep.table()
    xs = verify.random_points(sp, 200, run=verify.simulate_sampled(sp, 1.0))[1]
    assert xs[:, 0].min() > -1.0


def test_verify_fails_a_non_finite_reference_value_and_names_a_diverging_loop(tmp_path):
    from cfgen import verify
    from cfgen.binding import CController

    assert verify.compare([np.nan], [np.nan]) == np.inf and verify.compare([1.0], [1.0]) == 0.0
    c = CController(build(spec(**OVERFLOW), tmp_path), workdir=tmp_path)
    loop, ref, c_traj = verify.closed_loop(c, 1.0)
    assert ref.diverged and c_traj.diverged and all(e == np.inf for e in loop.values())
    note = verify.diagnose(ref, c_traj, loop, 1e-9)
    assert note.startswith("the loop diverges, C and reference alike (reference: controller state > 1e+06"), note
    bounded = dict(ref.__dict__, diverged=False, message="", status=ref.status * 0)
    other = verify.Trajectory(**bounded)
    assert verify.diagnose(other, c_traj, loop, 1e-9).startswith("the C disagrees with the reference"), note
