"""`cfgen prove` (docs/verification.md): Frama-C/Eva finds no run-time error in any shipped folder's
firmware file, catches one written into a copy, covers the design's state bounds (a weights
network, float, explicit RBF centers), and reads Frama-C's output strictly."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest
from conftest import ROOT

from cfgen import generate
from cfgen import spec as specmod
from cfgen.app import cli
from cfgen.app.shipped import SHIPPED
from cfgen.core.errors import SpecError
from cfgen.plan import plan
from cfgen.spec.folder import load_spec
from cfgen.verify import prove

GENERATED = ROOT / "generated"


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.slow
@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_folder_is_proved(name):
    folder = GENERATED / name
    before = _snapshot(folder)
    proof = prove.prove(folder)
    assert proof.alarms == (), proof.text()
    assert proof.ok and proof.unreached == () and proof.unanalysed == (), proof.text()
    assert {f"{name}_init", f"{name}_output", f"{name}_step"} <= {c.function for c in proof.coverage}
    assert all(c.reached > 0 for c in proof.coverage)
    assert re.match(r"\d+\.\d+", proof.version) and "-warn-special-float none" in " ".join(proof.options)
    assert "alarms: none" in proof.text() and "verdict: PROVED" in proof.text()
    assert _snapshot(folder) == before  # nothing written into the folder


# an out-of-bounds read of a static table, and a read of an element not yet written
BREAKS = {"index": ("x[i] > x_max[i]", "x[i] > x_max[i + 1]", "index_bound"),
          "uninitialised": ("const paper_real dk = t[k] ", "const paper_real dk = t[k + 1] ", "initialization")}


@pytest.mark.slow
@pytest.mark.parametrize("which", sorted(BREAKS))
def test_an_error_written_into_a_copy_is_caught(which, tmp_path, capsys):
    old, new, kind = BREAKS[which]
    folder = tmp_path / "paper"
    shutil.copytree(GENERATED / "paper", folder)
    source = (folder / "paper.c").read_text()
    assert source.count(old) == 1
    (folder / "paper.c").write_text(source.replace(old, new))
    line = source[:source.index(old)].count("\n") + 1
    assert cli.main(["prove", str(folder)]) == 1
    out = capsys.readouterr().out
    assert f"paper.c:{line} in " in out and kind in out and "verdict: NOT PROVED" in out, out
    proof = prove.prove(folder)
    assert [(a.file, a.line, a.kind) for a in proof.alarms] == [("paper.c", line, kind)], proof.text()


@pytest.mark.slow
def test_a_weights_network_in_float_with_explicit_centers_is_proved(paper_dict, tmp_path):
    """The state bounds of the projection (every weight within theta_max), the float builtins, the RBF
    as a direct sum over given centers, the actuator clamp and safe_u = hold."""
    d = paper_dict
    d["name"], d["design"] = "pw", {"network": "weights"}
    d["initial"].pop("theta", None)
    d["control"]["theta_max"] = 50
    d["rbf"] = {"nodes": 6, "width": 2, "centers": [-2.0, -1.0, 0.0, 0.5, 1.0, 2.0]}
    d["actuator"], d["guard"] = {"u_min": -10, "u_max": 10}, {"safe_u": "hold", "u_abs_max": 100}
    d["codegen"]["real"] = "float"
    sp = specmod.from_dict(d)
    generate.build(sp, tmp_path / "pw")
    bounds = {b.element: (b.lo, b.hi) for b in prove.state_bounds(sp)}
    assert bounds["theta[1][6]"] == ("-50.0f", "50.0f") and bounds["z[0][0]"] == ("-FLT_MAX", "FLT_MAX")
    proof = prove.prove(tmp_path / "pw")
    assert proof.ok, proof.text()
    assert "theta[0][j] in [-50.0f, 50.0f]" in proof.text()


def test_the_harness_covers_the_initial_estimates_beyond_the_projection(paper_dict):
    """NAME_init writes [initial] theta unprojected: the harness's bound must hold it too."""
    paper_dict["control"]["theta_max"] = [2, 3]
    paper_dict.setdefault("initial", {})["theta"] = [5, 1]
    bounds = {b.element: (b.lo, b.hi) for b in prove.state_bounds(specmod.from_dict(paper_dict))}
    assert bounds["theta[0]"] == ("-DBL_MAX", "5.0") and bounds["theta[1]"] == ("-DBL_MAX", "3.0")


def test_the_generated_readme_says_what_is_proved(paper_spec):
    readme = generate.generate(paper_spec).rendered.files["README.md"].decode()
    assert "`cfgen prove <this folder>`" in readme and "Not proved:" in readme and "paper_step" in readme


def test_the_harness_covers_the_layout_and_the_projection():
    sp = load_spec(GENERATED / "order3")
    bounds = prove.state_bounds(sp)

    assert [b.element for b in bounds] == [e.element for e in plan.layout_of(sp).entries] + ["u_last"]
    assert {b.element: b.hi for b in bounds if b.element.startswith("theta")} == {f"theta[{i}]": "20.0"
                                                                                   for i in range(3)}
    src = prove.harness_source(sp)
    assert src.count("order3_prove_calls(x, r);") == 1 + 3 * (3 + 2)  # all finite; one input NaN, +inf or -inf
    assert "r[1] = -(order3_real)INFINITY;" in src and "s->theta[2] = order3_prove_within(-DBL_MAX, 20.0);" in src


def test_no_frama_c_is_one_line_naming_the_package(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("PATH", str(tmp_path))
    assert cli.main(["prove", str(GENERATED / "paper")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "frama-c-base" in err and "Traceback" not in err, err


def test_c_that_frama_c_cannot_parse_is_one_line_naming_the_place(tmp_path, capsys):
    folder = tmp_path / "paper"
    shutil.copytree(GENERATED / "paper", folder)
    lines = (folder / "paper.c").read_text().count("\n")
    with (folder / "paper.c").open("a") as fh:
        fh.write("int broken(\n")
    assert cli.main(["prove", str(folder)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Frama-C stopped" in err, err
    assert f"{folder}/paper.c:{lines + 1}: syntax error" in err, err


def test_not_a_folder_is_a_user_error(tmp_path, capsys):
    assert cli.main(["prove", str(tmp_path)]) == 2
    assert "not a cfgen generated folder" in capsys.readouterr().err


def test_a_report_it_cannot_read_is_an_error():
    header = "directory\tfile\tline\tfunction\tproperty kind\tstatus\tproperty\n"
    alarms, assumed = prove.read_report(header + ".\tp.c\t3\tf\tmem_access\tUnknown\t\\valid(p)\n"
                                        ".\tp.c\t4\tf\tdivision_by_zero\tValid\tb != 0\n"
                                        ".\tp.c\t5\tf\tsigned_overflow\tDead\ta + b <= 2147483647\n"
                                        "FRAMAC_SHARE/libc\tmath.h\t9\tfmin\tassigns clause\tUnknown\t"
                                        "assigns \\nothing;\n")
    assert [(a.line, a.kind) for a in alarms] == [(3, "mem_access")] and [a.function for a in assumed] == ["fmin"]
    with pytest.raises(SpecError, match="columns"):
        prove.read_report("file\tline\tstatus\n")
    with pytest.raises(SpecError, match="Eva summary"):
        prove.read_alarm_count("[eva] done\n")
    assert prove.read_alarm_count("  1 alarm generated by the analysis:\n") == 1
    with pytest.raises(SpecError, match="coverage"):
        prove.read_coverage("nothing here", "p_prove_")
    mismatch = ("  Syntactically reachable functions = 3 (out of 3)\n  Semantically reached functions = 2\n"
                "[metrics] Statements analyzed by Eva\n  f: 3 stmts out of 4 (75.0%)\n")
    with pytest.raises(SpecError, match="unreached"):
        prove.read_coverage(mismatch, "p_prove_")
