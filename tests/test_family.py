"""The built-in family (`cfgen build --order N`): what cfgen/family.py's docstring claims about it.

Each member is generated, compiled with the C closed-loop harness (cfgen.harness: NAME_step
against the plant in double, RK4, dt = 1 ms) and run for 20 s; the linearized claims use
cfgen.check's linearization of the continuous loop at rest.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from cfgen import check, family, generate, harness
from cfgen import spec as specmod

STEPS = 20_000  # 20 s at dt = 1 ms


def loop(d: dict[str, Any], tmp: Path, tag: str) -> harness.Result:
    """Generate, compile and run the closed loop of spec content d; tail = the last 10 s."""
    out = tmp / tag
    generate.build(specmod.from_dict(d, source=tag), out)
    return harness.run(harness.compile_loop(out, tmp, name=f"loop_{tag}"), steps=STEPS, tail=0.5)


def test_member_2_is_the_papers_example(paper_dict):
    m = family.member(2)
    for key in ("filter", "compensation", "control", "rbf", "reference"):
        assert specmod.from_dict({**paper_dict, key: m[key]}) == specmod.from_dict(paper_dict), key
    assert [e.text for e in family.spec(2).plant.f] == paper_dict["plant"]["f"]
    assert [e.text for e in family.spec(2).plant.g] == paper_dict["plant"]["g"]


@pytest.mark.parametrize("n", [1, 2, 3])
def test_members_1_to_3_are_bounded_and_track(tmp_path, n):
    r = loop(family.member(n), tmp_path, f"order{n}")
    assert r.bounded and r.steps == STEPS and r.counts["ok"] == STEPS, r.values
    assert r.tail_max < 0.2, r.values  # peak |y - y_r| on [10, 20] s
    if n == 3:  # the figures the docstring quotes (beta = 100)
        assert r.max_u == pytest.approx(116, rel=0.02) and r.tail_max == pytest.approx(0.088, rel=0.05)


def test_order_3_needs_faster_filters_than_the_papers(tmp_path):
    d = family.member(3)
    d["filter"]["beta"] = 50
    assert not loop(d, tmp_path, "o3beta50").bounded
    d["filter"]["beta"] = 200
    r = loop(d, tmp_path, "o3beta200")
    assert r.bounded and r.max_u == pytest.approx(590, rel=0.02), r.values


def test_order_4_member_is_not_a_working_controller(tmp_path):
    r = loop(family.member(4), tmp_path, "order4")
    assert not r.bounded and r.steps < 1000, r.values  # |x| past 1e6 within 1 s


def chain(n: int, beta: float, k: float) -> specmod.Spec:
    """The member's chain of integrators (f_i = 0) with the given beta and k for every step."""
    d = family.member(n)
    d["plant"]["f"] = ["0"] * n
    d["filter"]["beta"], d["control"]["k"] = beta, k
    return specmod.from_dict(d)


def test_chain_of_integrators_linearized_at_rest():
    assert not check.linearize(chain(3, 50, 5)).stable
    assert check.linearize(chain(3, 100, 5)).stable
    assert check.linearize(chain(4, 1000, 5)).stable
    assert not check.linearize(chain(4, 200, 5)).stable
    marginal = check.linearize(chain(4, 200, 20)).worst
    assert 0 < marginal.real < 0.01, marginal  # just outside: marginal
    for beta in (50, 200, 1000):
        for k in (5, 20):
            assert not check.linearize(chain(6, beta, k)).stable, (beta, k)
