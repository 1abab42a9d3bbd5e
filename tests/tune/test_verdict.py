"""The robust verdict names the scenarios that no controller can track within the bound on |u|."""

from __future__ import annotations

import math

import numpy as np
from conftest import ROOT

from cfgen import spec as specmod
from cfgen.tune import score


def test_the_arm_scenarios_know_what_exact_tracking_needs():
    sp = specmod.load(ROOT / "examples" / "arm.toml")
    sc = score.scenarios(sp, 20.0)
    needs = dict(zip(sc.labels, sc.needs, strict=True))
    assert 5.2 < needs["nominal"] < 5.5 and 21.3 < needs["f x 2"] < 21.9 and 1.2 < needs["f x 0.5"] < 1.4
    assert all(math.isnan(v) for k, v in needs.items() if k.startswith(("noise", "delay")))


def test_a_verdict_beyond_any_controller_says_so():
    sc = score.Scenarios(("nominal", "f x 0.5", "f x 2"), tuple(np.zeros(3) for _ in range(3)), 0.2, 0.5, True,
                         needs=(5.3, 1.3, 21.6))
    v = score.verdict(sc, True, "", [0.01, 0.01, 0.39], [0.01, 0.01, 0.2], u_bound=12.0)
    assert not v.tracks and "beyond it under f x 2" in v.text
    assert v.text.endswith("; no controller tracks f x 2 within |u| <= 12: exact tracking needs 21.6")
    unbounded = score.verdict(sc, True, "", [0.01, 0.01, 0.39], [0.01, 0.01, 0.2])
    assert "no controller" not in unbounded.text  # within reach of some controller: the design's limit
