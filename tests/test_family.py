"""The built-in family (`cfgen build --order N`): what cfgen/family.py's docstring claims about it.

Each member is compiled with the C closed-loop harness (cfgen.harness: NAME_step against the
plant in double, RK4, dt = 1 ms) and run for 20 s; the shipped members (generated/order1, 3, 5,
kept in sync with the family by tests/test_shipped.py) are used as they are, the others generated.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from cfgen import check, family, generate, harness

ROOT = Path(__file__).resolve().parent.parent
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


@pytest.mark.parametrize("n", list(family.TRACKS))
def test_members_1_to_6_are_bounded_and_track(tmp_path, n):
    r = loop(n, tmp_path)
    refused = sum(v for k, v in r.counts.items() if k.startswith("err"))
    assert r.bounded and r.steps == STEPS and refused == 0, r.values  # u clamped at start-up, never refused
    assert r.max_u <= 6.0, r.values
    assert r.tail_max < 0.05, r.values  # peak |y - y_r| on [10, 20] s
    sp = family.spec(n)
    assert check.linearize(sp).stable and check.linearize_sampled(sp).stable


def test_member_7_diverges(tmp_path):
    """The docstring's admission: N >= 7 is not a working controller (refused within about 1 s)."""
    assert family.TRACKS == range(1, 7) and family.caveat(6) is None and "order-7" in (family.caveat(7) or "")
    r = loop(7, tmp_path)
    assert r.counts["err_nonfinite"] > 0 or not r.bounded, r.values
    assert not check.linearize(family.spec(7)).stable


def test_members_are_far_from_normal():
    """The docstring's why: max_t ||e^{At}|| grows about 30-fold per order (stable N = 5, 6 included)."""
    from scipy.linalg import expm

    def peak(n: int) -> float:
        step = expm(check.linearize(family.spec(n)).A * 0.01)
        E, out = step, 0.0
        for _ in range(100):
            out = max(out, float(np.linalg.norm(E, 2)))
            E = E @ step
        return out

    amp = [peak(n) for n in (4, 5, 6)]
    assert 1e3 < amp[0] < amp[1] < amp[2] and amp[2] > 1e6, amp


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
