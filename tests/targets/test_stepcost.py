"""The step's instructions in the build report (cfgen.targets.stepcost, Target.step_cost): counted on the
emulated Cortex-M4F, the worst and mean of a closed loop, the CPU load at a stated clock, the float
figure beside a double build, the same numbers in the README and target.json."""

from __future__ import annotations

import importlib.util
import json
import re
import subprocess
import sys

import pytest
from conftest import ROOT

from cfgen import family, generate
from cfgen.app import shipped
from cfgen.targets import registry, stepcost, trace

FOLDERS = sorted(shipped.SHIPPED)


def _perf():
    spec = importlib.util.spec_from_file_location("perf", ROOT / "benchmarks" / "perf.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["perf"] = mod
    spec.loader.exec_module(mod)
    return mod


def test_load_arithmetic():
    c = stepcost.StepCost(real="double", steps=1000, mean=70000.0, worst=72000.0, refused=0, dt=1e-3,
                          clock_hz=168e6, float_worst=2440.0)
    assert c.load == pytest.approx(72000 / 168000)  # instructions / (clock * dt)
    assert c.float_load == pytest.approx(2440 / 168000)
    line = stepcost.format_cost_report(c, "Cortex-M4F")
    assert "72,000 instructions worst" in line and "70,000 mean" in line and "at least 42.9%" in line
    assert "168 MHz" in line
    warn = stepcost.double_warning(c, "Cortex-M4F")
    assert warn and "2,440 in float" in warn and "1.5%" in warn
    assert stepcost.double_warning(stepcost.StepCost("float", 1000, 1.0, 2.0, 0, 1e-3, 168e6), "M") is None
    assert stepcost.steps_for(1e-3) == 1000 and stepcost.steps_for(0.1) == 10 and stepcost.steps_for(1e-6) == 1000


def test_trace_reads_the_worst_sample():
    text = ("CFGEN BEGIN n=1 real=8 steps=4 every=4\nS 0 0 0000000000000000 0000000000000000\n"
            "F 4 0000000000000000\nCFGEN TICKS 4000 4 2 100000 200000 1500\nCFGEN END failures=0\n")
    tr = trace.parse(text)
    assert tr.extra["instructions_per_step"] == pytest.approx((1000 - 2) * 2)
    assert tr.extra["instructions_worst_step"] == pytest.approx((1500 - 2) * 2)


@pytest.mark.parametrize("folder", FOLDERS)
def test_shipped_readme_and_target_json_state_the_cost(folder):
    d = ROOT / "generated" / folder
    doc = json.loads((d / "target.json").read_text())
    step = doc["step"]
    assert step["worst"] >= step["mean"] > 0 and step["steps"] == stepcost.steps_for(step["dt"])
    assert step["load"] == pytest.approx(step["worst"] / (step["clock_hz"] * step["dt"]), rel=1e-5)
    readme = (d / "README.md").read_text()
    assert f"**{step['worst']:,.0f}\ninstructions worst**" in readme or f"**{step['worst']:,.0f} instructions" \
        in readme.replace("\n", " ")
    assert f"{100 * step['load']:.1f}%" in readme
    if doc["real"] == "double":  # the Cortex-M4F's FPU is single precision: the float figure beside it
        assert step["float_worst"] and step["float_worst"] < step["worst"]
        assert f"{step['float_worst']:,.0f} instructions worst" in readme.replace("\n", " ")


@pytest.mark.slow
@pytest.mark.parametrize("folder", ["paper", "paper_float", "order3"])
def test_cost_agrees_with_the_perf_benchmark(folder, tmp_path):
    """benchmarks/perf.py's M4F count (its own firmware main, y_r spelled in C by hand) over the same
    samples gives the mean that the build reported, to 0.5 % (the two y_r texts may differ in the
    last bit, which can move a branch)."""
    perf = _perf()
    d = ROOT / "generated" / folder
    step = json.loads((d / "target.json").read_text())["step"]
    theirs = perf.m4_instructions(d, tmp_path, step["steps"])
    assert theirs == pytest.approx(step["mean"], rel=5e-3)


@pytest.mark.slow
def test_build_reports_cost_and_clock(tmp_path):
    out = tmp_path / "order1"
    res = subprocess.run([sys.executable, "-m", "cfgen", "build", "--order", "1", "--target", "cortex-m4",
                          "--clock-hz", "84e6", "--out", str(out)], capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    doc = json.loads((out / "target.json").read_text())["step"]
    assert doc["clock_hz"] == 84e6
    m = re.search(r"step on the emulated Cortex-M4F: ([\d,]+) instructions worst.*84 MHz: at least ([\d.]+)%",
                  res.stdout)
    assert m, res.stdout
    assert float(m.group(2)) == pytest.approx(100 * int(m.group(1).replace(",", "")) / (84e6 * 1e-3), abs=0.06)
    # order 1 is double: the warning names the float figure
    assert "single-precision FPU" in res.stderr and "in float" in res.stderr


@pytest.mark.parametrize("clock", ["fast", "1", "1e12"])
def test_bad_clock_is_one_line(clock, tmp_path):
    res = subprocess.run([sys.executable, "-m", "cfgen", "build", "--order", "1", "--target", "cortex-m4",
                          "--clock-hz", clock, "--out", str(tmp_path / "x")], capture_output=True, text=True)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert "--clock-hz" in res.stderr and not (tmp_path / "x").exists()


@pytest.mark.slow
def test_float_build_has_no_double_warning():
    gen = generate.generate(family.spec(1).with_codegen(real="float"), target="cortex-m4")
    assert gen.cost is not None and gen.cost.float_worst is None and gen.cost.real == "float"
    assert stepcost.double_warning(gen.cost, registry.get("cortex-m4").title) is None
