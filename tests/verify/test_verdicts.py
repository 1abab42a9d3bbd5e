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
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import build

from cfgen import spec as specmod
from cfgen.app import simulate
from cfgen.oracle import twins
from cfgen.verify import check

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


@pytest.mark.slow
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


@pytest.mark.slow
def test_check_warns_about_large_tracking_error_and_implausible_u_and_x():
    """Both loops are stable when linearized and bounded; before the fix both were OK."""
    fast_spec = spec(name="fast", y_r="sin(20*t)")  # filters of beta = 50 lag a 20 rad/s y_r
    fast = check.check(fast_spec, 1.0)
    assert not fast.ok and not fast.unstable and "large tracking error: peak |y - y_r| = " in fast.verdict, fast.text()
    assert "above 0.2 x the amplitude of y_r (half its peak-to-peak) = 0.2" in fast.verdict
    assert check.simulation_problems(fast_spec, fast.sim, check.Thresholds(error_fraction=10.0)) == []
    assert check.simulation_problems(fast_spec, fast.sim, check.Thresholds(10.0, x_max=0.01)) == [
        f"implausible x: peak |x{i}| = {fast.sim['peak_abs_x'][i - 1]:.4g} above 0.01" for i in (1, 2)]
    weak_spec = spec(name="weak", g=("1", "1e-4"))  # u = 1e4 x that of g_2 = 1
    weak = check.check(weak_spec, 1.0)
    assert "implausible u: peak |u| = 3.545e+04 above 1e+04" in weak.verdict, weak.verdict
    assert check.simulation_problems(weak_spec, weak.sim, check.Thresholds(1.0, u_max=1e5)) == []
    capped = spec(name="capped", extra="[actuator]\nu_min = -0.1\nu_max = 0.1")
    assert check.Thresholds().u_bound(capped) == pytest.approx(1.0)


@pytest.mark.slow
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


@pytest.mark.slow
def test_check_judges_the_error_against_the_amplitude_of_y_r_not_its_offset():
    """y_r = 10 + 2 sin(1.5 t): the amplitude is 2, not max |y_r| = 12. Before the fix the peak error
    of 1.85 passed under 0.2 x 12 = 2.4 (verdict OK) with 93 % of the amplitude as error."""
    rep = check.check(spec(name="offset", y_r="10 + 2*sin(1.5*t)", x0=(10, 0)), 4.0)
    assert rep.sim["amplitude_y_r"] == pytest.approx(2.0, rel=1e-6) and rep.sim["peak_abs_y_r"] == pytest.approx(12)
    assert "large tracking error" in rep.verdict and "the amplitude of y_r (half its peak-to-peak) = 0.4" in rep.verdict
    assert not rep.ok and "amplitude of y_r (half its peak-to-peak): 2" in rep.text()


@pytest.mark.slow
def test_check_warns_when_many_samples_are_saturated():
    """|u| <= 2.5 against the loop's 3.5: about 1,500 of 4,001 samples clamped (1,496 with the default
    projection of the estimates); before the fix: verdict OK."""
    import re

    sp = spec(name="clamped", extra="[actuator]\nu_min = -2.5\nu_max = 2.5")
    rep = check.check(sp, 4.0)
    m = re.search(r"u saturated on ([\d,]+) of 4,001 samples \(([\d.]+) %\), above 10 %", rep.verdict)
    assert m, rep.verdict
    count = int(m.group(1).replace(",", ""))
    assert 1200 < count < 1800 and float(m.group(2)) == round(100 * count / 4001, 1)
    assert check.simulation_problems(sp, rep.sim, check.Thresholds(saturated_fraction=0.5)) == []


TANKS = """name = "tanks"
[plant]
order = 2
g = ["1", "1"]
f = ["-0.1*x1", "0.1*x1 - 0.1*x2"]
[reference]
y_r = "1 + 0.5*sin(0.05*t)"
[filter]
beta = 2
gamma = 1
[compensation]
a = 1
b = 1
c = 1
[control]
k = 0.5
eps = 1
sigma = 0.01
h = 1
[rbf]
nodes = 10
width = 2
range = [0, 3]
[initial]
x = [1, 1]
[codegen]
dt = 0.1
integrator = "zoh-euler"
"""


@pytest.mark.slow
def test_check_window_covers_a_slow_reference_and_says_so(tmp_path):
    """A two-tank-like loop whose y_r has a period of 125.7 s: before the fix check ran 5 s (a
    twenty-fifth of a period: an "amplitude" of 0.012 on the window). The window is now 2 x that
    period (the slowest loop mode settles in 35 s), and the output says why."""
    import tomllib

    sp = specmod.from_dict(tomllib.loads(TANKS))
    rep = check.check(sp)
    assert rep.duration == pytest.approx(4 * np.pi / 0.05, rel=2e-3), rep.window
    assert rep.window.why.startswith("2 x the larger of y_r's period 125.7 s and the slowest loop mode's settling")
    assert f"simulation, {rep.window.text()}, sampled loop" in rep.text()
    assert rep.sim["amplitude_y_r"] == pytest.approx(0.5, rel=1e-3)
    assert check.check(sp, 5.0).window.why == "as given"
    p = tmp_path / "tanks.toml"
    p.write_text(TANKS)
    res = cfgen("check", p, cwd=tmp_path)
    assert "simulation, 251.4 s (2 x the larger of y_r's period 125.7 s" in res.stdout, res.stdout + res.stderr


# -- verify ----------------------------------------------------------------------------------


@pytest.mark.slow
def test_verify_draws_points_from_the_loop_domain(tmp_path):
    """g_2 = sqrt(x1 + 1.2) is NaN for x1 < -1.2, inside the old fixed box [-1.5, 1.5]^2 (where
    the C and the reference both gave NaN: FAIL); the loop itself stays at |x1| < 0.6."""
    from cfgen.verify import verify

    sp = spec(name="sqrtgain", g=("1", "sqrt(x1 + 1.2)"), y_r="0.5*sin(t)")
    folder = build(sp, tmp_path)
    rep = verify.verify(folder, points=200, duration=1.0)
    assert rep.ok, rep.table()
    xs = verify.random_points(sp, 200, run=verify.simulate_sampled(sp, 1.0))[1]
    assert xs[:, 0].min() > -1.0


def test_verify_fails_a_non_finite_reference_value_and_names_a_diverging_loop(tmp_path):
    from cfgen.verify import verify
    from cfgen.verify.binding import CController

    assert verify.compare([np.nan], [np.nan]) == np.inf and verify.compare([1.0], [1.0]) == 0.0
    c = CController(build(spec(**OVERFLOW), tmp_path), workdir=tmp_path)
    loop, ref, c_traj = verify.closed_loop(c, 1.0)
    assert ref.diverged and c_traj.diverged and all(e == np.inf for e in loop.values())
    note = verify.diagnose(ref, c_traj, loop, 1e-9)
    assert note.startswith("the loop diverges, C and reference alike (reference: controller state > 1e+06"), note
    bounded = dict(ref.__dict__, diverged=False, message="", status=ref.status * 0)
    other = verify.Trajectory(**bounded)
    assert verify.diagnose(other, c_traj, loop, 1e-9).startswith("the C disagrees with the reference"), note


def _judged_rows(report) -> dict[str, object]:
    return {r.check.split(" at ")[0].split(":")[-1].strip(" *+"): r for r in report.rows}


@pytest.mark.slow
def test_float_verify_passes_a_plant_whose_terms_cancel_and_names_the_simulation_only_file(tmp_path, monkeypatch):
    """A maglev-like plant, x2' = 1e5 - 1e5 x1^2 / 100 + u near x1 = 10: terms of 1e5 cancel to about
    0, which float rounds to 6e-3 of max(1, |x2'|) (fixed tolerance 1e-3). Before the fix verify
    failed the float build on it (plant 5.9e-03 FAIL) and said only FAIL; now each point is held
    to 16 x its rounding bound, and a failure of the plant alone names the simulation-only file."""
    from cfgen.verify import verify

    sp = spec(name="maglev", f=("0", "1e5 - 1e5*x1^2/100"), y_r="10 + 0.1*sin(t)", x0=(10, 0),
              extra='real = "float"')
    folder = build(sp, tmp_path)
    rep = verify.verify(folder, points=200, duration=1.0)
    rows = _judged_rows(rep)
    assert rep.ok and rep.verdict == "verdict: PASS", rep.table()
    plant = rows["plant"]
    assert plant.check.endswith(" +") and plant.files == ("maglev_plant.c",) and rows["output"].files == ("maglev.c",)
    assert plant.error <= 1e-3 < float(re.search(r"largest error (\S+), within its point's tolerance", rep.table())[1])
    assert "+ at some points the error is above 0.001 and within 16 x that point's rounding bound" in rep.table()
    monkeypatch.setattr(verify, "ROUNDING_FACTOR", 0.0)  # the fixed tolerance alone, as before the fix
    old = verify.verify(folder, points=200, duration=1.0)
    assert not old.ok and [r.check for r in old.rows if not r.ok] == ["plant at points near the loop"]
    assert old.verdict == ("verdict: FAIL (only the simulation-only maglev_plant.c; the firmware file maglev.c "
                           "agrees with the reference)"), old.table()


@pytest.mark.slow
def test_float_guard_compares_a_safe_u_as_float_holds_it(tmp_path):
    """[actuator] u_min = 0.1: the safe u is 0.1, which float holds as 0.100000001490116. Before the fix
    the guard check compared it with the double 0.1 exactly: 110 of these 200 points disagreed."""
    from cfgen.verify import verify
    from cfgen.verify.binding import CController

    sp = spec(name="safe01", extra='real = "float"\n[actuator]\nu_min = 0.1\nu_max = 10')
    c = CController(build(sp, tmp_path), workdir=tmp_path)
    assert verify.statuses(c, twins.of(sp), 200) == 0


@pytest.mark.slow
def test_float_closed_loop_is_judged_by_the_loops_own_float_conditioning(tmp_path):
    """The order-5 family member in float: its start-up amplifies rounding, so the float C puts u on
    the clamp (SATURATED) at t = 0.429 s where the reference is at 5.96 (OK), and u differs by 0.23 of
    its peak within 1 s, as the reference differs from itself (0.0057) when x(0) moves by one float
    rounding (2^-24). Before the fix: "the C disagrees with the reference" (inf); now it passes
    within 100 x that difference, and a SATURATED against OK status is judged by u. The member under the
    family's first rule (family.DESIGN, |u| <= 6, beta 200): its robust row (family.ROBUST) no longer
    amplifies rounding this much."""
    from cfgen import family
    from cfgen.verify import verify

    sp = specmod.from_dict(family.member(5, rule=family.DESIGN), source="order5").with_codegen(real="float")
    rep = verify.verify(build(sp, tmp_path), points=50, duration=1.0)
    loop = {r.check.split(": ")[1].rstrip(" *"): r for r in rep.rows if r.check.startswith("closed loop")}
    assert rep.ok, rep.table()
    assert loop["u"].error > verify.TOLERANCE["float"][1] and loop["u"].check.endswith("*")
    assert "when x(0) changes by 5.96e-08: this loop amplifies rounding" in rep.table()
    assert verify.status_disagreements(np.array([0, 1, 2, 1]), np.array([1, 0, 0, 2])).tolist() == [2, 3]
