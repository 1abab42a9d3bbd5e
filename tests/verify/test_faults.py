"""Faults at run time, in the compiled C closed loop (cfgen.verify.harness): bad values, glitches,
dropouts, a gain near zero, saturation; the [guard] plausibility limits and u bound; and the
reference's model of the guard agreeing with the C on every status.

Runs are 40 s of the paper's example (dt = 1 ms) with the fault at t = 10 s; "survived" means
bounded, no refused sample in the last 4 s and a final tracking error within twice the
fault-free run's (plus 1e-3).
"""

from __future__ import annotations

import math
import tomllib

import pytest
from conftest import ROOT, build

from cfgen import family
from cfgen import spec as specmod
from cfgen.core.errors import SpecError
from cfgen.verify import harness, verify
from cfgen.verify.binding import CController

# one worker runs the whole module: its module fixture is built once, not once per worker
pytestmark = [pytest.mark.xdist_group("faults"), pytest.mark.slow]  # slow: its module fixtures build and run C

STEPS, AT = 40_000, 10_000
LIMITS = {"x_min": -10, "x_max": [10, 20], "u_abs_max": 1e3}


def paper(name: str, **sections) -> specmod.Spec:
    with open(ROOT / "examples" / "paper.toml", "rb") as fh:
        d = tomllib.load(fh)
    d["guard"] = {}  # the example's plausibility limits off (the derived defaults, |x| <= 3000): each test sets its own
    for k, v in sections.items():
        d.setdefault(k, {}).update(v)
    d["name"] = name
    return specmod.from_dict(d)


@pytest.fixture(scope="module")
def loops(tmp_path_factory):
    work = tmp_path_factory.mktemp("faults")
    specs = {
        "plain": paper("fplain"),
        "limits": paper("flimits", guard=LIMITS),
        "unlimited": paper("funlim", guard={"x_min": -math.inf, "x_max": math.inf}),
        # g_1 = x1 + 2 vanishes at x1 = -2, out of the loop's way unless a sample puts it there
        "gain": paper("fgain", plant={"g": ["x1 + 2", "1"]}, guard={"u_abs_max": 1e3}),
        "sat": paper("fsat", actuator={"u_min": -12, "u_max": 12}),  # the start-up peak is |u| = 14.8
        "sat_tight": paper("fsat8", actuator={"u_min": -8, "u_max": 8}),
    }
    return {k: (harness.compile_loop(build(sp, work), work), sp) for k, sp in specs.items()}


def survived(r: harness.Result, nominal: harness.Result) -> bool:
    return r.bounded and r.tail_refused == 0 and r.tail_max <= 2 * nominal.tail_max + 1e-3


def run(loops, which: str, **fault) -> tuple[harness.Result, harness.Result]:
    exe = loops[which][0]
    return harness.run(exe, steps=STEPS, **fault), harness.run(exe, steps=STEPS)


@pytest.mark.slow
@pytest.mark.parametrize("value,status", [("nan", "err_input"), ("inf", "err_input"), ("-inf", "err_input")])
def test_nonfinite_sample_refused_and_survived(loops, value, status):
    r, nominal = run(loops, "plain", fault="set", at=AT, len=1, idx=1, val=value)
    assert r.counts[status] == 1 and r.refused == 1 and survived(r, nominal)


@pytest.mark.slow
def test_huge_value_passes_without_limits_and_is_refused_with_them(loops):
    r, _ = run(loops, "unlimited", fault="set", at=AT, len=1, idx=0, val=1e30)
    assert r.refused == 0 and r.max_u > 1e30  # the finding: status OK, u = 1.65e31
    for which in ("limits", "plain"):  # the spec's limits, and the default ones derived from the domain
        r, nominal = run(loops, which, fault="set", at=AT, len=1, idx=0, val=1e30)
        assert r.counts["err_input"] == 1 and r.max_u < 100 and survived(r, nominal), which


@pytest.mark.slow
@pytest.mark.parametrize("order", [1, 3])
def test_family_member_survives_1e30_by_default(tmp_path, order):
    """Issue #20, item 7: a family member gives no x limits; the defaults derived from its RBF domain
    refuse the one 1e30 sample (ERR_INPUT), where it used to pass and latch ERR_NONFINITE to the end."""
    sp = family.spec(order)
    assert sp.guard.x_min == (-3000.0,) * order and sp.guard.x_max == (3000.0,) * order
    exe = harness.compile_loop(build(sp, tmp_path), tmp_path)
    steps, at = 40_000, 10_000
    nominal = harness.run(exe, steps=steps)
    r = harness.run(exe, steps=steps, fault="set", at=at, len=1, idx=0, val=1e30)
    assert r.counts["err_input"] == 1 and r.refused == 1 and survived(r, nominal), r.values


@pytest.mark.slow
def test_a_latched_refusal_restarts_by_default(tmp_path):
    """Issue #20, item 7: order3's +3 glitch on x1 drives its compensation signals to 1e62 and every later
    sample is ERR_NONFINITE with restart_after = 0; the default restart_after (1 / min k in samples: 334)
    restarts it from the measurement and it tracks again."""
    sp = family.spec(3)
    assert sp.guard.restart_after == specmod.derived_restart_after(sp.control.k, sp.codegen.dt) == 334
    d = sp.to_dict()
    d["name"], d["guard"]["restart_after"] = "order3latch", 0
    steps, at = 40_000, 10_000
    fault = {"fault": "add", "val": 3.0, "len": 1, "idx": 0, "at": at}
    for s, restarts in ((sp, True), (specmod.from_dict(d), False)):
        exe = harness.compile_loop(build(s, tmp_path), tmp_path)
        nominal = harness.run(exe, steps=steps)
        r = harness.run(exe, steps=steps, **fault)
        assert r.counts["err_nonfinite"] > 0, r.values
        assert survived(r, nominal) == restarts and (r.tail_refused == 0) == restarts, r.values


@pytest.mark.slow
def test_arm_survives_glitch_and_dropouts_with_the_default_projection(tmp_path):
    """Issue #20, item 7: the shipped arm (no theta_max) wound its estimates up to 1e87 after a one-sample
    glitch or a 100-sample dropout and latched ERR_NONFINITE; the default projection theta_max =
    THETA_MAX_NORM bounds them and the arm tracks again."""
    with open(ROOT / "examples" / "arm.toml", "rb") as fh:
        d = tomllib.load(fh)
    assert "theta_max" not in d["control"]
    sp = specmod.from_dict(d)
    assert sp.control.theta_max == (specmod.THETA_MAX_NORM,) * 3
    exe = harness.compile_loop(build(sp, tmp_path), tmp_path)
    steps, at = 80_000, 20_000  # 40 s and 10 s at dt = 0.5 ms
    nominal = harness.run(exe, steps=steps)
    for fault in ({"fault": "add", "val": 1.5, "len": 1}, {"fault": "freeze", "len": 100},
                  {"fault": "nan", "len": 100}):
        r = harness.run(exe, steps=steps, at=at, **fault)
        assert r.counts["err_nonfinite"] == 0 and survived(r, nominal), (fault, r.values)


def test_glitch_survived(loops):
    for idx, val in ((0, 3.0), (1, 3.0), (0, -3.0)):
        r, nominal = run(loops, "plain", fault="add", at=AT, len=1, idx=idx, val=val)
        assert r.refused == 0 and survived(r, nominal), (idx, val, r.values)


@pytest.mark.parametrize("length", [1, 10, 100, 500])
def test_dropouts_survived(loops, length):
    r, nominal = run(loops, "plain", fault="nan", at=AT, len=length)
    assert r.counts["err_input"] == length and r.longest_refused == length and survived(r, nominal)
    r, nominal = run(loops, "plain", fault="freeze", at=AT, len=length)
    stale = loops["plain"][1].guard.stale_after  # [guard] stale_after (derived: 200): its K-th repeat on is refused
    assert r.counts["err_input"] == r.refused == max(0, length - stale + 1) and survived(r, nominal), r.values


def test_gain_near_zero(loops):
    """|g_1| below the floor: ERR_GAIN; just above it (|g| = 1.001e-6) u would be ~1e7: ERR_U_RANGE."""
    r, nominal = run(loops, "gain", fault="set", at=AT, len=1, idx=0, val=-2 + 5e-7)
    assert r.counts["err_gain"] == 1 and survived(r, nominal)
    r, nominal = run(loops, "gain", fault="set", at=AT, len=1, idx=0, val=-2 + 1.001e-6)
    assert r.counts["err_u_range"] == 1 and r.max_u < 1e3 and survived(r, nominal)


def test_saturation(loops):
    """Limits of +-12 clip the start-up peak (248 samples) and the loop tracks as without them;
    +-8 cannot hold f_1 = 2 x1^2 against the reference: it escapes (no anti-windup in this
    design), which the test records so that a change either way is noticed."""
    r, nominal = run(loops, "sat")
    plain = harness.run(loops["plain"][0], steps=STEPS)
    assert r.saturated > 0 and r.max_u == 12 and r.bounded and r.refused == 0
    assert r.tail_max <= plain.tail_max + 1e-4
    r, _ = run(loops, "sat_tight")
    assert r.saturated > 0 and not r.bounded


@pytest.mark.slow
def test_reference_guard_agrees_with_c(loops):
    """The reference's own model of the guard (limits, u bound, gain floor) gives the C's statuses."""
    for which in ("limits", "gain"):
        folder = loops[which][0].parent / loops[which][1].name
        c = CController(folder)
        from cfgen.oracle.reference import NumpyTwin
        assert verify.statuses(c, NumpyTwin(c.spec), 300, seed=3) == 0


def test_guard_spec_keys():
    sp = paper("g", guard=LIMITS)
    assert sp.guard.x_min == (-10.0, -10.0) and sp.guard.x_max == (10.0, 20.0) and sp.guard.u_abs_max == 1e3
    assert specmod.from_dict(sp.to_dict()) == sp


def test_default_x_limits_and_projection():
    """docs/limits.md: x limits derived from the RBF centers and x(0) when the spec gives neither x_min
    nor x_max (the spec's own win, a side it leaves out has none); -inf / inf for none;
    theta_max = THETA_MAX_NORM by default, inf for none."""
    sp = paper("g")  # rbf.range = [-3, 3], width 3, x(0) = 0
    assert sp.guard.x_min == (-3000.0, -3000.0) and sp.guard.x_max == (3000.0, 3000.0)
    assert sp.control.theta_max == (specmod.THETA_MAX_NORM,) * 2
    sp = paper("g", rbf={"range": [0, 20]}, initial={"x": [30, 0]})  # x_1: [0, 30] with x(0); x_2: [0, 20]
    assert sp.guard.x_min == (15 - 15_000.0, 10 - 10_000.0) and sp.guard.x_max == (15 + 15_000.0, 10 + 10_000.0)
    narrow = paper("g", rbf={"range": [-1, 1]})  # half-span 1 < width 3: the width counts
    assert narrow.guard.x_max == (3000.0, 3000.0)
    one = paper("g", guard={"x_max": [10, 20]})
    assert one.guard.x_min is None and one.guard.x_max == (10.0, 20.0)
    none = paper("g", guard={"x_min": -math.inf, "x_max": math.inf}, control={"theta_max": math.inf})
    assert none.guard.x_min is None and none.guard.x_max is None and none.control.theta_max is None
    assert paper("g", control={"theta_max": 7}).control.theta_max == (7.0, 7.0)
    for s in (sp, one, none):
        assert specmod.from_dict(s.to_dict()) == s
    for bad, key in (({"x_min": 5, "x_max": 1}, "guard.x_max"), ({"u_abs_max": 0}, "guard.u_abs_max"),
                     ({"x_min": [1, 2, 3]}, "guard.x_min"), ({"x_max": "a"}, "guard.x_max")):
        with pytest.raises(SpecError) as exc:
            paper("g", guard=bad)
        assert key in str(exc.value)


def test_header_documents_guard(loops):
    folder = loops["limits"][0].parent / "flimits"
    h = (folder / "flimits.h").read_text()
    assert "#define FLIMITS_ERR_U_RANGE 16u" in h and "#define FLIMITS_U_ABS_MAX 1000.0" in h
    assert "x_max = [10, 20]" in h and "#define FLIMITS_ERR_MASK 30u" in h


def test_runs_in_one_process_are_the_runs_alone(loops):
    """harness.run_many (valgrind starts once for the sanitizer runs): each group's line is the
    line of that run alone, in either order; the noise generator restarts with every run."""
    exe = loops["plain"][0]
    runs = [{"steps": 3000, "noise": 0.01}, {"steps": 2000, "fault": "add", "at": 300, "len": 3, "val": 0.5}]
    alone = [harness.run(exe, **r) for r in runs]
    assert harness.run_many(exe, runs) == alone
    assert harness.run_many(exe, runs[::-1]) == alone[::-1]
    assert alone[0].steps == 3000 and alone[1].steps == 2000 and alone[0].tail_rms != alone[1].tail_rms


@pytest.mark.slow
def test_robustness_benchmark_quick_mode():
    """benchmarks/robustness.py --quick (10^4 steps) runs and reports every example and build."""
    import subprocess
    import sys

    res = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "robustness.py"), "--quick"],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert "| paper | float | yes, " in res.stdout and "Fault scenarios:" in res.stdout
