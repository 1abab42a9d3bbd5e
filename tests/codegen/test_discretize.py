"""Integrators: stability limits that are real, refusal of an unstable dt, ZOH forms against the reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import STRICT_FLOAT, build, compile_c

from cfgen import generate
from cfgen.codegen import discretize
from cfgen.core.errors import SpecError
from cfgen.design import controller, model
from cfgen.verify import verify
from cfgen.verify.binding import CController


def ctrl_of(spec):
    return controller.build(model.build(spec))


def test_euler_limit_is_the_filter_formula(paper_spec):
    lim = discretize.stability_limit(ctrl_of(paper_spec), "euler")
    beta, gamma = 50.0, 2.0
    assert lim.dt_max == pytest.approx(2 / (beta * (gamma + math.sqrt(gamma**2 - 1))), rel=1e-12)  # 10.72 ms
    assert lim.block.startswith("command filter")


def test_rk4_limit_is_the_real_axis_bound(paper_spec):
    lim = discretize.stability_limit(ctrl_of(paper_spec), "rk4")
    assert lim.dt_max * abs(lim.eigenvalue) == pytest.approx(2.785293563, rel=1e-6)


def test_zoh_limits_come_from_theta_only(paper_spec):
    assert discretize.stability_limit(ctrl_of(paper_spec), "zoh-euler").dt_max == pytest.approx(2 / 0.1)
    assert discretize.stability_limit(ctrl_of(paper_spec), "zoh-rk4").block.startswith("adaptive law")


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_limit_separates_bounded_from_divergent(paper_spec, integrator):
    """Iterate the discretized linear block itself (inputs zero) just below and just above the limit."""
    c = ctrl_of(paper_spec)
    A, _ = discretize.linear_block(c)
    dt_max = discretize.stability_limit(c, integrator).dt_max
    eye = np.eye(A.shape[0])

    def growth(dt):
        H = dt * A
        M = eye + H if integrator == "euler" else \
            eye + H + H @ H / 2 + np.linalg.matrix_power(H, 3) / 6 + np.linalg.matrix_power(H, 4) / 24
        return max(abs(np.linalg.eigvals(M)))

    assert growth(0.99 * dt_max) < 1 < growth(1.01 * dt_max)


def test_unstable_dt_is_refused_with_the_limit(paper_spec):
    sp = paper_spec.with_codegen(dt=0.011)
    with pytest.raises(SpecError) as info:
        generate.generate(sp)
    msg = str(info.value)
    assert info.value.where.endswith("paper.toml: codegen.dt")
    assert info.value.message.startswith("dt = 0.011 s is beyond the stability limit 0.01072 s of euler")
    assert "zoh-euler" in msg and "allow_unstable_dt" in msg


def test_unstable_dt_can_be_allowed_with_a_warning(paper_spec):
    gen = generate.generate(paper_spec.with_codegen(dt=0.011, allow_unstable_dt=True))
    assert len(gen.warnings) == 1 and "beyond the stability limit" in gen.warnings[0]
    assert generate.generate(paper_spec.with_codegen(dt=0.011, integrator="zoh-euler")).warnings == ()


@pytest.mark.slow
@pytest.mark.parametrize("integrator,dt", [("rk4", 0.002), ("zoh-euler", 0.005), ("zoh-rk4", 0.011)])
def test_c_step_matches_reference(tmp_path, paper_spec, integrator, dt):
    sp = paper_spec.renamed("d").with_codegen(dt=dt, integrator=integrator)
    c = CController(build(sp, tmp_path), workdir=tmp_path)
    loop, ref, _ = verify.closed_loop(c, 10.0)
    assert not ref.diverged
    assert max(loop.values()) < 1e-9, loop


@pytest.mark.slow
def test_zoh_float_build_is_strict_single_precision(tmp_path, paper_spec):
    d = build(paper_spec.renamed("zf").with_codegen(real="float", integrator="zoh-rk4"), tmp_path)
    compile_c([*STRICT_FLOAT, "-c", str(d / "zf.c")], cwd=tmp_path)
    c = CController(d, workdir=tmp_path)
    loop, _, _ = verify.closed_loop(c, 5.0)
    assert max(loop.values()) < verify.TOLERANCE["float"][1], loop
