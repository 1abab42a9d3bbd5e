"""`--set key=value`: values land in the spec, bad keys and values are one clear line."""

from __future__ import annotations

import subprocess
import sys

import pytest
from conftest import ROOT

from cfgen.core.errors import SpecError
from cfgen.spec import overrides

PAPER = ROOT / "examples" / "paper.toml"


def test_values_are_applied(paper_spec):
    sp = overrides.apply(paper_spec, ["k=[5,30] beta=100", "rbf.nodes=20", "control.eps=[1, 0.5]"])
    assert sp.control.k == (5.0, 30.0) and sp.filter.beta == (100.0, 100.0)
    assert sp.rbf.nodes == 20 and len(sp.rbf.centers) == 20 and sp.rbf.centers[0] == (-3.0, -3.0)
    assert sp.control.eps == (1.0, 0.5)
    assert paper_spec.control.k == (5.0, 20.0)  # the base is unchanged
    # one entry of a list; bare words are strings; later assignments win
    sp = overrides.apply(paper_spec, ["k[2]=31 integrator=rk4 y_r=0.5*sin(t)", "beta=70", "filter.beta=80"])
    assert sp.control.k == (5.0, 31.0) and sp.codegen.integrator == "rk4" and sp.y_r.text == "0.5*sin(t)"
    assert sp.filter.beta == (80.0, 80.0)
    # explicit centers replace the range (and the other way round)
    sp = overrides.apply(paper_spec, ["nodes=2 centers=[-1,1]"])
    assert sp.rbf.centers == ((-1.0, -1.0), (1.0, 1.0)) and sp.rbf.range is None
    assert overrides.apply(sp, ["range=[-2,2]"]).rbf.range == (-2.0, 2.0)
    assert overrides.apply(paper_spec, ["name=mine", 'codegen.real="float"']).name == "mine"
    assert overrides.apply(paper_spec, []) is paper_spec


def test_every_spec_key_resolves():
    table = overrides.sections()
    assert table["control"] == ("k", "eps", "sigma", "h", "theta_max") and table["reference"] == ("y_r",)
    for section, keys in table.items():
        for key in keys:
            if (section, key) != ("design", "name"):  # a bare `name` is the spec's name: design.name in full
                assert overrides.resolve(key, "w") == (section, key)  # every other key is unique today
            assert overrides.resolve(f"{section}.{key}", "w") == (section, key)


BAD = [
    ("kk=1", "--set kk=1: unknown key 'kk'"),
    ("foo.k=1", "--set foo.k=1: unknown section 'foo'"),
    ("control.beta=1", "--set control.beta=1: unknown key 'beta' in [control]"),
    ("beta", "--set beta: expected key=value"),
    ("=3", "--set =3: expected key=value"),
    ("k=", "--set k=: missing value"),
    ("k=[5", "--set k=[5: invalid value '[5'"),
    ("k=[1,2,3]", "control.k: expected one value or a list of 2, got a list of 3"),
    ("k[3]=1", "--set k[3]=1: index 3 out of range"),
    ("k[0]=1", "an index is 1-based"),
    ("nodes=0", "rbf.nodes: must be between 1 and 1000, got 0"),
    ("dt=-1", "codegen.dt: must be > 0, got -1"),
    ("y_r=x1", "reference.y_r: in 'x1' at column 1: unknown name 'x1'"),
    ("k=five", "control.k: expected a number, got 'five'"),
]


@pytest.mark.parametrize("group,message", BAD, ids=[g for g, _ in BAD])
def test_bad_assignments_are_one_clear_line(paper_spec, group, message):
    with pytest.raises(SpecError) as exc:
        overrides.apply(paper_spec, [group])
    text = str(exc.value)
    assert message in text and "\n" not in text


@pytest.mark.parametrize("command", ["simulate", "check"])
def test_cli_bad_set_exits_2_with_one_line(tmp_path, command):
    res = subprocess.run([sys.executable, "-m", "cfgen", command, str(PAPER), "--set", "k=[5,30] kk=3"],
                         capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 2, res.stdout + res.stderr
    assert res.stderr.strip() == ("cfgen: error: --set kk=3: unknown key 'kk' (use section.key; sections: "
                                  "reference, plant, filter, compensation, control, rbf, initial, codegen, "
                                  "actuator, guard, design)")
    assert not (tmp_path / "out").exists()
