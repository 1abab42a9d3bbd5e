"""The firmware file a reviewer signs off (docs/misra.md): the cppcheck MISRA gate over every shipped
folder, what NAME.c defines (nm), upper-case macros and refused collisions, unsigned status,
the statement rules, the named signals, and NAME_SPEC_HASH with verify's stale / hand-edit check."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from conftest import ROOT, STRICT, compile_c

from cfgen.app.shipped import SHIPPED
from cfgen.core import output, text
from cfgen.core.errors import SpecError
from cfgen.spec import folder as folder_mod
from cfgen.verify import misra

GENERATED = ROOT / "generated"


@pytest.mark.slow
def test_misra_gate_every_shipped_folder():
    with ThreadPoolExecutor(2) as pool:
        found = dict(zip(SHIPPED, pool.map(lambda f: misra.findings(GENERATED / f), SHIPPED), strict=True))
    assert found == {f: [] for f in SHIPPED}


@pytest.mark.slow
def test_misra_gate_can_fail(tmp_path):
    (tmp_path / "bad.c").write_text("int bad(int a);\nint bad(int a)\n{\n    if (a)\n        return 1;\n"
                                    "    return 0;\n}\n")
    found = misra.findings(tmp_path)
    assert any("misra-c2012-15.5" in f for f in found) and any("misra-c2012-14.4" in f for f in found), found
    assert misra.suppressions_file().read_text().split() == ["misra-c2012-2.5:*.h"]  # docs/misra.md


def _defined(obj: Path) -> set[str]:
    res = subprocess.run(["nm", "-g", "--defined-only", str(obj)], capture_output=True, text=True, check=True)
    return {ln.split()[-1] for ln in res.stdout.splitlines() if len(ln.split()) == 3}


def test_firmware_file_defines_only_what_firmware_calls(tmp_path):
    d = GENERATED / "paper"
    objs = {}
    for src in ("paper.c", "paper_sim.c", "paper_plant.c"):
        objs[src] = tmp_path / (src + ".o")
        compile_c([*STRICT, "-O2", f"-I{d}", "-c", str(d / src), "-o", str(objs[src])])
    assert _defined(objs["paper.c"]) == {"paper_init", "paper_init_at", "paper_output", "paper_step"}
    assert _defined(objs["paper_sim.c"]) == {"paper_derivative"}
    assert "paper_derivative" not in (d / "paper.h").read_text()
    assert "paper_SIM_SRCS := $(paper_DIR)/paper_sim.c" in (d / "paper.mk").read_text()
    assert "add_library(paper_sim STATIC EXCLUDE_FROM_ALL paper_sim.c" in (d / "CMakeLists.txt").read_text()


def test_macros_are_upper_case_and_status_unsigned():
    for f in SHIPPED:
        h = (GENERATED / f / f"{f}.h").read_text()
        P = f.upper()
        macros = re.findall(r"^#define (\w+)", h, flags=re.M)
        assert macros and all(m == m.upper() and m.startswith(P + "_") for m in macros), macros
        assert f"#ifndef {P}_H\n#define {P}_H\n" in h and f"#endif /* {P}_H */" in h
        assert f"typedef uint8_t {f}_status;" in h and f"#define {P}_ERR_MASK 30u" in h
        status = dict(re.findall(rf"^#define {P}_(OK|SATURATED|ERR_\w+) (\S+)$", h, flags=re.M))
        assert status == {"OK": "0u", "SATURATED": "1u", "ERR_INPUT": "2u", "ERR_GAIN": "4u",
                          "ERR_NONFINITE": "8u", "ERR_U_RANGE": "16u", "ERR_MASK": "30u"}
        assert re.search(rf"^int {f}_", h, flags=re.M) is None  # status-returning functions are NAME_status
        # every public macro, type and function has a Doxygen comment just before it
        lines = h.splitlines()
        for i, ln in enumerate(lines):
            public = re.match(rf"(#define {P}_|typedef |{f}_status {f}_|void {f}_)", ln)
            if public and not ln.startswith(f"#define {P}_H"):
                prev = lines[i - 1].strip()
                assert prev.endswith("*/") and (prev.startswith("/**") or any(
                    lines[j].strip().startswith("/**") for j in range(i - 1, max(i - 40, 0), -1))), ln


def test_names_colliding_once_upper_cased_are_refused(tmp_path):
    with pytest.raises(SpecError, match="collides with 'paper' once upper-cased"):
        text.check_macro_name("Paper", "name", ("paper", "order3"))
    assert text.check_macro_name("paper", "name", ("paper", "order3")) == "paper"  # itself is no collision
    (tmp_path / "paper").mkdir()
    (tmp_path / "paper" / "spec.json").write_bytes((GENERATED / "paper" / "spec.json").read_bytes())
    res = subprocess.run([sys.executable, "-m", "cfgen", "build", "--order", "2", "--name", "PAPER", "--out",
                          str(tmp_path / "PAPER")], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert "collides with 'paper' once upper-cased" in res.stderr and not (tmp_path / "PAPER").exists()
    assert text.MAX_NAME + max(map(len, text.EXTERNAL_SUFFIXES)) == 31


BRACELESS = re.compile(r"^\s*(if|for|while|else if)\b.*\)\s*$|^\s*else\s*$")
MULTI_DECL = re.compile(r"^\s+(const\s+)?\w+\s+\**\w+(\[[^]]*\])*(\s*=[^,;]*)?,")


def test_statements_one_declaration_per_line_braces_everywhere():
    for f in SHIPPED:
        for src in (f"{f}.c", f"{f}_sim.c", f"{f}_plant.c", "example/main.c"):
            for n, ln in enumerate((GENERATED / f / src).read_text().splitlines(), 1):
                code = re.sub(r"/\*.*?\*/", "", ln)
                assert not BRACELESS.match(code), f"{f}/{src}:{n}: {ln}"
                assert not MULTI_DECL.match(code) or "(" in code.split(",")[0], f"{f}/{src}:{n}: {ln}"


def test_kernels_name_their_signals():
    c = (GENERATED / "paper" / "paper.c").read_text()
    for kernel in ("paper_output_kernel", "paper_step_kernel"):
        body = c.split(f"static void {kernel}(")[1].split("\n}\n")[0]
        for label in ("S_1 (error of step 1, sec. 3)", "S_2 (error of step 2, sec. 3)", "dphi_1 (eq. 23)",
                      "alpha_2 (u, eq. 14, 19)",
                      "v_2 (input of command filter 2, eq. 3); alpha_1 (virtual law, eq. 14)"):
            line = next((ln for ln in body.splitlines() if f"/* {label}" in ln or f"; {label}" in ln), None)
            assert line is not None and re.match(r"\s+w\d+ = ", line), (kernel, label)
    # Psi_i are the kernels' input psi[i], computed once per call by paper_rbf
    assert "The RBF features of x, once per call: Psi_i at psi[i]" in c
    sim = (GENERATED / "paper" / "paper_sim.c").read_text()
    assert "/* S_2 (error of step 2, sec. 3) */" in sim


def _copy(tmp_path: Path) -> Path:
    out = tmp_path / "paper"
    shutil.copytree(GENERATED / "paper", out)
    return out


def _rewrite_manifest(out: Path) -> None:
    files = {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*"))
             if p.is_file() and p.name != output.MANIFEST}
    (out / output.MANIFEST).write_bytes(output.manifest(files))


def test_spec_hash_in_header_and_spec_json():
    for f in SHIPPED:
        d = GENERATED / f
        h = folder_mod.spec_hash(folder_mod.load_spec(d))
        assert re.fullmatch(r"[0-9a-f]{16}", h)
        assert json.loads((d / "spec.json").read_text())["spec_hash"] == h
        assert f'#define {f.upper()}_SPEC_HASH "{h}"' in (d / f"{f}.h").read_text()
        assert folder_mod.check_fresh(d) == h


def test_verify_detects_stale_and_hand_edited_folders(tmp_path):
    out = _copy(tmp_path)
    c = (out / "paper.c").read_text()
    (out / "paper.c").write_text(c.replace("w0 = ", "w0 = 1.0 + ", 1))  # a hand edit
    with pytest.raises(SpecError, match="edited by hand.*paper.c was changed after cfgen wrote it"):
        folder_mod.check_fresh(out)
    (out / "paper.c").write_text(c)
    (out / "paper_sim.c").unlink()
    with pytest.raises(SpecError, match="edited by hand: paper_sim.c is missing"):
        folder_mod.check_fresh(out)
    shutil.copy(GENERATED / "paper" / "paper_sim.c", out / "paper_sim.c")
    # spec.json changed (k_1 = 6), manifest made consistent: its recorded hash no longer matches
    data = json.loads((out / "spec.json").read_text())
    data["control"]["k"][0] = 6.0
    (out / "spec.json").write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    _rewrite_manifest(out)
    with pytest.raises(SpecError, match="stale: records spec hash"):
        folder_mod.check_fresh(out)
    # spec.json with a fresh hash, header left behind: the header is stale
    data["spec_hash"] = folder_mod.spec_hash(folder_mod.load_spec(out))
    (out / "spec.json").write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    _rewrite_manifest(out)
    with pytest.raises(SpecError, match="stale: its PAPER_SPEC_HASH is not"):
        folder_mod.check_fresh(out)


def test_cli_verify_refuses_a_folder_made_from_another_spec(tmp_path):
    out = _copy(tmp_path)
    res = subprocess.run([sys.executable, "-m", "cfgen", "verify", str(out), "--spec",
                          str(ROOT / "examples" / "varying_gain.toml")], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert "stale: made from a spec with hash" in res.stderr and "Traceback" not in res.stderr
