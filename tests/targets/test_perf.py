"""benchmarks/perf.py in its quick mode (so that it cannot rot), and the hand-written yardstick.

One run of `benchmarks/perf.py --quick --out TMP` (the paper folder and the yardsticks, 300
replayed samples, about 10-20 s): the files are written, the numbers are sane, and the
hand-written C of benchmarks/handwritten/ agrees with the generated paper_step to 1e-12
relative over those closed-loop samples. Timings are never asserted, only that they exist.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT, STRICT, STRICT_FLOAT, compile_c

# one worker runs the whole module: its module fixture is built once, not once per worker
pytestmark = [pytest.mark.xdist_group("perf"), pytest.mark.slow]  # slow: its module fixtures build and run C

HANDWRITTEN = ROOT / "benchmarks" / "handwritten"


@pytest.fixture(scope="module")
def quick(tmp_path_factory) -> tuple[dict, str]:
    out = tmp_path_factory.mktemp("perf")
    res = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "perf.py"), "--quick", "--out", str(out)],
                         capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert res.returncode == 0, res.stdout + res.stderr
    return json.loads((out / "perf.json").read_text()), (out / "perf.md").read_text()


@pytest.mark.slow
def test_handwritten_agrees_with_generated(quick):
    """Same equations, integrator and dt: u of every replayed closed-loop sample within 1e-12
    relative (|du| / max(1, |u|)) of the generated paper_step, in double. CasADi's C of cfgen's
    own step function must agree as well."""
    r, _ = quick
    hw, cas = r["yardsticks"]["handwritten"]["agreement"], r["yardsticks"]["casadi"]["agreement"]
    assert hw["steps"] >= 300 and cas["steps"] == hw["steps"]
    assert hw["u_relative_error"] <= 1e-12
    assert cas["u_relative_error"] <= 1e-12


@pytest.mark.slow
def test_figures_are_sane(quick):
    r, _ = quick
    assert r["command"] == ".venv/bin/python benchmarks/perf.py --quick"
    assert list(r["folders"]) == ["paper"]
    f = r["folders"]["paper"]
    host, m4 = f["host"], f["m4"]
    assert host["callgrind_steps"] == [300, 150]
    # an RBF step of n = 2, N = 30 is a few thousand instructions; the difference of two run
    # lengths leaves no setup cost (the first exp's dynamic-linker lookup alone is ~10,000)
    assert 200 < host["instructions_per_step"] < 50_000
    assert math.isfinite(host["ns_per_step"]) and host["ns_per_step"] > 0
    assert 1_000 < m4["instructions_per_step"] < 1_000_000       # soft double on the M4F
    assert "paper_step" in m4["functions"] and m4["functions"]["paper_step"] < m4["flash"]
    assert sum(v for k, v in m4["functions"].items()) <= m4["flash"]
    assert 0 < m4["state"] <= m4["ram"] and 0 < m4["stack"] < 4096 and m4["stack_path"][0] == "paper_step"
    assert m4["frames"]["paper_step"] <= m4["stack"]
    y = r["yardsticks"]
    for key in ("generated", "handwritten", "casadi"):
        assert 200 < y[key]["host"]["instructions_per_step"] < 50_000, key
    assert y["generated"]["host"] == host                     # one replay, one driver
    assert 200 < y["generated"]["m4_float"] < 50_000
    assert 1_000 < y["handwritten"]["m4"]["instructions_per_step"] < 50_000
    assert y["handwritten"]["m4"]["flash"] > 0 and y["reference"]["ns_per_step"] > 0
    q = r["ratios"]
    assert q["host_double_generated_over_handwritten"] == pytest.approx(
        y["generated"]["host"]["instructions_per_step"] / y["handwritten"]["host"]["instructions_per_step"])
    assert q["m4_float_generated_over_handwritten"] == pytest.approx(
        y["generated"]["m4_float"] / y["handwritten"]["m4"]["instructions_per_step"])
    # the cost bar: at most a quarter of the straightforward hand-written C, on both (counts,
    # not times: callgrind and QEMU -icount are deterministic)
    assert q["host_double_generated_over_handwritten"] <= 0.25
    assert q["m4_float_generated_over_handwritten"] <= 0.25


def test_markdown_names_the_machine(quick):
    r, md = quick
    cpu = re.search(r"^model name\s*:\s*(.+)$", Path("/proc/cpuinfo").read_text(), re.M)
    if cpu is not None:  # x86's name for it; an ARM's /proc/cpuinfo has none, and platform names the CPU
        assert r["machine"]["cpu"] == cpu.group(1).strip()
    assert r["machine"]["cpu"] and r["machine"]["cpu"] in md
    for key in ("host_cc", "cross_cc", "qemu", "valgrind"):
        assert r["machine"][key] and r["machine"][key] in md
    assert re.search(r"^\| paper \| double \| 2 \| 30 \| euler \| [0-9,]+ \|", md, re.M)
    assert f"**{r['ratios']['host_double_generated_over_handwritten']:.2f}**" in md


@pytest.mark.parametrize("real", ["double", "float"])
def test_handwritten_compiles_cleanly(real, tmp_path):
    flags = STRICT if real == "double" else [*STRICT_FLOAT, "-DPAPER_HW_FLOAT"]
    res = compile_c([*flags, "-O2", "-c", str(HANDWRITTEN / "paper_step.c"), "-o", str(tmp_path / "hw.o")])
    assert res.returncode == 0, res.stderr


def test_unknown_folder_is_one_line(capsys):
    import perf

    assert perf.main(["--folders", "nosuch", "--quick"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nosuch" in err


def test_committed_results_come_from_the_command():
    """benchmarks/results/perf.md is the rendering of perf.json beside it (not edited by hand),
    and both come from the full command, over shipped folders (re-run it when the C changes)."""
    import perf

    from cfgen.app import shipped

    results = ROOT / "benchmarks" / "results"
    r = json.loads((results / "perf.json").read_text())
    assert r["command"] == ".venv/bin/python benchmarks/perf.py"
    assert r["folders"] and set(r["folders"]) <= set(shipped.SHIPPED)
    assert (results / "perf.md").read_text() == perf.markdown(r, r["command"])
