"""Designs as strategies (docs/designs.md, "A new option value"): a toy value of [design] compensation
added at test time as one class per side and three registrations (the plan's, the design stage's, the
oracle's), then generated, compiled and checked pointwise against its own NumPy twin."""

from __future__ import annotations

import inspect
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT

from cfgen import generate
from cfgen import spec as specmod
from cfgen.core.errors import SpecError
from cfgen.design import compensation as sx_compensation
from cfgen.design import designs
from cfgen.design import options as design_options
from cfgen.oracle import compensation as np_compensation
from cfgen.oracle import options as oracle_options
from cfgen.oracle import twins
from cfgen.oracle.reference import NumpyTwin
from cfgen.plan import layout, plan
from cfgen.verify import verify
from cfgen.verify.binding import CController


class ToyCompensation(sx_compensation.Paper):
    """SX: eq. 23 with the damping c of phi_i doubled in rows 1..n."""

    chain_doc = ("dphi_i  = a phi_{i+1} + b (z_{i,1} - v_i) - a phi_{i-1} - 2 c phi_i  (the toy)",
                 *sx_compensation.Paper.chain_doc[1:])

    def rate(self, phi, i, fe):
        a, b, c = self.cp.a, self.cp.b, self.cp.c
        below = phi[i - 1] if i > 0 else 0.0
        return a * phi[i + 1] + b * fe - a * below - 2.0 * c * phi[i]


class ToyCompensationTwin(np_compensation.PaperTwin):
    """NumPy, from the line above: dphi_i = a (phi_{i+1} - phi_{i-1}) + b (z_{i,1} - v_i) - 2 c phi_i."""

    def dphi(self, phi, i, fe_i):
        r = self.ref
        return r.a * (phi[i + 1] - (phi[i - 1] if i > 0 else 0.0)) + r.b * fe_i - 2.0 * r.c * phi[i]


@pytest.fixture
def toy():
    """Register the toy on both sides (and its plan: the paper's phi block), and remove it afterwards."""
    plan.register_option("compensation", "toy", plan.Choice(lambda spec: (layout.PHI,)))
    design_options.register("compensation", "toy", ToyCompensation)
    oracle_options.register("compensation", "toy", ToyCompensationTwin)
    yield
    oracle_options.unregister("compensation", "toy")
    design_options.unregister("compensation", "toy")
    plan.unregister_option("compensation", "toy")


def _toy_spec(paper_dict, value="toy"):
    """The paper's spec, small and fast (5 nodes, rk4 at 1 ms), with [design] compensation = value."""
    small = {"design": {"compensation": value}, "rbf": {**paper_dict["rbf"], "nodes": 5},
             "codegen": {"integrator": "rk4", "dt": 0.001}}
    return specmod.from_dict({**paper_dict, **small}, source="toy.toml")


def test_an_unknown_value_is_one_line_naming_the_key(paper_dict):
    with pytest.raises(SpecError) as exc:
        _toy_spec(paper_dict, "nope")
    assert exc.value.where == "toy.toml: design.compensation" and "\n" not in str(exc.value)


def test_a_value_the_plan_knows_but_a_stage_lacks_is_refused_by_that_stage(paper_dict):
    plan.register_option("compensation", "half", plan.Choice(lambda spec: (layout.PHI,)))
    try:
        sp = _toy_spec(paper_dict, "half")  # the spec accepts it now
        with pytest.raises(SpecError, match=r"design\.compensation: no SX strategy for 'half'"):
            designs.strategies_of(sp)
        with pytest.raises(SpecError, match=r"design\.compensation: no NumPy twin for 'half'"):
            NumpyTwin(sp)
    finally:
        plan.unregister_option("compensation", "half")
    with pytest.raises(SpecError):
        _toy_spec(paper_dict, "half")


def test_the_toy_is_one_class_per_side_and_its_registrations(toy):
    """Nothing of cfgen names the toy: its two classes are this file's, and cfgen only holds registrations."""
    assert Path(inspect.getsourcefile(ToyCompensation)) == Path(__file__)
    assert Path(inspect.getsourcefile(ToyCompensationTwin)) == Path(__file__)
    assert not [p for p in (ROOT / "cfgen").rglob("*.py") if '"toy"' in p.read_text()]
    assert "toy" in specmod.options.names("compensation")


@pytest.mark.slow
def test_toy_option_generates_compiles_and_agrees_with_its_twin(toy, paper_dict, tmp_path):
    sp = _toy_spec(paper_dict)
    folder = tmp_path / "toy"
    generate.build(sp, folder)
    # its equations in the C's comments are its class's (the templates name no value)
    assert " *   dphi_i  = a phi_{i+1} + b (z_{i,1} - v_i) - a phi_{i-1} - 2 c phi_i  (the toy)\n" in \
        (folder / f"{sp.name}.c").read_text()
    c = CController(folder, workdir=tmp_path)
    twin = twins.of(sp)
    assert isinstance(twin.comp, ToyCompensationTwin)
    err = verify.pointwise(c, twin, 50)
    assert max(err.values()) < 1e-12, err
    rep = verify.verify(folder, points=50, duration=0.2)
    assert rep.ok, rep.table()
    # the C really is the toy: against the paper's twin its phi rates disagree
    paper = NumpyTwin(specmod.from_dict({**sp.to_dict(), "design": {}}))
    states, xs, yrs, _ = verify.random_points(sp, 20)
    diff = max(np.max(np.abs(c.derivative(s, x, y) - paper.derivative(s, x, y))[c.layout.slice("phi")])
               for s, x, y in zip(states, xs, yrs, strict=True))
    assert diff > 1e-3


def test_cfgen_tune_searches_a_registered_value_with_its_facts(toy, paper_dict):
    """The tune stage reads the registry, not a list of names: the toy is an arm of its design search, and
    a value's facts (spec.options.Value: what it leaves unread) decide what tune freezes."""
    from cfgen.spec import options
    from cfgen.tune import space

    sp = specmod.from_dict(paper_dict)
    labels = [label for label, _ in space.design_choices(sp, keep_design=False)]
    assert "toy/filter" in labels and "toy/exact" in labels and labels[0] == "paper/filter"
    toy_spec = dict(space.design_choices(sp, False))["toy/exact"]
    assert space.unused(toy_spec) == {"filter.beta[0]", "filter.gamma[0]"}  # the toy reads a, b, c
    assert options.get("compensation", "toy").ignores == ()
