"""Sanitizers and static analysis over the shipped generated C: findings per tool and folder.

    .venv/bin/python benchmarks/analysis.py      # writes benchmarks/results/analysis.md

The same checks run in the tests (tests/verify/test_sanitizers.py imports this module), so the README's
figures and the CI gate are one code path:
  - ASan+UBSan (-fno-sanitize-recover=all: the first finding aborts) and valgrind memcheck
    (--error-exitcode) over each folder's closed loop (cfgen.verify.harness), nominal and with refused
    samples (a NaN dropout, a 1e30 value), so the guard's refusal paths run too;
  - cppcheck --enable=all over NAME.c, NAME_sim.c, NAME_plant.c and example/main.c; the only suppressions are
    unusedFunction for the public API by symbol name (NAME_init, NAME_output, NAME_derivative, NAME_plant,
    SysTick_Handler: called by the user's firmware, not in the folder) and missingIncludeSystem
    (cppcheck is not given the libc headers);
  - clang -Weverything -Werror over the same files, with no -Wno-... at all.
A finding is a non-zero exit or any diagnostic output.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cfgen.app.shipped import SHIPPED  # noqa: E402
from cfgen.verify import harness  # noqa: E402

SANITIZE = ("-O1", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer")
RUNS: tuple[dict, ...] = ({}, {"fault": "nan", "at": 200, "len": 50},
                          {"fault": "set", "at": 300, "len": 3, "idx": 0, "val": 1e30})
VALGRIND_FOLDERS = tuple(SHIPPED)


def tool(name: str) -> str:
    path = shutil.which(name)
    assert path, f"{name} not installed: scripts/setup installs it"
    return path


def folder_path(folder: str) -> Path:
    return ROOT / "generated" / folder


def sources(folder: str) -> list[str]:
    d = folder_path(folder)
    return [str(d / f"{folder}.c"), str(d / f"{folder}_sim.c"), str(d / f"{folder}_plant.c"),
            str(d / "example" / "main.c")]


def suppressions(folder: str, path: Path) -> str:
    """unusedFunction suppressed for this folder's public API by symbol name, nothing else."""
    names = ["SysTick_Handler"] + [f"{folder}_{fn}" for fn in ("init", "output", "derivative", "plant")]
    path.write_text("<?xml version=\"1.0\"?>\n<suppressions>\n" + "".join(
        f"<suppress><id>unusedFunction</id><symbolName>{n}</symbolName></suppress>\n" for n in names)
        + "<suppress><id>missingIncludeSystem</id></suppress>\n</suppressions>\n")
    return str(path)


def asan(folder: str, workdir: Path) -> list[str]:
    """Findings of ASan+UBSan over the closed-loop runs (a finding aborts the run)."""
    exe = harness.compile_loop(folder_path(folder), workdir, flags=SANITIZE, cc=tool("gcc"), name="loop_asan")
    env = {"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0", "UBSAN_OPTIONS": "print_stacktrace=1",
           "PATH": "/usr/bin:/bin"}
    return _runs(exe, (), env, 1000)


def valgrind(folder: str, workdir: Path) -> list[str]:
    exe = harness.compile_loop(folder_path(folder), workdir, flags=("-O2", "-g"), name="loop_vg")
    vg = (tool("valgrind"), "--tool=memcheck", "--error-exitcode=99", "--leak-check=full", "-q")
    return _runs(exe, vg, None, 400)


def _runs(exe: Path, prefix: tuple[str, ...], env: dict | None, steps: int) -> list[str]:
    """The RUNS in one process (valgrind starts once); a finding per failing process."""
    try:
        harness.run_many(exe, [{"steps": steps, **args} for args in RUNS], prefix=prefix, env=env)
    except RuntimeError as exc:  # a non-zero exit: the sanitizer or valgrind reported
        return [str(exc)]
    return []


def cppcheck(folder: str, workdir: Path) -> list[str]:
    cmd = [tool("cppcheck"), "--enable=all", "--error-exitcode=1", "--inline-suppr", "--std=c99", "--quiet",
           f"--suppress-xml={suppressions(folder, workdir / 'supp.xml')}", f"-I{folder_path(folder)}",
           *sources(folder)]
    return _findings(cmd)


def clang(folder: str, workdir: Path) -> list[str]:
    cmd = [tool("clang"), "-std=c99", "-Weverything", "-Werror", "-fsyntax-only", f"-I{folder_path(folder)}",
           *sources(folder)]
    return _findings(cmd)


def _findings(cmd: list[str]) -> list[str]:
    res = subprocess.run(cmd, capture_output=True, text=True)
    out = (res.stdout + res.stderr).strip()
    return [line for line in out.splitlines() if line.strip()] or ([f"exit {res.returncode}"] if res.returncode else [])


TOOLS = {"ASan+UBSan": asan, "valgrind memcheck": valgrind, "cppcheck --enable=all": cppcheck,
         "clang -Weverything": clang}


def table() -> str:
    rows = []
    for name, fn in TOOLS.items():
        folders = VALGRIND_FOLDERS if fn is valgrind else tuple(SHIPPED)
        total = 0
        for folder in folders:
            with tempfile.TemporaryDirectory() as tmp:
                total += len(fn(folder, Path(tmp)))
        rows.append(f"| {name} | {len(folders)} | {total} |")
    return ("Sanitizers and static analysis over the shipped generated C. Made by `benchmarks/analysis.py`\n"
            "(the same checks gate the tests: tests/verify/test_sanitizers.py).\n\n"
            "| tool | shipped folders | findings |\n|---|---|---|\n" + "\n".join(rows) + "\n")


if __name__ == "__main__":
    text = table()
    (ROOT / "benchmarks" / "results" / "analysis.md").write_text(text)
    print(text, end="")
