"""Hand-made bad specs, one table: each is refused with one line naming the file and the right key.

Every case changes the paper's spec (examples/paper.toml) and names the key the error must
blame. Each is checked twice:
  - through the Python API (`spec.from_dict` with a source, then `generate.generate`):
    a SpecError, one line, `where` = "FILE: KEY";
  - through the CLI in-process (`cfgen build --spec FILE --out DIR`, from a TOML file): exit 2,
    exactly one line on stderr, "cfgen: error: FILE: KEY: ...", nothing on stdout, nothing in DIR.
"""

from __future__ import annotations

import copy
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from cfgen import generate
from cfgen import spec as specmod
from cfgen.app import cli
from cfgen.core.errors import SpecError
from cfgen.spec import limits, schema

DELETE = object()  # remove the key
NAN, INF = math.nan, math.inf
N30 = [0.1 * j for j in range(30)]  # 30 explicit centers
HUGE = [1.0] * 100_000

# (changes: {dotted path: value or DELETE}, the key the error must name)
CASES: list[tuple[dict[str, Any], str]] = [
    # -- top level and sections
    ({"bogus": 1}, "bogus"),
    ({"name": DELETE}, "name"),
    ({"name": 5}, "name"),
    ({"name": ""}, "name"),
    ({"name": "1abc"}, "name"),
    ({"name": "a b"}, "name"),
    ({"name": "int"}, "name"),
    ({"name": "x" * 41}, "name"),
    ({"name": True}, "name"),
    ({"name": ["paper"]}, "name"),
    ({"name": {"a": 1}}, "name"),
    ({"plant": DELETE}, "plant"),
    ({"plant": [1, 2]}, "plant"),
    ({"plant": "x"}, "plant"),
    ({"reference": DELETE}, "reference"),
    ({"filter": 3}, "filter"),
    ({"filter": DELETE}, "filter"),
    ({"compensation": DELETE}, "compensation"),
    ({"control": [1]}, "control"),
    ({"rbf": DELETE}, "rbf"),
    ({"codegen": []}, "codegen"),
    ({"guard": "x"}, "guard"),
    ({"actuator": 1}, "actuator"),
    ({"initial": True}, "initial"),
    # -- plant
    ({"plant.bogus": 1}, "plant.bogus"),
    ({"plant.order": DELETE}, "plant.order"),
    ({"plant.order": 0}, "plant.order"),
    ({"plant.order": 33}, "plant.order"),
    ({"plant.order": -1}, "plant.order"),
    ({"plant.order": 2.0}, "plant.order"),
    ({"plant.order": "2"}, "plant.order"),
    ({"plant.order": True}, "plant.order"),
    ({"plant.order": 10**30}, "plant.order"),
    ({"plant.order": [2]}, "plant.order"),
    ({"plant.order": 3}, "plant.states"),
    ({"plant.states": ["x1"]}, "plant.states"),
    ({"plant.states": ["x1", "x1"]}, "plant.states"),
    ({"plant.states": ["x1", "t"]}, "plant.states"),
    ({"plant.states": ["x1", "sin"]}, "plant.states"),
    ({"plant.states": ["x1", "int"]}, "plant.states"),
    ({"plant.states": ["x1", "for"]}, "plant.states"),
    ({"plant.states": ["x1", "2a"]}, "plant.states"),
    ({"plant.states": ["x1", ""]}, "plant.states"),
    ({"plant.states": ["x1", 5]}, "plant.states"),
    ({"plant.states": "x1"}, "plant.states"),
    ({"plant.states": [["x1"], ["x2"]]}, "plant.states"),
    ({"plant.states": {"a": "x1"}}, "plant.states"),
    ({"plant.g": DELETE}, "plant.g"),
    ({"plant.g": ["1"]}, "plant.g"),
    ({"plant.g": ["1", "1", "1"]}, "plant.g"),
    ({"plant.g": "1"}, "plant.g"),
    ({"plant.g": {"a": "1"}}, "plant.g"),
    ({"plant.g": [{"a": 1}, "1"]}, "plant.g[1]"),
    ({"plant.g": [True, "1"]}, "plant.g[1]"),
    ({"plant.g": [["1"], "1"]}, "plant.g[1]"),
    ({"plant.g": ["1", ""]}, "plant.g[2]"),
    ({"plant.g": ["x2", "1"]}, "plant.g[1]"),
    ({"plant.g": ["0", "1"]}, "plant.g[1]"),
    ({"plant.g": ["1", "x1 - x1"]}, "plant.g[2]"),
    # CasADi would simplify these where they have no value as written (docs/expressions.md)
    ({"plant.g": ["1", "1 + x2/x2"]}, "plant.g[2]"),
    ({"plant.g": ["1 + sin(x1)/sin(x1)", "1"]}, "plant.g[1]"),
    ({"plant.f": ["0*exp(x1)", "x1"]}, "plant.f[1]"),
    ({"plant.f": ["x1", "log(exp(x2))"]}, "plant.f[2]"),
    ({"reference.y_r": "sin(t) + t/t"}, "reference.y_r"),
    ({"plant.g": ["1", "import os"]}, "plant.g[2]"),
    ({"plant.g": ["1", "__import__('os')"]}, "plant.g[2]"),
    ({"plant.g": ["1", "y"]}, "plant.g[2]"),
    ({"plant.g": ["1", "x1.real"]}, "plant.g[2]"),
    ({"plant.f": DELETE}, "plant.f"),
    ({"plant.f": ["2*x1^2"]}, "plant.f"),
    ({"plant.f": ["2*x1^2 + x2", "x1"]}, "plant.f[1]"),
    ({"plant.f": ["x1", "sin("]}, "plant.f[2]"),
    ({"plant.f": ["x1", "x1 +"]}, "plant.f[2]"),
    ({"plant.f": ["x1", "lambda: 1"]}, "plant.f[2]"),
    ({"plant.f": ["x1", "[1, 2]"]}, "plant.f[2]"),
    ({"plant.f": ["x1", "x1 if x1 else 1"]}, "plant.f[2]"),
    ({"plant.f": ["x1", "foo(x1)"]}, "plant.f[2]"),
    ({"plant.f": ["x1", NAN]}, "plant.f[2]"),
    ({"plant.f": ["x1", "x" * 100_000]}, "plant.f[2]"),
    ({"plant.units": ["m"]}, "plant.units"),
    ({"plant.units": 5}, "plant.units"),
    ({"plant.units": ["m", 3]}, "plant.units"),
    ({"plant.input_unit": 5}, "plant.input_unit"),
    ({"plant.input_unit": ["V"]}, "plant.input_unit"),
    # [plant] f_model: checked like f (docs/designs.md)
    ({"plant.f_model": ["x1"]}, "plant.f_model"),
    ({"plant.f_model": "x1"}, "plant.f_model"),
    ({"plant.f_model": ["x1 + x2", "0"]}, "plant.f_model[1]"),
    ({"plant.f_model": ["x1", "y"]}, "plant.f_model[2]"),
    ({"plant.f_model": ["x1", "sin("]}, "plant.f_model[2]"),
    ({"plant.f_model": [True, "0"]}, "plant.f_model[1]"),
    ({"plant.f_model": ["x1", "log(x1 - x1)"]}, "plant.f_model[2]"),
    ({"plant.f_model": ["x1", "x2/x2"]}, "plant.f_model[2]"),
    ({"plant.f_model": ["0*exp(x1)", "0"]}, "plant.f_model[1]"),
    # -- reference
    ({"reference.y_r": DELETE}, "reference.y_r"),
    ({"reference.y_r": True}, "reference.y_r"),
    ({"reference.y_r": ""}, "reference.y_r"),
    ({"reference.y_r": "x1"}, "reference.y_r"),
    ({"reference.y_r": "sin("}, "reference.y_r"),
    ({"reference.y_r": ["sin(t)"]}, "reference.y_r"),
    ({"reference.bogus": "t"}, "reference.bogus"),
    # -- filter
    ({"filter.beta": DELETE}, "filter.beta"),
    ({"filter.beta": 0}, "filter.beta"),
    ({"filter.beta": -1}, "filter.beta"),
    ({"filter.beta": 1e308}, "filter.beta"),
    ({"filter.beta": 1e-308}, "filter.beta"),
    ({"filter.beta": 1e8}, "filter.beta"),
    ({"filter.beta": "50"}, "filter.beta"),
    ({"filter.beta": True}, "filter.beta"),
    ({"filter.beta": [50]}, "filter.beta"),
    ({"filter.beta": [50, 50, 50]}, "filter.beta"),
    ({"filter.beta": [[50], [50]]}, "filter.beta"),
    ({"filter.beta": {"a": 1}}, "filter.beta"),
    ({"filter.beta": NAN}, "filter.beta"),
    ({"filter.beta": INF}, "filter.beta"),
    ({"filter.beta": 10**400}, "filter.beta"),
    ({"filter.beta": [50, "x"]}, "filter.beta"),
    ({"filter.beta": HUGE}, "filter.beta"),
    ({"filter.gamma": DELETE}, "filter.gamma"),
    ({"filter.gamma": 0}, "filter.gamma"),
    ({"filter.gamma": 1e308}, "filter.gamma"),
    ({"filter.gamma": 1e-7}, "filter.gamma"),
    ({"filter.gamma": []}, "filter.gamma"),
    ({"filter.bogus": 1}, "filter.bogus"),
    # -- compensation
    ({"compensation.a": DELETE}, "compensation.a"),
    ({"compensation.a": "3"}, "compensation.a"),
    ({"compensation.a": 1e10}, "compensation.a"),
    ({"compensation.a": -1e10}, "compensation.a"),
    ({"compensation.a": True}, "compensation.a"),
    ({"compensation.b": [3]}, "compensation.b"),
    ({"compensation.b": 1e308}, "compensation.b"),
    ({"compensation.c": 0}, "compensation.c"),
    ({"compensation.c": -5}, "compensation.c"),
    ({"compensation.c": 1e308}, "compensation.c"),
    ({"compensation.c": DELETE}, "compensation.c"),
    ({"compensation.bogus": 1}, "compensation.bogus"),
    # -- control
    ({"control.k": DELETE}, "control.k"),
    ({"control.k": 0}, "control.k"),
    ({"control.k": -5}, "control.k"),
    ({"control.k": [5]}, "control.k"),
    ({"control.k": 1e10}, "control.k"),
    ({"control.k": "5"}, "control.k"),
    ({"control.k": [5, NAN]}, "control.k"),
    ({"control.eps": 0}, "control.eps"),
    ({"control.eps": [1, 0]}, "control.eps"),
    ({"control.eps": 1e308}, "control.eps"),
    ({"control.eps": 1e-10}, "control.eps"),
    ({"control.eps": -1e-10}, "control.eps"),
    ({"control.eps": -1e10}, "control.eps"),
    ({"control.sigma": -0.1}, "control.sigma"),
    ({"control.sigma": 1e10}, "control.sigma"),
    ({"control.sigma": "0.1"}, "control.sigma"),
    ({"control.h": 0}, "control.h"),
    ({"control.h": 1e308}, "control.h"),
    ({"control.h": -20}, "control.h"),
    ({"control.h": DELETE}, "control.h"),
    ({"control.bogus": 1}, "control.bogus"),
    # -- rbf
    ({"rbf.nodes": 0}, "rbf.nodes"),
    ({"rbf.nodes": 1001}, "rbf.nodes"),
    ({"rbf.nodes": 30.0}, "rbf.nodes"),
    ({"rbf.nodes": "30"}, "rbf.nodes"),
    ({"rbf.nodes": True}, "rbf.nodes"),
    ({"rbf.nodes": DELETE}, "rbf.nodes"),
    ({"rbf.nodes": -5}, "rbf.nodes"),
    ({"rbf.width": 0}, "rbf.width"),
    ({"rbf.width": -3}, "rbf.width"),
    ({"rbf.width": 1e-200}, "rbf.width"),
    ({"rbf.width": 1e308}, "rbf.width"),
    ({"rbf.width": 1e-7}, "rbf.width"),
    ({"rbf.width": 1e7}, "rbf.width"),
    ({"rbf.width": 0.001}, "rbf.width"),  # below 1/100 of the center spacing 0.207
    ({"rbf.width": DELETE}, "rbf.width"),
    ({"rbf.width": "3"}, "rbf.width"),
    ({"rbf.range": [3, -3]}, "rbf.range"),
    ({"rbf.range": [1]}, "rbf.range"),
    ({"rbf.range": [0, 0]}, "rbf.range"),
    ({"rbf.range": ["a", "b"]}, "rbf.range"),
    ({"rbf.range": 5}, "rbf.range"),
    ({"rbf.range": [-1e7, 1e7]}, "rbf.range"),
    ({"rbf.range": [-3, NAN]}, "rbf.range"),
    ({"rbf.centers": N30}, "rbf.centers"),
    ({"rbf.range": DELETE, "rbf.centers": [0.5]}, "rbf.centers"),
    ({"rbf.range": DELETE, "rbf.centers": 0.5}, "rbf.centers"),
    ({"rbf.range": DELETE, "rbf.centers": [[1, 2, 3]] + N30[1:]}, "rbf.centers[1]"),
    ({"rbf.range": DELETE, "rbf.centers": N30[:29] + [1e7]}, "rbf.centers[30]"),
    ({"rbf.range": DELETE, "rbf.centers": ["a"] + N30[1:]}, "rbf.centers[1]"),
    ({"rbf.range": DELETE, "rbf.centers": [{"x": 1}] + N30[1:]}, "rbf.centers[1]"),
    ({"rbf.bogus": 1}, "rbf.bogus"),
    # -- initial
    ({"initial.x": [0]}, "initial.x"),
    ({"initial.x": [0, 1e10]}, "initial.x"),
    ({"initial.x": "0"}, "initial.x"),
    ({"initial.x": [0, NAN]}, "initial.x"),
    ({"initial.z": [[0, 0]]}, "initial.z"),
    ({"initial.z": [[0], [0]]}, "initial.z"),
    ({"initial.z": [[0, 0], [0, "a"]]}, "initial.z"),
    ({"initial.z": 5}, "initial.z"),
    ({"initial.z": [[0, 0], [0, 1e10]]}, "initial.z"),
    ({"initial.phi": [0, 0]}, "initial.phi"),
    ({"initial.phi": 1e10}, "initial.phi"),
    ({"initial.theta": [0, 0, 0]}, "initial.theta"),
    ({"initial.theta": "a"}, "initial.theta"),
    ({"initial.bogus": 1}, "initial.bogus"),
    # -- design
    ({"design.name": "nope"}, "design.name"),
    ({"design.name": 3}, "design.name"),
    ({"design.name": ""}, "design.name"),
    ({"design.bogus": 1}, "design.bogus"),
    # -- codegen
    ({"codegen.real": "single"}, "codegen.real"),
    ({"codegen.real": 5}, "codegen.real"),
    ({"codegen.real": ["double"]}, "codegen.real"),
    ({"codegen.dt": 0}, "codegen.dt"),
    ({"codegen.dt": -1}, "codegen.dt"),
    ({"codegen.dt": 1e-320}, "codegen.dt"),
    ({"codegen.dt": 1e-8}, "codegen.dt"),
    ({"codegen.dt": 11}, "codegen.dt"),
    ({"codegen.dt": "0.001"}, "codegen.dt"),
    ({"codegen.dt": True}, "codegen.dt"),
    ({"codegen.dt": 0.011}, "codegen.dt"),  # beyond euler's stability limit 0.01072 s
    ({"codegen.integrator": "rk5"}, "codegen.integrator"),
    ({"codegen.integrator": 4}, "codegen.integrator"),
    ({"codegen.integrator": ["euler"]}, "codegen.integrator"),
    ({"codegen.allow_unstable_dt": "yes"}, "codegen.allow_unstable_dt"),
    ({"codegen.allow_unstable_dt": 1}, "codegen.allow_unstable_dt"),
    ({"codegen.max_operations": 50}, "rbf.nodes"),  # the paper's estimate is 90
    ({"codegen.max_operations": 0}, "codegen.max_operations"),
    ({"codegen.max_operations": 1.5}, "codegen.max_operations"),
    ({"codegen.max_operations": "many"}, "codegen.max_operations"),
    ({"codegen.max_operations": 10**9}, "codegen.max_operations"),  # the spec cannot lift its own budget
    ({"codegen.max_operations": 200_001}, "codegen.max_operations"),  # limits.MAX_OPERATIONS_CAP + 1
    ({"codegen.bogus": 1}, "codegen.bogus"),
    # -- actuator
    ({"actuator.u_min": 10, "actuator.u_max": 5}, "actuator.u_max"),
    ({"actuator.u_min": "x"}, "actuator.u_min"),
    ({"actuator.u_min": 1e13}, "actuator.u_min"),
    ({"actuator.u_min": NAN}, "actuator.u_min"),
    ({"actuator.u_max": [1]}, "actuator.u_max"),
    ({"actuator.u_max": -1e300}, "actuator.u_max"),
    ({"actuator.bogus": 1}, "actuator.bogus"),
    # -- guard
    ({"guard.g_floor": -1}, "guard.g_floor"),
    ({"guard.g_floor": 1e7}, "guard.g_floor"),
    ({"guard.g_floor": 1e-40}, "guard.g_floor"),
    ({"guard.g_floor": "1e-6"}, "guard.g_floor"),
    ({"guard.g_floor": True}, "guard.g_floor"),
    ({"guard.safe_u": "none"}, "guard.safe_u"),
    ({"guard.safe_u": 0}, "guard.safe_u"),
    ({"guard.bogus": 1}, "guard.bogus"),
    # -- plant parameters and the uncertainty (cfgen.spec.uncertainty)
    ({"plant.parameters": 5}, "plant.parameters"),
    ({"plant.parameters.x1": {"nominal": 1}}, "plant.parameters.x1"),
    ({"plant.parameters.sin": {"nominal": 1}}, "plant.parameters.sin"),
    ({"plant.parameters.m": {"range": [0, 1]}}, "plant.parameters.m.nominal"),
    ({"plant.parameters.m": {"nominal": 1, "range": [2, 3]}}, "plant.parameters.m.range"),
    ({"plant.parameters.m": {"nominal": 1, "range": [0]}}, "plant.parameters.m.range"),
    ({"plant.parameters.m": {"nominal": 1, "sd": -1}}, "plant.parameters.m.sd"),
    ({"plant.parameters.m": {"nominal": 1, "colour": 2}}, "plant.parameters.m.colour"),
    ({"plant.parameters.m": {"nominal": 1e10}}, "plant.parameters.m.nominal"),
    ({"plant.f": ["q*x1^2", "x1"]}, "plant.f[1]"),  # not a parameter
    ({"uncertainty": 5}, "uncertainty"),
    ({"uncertainty.bogus": 1}, "uncertainty.bogus"),
    ({"uncertainty.f_scale": [2, 1]}, "uncertainty.f_scale"),
    ({"uncertainty.f_scale": [-1, 2]}, "uncertainty.f_scale"),
    ({"uncertainty.f_scale": [1, 2, 3]}, "uncertainty.f_scale"),
    ({"uncertainty.noise": -1}, "uncertainty.noise"),
    ({"uncertainty.noise": [1, 2, 3]}, "uncertainty.noise"),
    ({"uncertainty.delay": 1.5}, "uncertainty.delay"),
    ({"uncertainty.delay": 1000}, "uncertainty.delay"),
    ({"uncertainty.x0_offset": "a"}, "uncertainty.x0_offset"),
    ({"uncertainty.disturbance": ["0"]}, "uncertainty.disturbance"),
    ({"uncertainty.disturbance": ["0", "y*t"]}, "uncertainty.disturbance[2]"),
    ({"uncertainty.tolerance": 0}, "uncertainty.tolerance"),
    ({"uncertainty.scale": [1, 0]}, "uncertainty.scale[2]"),
]


def apply(base: dict, changes: dict[str, Any]) -> dict:
    d = copy.deepcopy(base)
    for path, value in changes.items():
        *parents, last = path.split(".")
        t = d
        for p in parents:
            t = t.setdefault(p, {})
        if value is DELETE:
            t.pop(last, None)
        else:
            t[last] = value
    return d


def toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def to_toml(d: dict) -> str:
    """TOML text of a spec dict (top-level values first, then one [section] per table)."""
    lines = [f"{json.dumps(k)} = {toml_value(v)}" for k, v in d.items() if not isinstance(v, dict)]
    for k, v in d.items():
        if isinstance(v, dict):
            lines.append(f"[{json.dumps(k)}]")
            lines += [f"{json.dumps(kk)} = {toml_value(vv)}" for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


def case_id(case: tuple[dict[str, Any], str]) -> str:
    changes, _ = case
    parts = []
    for k, v in changes.items():
        r = "DELETE" if v is DELETE else (f"list{len(v)}" if isinstance(v, list) and len(v) > 5 else repr(v))
        parts.append(f"{k}={r[:24]}")
    return ",".join(parts)


def test_the_table_covers_every_section_and_100_cases():
    keys = {key.split(".")[0].split("[")[0] for _, key in CASES}
    assert set(schema._Reader.SECTIONS) <= keys
    assert len(CASES) >= 100


def test_the_unchanged_paper_spec_is_accepted_by_both_routes(paper_dict, tmp_path, capsys):
    f = tmp_path / "good.toml"
    f.write_text(to_toml(paper_dict))
    assert cli.main(["build", "--spec", str(f), "--out", str(tmp_path / "out")]) == 0
    assert (tmp_path / "out" / "paper.c").exists()


@pytest.mark.parametrize("case", CASES, ids=[case_id(c) for c in CASES])
def test_bad_spec_is_refused_in_one_line_naming_the_key(case, paper_dict, tmp_path, capsys):
    changes, key = case
    d = apply(paper_dict, changes)
    f = tmp_path / "bad.toml"
    # the Python API
    with pytest.raises(SpecError) as info:
        generate.generate(specmod.from_dict(d, source=str(f)))
    err = info.value
    assert "\n" not in str(err) and "\r" not in str(err)
    assert err.where == f"{f}: {key}", str(err)
    # the command line, from a file
    f.write_text(to_toml(d))
    out = tmp_path / "out"
    assert cli.main(["build", "--spec", str(f), "--out", str(out)]) == 2
    cap = capsys.readouterr()
    lines = cap.err.splitlines()
    assert len(lines) == 1 and cap.err.endswith("\n"), cap.err
    assert lines[0].startswith(f"cfgen: error: {f}: {key}: "), lines[0]
    assert cap.out == ""
    assert not out.exists()


def test_a_build_beyond_the_budget_is_refused_naming_the_keys(tmp_path, capsys):
    """Order 32 with 1,000 nodes and rk4 (the audit's 243 s, 742 MB build) is refused at once."""
    from cfgen import family

    d = family.spec(32).to_dict()
    d["rbf"]["nodes"] = 1000
    d["codegen"]["integrator"] = "rk4"
    f = tmp_path / "big.toml"
    f.write_text(to_toml(d))
    assert cli.main(["build", "--spec", str(f), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"cfgen: error: {f}: rbf.nodes: ")
    for word in ("plant.order", "rbf.nodes", "codegen.integrator", "633,600", f"{specmod.MAX_OPERATIONS:,}",
                 "max_operations"):
        assert word in err
    assert not (tmp_path / "out").exists()
    # the spec can raise its budget up to limits.MAX_OPERATIONS_CAP only: this one stays beyond it
    cap = limits.MAX_OPERATIONS_CAP
    d["codegen"]["max_operations"] = cap
    with pytest.raises(SpecError, match=f"budget of {cap:,}"):
        specmod.from_dict(d)
    d["rbf"]["nodes"] = 300  # 32*300*33/2 x 1.2 = 190,080: within the raised budget (validated only)
    assert specmod.from_dict(d).codegen.max_operations == cap
    assert specmod.from_dict(specmod.from_dict(d).to_dict()) == specmod.from_dict(d)


def test_every_range_is_stated_and_its_ends_are_accepted(paper_dict):
    """Each RANGES entry: both ends accepted by spec.from_dict, just outside refused naming the key."""
    for key, rg in specmod.RANGES.items():
        section, name = key.split(".")
        for v, ok in ((rg.lo, True), (rg.hi, True), (rg.hi * 1.5 if rg.hi > 0 else rg.hi / 1.5 + 1, False)):
            d = copy.deepcopy(paper_dict)
            if key == "rbf.centers":
                d["rbf"].pop("range")
                d["rbf"].update(nodes=1, centers=[v])
            elif key == "rbf.range":
                d["rbf"]["range"] = [min(v, 0.0) - 1.0, v] if v > 0 else [v, v + 1.0]
                d["rbf"]["width"] = 1e6 if ok else 3
            elif key == "initial.z":
                d["initial"]["z"] = [[v, 0], [0, 0]]
            elif key == "rbf.width":
                d["rbf"].update(nodes=1, width=v)
            elif key.startswith(("actuator.", "guard.x_")):
                d[section] = {name: v}
            elif key == "plant.parameters":
                lo, hi = min(v, 0.0), max(v, 0.0)
                d["plant"]["parameters"] = {"m": {"nominal": v, "range": [lo, hi]}}
            elif key == "uncertainty.f_scale":
                d["uncertainty"] = {"f_scale": [v, v]}
            else:
                d.setdefault(section, {})[name] = v
            if ok:
                specmod.from_dict(d)
            else:
                with pytest.raises(SpecError) as info:
                    specmod.from_dict(d, source="r.toml")
                assert info.value.where in (f"r.toml: {key}", f"r.toml: {key}[1]") or (
                    key == "plant.parameters" and info.value.where == "r.toml: plant.parameters.m.nominal"), \
                    (key, v, str(info.value))


def test_the_ranges_are_documented():
    """docs/limits.md has one row per RANGES entry, with its bounds."""
    from conftest import ROOT

    doc = (ROOT / "docs" / "limits.md").read_text()
    for key, rg in specmod.RANGES.items():
        lo = "0" if rg.lo == 0 else f"{rg.lo:g}"
        assert f"| `{key}` | {lo} | {rg.hi:g} |" in doc, key
    assert f"**{specmod.MAX_OPERATIONS:,}**" in doc
    for integ, cost in specmod.INTEGRATOR_COST.items():
        assert f"{integ} {cost:g}" in doc


def test_a_compiler_that_does_not_finish_ends_verify_in_one_line(tmp_path, capsys, monkeypatch):
    """Every compiler call of verify has a timeout (toolchain.COMPILE_TIMEOUT): past it, one line, exit 2,
    and no compiler left running. The real compiler runs; only the timeout is made shorter than it needs."""
    from conftest import ROOT

    from cfgen.core import toolchain

    monkeypatch.setattr(toolchain, "COMPILE_TIMEOUT", 0.01)
    monkeypatch.setenv(toolchain.CACHE_ENV, str(tmp_path / "libs"))  # an empty cache: the library is compiled
    assert cli.main(["verify", str(ROOT / "generated" / "paper"), "--points", "1", "--duration", "0.01"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"cfgen: error: {ROOT / 'generated' / 'paper'}: ")
    assert "did not finish within 0.01 s" in err


# ---------------------------------------------------------------- issue #18: hostile input (appended)

def _refused_in_one_line(capsys, argv: list[str]) -> str:
    assert cli.main(argv) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and cap.err.count("\n") == 1 and cap.err.startswith("cfgen: error: "), cap.err[:300]
    return cap.err


@pytest.mark.parametrize("depth", [17, 600, 100_000])
def test_deeply_nested_toml_is_refused_in_one_line(depth, paper_dict, tmp_path, capsys):
    """600 nested brackets were a RecursionError (an internal error) in a file and in --set."""
    from conftest import ROOT

    f = tmp_path / "deep.toml"
    f.write_text(to_toml(paper_dict).replace('"nodes" = 30', '"nodes" = ' + "[" * depth + "]" * depth))
    err = _refused_in_one_line(capsys, ["build", "--spec", str(f), "--out", str(tmp_path / "out")])
    assert err.startswith(f"cfgen: error: {f}: line ") and "nested deeper than 16 levels" in err, err
    nested = "[" * depth + "1" + "]" * depth
    err = _refused_in_one_line(capsys, ["check", str(ROOT / "examples" / "paper.toml"), "--set", f"nodes={nested}"])
    assert "nested deeper than 16 levels" in err and len(err) < 400, err
    assert not (tmp_path / "out").exists()


def test_nesting_in_strings_and_comments_and_up_to_the_limit_is_accepted(paper_dict, tmp_path, capsys):
    d = apply(paper_dict, {"plant.units": ["[[[[[[[[[[[[[[[[[[[[", "{{{{{{{{{{{{{{{{{{{{"]})
    f = tmp_path / "ok.toml"
    f.write_text("# " + "[" * 40 + "\n" + to_toml(d).replace("[rbf]", "[rbf]\n# " + "{" * 40))
    with pytest.raises(SpecError, match="plant.units"):  # the units' characters, not their nesting
        specmod.load(f)
    from cfgen.core import text

    assert text.check_nesting("v = " + "[" * 16 + "]" * 16, "w")


def test_a_100_kb_key_is_refused_in_a_bounded_line(paper_dict, tmp_path, capsys):
    from cfgen.core.errors import MESSAGE_MAX, WHERE_MAX

    f = tmp_path / "big.toml"
    f.write_text(to_toml(apply(paper_dict, {"rbf." + "n" * 100_000: 1})))
    err = _refused_in_one_line(capsys, ["build", "--spec", str(f), "--out", str(tmp_path / "out")])
    assert err.startswith(f"cfgen: error: {f}: rbf.nnnn") and "...nnnn" in err, err[:300]
    assert len(err) <= len("cfgen: error: : \n") + WHERE_MAX + MESSAGE_MAX and "unknown key" in err


# ------------------------------------------------ issue #18: simulate, a loop that cannot start (appended)

# Specs the checks accept whose continuous-time closed loop cannot leave t = 0: `cfgen simulate`
# refuses them with one line naming the file and key, exit status 2, nothing written.
SIMULATE_CASES: list[tuple[dict[str, Any], str, str]] = [
    ({"plant.g": ["1e-20", "1"]}, "plant.g[1]", "the solver failed before its first step"),  # too stiff
    ({"plant.g": ["1e-7*x1", "1"]}, "plant.g[1]", "its derivative is not finite"),  # g_1(x(0)) = 0
]


@pytest.mark.parametrize("case", SIMULATE_CASES, ids=[case_id(c[:2]) for c in SIMULATE_CASES])
def test_a_loop_that_cannot_start_is_refused_by_simulate_in_one_line(case, paper_dict, tmp_path, capsys):
    changes, key, why = case
    f = tmp_path / "bad.toml"
    f.write_text(to_toml(apply(paper_dict, changes)))
    out = tmp_path / "out"
    assert cli.main(["simulate", str(f), "--duration", "1", "--out", str(out)]) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and cap.err.count("\n") == 1, cap.err
    assert cap.err.startswith(f"cfgen: error: {f}: {key}: ") and why in cap.err, cap.err
    assert not out.exists()


@pytest.mark.parametrize("name", ["paper_plant", "paper_sim", "Paper_SIM", "order2_example"])
def test_a_name_that_would_collide_with_a_neighbours_files_is_refused(name, paper_dict, tmp_path, capsys):
    """`paper_plant` beside `paper` collided: the CMake target paper_plant, paper_plant.h, PAPER_PLANT_H."""
    f = tmp_path / "bad.toml"
    f.write_text(to_toml(apply(paper_dict, {"name": name})))
    err = _refused_in_one_line(capsys, ["build", "--spec", str(f), "--out", str(tmp_path / "out")])
    assert err.startswith(f"cfgen: error: {f}: name: '{name}' is not usable as a name: it ends in _"), err
    assert "beside a controller" in err and not (tmp_path / "out").exists()


# -- the run-time budget (cfgen.spec.budget, docs/limits.md) ------------------------------------------
def cli_within(args: list[str], seconds: float = 120) -> subprocess.CompletedProcess:
    """`cfgen ARGS` in its own process, which must end within `seconds` (without a budget these ran for hours)."""
    return subprocess.run([sys.executable, "-m", "cfgen", *args], capture_output=True, text=True, timeout=seconds)


@pytest.mark.slow
def test_runs_beyond_the_work_budget_are_refused_before_they_start(tmp_path, paper_dict):
    """dt = 1e-7 made verify --duration 0.1 take 311 s and 576 MB (17 h at the default 20 s), check and
    simulate --c likewise: each is now estimated first and refused in one line, exit 2, nothing written."""
    from cfgen import generate

    fine = paper_dict | {"codegen": {**paper_dict["codegen"], "dt": 1e-7}, "name": "fine"}
    spec_file = tmp_path / "fine.toml"
    spec_file.write_text(to_toml(fine))
    generate.build(specmod.from_dict(fine), tmp_path / "fine")
    for args in (["verify", str(tmp_path / "fine"), "--duration", "0.1"],
                 ["check", str(spec_file)],
                 ["simulate", str(spec_file), "--c", "--no-plots", "--out", str(tmp_path / "sim")],
                 ["tune", str(spec_file), "--out", str(tmp_path / "tuned.toml")]):
        res = cli_within(args)
        assert res.returncode == 2 and res.stdout == "", (args, res.stdout, res.stderr)
        assert res.stderr.count("\n") == 1 and res.stderr.startswith(f"cfgen: error: cfgen {args[0]}: about "), \
            res.stderr
        assert "beyond the budget of 1e+11" in res.stderr and "--max-work" in res.stderr
    assert not (tmp_path / "sim").exists() and not (tmp_path / "tuned.toml").exists()
    # the flag raises the budget: the same estimate is then within it (refused here for another reason)
    res = cli_within(["tune", str(spec_file), "--out", str(tmp_path), "--max-work", "1e20"])
    assert res.returncode == 2 and "exists" in res.stderr and "budget" not in res.stderr


@pytest.mark.slow
def test_the_continuous_solver_is_stopped_at_the_budget(tmp_path, capsys):
    """eps = 1e-9 made simulate take 103 s for 1 ms: the solver's steps cannot be estimated before, so they
    are metered, and the run is stopped in one line at the budget, nothing written."""
    from conftest import ROOT

    out = tmp_path / "sim"
    assert cli.main(["simulate", str(ROOT / "examples" / "paper.toml"), "--set", "eps=1e-9", "--duration", "0.001",
                     "--no-plots", "--out", str(out), "--max-work", "2e9"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "the continuous loop's solver" in err and "passed the budget of 2e+09" in err
    assert not out.exists()


def test_a_long_run_reports_its_progress_on_stderr(monkeypatch, capsys):
    from cfgen.oracle.simulation import simulate_sampled
    from cfgen.spec import budget

    sp = specmod.load(Path(__file__).resolve().parents[2] / "examples" / "paper.toml")
    work = budget.check_work(sp, 0.05)
    monkeypatch.setattr(budget, "PROGRESS_SECONDS", 0.0)
    monkeypatch.setattr(budget, "LONG", 0.0)
    with budget.within(work, budget.MAX_WORK) as meter:
        simulate_sampled(sp, 0.05)
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == samples(sp, 0.05) and lines[-1].startswith("cfgen: check: 97% of the estimate, ")
    assert meter.done == pytest.approx(samples(sp, 0.05) * budget.reference_units(sp))


def samples(sp, duration: float) -> int:
    from cfgen.spec import budget

    return budget.samples(sp, duration)


@pytest.mark.parametrize("source", ["examples/paper.toml", "order:5"])
def test_the_shipped_examples_default_commands_are_within_the_budget(source):
    from cfgen.app import shipped
    from cfgen.spec import budget
    from cfgen.verify import check

    sp = shipped.spec_of(source)
    lin = check.linearize(sp)
    for work in (budget.verify_work(sp, 1000, check.closed_loop_window(sp, None).duration),
                 budget.check_work(sp, check.window(sp, check.CHECK_WINDOW, lin).duration),
                 budget.simulate_work([sp], 20.0, with_c=True), budget.tune_work(sp, 20.0, 1500)):
        assert work.total < budget.MAX_WORK, work


def test_tune_lowers_its_default_evaluations_to_the_budget():
    """The robust tune of examples/arm.toml (7 scenarios of 40,001 samples) would need 1.6e11 units at the
    default 1500 evaluations: without --evaluations cfgen tune runs the most that fit --max-work."""
    from cfgen.spec import budget
    from cfgen.tune import score, search

    sp = specmod.load(Path(__file__).resolve().parents[2] / "examples" / "arm.toml")
    duration, _ = search.scoring_window(sp)
    runs = len(score.chosen(sp, True))
    assert budget.tune_work(sp, duration, cli.TUNE_EVALUATIONS * runs).total > budget.MAX_WORK
    fits = budget.tune_evaluations_within(sp, duration, runs, budget.MAX_WORK, cli.TUNE_EVALUATIONS)
    assert cli.MIN_FITTED <= fits < cli.TUNE_EVALUATIONS
    assert budget.tune_work(sp, duration, fits * runs).total <= budget.MAX_WORK
    assert budget.tune_work(sp, duration, (fits + 1) * runs).total > budget.MAX_WORK
    assert budget.tune_evaluations_within(sp, duration, runs, 1e20, cli.TUNE_EVALUATIONS) == cli.TUNE_EVALUATIONS
    assert budget.tune_evaluations_within(sp, duration, runs, 1.0, cli.TUNE_EVALUATIONS) == 0
