"""Documentation that cannot go stale: the generated files' comments, and the docs/ pages."""

from __future__ import annotations

import re
import tomllib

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
    first = {k: {row[k] for row in table.values()} for k in ("NaN x1, 1 sample", "inf x1, 1 sample")}
    assert "NaN and infinity survived: every build." in text and first == {k: {"yes"} for k in first}
    glitch = {e: row[next(k for k in row if k.startswith("glitch"))] for e, row in table.items()}
    named = re.search(r"A one-sample glitch is not survived\*\* by ([^;]+);", text)
    assert named and re.findall(r"(\w+) \(\+", named.group(1)) == [e for e, c in glitch.items() if c != "yes"]
    assert "none of them diverges" in text and "unbounded" not in glitch.values()
    assert "10 samples (5 ms on arm) are survived everywhere" in text
    assert {row[k] for row in table.values() for k in ("frozen 10", "refused (NaN) 10")} == {"yes"}
    # the dropout bullet, example by example: (frozen 100, refused 100, frozen 500, refused 500)
    dropouts = {"arm": ("no", "no", "no", "no"), "compressor": ("no", "yes", "unbounded", "yes"),
                "order3": ("yes", "yes", "unbounded", "unbounded"), "order5": ("no", "unbounded", "no", "no")}
    for example, cells in dropouts.items():
        got = tuple(table[example][f"{how} {k}"] for k in (100, 500) for how in ("frozen", "refused (NaN)"))
        assert got == cells, example
    assert "order3 survives 100 samples and diverges after 500, frozen or refused" in text
