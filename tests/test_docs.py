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
