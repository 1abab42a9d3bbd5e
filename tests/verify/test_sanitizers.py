"""The shipped generated C under sanitizers and static analysis, all at zero findings.

The checks themselves (flags, runs, suppressions) are in benchmarks/analysis.py, which also
writes the README's table: ASan+UBSan and valgrind over each folder's closed loop, cppcheck
--enable=all (unusedFunction suppressed for the public API by name only) and clang
-Weverything -Werror (no -Wno-...) over NAME.c, NAME_sim.c, NAME_plant.c and example/main.c.
"""

from __future__ import annotations

import subprocess

import analysis
import pytest


@pytest.mark.slow
@pytest.mark.parametrize("folder", list(analysis.SHIPPED))
def test_asan_ubsan_closed_loop(folder, tmp_path):
    assert analysis.asan(folder, tmp_path) == []


@pytest.mark.slow
@pytest.mark.parametrize("folder", analysis.VALGRIND_FOLDERS)
def test_valgrind_closed_loop(folder, tmp_path):
    assert analysis.valgrind(folder, tmp_path) == []


@pytest.mark.parametrize("folder", list(analysis.SHIPPED))
def test_cppcheck_all_zero_findings(folder, tmp_path):
    assert analysis.cppcheck(folder, tmp_path) == []


def test_cppcheck_would_report_an_unused_function(tmp_path):
    """The suppression list is by name: another unused function is still reported."""
    src = tmp_path / "x.c"
    src.write_text("int paper_other(int a);\nint paper_other(int a) { return a + 1; }\n")
    res = subprocess.run([analysis.tool("cppcheck"), "--enable=all", "--error-exitcode=1", "--quiet", str(src)],
                         capture_output=True, text=True)
    assert "unusedFunction" in res.stderr


@pytest.mark.parametrize("folder", list(analysis.SHIPPED))
def test_clang_weverything(folder, tmp_path):
    assert analysis.clang(folder, tmp_path) == []


def test_a_finding_is_counted(tmp_path):
    """The counting can fail: clang -Weverything on a file with an unused variable is one finding."""
    src = tmp_path / "y.c"
    src.write_text("void f(void);\nvoid f(void) { int unused; }\n")
    assert analysis._findings([analysis.tool("clang"), "-std=c99", "-Weverything", "-Werror", "-fsyntax-only",
                               str(src)]) != []
