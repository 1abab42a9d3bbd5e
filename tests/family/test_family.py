"""The built-in family (`cfgen build --order N`): what cfgen/family/rule.py's docstring claims about it.

Each member is compiled with the C closed-loop harness (cfgen.verify.harness: NAME_step against the
plant in double, RK4, dt = 1 ms) and run for 20 s; the shipped members (generated/order1, 3, 5,
kept in sync with the family by tests/codegen/test_codegen.py) are used as they are, the others generated.
"""

from __future__ import annotations

import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from cfgen import family, generate
from cfgen import spec as specmod
from cfgen.oracle import twins
from cfgen.plan import plan
from cfgen.verify import check, harness

ROOT = Path(__file__).resolve().parents[2]
STEPS = 20_000  # 20 s at dt = 1 ms
SHIPPED = {1, 3, 5}


def loop(n: int, tmp: Path) -> harness.Result:
    """The closed loop of member n; tail = the last 10 s."""
    folder = ROOT / "generated" / f"order{n}"
    if n not in SHIPPED:
        folder = tmp / f"order{n}"
        generate.build(family.spec(n), folder)
    return harness.run(harness.compile_loop(folder, tmp, name=f"loop{n}"), steps=STEPS, tail=0.5)


def test_member_2_is_the_papers_plant(paper_dict):
    sp = family.spec(2)
    assert [e.text for e in sp.plant.f] == paper_dict["plant"]["f"]
    assert [e.text for e in sp.plant.g] == paper_dict["plant"]["g"]
    assert sp.y_r.text == paper_dict["reference"]["y_r"]


@pytest.mark.slow
@pytest.mark.parametrize("n", list(family.TRACKS))
def test_members_in_tracks_are_bounded_and_track(tmp_path, n):
    r = loop(n, tmp_path)
    refused = sum(v for k, v in r.counts.items() if k.startswith("err"))
    assert r.bounded and r.steps == STEPS and refused == 0, r.values  # u clamped at start-up, never refused
    assert r.max_u <= family.design(n)["actuator"]["u_max"], r.values
    assert r.tail_max < 0.05, r.values  # peak |y - y_r| on [10, 20] s
    sp = family.spec(n)
    assert check.linearize(sp).stable and check.linearize_sampled(sp).stable


@pytest.mark.slow
@pytest.mark.parametrize("real", ["double", "float"])
@pytest.mark.parametrize("n", [1, *sorted(family.ROBUST)])
def test_members_track_under_every_robust_corner(tmp_path, n, real):
    """Issue #20, item 6: members 1..6 (family.ROBUST) track to 0.05 on [10, 20] s in their own C (double
    and float) with the plant integrated independently, under f x 0.5, f x 2, noise sd 1e-3 on every state
    (seeds 1..5), 1 sample of delay and x_1(0) + 0.1 started by NAME_init_at; no refused sample, |u| within
    the bound. Under the rule before family.ROBUST (DESIGN, |u| <= 6) N = 2..5 diverge here (f x 2, noise)."""
    import family_robust  # benchmarks/family_robust.py, which writes benchmarks/results/family_robust.md

    cells, peak_u = family_robust.member_cells(n, real, tmp_path)
    assert len(cells) == 10 and family_robust.tracks(cells), cells
    assert peak_u <= family.design(n)["actuator"]["u_max"], peak_u


def test_docs_robust_table_is_the_benchmarks():
    """docs/family.md's robust table is benchmarks/results/family_robust.md's (made by its command), and
    the members it says track are those of family.ROBUST (and N = 1)."""
    doc = (ROOT / "docs" / "family.md").read_text()
    copy = doc.split("<!-- robust-table: benchmarks/results/family_robust.md -->\n")[1].split("\n<!-- end -->")[0]
    made = (ROOT / "benchmarks" / "results" / "family_robust.md").read_text()
    assert copy.splitlines() == [line for line in made.splitlines() if line.startswith("|")]
    tracking = {int(row.split("|")[1]) for row in copy.splitlines()[2:] if row.rstrip().endswith("| yes |")}
    assert tracking == {1, *family.ROBUST}, tracking


@pytest.mark.slow
def test_member_7_does_not_survive_noise(tmp_path):
    """docs/family.md's admission: from N = 7 the high-order rule diverges under sensor noise sd 1e-3, every
    seed (samples refused, or diverged); so family.ROBUST_TRACKS ends at 6 (its per-step row, family.ROBUST)
    and `cfgen build --order 7` warns (family.caveat)."""
    assert family.ROBUST_TRACKS == range(1, 7) and max(family.ROBUST) == 6
    assert "diverges under sensor noise" in (family.caveat(7) or "") and family.caveat(6) is None
    import family_robust

    cells, _ = family_robust.member_cells(7, "double", tmp_path)
    assert all(cells[f"noise {k}"] in ("REF", "DIV") for k in family_robust.SEEDS), cells


@pytest.mark.slow
def test_member_9_diverges(tmp_path):
    """The docstring's admission: N >= 9 is not a working controller (refused after a few samples)."""
    assert family.TRACKS == range(1, 9) and "order-9 member does not track" in (family.caveat(9) or "")
    assert family.caveat(5) is None and "order-8 member tracks the nominal plant" in (family.caveat(8) or "")
    import family as family_benchmark  # benchmarks/family.py, which writes benchmarks/results/family.md

    r = loop(9, tmp_path)  # restarting after its refusals ([guard] restart_after, on by default): it diverges
    refused = sum(v for k, v in r.counts.items() if k.startswith("err"))
    assert refused > 0 and not r.bounded, r.values
    assert family_benchmark.bounded_cell(r, refused) == "**no**"
    # with the refusals latched (restart_after = 0) it stays bounded in the harness's sense (|x| small) with
    # nearly every sample refused: before issue #20 the table said "bounded: yes"; now "refused"
    folder = tmp_path / "latched"
    generate.build(specmod.from_dict({**family.member(9), "name": "order9",
                                      "guard": {"restart_after": 0}}), folder)
    latched = harness.run(harness.compile_loop(folder, tmp_path, name="latched9"), steps=STEPS, tail=0.5)
    refused = sum(v for k, v in latched.counts.items() if k.startswith("err"))
    assert latched.bounded and refused > STEPS // 2, latched.values
    cell = family_benchmark.bounded_cell(latched, refused)
    assert cell == f"**refused** ({refused:,} of {STEPS:,} samples)", cell


def test_the_high_order_rule_starts_from_n_7_and_keeps_the_shipped_members():
    """N <= 5 keep DESIGN with their row of ROBUST and the start at each filter's command; from N = 6 the
    rule of HIGH_ORDER (N = 6 with its per-step row of ROBUST), the estimates at their bound and the
    consistent start."""
    assert family.HIGH == 6 and sorted(family.ROBUST) == [2, 3, 4, 5, 6] and family.design(1) == family.DESIGN
    low, high = family.member(5), family.member(7)
    assert family.design(5) == family.with_changes(family.DESIGN, family.ROBUST[5])
    assert low["control"] == {**family.DESIGN["control"], "k": 2} and low["filter"] == {"beta": 30, "gamma": 0.7}
    x, xd = family.start(5)
    assert low["initial"]["z"] == [[a, b / 30.0] for a, b in zip(x, xd, strict=True)]
    assert "theta" not in low["initial"] and "xi" not in low["initial"]
    assert high["control"] == {**family.DESIGN["control"], **family.HIGH_ORDER["control"]}
    assert high["actuator"] == family.HIGH_ORDER["actuator"]
    assert high["initial"]["theta"] == [high["control"]["theta_max"]] * 7
    slow = family.slow_start(7, 200.0, 2.0)
    assert [r[1] for r in high["initial"]["z"]] == [r[1] for r in slow]  # the derivative states: slow


@pytest.mark.parametrize("n", [6, 7, 8])
def test_consistent_start_zeroes_every_compensated_error(n):
    """At t = 0 of a high-order member, by the reference: S_i = e_i - xi_i = 0 for every step, and each
    filter i + 1 sits at alpha_i plus its slow-manifold lag (z_{i+1,1} - alpha_i = that of slow_start)."""

    sp = family.spec(n)
    lay, ref = plan.layout_of(sp), twins.of(sp)
    sig = ref.evaluate(np.array(lay.initial(sp)), np.array(sp.initial.x), np.array([0.0, 1.0]))
    assert np.max(np.abs(sig["S"])) < 1e-15
    slow = family.slow_start(n, list(sp.filter.beta), list(sp.filter.gamma))  # N = 6: one per filter
    lag = [slow[i][0] - math.sin(i * math.pi / 2) for i in range(1, n)]  # z_{i+1,1} - v_{i+1}(0), trajectory
    z1 = [row[0] for row in sp.initial.z[1:]]
    assert np.allclose(np.array(z1) - sig["alpha"][: n - 1], lag, rtol=0, atol=1e-14)
    assert sp.initial.xi is not None and np.allclose(sp.initial.xi, sig["e"], rtol=0, atol=1e-15)


@pytest.mark.slow
@pytest.mark.parametrize("i", [1, 2, 3, 6])
def test_slow_start_is_the_filters_steady_state(i):
    """family.slow_start against the command filter (eq. 3) run for 2 s on its input
    v_i(t) = sin^(i-1)(t) (the exact trajectory's x_{i-1}'), from rest, by an independent ODE solver:
    its slowest mode, beta (gamma - sqrt(gamma^2 - 1)) = 54/s, forgets the start by e^-107."""
    from scipy.integrate import solve_ivp

    beta, gamma = 200.0, 2.0

    def v(t: float) -> float:
        return math.sin(t + (i - 1) * math.pi / 2)

    def rate(t, z):
        return [beta * z[1], -2 * gamma * beta * z[1] - beta * (z[0] - v(t))]

    sol = solve_ivp(rate, (-2.0, 0.0), [0.0, 0.0], method="Radau", rtol=1e-12, atol=1e-14)
    z1, z2 = family.slow_start(i, beta, gamma)[i - 1]
    assert sol.y[0, -1] == pytest.approx(z1, abs=1e-10) and sol.y[1, -1] == pytest.approx(z2, abs=1e-12)


def test_members_are_far_from_normal():
    """The docstring's why: max_t ||e^{At}|| grows with the order (stable N = 5, 7 included); the robust
    rule's slower filters at N = 4, 5 (beta 100, 30) lower it there to 9.1e2 and 9.8e3 (3.3e3, 1.2e5 before),
    and N = 6's per-step row to 9.1e3 (4.6e6 under the high-order rule)."""
    from scipy.linalg import expm

    def peak(n: int) -> float:
        step = expm(check.linearize(family.spec(n)).A * 0.01)
        E, out = step, 0.0
        for _ in range(100):
            out = max(out, float(np.linalg.norm(E, 2)))
            E = E @ step
        return out

    amp = {n: peak(n) for n in (4, 5, 6, 7)}
    assert 5e2 < amp[4] < amp[5] < amp[7] and amp[7] > 1e6 and amp[6] < 1e4, amp


@pytest.mark.parametrize("n", [1, 2, 4, 7])
def test_start_is_on_the_exact_tracking_trajectory(n):
    """x(0), x'(0) of family.start: x_1 = sin(t), x_{i+1} = x_i' - f_i (by CasADi, independently)."""
    t = ca.SX.sym("t")
    xs = [ca.sin(t)]
    f = family.plant_f(n)
    for i in range(1, n):
        fi = {"0": 0, f"2*x{i}^2": 2 * xs[i - 1] ** 2}[f[i - 1]]
        xs.append(ca.jacobian(xs[i - 1], t) - fi)
    fun = ca.Function("x", [t], [ca.vertcat(*xs), ca.jacobian(ca.vertcat(*xs), t)])
    x0, xd0 = (list(ca.DM(v).full().ravel()) for v in fun(0.0))
    assert family.start(n) == (pytest.approx(x0), pytest.approx(xd0))


@pytest.mark.slow
def test_verify_passes_member_7_within_its_own_conditioning(tmp_path):
    """The order-7 loop amplifies rounding: C and reference differ by more than the fixed 1e-9 over
    its start-up, as the reference differs from itself when x(0) moves by 1e-15. cfgen verify
    raises the tolerance to 100 times that difference, says so, and passes."""
    from cfgen.verify import verify

    folder = tmp_path / "order7"
    generate.build(family.spec(7), folder)
    report = verify.verify(folder, points=50, duration=1.0)  # the start-up: u off by 2.6e-5 within 1 s
    loop = {r.check.split(": ")[1].rstrip(" *"): r for r in report.rows if r.check.startswith("closed loop")}
    assert report.ok, report.table()
    assert loop["u"].error > verify.TOLERANCE["double"][1]  # the fixed tolerance would fail it
    assert all(r.tolerance > verify.TOLERANCE["double"][1] and r.check.endswith("*") for r in loop.values())
    assert report.footnotes and "amplifies rounding" in report.table()
    own = verify.conditioning(family.spec(7), 1.0, verify.simulate_sampled(family.spec(7), 1.0))
    assert all(loop[k].tolerance == pytest.approx(verify.CONDITION_FACTOR * own[k]) for k in own)


@pytest.mark.slow
@pytest.mark.parametrize("n, dx, restart, ok", [(3, 0.1, False, True), (8, 1e-4, False, False), (8, 0.1, True, True)])
def test_offset_start(tmp_path, n, dx, restart, ok):
    """The docstring's robustness claim: N = 1..4 track with x_1(0) off by 0.1 (the controller's start
    unchanged); a high-order member only from the start its controller was made for, which
    family.member(n, x0) makes for any x0."""
    from cfgen.spec import from_dict

    d = family.offset(n, dx, restart)
    assert d["initial"]["x"][0] == family.start(n)[0][0] + dx
    folder = tmp_path / f"order{n}"
    generate.build(from_dict(d, source="offset"), folder)
    r = harness.run(harness.compile_loop(folder, tmp_path, name="loop"), steps=STEPS, tail=0.5)
    refused = sum(v for k, v in r.counts.items() if k.startswith("err"))
    assert (r.bounded and refused == 0 and r.tail_max < 0.05) == ok, r.values


def test_slow_start_takes_a_value_per_filter():
    """family.slow_start with one beta and gamma per filter (the grids of benchmarks/family_noise.py): filter
    i's row is that of its own values; one value is the same as that value for every filter, and
    member(n) of a rule with a per-step beta starts each filter on its own slow manifold."""
    betas, gammas = [30.0, 40.0, 50.0, 60.0, 70.0, 80.0], [0.7, 1.0, 0.7, 1.0, 0.7, 1.0]
    rows = family.slow_start(6, betas, gammas)
    for i in range(6):
        assert rows[i] == family.slow_start(6, betas[i], gammas[i])[i]
    assert family.slow_start(6, [200.0] * 6, [2.0] * 6) == family.slow_start(6, 200.0, 2.0)
    rule = family.with_changes(family.design(6), {"filter": {"beta": betas, "gamma": 0.7}})
    d = family.member(6, rule=rule)
    slow = family.slow_start(6, betas, 0.7)
    assert [r[1] for r in d["initial"]["z"]] == [r[1] for r in slow]
