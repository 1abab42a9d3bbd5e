"""NAME_init_at, the consistent start (docs/designs.md, "A consistent start"), and [guard] restart_after
(docs/faults.md): the C against the independent NumPy reference for every design, its guard, the
family's high-order members started from an offset state in the C loop, and a dropout that latches
without the restart and recovers with it."""

from __future__ import annotations

import copy
import math
import tomllib

import numpy as np
import pytest
from conftest import ROOT, build

from cfgen import family
from cfgen import spec as specmod
from cfgen.core import status as codes
from cfgen.core.errors import SpecError
from cfgen.core.numbers import relative_error
from cfgen.oracle import twins
from cfgen.plan import plan
from cfgen.spec import schema
from cfgen.verify import harness
from cfgen.verify.binding import CController

DESIGNS = [("paper", "filter", "norm"), ("paper", "exact", "norm"), ("standard", "filter", "norm"),
           ("standard", "exact", "norm"), ("none", "filter", "norm"), ("none", "exact", "norm"),
           ("paper", "filter", "weights")]
ERR = codes.ERR_MASK


def _order3(paper_dict: dict, comp: str, ref: str, net: str) -> specmod.Spec:
    """An order-3 plant with non-constant gains (one negative), actuator limits, non-zero [initial] theta."""
    d = copy.deepcopy(paper_dict)
    d["name"] = f"ia_{comp[:3]}_{ref[:3]}_{net[0]}"
    d["plant"] = {"order": 3, "states": ["p", "v", "w"], "g": ["-(1.5 + 0.5*sin(p))", "1 + 0.2*cos(v)", "2"],
                  "f": ["0.1*p^2", "-0.5*v", "sin(w) - p"]}
    d["reference"] = {"y_r": "0.5*sin(t) + 0.2*cos(2*t)"}
    d["control"] = {"k": [5, 8, 10], "eps": [1, 0.5, 2], "sigma": 0.1, "h": 5}
    d["rbf"] = {"nodes": 5, "width": 2, "range": [-2, 2]}
    theta = [[0.1 * (i + j) for j in range(6)] for i in range(3)] if net == "weights" else [0.5, 1.0, 2.0]
    d["initial"] = {"x": [0.1, 0, 0], "z": [[0.3, 0.1]] * 3, "theta": theta}
    d["actuator"] = {"u_min": -40.0, "u_max": 40.0}
    d["design"] = {"compensation": comp, "reference": ref, "network": net}
    return specmod.from_dict(d, source="t.toml")


@pytest.mark.slow
@pytest.mark.parametrize(("comp", "ref", "net"), DESIGNS)
def test_c_init_at_equals_the_reference_and_zeroes_the_compensated_errors(paper_dict, tmp_path, comp, ref, net):
    sp = _order3(paper_dict, comp, ref, net)
    c = CController(build(sp, tmp_path), workdir=tmp_path)
    oracle = twins.of(sp)
    rng = np.random.default_rng(7)
    for _ in range(8):
        x = rng.uniform(-1.5, 1.5, sp.n)
        r = oracle.reference_input(rng.uniform(0, 10))
        s_c, s_ref = c.init_at(x, r), oracle.init_at(x, r)
        assert c.status == oracle.status == codes.STATUS["OK"]
        assert relative_error(s_c, s_ref, per="value") < 1e-12
        sig = oracle.evaluate(s_ref, x, r)
        if comp != "none":  # the compensated errors are zero at the start
            assert np.abs(sig["S"]).max() < 1e-12
        z1 = s_ref[plan.layout_of(sp).slice("z", 0)]  # every filter at its input: y_r (filter 1), alpha_{i-1}
        inputs = ([] if ref == "exact" else [r]) + list(sig["alpha"][: sp.n - 1])
        assert np.allclose(z1, inputs, rtol=1e-12, atol=1e-12)
        assert not s_ref[plan.layout_of(sp).slice("z", 1)].any()  # z_{i,2} = 0
        theta = plan.layout_of(sp).slice("theta")
        assert np.array_equal(s_ref[theta], oracle.initial_state()[theta])  # [initial] theta, as NAME_init


def test_init_at_refuses_like_step_and_leaves_the_init_state(paper_dict, tmp_path):
    d = copy.deepcopy(paper_dict)
    d["name"], d["guard"] = "iaguard", {"x_max": [2, 5], "safe_u": "hold"}
    sp = specmod.from_dict(d)
    c = CController(build(sp, tmp_path), workdir=tmp_path)
    oracle = twins.of(sp)
    init = c.initial_state()
    for x, y_r, status in (([math.nan, 0.0], 0.1, "ERR_INPUT"), ([0.1, 0.0], math.inf, "ERR_INPUT"),
                           ([3.0, 0.0], 0.1, "ERR_INPUT"), ([0.5, 0.2], 0.1, "OK")):
        c.step(init + 1.0, [0.1, 0.1], 0.2)  # a state and u_last that init_at must replace
        s, s_ref = c.init_at(x, y_r), oracle.init_at(x, y_r)
        assert c.status == oracle.status == codes.STATUS[status]
        assert c.u_last == 0.0  # NAME_init's
        assert relative_error(s, s_ref, per="value") < 1e-12
        if status != "OK":
            assert np.array_equal(s, init)


def test_init_at_start_not_finite_is_refused(paper_dict, tmp_path):
    """A start that is not finite (g_1 = x_1 - a, at x_1 = 0: the paper's alpha_1 (g_1 + a) = ... has no solution,
    docs/designs.md) gives ERR_NONFINITE and NAME_init's state, in the C and the reference."""
    d = copy.deepcopy(paper_dict)
    d["name"], d["plant"]["g"] = "iabig", [f"x1 - {d['compensation']['a']}", "1"]
    sp = specmod.from_dict(d)
    c = CController(build(sp, tmp_path), workdir=tmp_path)
    oracle = twins.of(sp)
    x = [0.0, 0.2]
    s_c, s_ref = c.init_at(x, 0.0), oracle.init_at(x, 0.0)
    assert c.status == oracle.status == codes.STATUS["ERR_NONFINITE"]
    assert np.array_equal(s_c, c.initial_state()) and np.array_equal(s_ref, oracle.initial_state())


def _loop(c: CController, x0, seconds: float):
    """The binding's C loop (the plant by RK4 in C from NAME_plant) from init_at(x0, r(0))."""
    ref = twins.of(c.spec)
    t = np.arange(int(round(seconds / c.dt)) + 1) * c.dt
    r = np.array([ref.reference_input(tk) for tk in t]).reshape(len(t), -1)
    s0 = c.init_at(x0, r[0])
    assert c.status == 0
    X, _, _, status = c.sampled_loop(x0, s0, r, c.dt, 4, 1e6, 1e12)
    return t[: len(X)], X, status


@pytest.mark.slow
@pytest.mark.parametrize("n", [6, 8])
def test_family_member_started_by_init_at_from_an_offset_state_tracks(tmp_path, n):
    """docs/family.md: the high-order members need a start consistent with x(0); NAME_init_at gives it in C
    from x_1(0) + 0.1 (the controller built for the exact start, its [initial] not used)."""
    c = CController(build(family.spec(n), tmp_path), workdir=tmp_path)
    x0 = list(family.start(n)[0])
    x0[0] += 0.1
    t, X, status = _loop(c, x0, 20.0)
    assert len(t) == 20_001 and not (status & ERR).any()
    tail = t >= 10.0
    assert np.abs(X[tail, 0] - np.sin(t[tail])).max() < 0.05


@pytest.mark.slow
def test_family_order7_does_not_track_from_init_at(tmp_path):
    """Measured, and said in docs/family.md: N = 7 diverges from NAME_init_at's start (z_{i,2} = 0), even at
    the exact-tracking x(0); its tracking needs the trajectory's derivatives (family.member(7, x0))."""
    c = CController(build(family.spec(7), tmp_path), workdir=tmp_path)
    t, X, status = _loop(c, family.start(7)[0], 2.0)
    assert len(t) < 2001 or (status & ERR).any()


def _arm(restart: int) -> specmod.Spec:
    with open(ROOT / "examples" / "arm.toml", "rb") as fh:
        d = tomllib.load(fh)
    d["name"] = f"armr{restart}"
    d["control"]["theta_max"] = 1e9  # the estimates unbounded (the example's as written), whatever the default
    d.setdefault("guard", {})["restart_after"] = restart  # 0: off (the default is derived, on)
    return specmod.from_dict(d)


@pytest.mark.slow
def test_restart_after_recovers_a_dropout_that_latches_without_it(tmp_path):
    """arm, a NaN dropout of 500 samples at t = 10 s of 40 s (harness, C loop): without restart_after the
    controller refuses every sample after it (ERR_NONFINITE to the end); with restart_after = 100 it restarts
    at the first good sample and tracks as the fault-free run does."""
    fault = {"steps": 40_000, "fault": "nan", "at": 10_000, "len": 500}
    results = {}
    for k in (0, 100):
        exe = harness.compile_loop(build(_arm(k), tmp_path), tmp_path)
        results[k] = harness.run_many(exe, [fault, {"steps": 40_000}])
    latched, nominal = results[0]
    assert latched.tail_refused > 0 and latched.counts["err_nonfinite"] > 20_000
    restarted, nominal_k = results[100]
    assert nominal_k.values == nominal.values  # the option changes nothing while nothing is refused
    assert restarted.bounded and restarted.tail_refused == 0
    assert restarted.counts["err_input"] == 500 and restarted.counts["err_nonfinite"] == 0
    assert restarted.tail_max <= 2 * nominal.tail_max + 1e-3


def test_restart_after_c_equals_the_reference(tmp_path):
    """Step by step through a dropout of 3 samples with restart_after = 2: the same statuses, the same u and
    states (1e-12) in the C and the reference, the restart at the first good sample included."""
    with open(ROOT / "examples" / "paper.toml", "rb") as fh:
        d = tomllib.load(fh)
    d["name"], d["guard"] = "iarestart", {"restart_after": 2, "safe_u": "hold"}
    sp = specmod.from_dict(d)
    c = CController(build(sp, tmp_path), workdir=tmp_path)
    oracle = twins.of(sp)
    s_c = s_ref = oracle.initial_state()
    xs = [[0.2, 0.1], [0.3, 0.0], [math.nan, 0.0], [math.nan, 0.0], [math.nan, 0.0], [0.6, -0.4], [0.5, -0.3]]
    restarted = False
    for k, x in enumerate(xs):
        y_r = math.sin(k * sp.codegen.dt)
        u_c, s_c = c.step(s_c, x, y_r)
        u_ref, s_ref = oracle.step(s_ref, x, y_r)
        assert c.status == oracle.status and relative_error(u_c, u_ref, per="value") < 1e-12
        assert relative_error(s_c, s_ref, per="value") < 1e-12
        if k == 5:  # the first good sample after 3 refused ones: it starts from init_at's state
            u_fresh, _ = twins.of(sp).step(oracle.start(x, y_r), x, y_r)
            restarted = relative_error(u_ref, u_fresh, per="value") < 1e-12
    assert restarted


@pytest.mark.slow
@pytest.mark.parametrize("real", ["double", "float"])
def test_restart_build_is_warning_free_and_misra_clean(paper_dict, tmp_path, real):
    """The restart's counter and code under clang -Weverything (no padding: the counter is a real's size)
    and the MISRA gate; init_at itself is in every folder (its gate: tests/verify/test_misra.py)."""
    import shutil
    import subprocess

    from cfgen.verify import misra

    d = copy.deepcopy(paper_dict)
    d["name"], d["guard"], d["codegen"]["real"] = "iastrict", {"restart_after": 7}, real
    d["design"] = {"compensation": "standard", "reference": "exact"}
    folder = build(specmod.from_dict(d), tmp_path)
    assert misra.findings(folder) == []
    clang = shutil.which("clang")
    assert clang, "scripts/setup installs clang"
    for src in (folder / "iastrict.c", folder / "example" / "main.c"):
        res = subprocess.run([clang, "-std=c99", "-Weverything", "-Werror", "-fsyntax-only", f"-I{folder}", str(src)],
                             capture_output=True, text=True)
        assert res.returncode == 0, res.stderr


def test_restart_after_derived_by_default_and_checked(paper_dict):
    """Without the key: 1 / min_i k_i in samples (at least 10), written back; 0 turns it off and stays 0."""
    sp = specmod.from_dict(paper_dict)
    k, dt = min(sp.control.k), sp.codegen.dt
    assert sp.guard.restart_after == max(10, math.ceil(1 / (k * dt) - 1e-9)) > 0
    assert specmod.from_dict(sp.to_dict()).guard == sp.guard
    assert specmod.derived_restart_after((1000.0,), 1e-3) == schema.RESTART_MIN_SAMPLES
    assert specmod.derived_restart_after((5.0, 20.0), 1e-3) == 200
    d = copy.deepcopy(paper_dict)
    d["guard"] = {"restart_after": 0}
    off = specmod.from_dict(d)
    assert off.guard.restart_after == 0 and specmod.from_dict(off.to_dict()).guard.restart_after == 0
    for bad in (-1, 1.5, True, "10", 10**10):
        d = copy.deepcopy(paper_dict)
        d["guard"] = {"restart_after": bad}
        with pytest.raises(SpecError, match="guard.restart_after"):
            specmod.from_dict(d, source="t.toml")


@pytest.mark.parametrize("ref", ["filter", "exact"])
def test_readme_and_example_show_init_at_as_the_header_declares_it(paper_dict, tmp_path, ref):
    """README's C API has NAME_init_at in both forms, each the header's; example/main.c calls it."""
    import re

    d = copy.deepcopy(paper_dict)
    d["name"], d["design"] = "paper", {"reference": ref}
    folder = build(specmod.from_dict(d), tmp_path)
    header = " ".join((folder / "paper.h").read_text().split())
    api = re.search(r"## The C API\n.*?```c\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    assert api
    wanted = "const NAME_real r[NAME_NR]" if ref == "exact" else "NAME_real y_r)"
    protos = [p for p in re.findall(r"^NAME_status NAME_init_at\(.*?;", api.group(1), re.M) if wanted in p]
    assert len(protos) == 1, protos
    assert protos[0].replace("NAME_N", "PAPER_N").replace("NAME", "paper") in header
    assert "paper_init_at(&controller, x0, " in (folder / "example" / "main.c").read_text()


def offset_table(orders=range(1, 9), offsets=(0.0, 0.01, 0.1, 0.3, 1.0)) -> str:
    """docs/family.md's table: each member's C loop (20 s) from NAME_init_at at x(0) with x_1(0) + dx: the
    peak tracking error on [10, 20] s, or the sample where the loop stopped (refused or diverged)."""
    import tempfile
    from pathlib import Path

    rows = ["| N | " + " | ".join(f"x_1(0) + {dx:g}" for dx in offsets) + " |", "|---" * (len(offsets) + 1) + "|"]
    with tempfile.TemporaryDirectory() as tmp:
        for n in orders:
            c = CController(build(family.spec(n), Path(tmp)), workdir=tmp)
            cells = []
            for dx in offsets:
                x0 = list(family.start(n)[0])
                x0[0] += dx
                t, X, status = _loop(c, x0, 20.0)
                if len(t) < 20_001 or (status & ERR).any():
                    stop = len(t) - 1 if len(t) < 20_001 else int(np.flatnonzero(status & ERR)[0])
                    cells.append(f"stops at sample {stop:,}")
                else:
                    tail = t >= 10.0
                    cells.append(f"{np.abs(X[tail, 0] - np.sin(t[tail])).max():.3f}")
            rows.append(f"| {n} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


if __name__ == "__main__":  # python tests/verify/test_init_at.py: the table of docs/family.md
    print(offset_table())
