"""[guard] stale_after (docs/faults.md, "A frozen sensor"): a measurement that stays equal to the last good
one while y_r moves is refused after stale_after samples; the C against the reference step by step, the
default, a set point (a constant x with a constant y_r is never stale), and the shipped arm's 500-sample
frozen sensor, which it did not survive without the check."""

from __future__ import annotations

import math
import tomllib

import pytest
from conftest import ROOT, build

from cfgen import spec as specmod
from cfgen.core import status as codes
from cfgen.core.errors import SpecError
from cfgen.core.numbers import relative_error
from cfgen.oracle import twins
from cfgen.verify import harness
from cfgen.verify.binding import CController


def _spec(example: str, name: str, **guard) -> specmod.Spec:
    with open(ROOT / "examples" / f"{example}.toml", "rb") as fh:
        d = tomllib.load(fh)
    d["name"] = name
    d.setdefault("guard", {}).update(guard)
    return specmod.from_dict(d)


def test_stale_after_derived_by_default_and_checked():
    """Without the key: restart_after's derived value (1 / min_i k_i in samples, at least 10), not written
    back; 0 turns it off and is written; a bad value names the key."""
    sp = _spec("arm", "stale")
    assert sp.guard.stale_after == specmod.derived_restart_after(sp.control.k, sp.codegen.dt) == 200
    assert "stale_after" not in sp.to_dict()["guard"]
    off = _spec("arm", "stale", stale_after=0)
    assert off.guard.stale_after == 0 and specmod.from_dict(off.to_dict()).guard.stale_after == 0
    for bad in (-1, 1.5, "10", 10**10):
        with pytest.raises(SpecError, match="guard.stale_after"):
            _spec("arm", "stale", stale_after=bad)


def test_stale_after_c_equals_the_reference(tmp_path):
    """Step by step, stale_after = 3 and restart_after = 2 (hold): x frozen while y_r moves is good for two
    samples and refused (ERR_INPUT) from the third; with y_r still the count stays; a new x is good again and
    restarts after the refusals; a sample refused for its inputs (NaN) leaves the count. The C and the
    reference give the same statuses, u and states (1e-12)."""
    sp = _spec("paper", "stale3", stale_after=3, restart_after=2, safe_u="hold")
    c = CController(build(sp, tmp_path), workdir=tmp_path)
    oracle = twins.of(sp)
    s_c = s_ref = oracle.initial_state()
    a, b = [0.2, 0.1], [0.25, 0.05]
    # (x, y_r, refused?): a frozen at a while y_r moves; y_r held with x frozen (the count stays at 3);
    # a new x, held with y_r held (never counted), then y_r moving (1); NaN (refused for its input: the count
    # stays 1); b twice more (2, 3: refused); a new x good
    seq = [(a, 0.0, False), (a, 0.1, False), (a, 0.2, False), (a, 0.3, True), (a, 0.4, True), (a, 0.4, True),
           (b, 0.5, False), (b, 0.5, False), (b, 0.5, False), (b, 0.55, False), ([math.nan, 0.0], 0.6, True),
           (b, 0.7, False), (b, 0.8, True), ([0.3, 0.0], 1.0, False)]
    for k, (x, y_r, refused) in enumerate(seq):
        u_c, s_c = c.step(s_c, x, y_r)
        u_ref, s_ref = oracle.step(s_ref, x, y_r)
        assert c.status == oracle.status, k
        assert bool(oracle.status & codes.ERR_MASK) == refused, (k, oracle.status)
        assert relative_error(u_c, u_ref, per="value") < 1e-12 and relative_error(s_c, s_ref, per="value") < 1e-12
        if refused and not math.isnan(x[0]):
            assert oracle.status == codes.STATUS["ERR_INPUT"]


@pytest.mark.slow
def test_a_frozen_sensor_is_refused_and_the_arm_recovers(tmp_path):
    """Issue #20, item 7: the shipped arm with q, w, i frozen for 500 samples (0.25 s) at t = 10 s of 40 s:
    without the check every frozen sample passes the guard, u acts on a stale angle and the arm ends 0.5 rad
    off; with the default (stale_after = 200) the 200th repeat of the last good x and all after it (301)
    are refused (ERR_INPUT), the default restart starts it again from the measurement and it tracks as
    the fault-free run does. The nominal run is the same with and without the check (nothing is stale)."""
    steps, fault = 80_000, {"fault": "freeze", "len": 500, "at": 20_000}
    results = {}
    for name, guard in (("armstale", {}), ("armnostale", {"stale_after": 0})):
        exe = harness.compile_loop(build(_spec("arm", name, **guard), tmp_path), tmp_path)
        results[name] = harness.run_many(exe, [{"steps": steps}, {"steps": steps, **fault}])
    (nominal, checked), (nominal_off, unchecked) = results["armstale"], results["armnostale"]
    assert nominal.values == nominal_off.values
    assert unchecked.refused == 0 and unchecked.tail_max > 0.1, unchecked.values
    assert checked.counts["err_input"] == 301 and checked.tail_refused == 0, checked.values
    assert checked.tail_max <= 2 * nominal.tail_max + 1e-3
