"""cfgen.design.flat: the input of exact tracking, the least any controller needs (docs/robustness.md)."""

from __future__ import annotations

import numpy as np
from conftest import ROOT
from scipy.integrate import solve_ivp

from cfgen import family
from cfgen import spec as specmod
from cfgen.design import flat
from cfgen.oracle import twins


def test_exact_input_drives_the_independent_plant_along_y_r():
    """The arm's exact-tracking u(t), applied to the NumPy reference's plant from x(0) of the same
    trajectory, keeps x_1 on y_r (solve_ivp, tight tolerances): the recursion is right."""
    sp = specmod.load(ROOT / "examples" / "arm.toml")
    fn, ref = flat.trajectory(sp), twins.of(sp)
    x0 = np.asarray(fn(0.0)[0], dtype=float).ravel()
    u = lambda t: float(fn(t)[1])  # noqa: E731
    sol = solve_ivp(lambda t, x: ref.plant(x, u(t)), (0.0, 3.0), x0, rtol=1e-10, atol=1e-12, dense_output=True)
    t = np.linspace(0.0, 3.0, 61)
    y_r = np.array([ref.reference(tk) for tk in t])
    assert np.max(np.abs(sol.sol(t)[0] - y_r)) < 1e-6


def test_the_arm_under_f_x_2_needs_more_than_its_12_volts():
    """x2' = 15.58 x3 - 35.54 sin x1 - 0.281 x2, x3' = 40 u - 200 x3 - 36 x2, y_r = 0.5 sin t: 5.3 V nominal,
    21.6 V with every f_i doubled, beyond the 12 V supply: no controller tracks that corner."""
    sp = specmod.load(ROOT / "examples" / "arm.toml")
    nominal, doubled = flat.peak_input(sp, 10, 20), flat.peak_input(sp, 10, 20, f_scale=2.0)
    assert 5.2 < nominal < 5.5 and 21.3 < doubled < 21.9
    assert nominal < sp.actuator.u_max < doubled


def test_the_family_needs_the_same_input_at_every_order():
    """rule.py's claim: the exact-tracking input of member N stays 4.4 whatever N (the paper's last two steps)."""
    peaks = [flat.peak_input(family.spec(n), 10, 20) for n in (2, 4, 7)]
    assert all(abs(p - 4.384) < 0.01 for p in peaks), peaks
