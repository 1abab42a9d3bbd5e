"""The shipped generated C under sanitizers and static analysis, all at zero findings.

Each shipped folder's closed loop (NAME.c + NAME_plant.c + the harness of cfgen.harness) runs
under ASan+UBSan (no recovery: the first finding aborts) and under valgrind memcheck
(--error-exitcode), nominal and with refused samples (a NaN dropout and a 1e30 value), so the
guard's refusal paths run too. cppcheck --enable=all and clang -Weverything -Werror check the
generated files themselves (NAME.c, NAME_plant.c, example/main.c):
  - cppcheck: the only suppressions are unusedFunction for the public API, by symbol name
    (NAME_output, NAME_derivative, NAME_plant, SysTick_Handler: called by the user's
    firmware, not in the folder), and missingIncludeSystem (it is not given the libc headers);
  - clang -Weverything: no -Wno-... at all.
"""

from __future__ import annotations

import shutil
import subprocess

import pytest

from cfgen import harness
from cfgen.shipped import SHIPPED
from conftest import ROOT

FOLDERS = list(SHIPPED)
SANITIZE = ("-O1", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer")
RUNS = ({}, {"fault": "nan", "at": 200, "len": 50}, {"fault": "set", "at": 300, "len": 3, "idx": 0, "val": 1e30})


def tool(name: str) -> str:
    path = shutil.which(name)
    assert path, f"{name} not installed: scripts/setup installs it"
    return path


def sources(folder: str) -> list[str]:
    d = ROOT / "generated" / folder
    return [str(d / f"{folder}.c"), str(d / f"{folder}_plant.c"), str(d / "example" / "main.c")]


@pytest.mark.parametrize("folder", FOLDERS)
def test_asan_ubsan_closed_loop(folder, tmp_path):
    exe = harness.compile_loop(ROOT / "generated" / folder, tmp_path, flags=SANITIZE, cc=tool("gcc"))
    env = {"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0", "UBSAN_OPTIONS": "print_stacktrace=1",
           "PATH": "/usr/bin:/bin"}
    for args in RUNS:
        r = harness.run(exe, env=env, steps=1000, **args)  # raises on a non-zero exit (a finding)
        assert r.steps > 0


@pytest.mark.parametrize("folder", ["paper_float", "arm"])
def test_valgrind_closed_loop(folder, tmp_path):
    exe = harness.compile_loop(ROOT / "generated" / folder, tmp_path, flags=("-O2", "-g"))
    vg = (tool("valgrind"), "--tool=memcheck", "--error-exitcode=99", "--leak-check=full", "-q")
    for args in RUNS:
        r = harness.run(exe, prefix=vg, steps=400, **args)
        assert r.steps > 0


def suppressions(folder: str, path) -> str:
    """unusedFunction suppressed for this folder's public API by symbol name, nothing else."""
    names = ["SysTick_Handler"] + [f"{folder}_{fn}" for fn in ("output", "derivative", "plant")]
    path.write_text("<?xml version=\"1.0\"?>\n<suppressions>\n" + "".join(
        f"<suppress><id>unusedFunction</id><symbolName>{n}</symbolName></suppress>\n" for n in names)
        + "<suppress><id>missingIncludeSystem</id></suppress>\n</suppressions>\n")
    return str(path)


@pytest.mark.parametrize("folder", FOLDERS)
def test_cppcheck_all_zero_findings(folder, tmp_path):
    cmd = [tool("cppcheck"), "--enable=all", "--error-exitcode=1", "--inline-suppr", "--std=c99", "--quiet",
           f"--suppress-xml={suppressions(folder, tmp_path / 'supp.xml')}", f"-I{ROOT / 'generated' / folder}",
           *sources(folder)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0 and not res.stderr.strip(), f"{folder}:\n{res.stdout}{res.stderr}"


def test_cppcheck_would_report_an_unused_function(tmp_path):
    """The suppression list is by name: another unused function is still reported."""
    src = tmp_path / "x.c"
    src.write_text("int paper_other(int a);\nint paper_other(int a) { return a + 1; }\n")
    res = subprocess.run([tool("cppcheck"), "--enable=all", "--error-exitcode=1", "--quiet", str(src)],
                         capture_output=True, text=True)
    assert "unusedFunction" in res.stderr


@pytest.mark.parametrize("folder", FOLDERS)
def test_clang_weverything(folder):
    cmd = [tool("clang"), "-std=c99", "-Weverything", "-Werror", "-fsyntax-only",
           f"-I{ROOT / 'generated' / folder}", *sources(folder)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0 and not res.stderr.strip(), res.stderr
