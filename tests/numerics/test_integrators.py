"""cfgen.numerics.integrators: the explicit Runge-Kutta helper, and a toy integrator (Heun) added
through the interface alone, built into C and verified."""

from __future__ import annotations

import math
from fractions import Fraction

import casadi as ca
import numpy as np
import pytest

from cfgen import generate
from cfgen import spec as specmod
from cfgen.codegen import discretize
from cfgen.design import designs
from cfgen.numerics import integrators
from cfgen.numerics.integrators import RK4, ExplicitRK, Tableau, explicit_rk, rk_dt_max
from cfgen.oracle.reference import NumpyTwin
from cfgen.verify import verify
from cfgen.verify.binding import CController

HEUN = Tableau.of([[], [1]], ["1/2", "1/2"])


def test_rk4_tableau_and_helper_on_numpy_and_sx():
    assert RK4.c == (0, Fraction(1, 2), Fraction(1, 2), 1)
    assert RK4.stability == (1, 1, Fraction(1, 2), Fraction(1, 6), Fraction(1, 24))
    h = 0.1
    y = explicit_rk(lambda c, q: q, np.array([1.0]), h, RK4)
    assert y[0] == pytest.approx(1 + h + h**2 / 2 + h**3 / 6 + h**4 / 24, rel=1e-15)
    q = ca.SX.sym("q")
    sx = explicit_rk(lambda c, r: -2.0 * r, q, h, RK4)
    assert float(ca.Function("f", [q], [sx])(1.0)) == pytest.approx(float(explicit_rk(lambda c, r: -2.0 * r,
                                                                                       np.array(1.0), h, RK4)))
    assert rk_dt_max(RK4, -1 + 0j) == pytest.approx(2.785293563, rel=1e-8)
    assert rk_dt_max(integrators.EULER, -4 + 0j) == 0.5 and rk_dt_max(HEUN, -1 + 0j) == pytest.approx(2.0, rel=1e-9)


@pytest.fixture
def heun():
    yield integrators.register(ExplicitRK("heun", "Heun's method (explicit trapezoid) on the whole state", 1.1, HEUN))
    integrators.unregister("heun")


@pytest.mark.slow
def test_toy_integrator_builds_and_verifies(heun, paper_dict, tmp_path):
    paper_dict["rbf"]["nodes"] = 5
    paper_dict["codegen"] = {"integrator": "heun", "dt": 0.001}
    sp = specmod.from_dict(paper_dict)
    lim = discretize.stability_limit(designs.build_controller(sp))
    assert 0 < lim.dt_max < math.inf and lim.integrator == "heun"
    folder = tmp_path / "heun"
    generate.build(sp, folder)
    assert "(heun)" in (folder / f"{sp.name}.h").read_text()
    rep = verify.verify(folder, points=50, duration=0.2)
    assert rep.ok, rep.table()
    # the C step against Heun written out by hand on the reference's derivative
    c, ref = CController(folder, workdir=tmp_path), NumpyTwin(sp)
    states, xs, yrs, _ = verify.random_points(sp, 10)
    for s, x, y in zip(states, xs, yrs, strict=True):
        k1 = ref.derivative(s, x, y)
        k2 = ref.derivative(s + sp.codegen.dt * k1, x, y)
        want = s + sp.codegen.dt / 2 * (k1 + k2)
        _, got = c.step(s, x, y)
        assert np.max(np.abs(got - want) / np.maximum(1.0, np.abs(want))) < 1e-12
    with pytest.raises(ValueError, match="already registered"):
        integrators.register(heun)
