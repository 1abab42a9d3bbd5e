"""The MISRA C:2012 gate of a generated folder: cppcheck's misra addon over its C sources.

    python -m cfgen.verify.misra FOLDER...      # prints each finding, exit 1 if any (2: no cppcheck)

cppcheck runs over the folder's .c and .h files (example/ included) with the folder on the
include path and the deviations of `SUPPRESSIONS` (templates/misra.supp, shipped in the package;
docs/misra.md justifies each). The addon works without the rule texts: a finding names its rule
(misra-c2012-15.6). System headers are not parsed (cppcheck does not need them), so rules about
the standard library's own declarations are outside what it sees; docs/misra.md says how those
are covered.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tempfile
from importlib import resources
from pathlib import Path

from cfgen.core.errors import SpecError
from cfgen.core.templating import TEMPLATE_PACKAGE

SUPPRESSIONS = "misra.supp"
_FINDING = re.compile(r"^(?P<file>[^:\s]+):(?P<line>\d+):(?P<col>\d+): \w+: .*\[(?P<id>[\w.-]+)\]$")


def suppressions_file() -> Path:
    """The deviation list in the installed package (a file: cppcheck reads it by path)."""
    return Path(str(resources.files(TEMPLATE_PACKAGE).joinpath(SUPPRESSIONS)))


def command(folder: Path, build_dir: Path) -> list[str]:
    """The cppcheck call; its dump and ctu-info files go to build_dir, never into the folder."""
    exe = shutil.which("cppcheck")
    if exe is None:
        raise SpecError("cppcheck", "not found on PATH: the MISRA gate needs cppcheck (apt-get install cppcheck)")
    return [exe, "--addon=misra", "--std=c99", "--language=c", "-q", "--error-exitcode=0", f"-I{folder}",
            f"--cppcheck-build-dir={build_dir}",
            f"--suppressions-list={suppressions_file()}", "--inline-suppr", "--template=gcc", str(folder)]


def findings(folder: str | Path) -> list[str]:
    """Every finding of cppcheck (misra addon and cppcheck's own errors) on the folder, one line each:
    'paper.c:12:5: misra-c2012-15.6'. Empty: the folder passes."""
    folder = Path(folder).resolve()
    with tempfile.TemporaryDirectory(prefix="cfgen-misra-") as build_dir:
        res = subprocess.run(command(folder, Path(build_dir)), capture_output=True, text=True, cwd=folder)
    out = []
    for line in (res.stdout + res.stderr).splitlines():
        m = _FINDING.match(line.strip())
        if m:
            rel = Path(m["file"]).resolve()
            name = rel.relative_to(folder) if rel.is_relative_to(folder) else rel
            out.append(f"{name}:{m['line']}:{m['col']}: {m['id']}")
    if res.returncode != 0:
        out.append(f"cppcheck exited with status {res.returncode}: {res.stderr.strip()[:200]}")
    return sorted(set(out))


def main(argv: list[str]) -> int:
    if not argv:
        print("usage: python -m cfgen.verify.misra FOLDER...", file=sys.stderr)
        return 2
    bad = 0
    for folder in argv:
        try:
            found = findings(folder)
        except SpecError as exc:
            print(f"cfgen: error: {exc}", file=sys.stderr)
            return 2
        for f in found:
            print(f"{folder}/{f}")
        print(f"{folder}: {'PASS' if not found else f'{len(found)} finding(s)'}")
        bad += bool(found)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
