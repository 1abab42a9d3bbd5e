"""cfgen.design.designs: the spec's [design] name, and a toy design added at test time, end to end
(generate, compile, verify against its own reference)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT

from cfgen import generate
from cfgen import spec as specmod
from cfgen.core.errors import SpecError
from cfgen.design import compensation, designs
from cfgen.oracle import twins
from cfgen.oracle.compensation import PaperTwin
from cfgen.oracle.reference import NumpyTwin
from cfgen.verify import verify
from cfgen.verify.binding import CController


class ToyPaper(compensation.Paper):
    """eq. 23 with the damping of phi_i doubled (rows 1..n)."""

    def rate(self, phi, i, fe):
        a, b, c = self.cp.a, self.cp.b, self.cp.c
        prev = phi[i - 1] if i > 0 else 0.0
        return a * phi[i + 1] + b * fe - a * prev - 2.0 * c * phi[i]


class ToyPaperTwin(PaperTwin):
    """The toy's own NumPy twin of its compensation: only its rows differ, written out here."""

    def dphi(self, phi, i, fe_i):
        r, below = self.ref, 0.0 if i == 0 else phi[i - 1]
        return r.a * (phi[i + 1] - below) + r.b * fe_i - 2.0 * r.c * phi[i]


class ToyTwin(NumpyTwin):
    """The toy design's NumPy twin: the paper's with the toy compensation."""

    def __init__(self, spec, layout=None):
        super().__init__(spec, layout)
        self.comp = ToyPaperTwin(self)


@pytest.fixture
def toy():
    v = designs.register(designs.Variant("toy", {"compensation": ToyPaper},
                                         doc="tests/design/test_designs.py"))
    twins.register("toy", ToyTwin)  # its twin in the oracle, registered apart
    yield v
    designs.unregister("toy")
    twins.unregister("toy")


def _toy_spec(paper_dict, name="toy"):
    d = paper_dict
    d["design"] = {"name": name}
    d["rbf"]["nodes"] = 5  # small and fast
    d["codegen"] = {"integrator": "rk4", "dt": 0.001}
    return specmod.from_dict(d, source="toy.toml")


def test_design_key_defaults_to_paper_and_is_left_out_of_spec_json(paper_spec, paper_dict):
    assert paper_spec.design.name == "paper" and "design" not in paper_spec.to_dict()
    sp = _toy_spec(paper_dict, "other")
    assert sp.design.name == "other" and specmod.from_dict(sp.to_dict()).design.name == "other"
    with pytest.raises(SpecError, match="design.name"):
        specmod.from_dict({**paper_spec.to_dict(), "design": {"name": 3}})


@pytest.mark.slow
def test_unknown_design_is_one_line_exit_2_and_writes_nothing(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text((ROOT / "examples" / "paper.toml").read_text() + '\n[design]\nname = "nope"\n')
    res = subprocess.run([sys.executable, "-m", "cfgen", "build", "--spec", str(p), "--out", str(tmp_path / "out")],
                         capture_output=True, text=True)
    assert res.returncode == 2
    assert res.stderr.strip() == f"cfgen: error: {p}: design.name: unknown design 'nope' (expected one of: paper)"
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_toy_design_generates_compiles_and_verifies(toy, paper_dict, tmp_path):
    sp = _toy_spec(paper_dict)
    folder = tmp_path / "toy"
    generate.build(sp, folder)
    assert '"design"' in (folder / "spec.json").read_text()
    rep = verify.verify(folder, points=50, duration=0.2)
    assert rep.ok, rep.table()
    # the C really is the toy: against the paper's reference its phi rates disagree
    c = CController(folder, workdir=tmp_path)
    paper = NumpyTwin(sp)
    states, xs, yrs, _ = verify.random_points(sp, 20)
    lay = c.layout
    diff = max(np.max(np.abs(c.derivative(s, x, y) - paper.derivative(s, x, y))[lay.slice("phi")])
               for s, x, y in zip(states, xs, yrs, strict=True))
    assert diff > 1e-3
    assert verify.pointwise(c, twins.of(sp), 20)["derivative"] < 1e-12
