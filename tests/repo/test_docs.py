"""Documentation that cannot go stale: the generated files' comments, and the docs/ pages."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tomllib
from pathlib import Path

import pytest
from conftest import ROOT

from cfgen import generate
from cfgen import spec as specmod


# Specs that between them take every branch of the comment blocks of the templates: guard limits
# on x and u or none, actuator limits, safe_u = "hold", float, the designs beyond the paper.
def paper_with(**sections) -> specmod.Spec:
    """examples/paper.toml with whole sections replaced (a value of None drops the section)."""
    with open(ROOT / "examples" / "paper.toml", "rb") as fh:
        d = tomllib.load(fh)
    for key, value in sections.items():
        d.pop(key, None) if value is None else d.__setitem__(key, value)
    return specmod.from_dict(d)


COMMENT_CASES = {
    "paper": lambda: specmod.load(ROOT / "examples" / "paper.toml"),
    "arm": lambda: specmod.load(ROOT / "examples" / "arm.toml"),  # actuator limits, per-state x limits
    "compressor": lambda: specmod.load(ROOT / "examples" / "compressor.toml"),
    "guarded": lambda: paper_with(guard={"u_abs_max": 100, "safe_u": "hold", "x_min": -5},
                                  actuator={"u_min": -50, "u_max": 50}),
    "unguarded": lambda: paper_with(guard=None),
    "float_weights": lambda: paper_with(design={"network": "weights"}, control={
        "k": [5, 20], "eps": 1, "sigma": 0.1, "h": 20, "theta_max": 10},
        codegen={"real": "float", "dt": 0.001, "integrator": "rk4"}),
}

RUN_TOGETHER = re.compile(r"\S \*( {2,}|$)")  # "safe u = 0 *   plausible x": a second comment line's " * "


def block_comments(source: str) -> list[tuple[int, list[str]]]:
    """The multi-line /* ... */ comments of C source: (first line number, the lines between)."""
    found = []
    for m in re.finditer(r"/\*(.*?)\*/", source, re.S):
        lines = m.group(1).split("\n")
        if len(lines) > 1:
            found.append((source.count("\n", 0, m.start()) + 1, lines[1:-1]))
    return found


def comment_faults(name: str, source: str) -> list[str]:
    """Lines of a block comment that are not one ` * ` line each: two run together, or a bare line."""
    faults = []
    for start, inner in block_comments(source):
        for k, line in enumerate(inner, start + 1):
            if not re.match(r"^\s*\*( |$)", line) or RUN_TOGETHER.search(line):
                faults.append(f"{name}:{k}: {line!r}")
    return faults


def test_comment_check_finds_the_faults_of_issue_18():
    """The check itself, on the two faults the shipped paper.h had (lines 23 and 60) and a sound block."""
    bad = ("/**\n *   runtime guard    |g_i| >= 1e-06, safe u = 0 *   plausible x   x >= -10000\n\n */\n"
           "/**\n * PAPER_ERR_U_RANGE (16): |u| > PAPER_U_ABS_MAX *     (never returned here).\n */\n")
    assert len(comment_faults("bad.h", bad)) == 3
    assert comment_faults("good.h", "/**\n * a = 2 * b, and\n *\n *   x * y\n */\nint x; /* one */\n") == []


@pytest.mark.parametrize("case", sorted(COMMENT_CASES))
def test_no_two_comment_lines_run_together_in_a_rendered_file(case):
    files = generate.generate(COMMENT_CASES[case]()).rendered.files
    faults = [f for name, data in files.items() if name.endswith((".h", ".c"))
              for f in comment_faults(name, data.decode())]
    assert faults == []


# -- docs/faults.md: its figures are the committed benchmarks/results/faults.md --------------------

COPY = re.compile(r"<!-- (benchmarks/results/[\w.-]+\.md) -->\n(.*?)<!-- end -->", re.S)


def fault_table() -> tuple[str, dict[str, dict[str, str]]]:
    """The committed fault results: their heading, and each example's cell per scenario."""
    text = (ROOT / "benchmarks" / "results" / "faults.md").read_text()
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in text.splitlines() if line.startswith("| ")]
    head, body = rows[0], rows[1:]
    return text.splitlines()[0], {r[0]: dict(zip(head[1:], r[1:], strict=True)) for r in body}


def findings() -> str:
    return " ".join((ROOT / "docs" / "faults.md").read_text().split("Findings (", 1)[1].split())


@pytest.mark.parametrize("page", sorted(p.name for p in (ROOT / "docs").glob("*.md")))
def test_a_results_table_copied_into_docs_is_the_committed_one(page):
    text = (ROOT / "docs" / page).read_text()
    for source, copy in COPY.findall(text):
        assert copy == (ROOT / source).read_text(), f"docs/{page}: run scripts/update-readme"


def test_faults_doc_quotes_the_committed_survival_count():
    """Issue #18: docs/faults.md said 58 of 72 while the results said 65 of 84."""
    heading, _ = fault_table()
    counted = re.fullmatch(r"# Fault scenarios: (\d+) of (\d+) survived", heading)
    assert counted, heading
    doc = (ROOT / "docs" / "faults.md").read_text()
    assert set(re.findall(r"\b(\d+) of (\d+)\b", doc)) == {counted.groups()}
    assert "<!-- benchmarks/results/faults.md -->" in doc


def test_faults_doc_findings_are_the_committed_table():
    _, table = fault_table()
    text = findings()
    every = re.search(r"Every scenario survived: ([\w, ]+)\.", text)
    assert every and every.group(1).split(", ") == [e for e, row in table.items() if set(row.values()) == {"yes"}]
    first = {k: {row[k] for row in table.values()}
             for k in ("NaN x1, 1 sample", "inf x1, 1 sample", "1e30 x1, 1 sample")}
    assert "NaN and infinity survived: every build." in text and "1e30 survived: every build." in text
    assert first == {k: {"yes"} for k in first}
    glitch = {e: row[next(k for k in row if k.startswith("glitch"))] for e, row in table.items()}
    named = re.search(r"A one-sample glitch is not survived\*\* by ([^;]+);", text)
    assert named and re.findall(r"(\w+) \(\+", named.group(1)) == [e for e, c in glitch.items() if c != "yes"]
    assert "order5 diverges, its estimates within their bound" in text
    assert [e for e, c in glitch.items() if c == "unbounded"] == ["order5"]
    assert "10 samples (5 ms on arm) are survived everywhere" in text
    assert {row[k] for row in table.values() for k in ("frozen 10", "refused (NaN) 10")} == {"yes"}
    # the dropout bullet, example by example: (frozen 100, refused 100, frozen 500, refused 500)
    dropouts = {"arm": ("yes",) * 4, "compressor": ("yes",) * 4,
                "order3": ("yes", "yes", "yes", "yes"), "order5": ("unbounded",) * 4}
    for example, cells in dropouts.items():
        got = tuple(table[example][f"{how} {k}"] for k in (100, 500) for how in ("frozen", "refused (NaN)"))
        assert got == cells, example
    assert "order3 survives 100 and 500 samples, frozen or refused" in text
    assert "order5 diverges after 100 and after 500, frozen or refused" in text


# -- every command shown in docs/ runs ---------------------------------------------------------------
# A command shown is a line of a code block (indented by four spaces, as the README's two commands that
# tests/repo/test_readme.py reads, or fenced as sh/bash/console) that starts with one of the programs below,
# with its continuation lines (a trailing backslash) and its here-document; and an inline span that
# starts with .venv/bin/. Each runs in page order, with bash, in a copy of the checkout (so nothing it
# writes lands in the repository), with .venv/bin first on PATH, and must exit 0.

PROGRAM = re.compile(r"^(\.venv/bin/\S+|cfgen|python3?|pip|scripts/\S+|cppcheck|cc|arm-none-eabi-gcc|cmake|make)( |$)")
SHELL_FENCES = ("sh", "bash", "console", "shell")
FAULTS_FULL = "10^6-step runs of every shipped build, about a minute and a half on 2 cores"

# Run by another test of the suite (which names the script), not again here: command -> (test file, why).
ELSEWHERE = {
    ".venv/bin/python benchmarks/perf.py": ("tests/targets/test_perf.py", "all shipped folders take minutes: the test "
                                            "runs its --quick form"),
    ".venv/bin/python benchmarks/perf.py --quick": ("tests/targets/test_perf.py",
                                                    "the test runs it (--out TMP) and checks its figures"),
    ".venv/bin/python benchmarks/robustness.py": ("tests/verify/test_faults.py",
                                                  f"{FAULTS_FULL}: the test runs --quick"),
    ".venv/bin/python benchmarks/fuzz.py": ("tests/spec/test_fuzz.py", "2,000 cases: the test runs it at scale 0.02"),
    ".venv/bin/python benchmarks/blas_repro.py": ("tests/codegen/test_repro.py", "the test runs its builds under the "
                                                  "core types this CPU can execute"),
}
# Run in a quick form: command -> (the form run, why).
QUICK = {
    ".venv/bin/python -m pytest -q": (".venv/bin/python -m pytest -q -n 0 --co tests/repo/test_readme.py",
                                      "it is the suite this test is part of: collected, not run"),
    ".venv/bin/python -m pytest -q -n 0": (".venv/bin/python -m pytest -q -n 0 --co tests/repo/test_readme.py",
                                           "the suite in one process: collected, not run"),
    '.venv/bin/python -m pytest -q -m "not slow"': ('.venv/bin/python -m pytest -q -n 0 -m "not slow" --co tests/core',
                                                   "the fast tier of the suite this test is part of: collected"),
    ".venv/bin/python -m pytest -q tests/codegen": (".venv/bin/python -m pytest -q -n 0 --co tests/codegen",
                                                   "one stage of the suite this test is part of: collected"),
    ".venv/bin/python benchmarks/suite.py": (".venv/bin/python benchmarks/suite.py --from "
                                             "benchmarks/results/suite-after.txt",
                                             "it runs the whole suite: its documented --from form instead"),
    ".venv/bin/python benchmarks/network.py": (".venv/bin/python benchmarks/network.py --quick",
                                               "its quick mode: the full run compiles 14 loops and runs 2 minutes of "
                                               "simulated time"),
    ".venv/bin/python benchmarks/f_model.py": (".venv/bin/python benchmarks/f_model.py --quick",
                                               "its quick mode: the full run is 8 loops of 40 s"),
    ".venv/bin/python benchmarks/designs.py": (".venv/bin/python benchmarks/designs.py --quick",
                                               "its quick mode: the full run compiles 32 loops"),
    ".venv/bin/python benchmarks/robustness.py --theta-max 30 40 50 70 100 1e9": (
        ".venv/bin/python benchmarks/robustness.py --theta-max 40", "one bound: the six take half a minute"),
    ".venv/bin/python benchmarks/sigint_start.py": (".venv/bin/python benchmarks/sigint_start.py --runs 4",
                                                    "4 SIGINTs: each of the 40 starts a cfgen build"),
    ".venv/bin/python tests/codegen/test_rbf_lean.py": (".venv/bin/python tests/codegen/test_rbf_lean.py 2",
                                                "order 2 only: the other orders are that file's own test cases"),
    "cfgen fmu generated/paper --out DIR [--force]": ("cfgen fmu generated/paper --out fmu_dir --force",
                                                      "a usage line: DIR and the option filled in"),
    "cfgen build --spec examples/paper.toml --fmu [DIR]": ("cfgen build --spec examples/paper.toml --fmu",
                                                           "a usage line: the default DIR"),
    "cfgen tune examples/paper.toml --out paper_tuned.toml --u-max 15": (
        "cfgen tune examples/paper.toml --out paper_tuned.toml --u-max 15 --evaluations 40 --starts 1 --keep-design",
        "1500 evaluations take about a minute: 40, one start, the spec's design (the commands after it read "
        "paper_tuned.toml; tests/tune/test_tune.py searches the designs)"),
    "cppcheck --addon=misra --std=c99 --language=c -q -I FOLDER --suppressions-list=$(python -c 'import "
    "cfgen.verify.misra as m; print(m.suppressions_file())') FOLDER": (
        "cppcheck --addon=misra --std=c99 --language=c -q -I generated/paper --suppressions-list=$(python -c "
        "'import cfgen.verify.misra as m; print(m.suppressions_file())') generated/paper", "FOLDER filled in"),
    "cfgen robust SPEC_OR_FOLDER [--samples N] [--seed S] [--jobs J] [--scheduler ADDRESS]": (
        "cfgen robust examples/paper.toml --samples 8 --duration 2 --no-plots",
        "a usage line: SPEC_OR_FOLDER filled in, 8 plants of 2 s (the default 1000 of 20 s take minutes)"),
}
TUNE_RUNS = ("seven cfgen tune runs, each compiling its designs and confirming with a 20 to 200 s reference run: "
             "minutes even at 4 evaluations; cfgen tune itself runs above, in tuning.md's own example")
NOT_RUN = {
    "pip install fmpy": "it installs from the network into the shared venv; scripts/setup installs fmpy "
                        "(constraints.txt) and tests/verify/test_fmu.py uses it",
    ".venv/bin/python benchmarks/tune.py": TUNE_RUNS,
    "pip install 'cfgen[cluster]'": "it installs from the network into the shared venv",
    "cfgen robust examples/paper.toml --samples 100000 --scheduler tcp://HOST:8786": "it needs a Dask scheduler "
    "at HOST; the same campaign on this machine runs above in the usage line's quick form",
    "cfgen tune SPEC --out TUNED.toml [--u-max U] [--budget SECONDS] [--evaluations N] [--seed S]": "a usage "
    "line: the example that follows it is run (a tune compiles every design: a second run costs as much)",
    ".venv/bin/python benchmarks/tune.py --timing": "it times two cfgen tune runs with every default (1500 "
                                                    "evaluations, no time limit): several minutes",
    ".venv/bin/python benchmarks/tune.py --robust": "it times two cfgen tune runs of the paper with every default "
                                                    "(a robust and a nominal one): about 3 minutes of CPU; the tune "
                                                    "itself runs above, in tuning.md's own example",
}

# Known to fail: command -> (what its output says, why). The test runs it and requires that failure, so
# the entry must go (and the command then runs as shown) once it is fixed.
KNOWN_BROKEN = {
    ".venv/bin/python benchmarks/budget.py": (
        "max_operations=10**9",  # the child's spec, in the CalledProcessError (its refusal goes to its stderr)
        "it measures generation beyond the budget on purpose (max_operations = 10**9), which the cap "
        "limits.MAX_OPERATIONS_CAP refuses since commit 065de97"),
}


def shown_commands(text: str) -> list[str]:
    """The commands a page shows, in order, each once (see above)."""
    lines, found, fence, i = text.split("\n"), [], None, 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("```"):
            fence = None if fence is not None else line[3:].strip()
        body = line[4:] if line.startswith("    ") and fence is None else line if fence in SHELL_FENCES else None
        if body is not None and PROGRAM.match(body):
            cmd, i = joined(lines, i, body)
            found.append(cmd)
        i += 1
    found += re.findall(r"`(\.venv/bin/[^`]+)`", text)
    return list(dict.fromkeys(found))


def joined(lines: list[str], i: int, cmd: str) -> tuple[str, int]:
    """A command with its continuation lines and here-document; its trailing comment dropped."""
    while cmd.endswith("\\") and i + 1 < len(lines):
        i += 1
        cmd = cmd[:-1].rstrip() + " " + lines[i].strip()
    heredoc = re.search(r"<<\s*'?(\w+)'?", cmd)
    if not heredoc:
        return re.sub(r"\s+# .*$", "", cmd).rstrip(), i
    body = []
    while i + 1 < len(lines) and lines[i + 1].strip() != heredoc.group(1):
        i += 1
        body.append(lines[i][4:])
    return "\n".join([cmd, *body, heredoc.group(1)]), i + 1


def doc_commands() -> dict[str, list[str]]:
    return {p.name: cmds for p in sorted((ROOT / "docs").glob("*.md")) if (cmds := shown_commands(p.read_text()))}


def test_shown_commands_finds_blocks_continuations_heredocs_and_inline_spans():
    text = ("Run\n\n    .venv/bin/cfgen verify generated/paper    # a comment\n    x_i' = g_i x_{i+1}\n"
            "    cppcheck -q \\\n        FOLDER\n    python - <<'EOF'\n    print(1)\n    EOF\n\n"
            "```sh\ncfgen check examples/paper.toml\n```\n```toml\ncfgen = 1\n```\n"
            "and `.venv/bin/python benchmarks/x.py` writes; `cfgen verify` is a name.\n")
    assert shown_commands(text) == [".venv/bin/cfgen verify generated/paper", "cppcheck -q FOLDER",
                                    "python - <<'EOF'\nprint(1)\nEOF", "cfgen check examples/paper.toml",
                                    ".venv/bin/python benchmarks/x.py"]


def test_every_stated_exception_is_a_command_a_doc_shows():
    shown = {c for cmds in doc_commands().values() for c in cmds}
    stated = set(ELSEWHERE) | set(QUICK) | set(NOT_RUN) | set(KNOWN_BROKEN)
    assert stated <= shown, stated - shown
    for cmd, (test, _) in ELSEWHERE.items():
        script = cmd.split()[1]
        assert Path(script).stem in (ROOT / test).read_text(), f"{test} no longer runs {script}"


def sandbox(tmp_path: Path) -> Path:
    """A copy of the checkout for the commands to run in: its files but not the package (cfgen and its
    templates come from the venv's editable install) and the venv itself (a link)."""
    box = tmp_path / "checkout"
    junk = shutil.ignore_patterns("__pycache__", "*.pyc", "out", "fmu")
    for name in ("README.md", "pyproject.toml", "constraints.txt"):
        (box / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, box / name)
    for name in ("benchmarks", "docs", "examples", "generated", "scripts", "tests"):
        shutil.copytree(ROOT / name, box / name, ignore=junk)
    (box / ".venv").symlink_to(ROOT / ".venv")
    return box


@pytest.mark.slow
@pytest.mark.parametrize("page", sorted(doc_commands()))
def test_every_command_shown_in_a_doc_page_runs(page, tmp_path):
    box = sandbox(tmp_path)
    env = {**os.environ, "PATH": f"{box / '.venv' / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}"}
    for cmd in doc_commands()[page]:
        if cmd in NOT_RUN or cmd in ELSEWHERE:
            continue
        run = QUICK[cmd][0] if cmd in QUICK else cmd
        res = subprocess.run(["bash", "-c", run], cwd=box, env=env, capture_output=True, text=True, timeout=900)
        said = f"docs/{page}: `{run}` exited {res.returncode}:\n{res.stdout[-2000:]}\n{res.stderr[-2000:]}"
        if cmd in KNOWN_BROKEN:
            assert res.returncode != 0 and KNOWN_BROKEN[cmd][0] in res.stdout + res.stderr, f"fixed? {said}"
            continue
        assert res.returncode == 0, said
