"""[plant.parameters] and [uncertainty] (cfgen.spec.uncertainty): read, defaults, round trip, corners, draws."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from cfgen import spec as specmod
from cfgen.design import model
from cfgen.spec import expr, uncertainty


@pytest.fixture
def maglev_dict(paper_dict):
    d = copy.deepcopy(paper_dict)
    d["plant"]["parameters"] = {"m": {"nominal": 0.1, "range": [0.08, 0.12]}, "k": {"nominal": 2.0, "sd": 0.1}}
    d["plant"]["f"] = ["k*x1^2", "x1 + cos(x2) - 9.81*m"]
    d["plant"]["g"] = ["1", "1/m"]
    return d


def test_parameters_hold_their_nominal_values_for_the_controller(maglev_dict):
    sp = specmod.from_dict(maglev_dict)
    assert [p.name for p in sp.plant.parameters] == ["m", "k"]
    assert sp.plant.f[0].names == {"x1"} and "m" not in sp.plant.g[1].names
    mdl = model.build(sp)  # the model (and so the controller and its C) sees numbers only
    import casadi as ca

    fn = ca.Function("g", [mdl.x], [mdl.g[1]])
    assert float(fn([0.3, 0.2])) == pytest.approx(10.0)
    # the user's text is kept, so the spec written back still names the parameters
    assert sp.plant.g[1].text == "1/m"
    again = specmod.from_dict(sp.to_dict())
    assert again == sp and again.to_dict()["plant"]["parameters"]["k"] == {"nominal": 2.0, "sd": 0.1}


def test_bind_replaces_names_by_numbers_and_keeps_the_text():
    e = expr.parse("a*x1 - b", {"x1", "a", "b"}, "w")
    b = expr.bind(e, {"a": 2.0, "b": -3.0})
    assert b.text == "a*x1 - b" and b.names == {"x1"}
    assert b.numpy(["x1"])(1.5) == pytest.approx(6.0)
    assert expr.bind(e, {}) is e


def test_defaults_when_the_section_is_absent(paper_dict):
    sp = specmod.from_dict(paper_dict)
    u = sp.uncertainty
    assert not u.given and u.f_scale == (0.5, 2.0) and u.delay == 1 and u.tolerance == 0.2
    # each state's scale is 1 unless the spec states it: a noise sd of 1e-3
    assert u.scale == (1.0, 1.0) and u.noise == pytest.approx((1e-3, 1e-3))
    assert "uncertainty" not in sp.to_dict()  # the defaults are not written into spec.json


def test_section_round_trips(paper_dict):
    d = copy.deepcopy(paper_dict)
    d["uncertainty"] = {"f_scale": 1.5, "noise": [0.01, 0.0], "delay": 2, "x0_offset": [0.1, 0],
                        "disturbance": ["0", "0.5*sin(3*t) + 0.1*x1"], "tolerance": 0.2}
    sp = specmod.from_dict(d)
    u = sp.uncertainty
    assert u.given and u.f_scale == (1.5, 1.5) and u.noise == (0.01, 0.0) and u.delay == 2
    assert u.disturbance is not None and u.disturbance[1].names == {"t", "x1"}
    assert specmod.from_dict(sp.to_dict()) == sp


def test_corners_cover_each_end(maglev_dict):
    maglev_dict["uncertainty"] = {"x0_offset": [0.1, 0.0], "disturbance": ["0", "sin(t)"]}
    sp = specmod.from_dict(maglev_dict)
    cs = uncertainty.corners(sp.uncertainty, sp.plant.parameters)
    labels = [c.label for c in cs]
    assert labels[0] == "nominal" and "f x 0.5" in labels and "f x 2" in labels
    assert sum(lab.startswith("noise") for lab in labels) == uncertainty.NOISE_SEEDS and "delay 1" in labels
    assert "x0 +offset" in labels and "x0 -offset" in labels and "disturbance" in labels
    assert "m = 0.08" in labels and "m = 0.12" in labels and "k = 1.7" in labels and "k = 2.3" in labels
    m_lo = next(c for c in cs if c.label == "m = 0.08")
    assert m_lo.parameters == (0.08, 2.0)
    assert len(set(labels)) == len(labels)


def test_draws_depend_on_seed_and_index_alone(maglev_dict):
    sp = specmod.from_dict(maglev_dict)
    u, ps = sp.uncertainty, sp.plant.parameters
    a = [uncertainty.draw(u, ps, 7, i) for i in range(50)]
    b = [uncertainty.draw(u, ps, 7, i) for i in reversed(range(50))][::-1]
    assert a == b
    assert uncertainty.draw(u, ps, 8, 0) != a[0]
    f = np.array([s.f_scale for s in a])
    assert f.min() >= 0.5 and f.max() <= 2.0 and f.std() > 0.2
    m = np.array([s.parameters[0] for s in a])
    assert m.min() >= 0.08 and m.max() <= 0.12
    k = np.array([s.parameters[1] for s in a])
    assert k.min() >= 1.7 and k.max() <= 2.3 and abs(k.mean() - 2.0) < 0.05
    assert {s.delay for s in a} == {0, 1}
    assert all(s.values(("m", "k"))["m"] == s.parameters[0] for s in a)
