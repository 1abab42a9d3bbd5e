"""The spec: every refused spec gives the right one-line error; the API round-trips."""

from __future__ import annotations

import json

import fuzzing
import pytest
from hypothesis import HealthCheck, given, settings

from cfgen import spec as specmod
from cfgen.core.errors import SpecError
from cfgen.design import model
from cfgen.plan import plan


def refused(d) -> str:
    with pytest.raises(SpecError) as info:
        model.build(specmod.from_dict(d))
    msg = str(info.value)
    assert "\n" not in msg
    return msg


def test_paper_example_is_the_paper(paper_spec):
    s = paper_spec
    assert s.n == 2 and s.plant.states == ("x1", "x2")
    assert [e.text for e in s.plant.f] == ["2*x1^2", "x1 + cos(x2)"]
    assert s.filter.beta == (50.0, 50.0) and s.filter.gamma == (2.0, 2.0)
    assert (s.compensation.a, s.compensation.b, s.compensation.c) == (3.0, 3.0, 5.0)
    assert s.control.k == (5.0, 20.0) and s.control.eps == (1.0, 1.0)
    assert s.control.sigma == (0.1, 0.1) and s.control.h == (20.0, 20.0)
    assert s.rbf.nodes == 30 and s.rbf.width == 3.0
    assert s.rbf.centers[0] == (-3.0, -3.0) and s.rbf.centers[-1] == (3.0, 3.0)
    assert s.initial.x == (0.0, 0.0) and s.initial.theta == (0.0, 0.0)
    assert s.codegen.dt == 0.001 and s.codegen.integrator == "euler"


def test_round_trip(paper_spec):
    assert specmod.from_dict(paper_spec.to_dict()) == paper_spec


@pytest.mark.slow
@settings(max_examples=300, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(fuzzing.valid_specs())
def test_to_dict_round_trips_every_valid_spec(d):
    """from_dict(to_dict(s)) == s, also through spec.json's JSON, and to_dict is a fixed point."""
    s = specmod.from_dict(d)
    out = s.to_dict()
    assert specmod.from_dict(out) == s
    assert specmod.from_dict(json.loads(json.dumps(out))) == s
    assert specmod.from_dict(out).to_dict() == out
    assert out["codegen"].get("max_operations") != specmod.MAX_OPERATIONS  # written only when not the default
    assert ("centers" in out["rbf"]) != ("range" in out["rbf"])


def test_defaults_are_the_dataclass_defaults(paper_dict):
    """A spec without [codegen], [actuator] and [guard] gets exactly the dataclasses' defaults (the x
    limits derived from the spec: docs/limits.md)."""
    for key in ("codegen", "actuator", "guard"):
        paper_dict.pop(key, None)
    s = specmod.from_dict(paper_dict)
    lo, hi = specmod.derived_x_limits(s.rbf, s.initial.x)
    restart = specmod.derived_restart_after(s.control.k, s.codegen.dt)  # derived too: docs/limits.md
    assert (s.codegen, s.actuator, s.guard) == (specmod.Codegen(), specmod.Actuator(),
                                                 specmod.Guard(x_min=lo, x_max=hi, restart_after=restart,
                                                               stale_after=restart))
    assert s.plant.units is None and s.plant.input_unit is None
    del paper_dict["rbf"]["range"]
    assert specmod.from_dict(paper_dict).rbf.range == specmod.DEFAULT_RANGE


def test_to_dict_leaves_out_what_the_reader_treats_as_absent(paper_dict):
    del paper_dict["guard"]
    out = specmod.from_dict(paper_dict).to_dict()
    assert out["actuator"] == {} and "source" not in out
    # derived x limits; restart_after at its value derived from k and dt (re-derived on reading), u_abs_max infinite
    assert set(out["guard"]) == {"g_floor", "safe_u", "x_min", "x_max"}
    assert "max_operations" not in out["codegen"] and "units" not in out["plant"]
    assert out["reference"] == {"y_r": "sin(t)"} and "y_r" not in out
    paper_dict["actuator"] = {"u_max": 5}
    paper_dict["guard"] = {"x_min": [-1, -2], "u_abs_max": 100}
    paper_dict["codegen"]["max_operations"] = 10**5
    out = specmod.from_dict(paper_dict).to_dict()
    assert out["actuator"] == {"u_max": 5.0}
    assert out["guard"]["x_min"] == [-1.0, -2.0] and out["guard"]["u_abs_max"] == 100.0
    assert out["codegen"]["max_operations"] == 10**5


def test_explicit_centers(paper_dict):
    paper_dict["rbf"] = {"nodes": 2, "width": 1, "centers": [0.5, [1, 2]]}
    s = specmod.from_dict(paper_dict)
    assert s.rbf.centers == ((0.5, 0.5), (1.0, 2.0))


CASES = [
    # (path to set, value, expected fragment of the error)
    ("plant.f", ["2*x1^2 + x2", "x1"],
     "plant.f[1]: f_1 = '2*x1^2 + x2' depends on x2, but strict-feedback form allows only x1"),
    ("plant.g", ["1 + x2", "1"], "plant.g[1]: g_1 = '1 + x2' depends on x2"),
    ("plant.g", ["1", "0"], "plant.g[2]: g_2 = '0' is identically zero"),
    ("plant.g", ["x1 - x1", "1"], "plant.g[1]: g_1 = 'x1 - x1' is identically zero"),
    ("plant.g", ["sin(x1)^2 + cos(x1)^2 - 1", "1"], "is identically zero"),
    ("plant.f", ["2*x1^2"], "plant.f: expected a list of 2 items (one per state), got 1 items"),
    ("control.k", [5, 20, 3], "control.k: expected one value or a list of 2, got a list of 3"),
    ("filter.beta", 0, "filter.beta: must be > 0, got 0"),
    ("filter.gamma", -1, "filter.gamma: must be > 0, got -1"),
    ("rbf.width", 0, "rbf.width: must be > 0, got 0"),
    ("codegen.dt", 0, "codegen.dt: must be > 0, got 0"),
    ("control.h", [20, -1], "control.h: must be > 0, got -1 (index 2)"),
    ("control.k", [0, 20], "control.k: must be > 0, got 0 (index 1)"),
    ("control.sigma", -0.1, "control.sigma: must be >= 0, got -0.1"),
    ("control.eps", 0, "control.eps: must be non-zero"),
    ("rbf.nodes", 0, "rbf.nodes: must be between 1 and"),
    ("plant.order", 0, "plant.order: must be between 1 and"),
    ("compensation.c", 0, "compensation.c: must be > 0"),
    ("plant.colour", "red",
     "plant.colour: unknown key (expected one of: order, states, g, f, units, input_unit, parameters, f_model)"),
    ("codegen.real", "half", "codegen.real: expected one of double, float, got 'half'"),
    ("codegen.integrator", "leapfrog", "codegen.integrator: expected one of"),
    ("name", "9lives", "name: '9lives' is not a plain C identifier"),
    ("name", "int", "is not a plain C identifier"),
    ("filter.beta", "fast", "filter.beta: expected a number, got 'fast'"),
    ("filter.beta", True, "filter.beta: expected a number, got True"),
    ("plant.states", ["x1", "x1"], "state name 'x1' appears twice"),
    ("plant.states", ["t", "x2"], "'t' is not usable as a state name"),
    ("plant.f", ["2*x1^^2", "x1"], "plant.f[1]: in '2*x1^^2' at column 6: invalid syntax"),
    ("plant.f", ["2*x1^2", "x1 + coz(x2)"], "plant.f[2]: in 'x1 + coz(x2)' at column 6: unknown function 'coz'"),
    ("plant.f", ["2*x1^2", "x1 + y"], "plant.f[2]: in 'x1 + y' at column 6: unknown name 'y'"),
    ("plant.f", ["__import__('os')", "x1"], "at column 12: character \"'\" is not allowed"),
    ("plant.f", ["__import__(x1)", "x1"], "unknown function '__import__'"),
    ("plant.f", ["x1.real", "x1"], "at column 3: attribute access ('x1.') is not allowed"),
    ("plant.f", ["np.cos(x2)", "x1"], "plant.f[1]: in 'np.cos(x2)' at column 3: attribute access"),
    ("plant.f", ["exp(1000)", "x1"], "plant.f[1]: in 'exp(1000)' at column 1: the constant 'exp(1000)' overflows"),
    ("plant.g", ["1", "sqrt(-1)"], "plant.g[2]: in 'sqrt(-1)' at column 1: the constant 'sqrt(-1)' has no real"),
    ("reference.y_r", "log(0)", "reference.y_r: in 'log(0)' at column 1: the constant 'log(0)' has no real"),
    ("name", "math", "name: 'math' is not usable as a name: math.h is a C standard header"),
    ("name", "STDIO", "stdio.h is a C standard header"),
    ("name", "string", "string.h is a C standard header"),
    ("name", "Clean", "name: 'Clean' is not usable as a name: it is a reserved CMake target name"),
    ("name", "all", "reserved CMake target name"),
    ("name", "a" * 21, "is longer than 20 characters"),
    ("name", "caf\u00e9", "is not a plain C identifier"),
    ("plant.states", ["x1", "q" * 17], "plant.states: 'qqqqqqqqqqqqqqqqq' is longer than 16 characters"),
    ("plant.states", ["x1", "\uff58"], "is not a plain C identifier"),
    ("plant.units", ["m", "m */ x /*"], "plant.units[2]: 'm */ x /*': '*/' at column 3 is not allowed"),
    ("plant.units", ["m", "a\nb"], "plant.units[2]: 'a\\nb': character U+000A at column 2 is not allowed"),
    ("plant.units", ["m", "u" * 33], "plant.units[2]: 'uuuuuuuuuuuuuuuuuuuuuuuuuuuuuuuuu' is longer than 32"),
    ("plant.units", ["m", 3], "plant.units: expected strings"),
    ("plant.input_unit", "V??/", "plant.input_unit: 'V??/': character '?' at column 2 is not allowed"),
    ("plant.input_unit", "N\\m", "plant.input_unit: 'N\\m': character '\\\\' at column 2"),
    ("plant.input_unit", 5, "plant.input_unit: expected a string, got int"),
    ("reference.y_r", "sin(x1)", "reference.y_r: in 'sin(x1)' at column 5: unknown name 'x1' (expected one of: pi, t)"),
    ("plant.g", ["1", "sin(x1, x2)"], "'sin' takes 1 argument, got 2"),
    ("initial.x", [0], "initial.x: expected one value or a list of 2, got a list of 1"),
    ("rbf.range", [3, -3], "rbf.range: expected low < high"),
]


@pytest.mark.parametrize("path,value,expected", CASES, ids=[f"{c[0]}={c[1]!r}" for c in CASES])
def test_refused(paper_dict, path, value, expected):
    keys = path.split(".")
    d = paper_dict
    for k in keys[:-1]:
        d = d[k]
    d[keys[-1]] = value
    assert expected in refused(paper_dict)


def test_missing_section(paper_dict):
    del paper_dict["filter"]
    assert "filter: missing section" in refused(paper_dict)


def test_unknown_top_level_key(paper_dict):
    paper_dict["plnat"] = {}
    assert "plnat: unknown key" in refused(paper_dict)


def test_load_names_the_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("name = 'x'\n[plant\n")
    with pytest.raises(SpecError) as info:
        specmod.load(p)
    assert str(p) in str(info.value) and "invalid TOML" in str(info.value)


def test_deep_nesting_is_an_error_not_a_crash(paper_dict):
    paper_dict["plant"]["f"] = ["(" * 1500 + "x1" + ")" * 1500, "x1"]
    msg = refused(paper_dict)
    assert msg.startswith("plant.f[1]: ") and ("nested" in msg or "invalid syntax" in msg)
    paper_dict["plant"]["f"] = ["-" * 3000 + "x1", "x1"]
    msg = refused(paper_dict)
    assert msg.startswith("plant.f[1]: ")


def test_initial_xi_belongs_to_the_standard_compensation(paper_dict):
    """[initial] xi: the standard compensation's state, read, written back and in the C's initial
    state; refused in one line with another compensation (it would be ignored)."""

    paper_dict["design"] = {"compensation": "standard"}
    paper_dict["initial"]["xi"] = [0.25, -0.5]
    sp = specmod.from_dict(paper_dict)
    assert sp.initial.xi == (0.25, -0.5)
    assert specmod.from_dict(sp.to_dict()) == sp and sp.to_dict()["initial"]["xi"] == [0.25, -0.5]
    lay = plan.layout_of(sp)
    assert list(lay.initial(sp)[lay.slice("xi")]) == [0.25, -0.5]
    paper_dict["design"] = {"compensation": "paper"}
    with pytest.raises(SpecError, match=r"initial\.xi: the compensation signals xi belong to \[design\] "
                                        r'compensation = "standard", not "paper"'):
        specmod.from_dict(paper_dict)
    del paper_dict["initial"]["xi"]
    assert "xi" not in specmod.from_dict(paper_dict).to_dict()["initial"]  # absent: left out, zeros
