"""The scaling and classical-backstepping benchmarks run (quick mode, into a temporary folder),
and `cfgen build` does not import scipy or matplotlib (docs/scaling.md)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _run(script: str, out: Path) -> str:
    res = subprocess.run([sys.executable, str(ROOT / "benchmarks" / script), "--quick", "--out", str(out)],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    return res.stdout


def _rows(md: Path) -> list[list[str]]:
    """The body rows of the first Markdown table in md, as cells."""
    rows = [ln.strip("|").split("|") for ln in md.read_text().splitlines() if ln.startswith("| ")]
    return [[c.strip() for c in r] for r in rows[1:]]


def _number(cell: str) -> float:
    return float(cell.replace(",", "").split()[0])


@pytest.mark.slow
def test_scaling_quick(tmp_path: Path) -> None:
    _run("scaling.py", tmp_path)
    md, png = tmp_path / "scaling.md", tmp_path / "scaling.png"
    assert png.stat().st_size > 10_000
    rows = _rows(md)
    assert [(r[0], r[1]) for r in rows] == [("1", "10"), ("2", "10")]
    for r in rows:  # every column measured: operations, seconds, lines, bytes, text, instructions per step
        assert all(_number(c) > 0 for c in r[2:]), r
    per_step = [_number(r[8]) for r in rows]
    assert per_step[1] > per_step[0]  # order 2 does more per step than order 1


@pytest.mark.slow
def test_classical_grows_faster_than_command_filtering(tmp_path: Path) -> None:
    _run("classical.py", tmp_path)
    assert (tmp_path / "classical.png").stat().st_size > 10_000
    rows = _rows(tmp_path / "classical.md")
    assert [r[0] for r in rows] == ["1", "2", "3", "4"]
    cfgen = [_number(r[2]) for r in rows]
    classical = [_number(r[5]) for r in rows]
    assert classical[-1] / classical[0] > 2 * (cfgen[-1] / cfgen[0])
    steps_c = [b / a for a, b in zip(classical, classical[1:], strict=False)]
    steps_f = [b / a for a, b in zip(cfgen, cfgen[1:], strict=False)]
    assert steps_c[-1] > steps_f[-1]  # and its growth per order is larger at the end


CHILD = r"""
import sys
from cfgen.app import cli
status = cli.main(["build", "--order", "2", "--out", sys.argv[1]])
heavy = sorted({m.split(".")[0] for m in sys.modules} & {"scipy", "matplotlib"})
print(status, ",".join(heavy) or "-")
"""


@pytest.mark.slow
def test_build_imports_neither_scipy_nor_matplotlib(tmp_path: Path) -> None:
    res = subprocess.run([sys.executable, "-c", CHILD, str(tmp_path / "o2")], capture_output=True, text=True,
                         timeout=300, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split()[-2:] == ["0", "-"], res.stdout
    assert (tmp_path / "o2" / "order2.c").is_file()


@pytest.mark.slow
def test_zoh_order_quick() -> None:
    """benchmarks/zoh_order.py --quick: a row per order with its time, and the hash of the files."""
    res = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "zoh_order.py"), "--quick"],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    rows = [ln for ln in res.stdout.splitlines() if ln.startswith("| ") and ln[2].isdigit()]
    assert [r.split("|")[1].strip() for r in rows] == ["2 (7)", "4 (13)"]
    assert all(0 < _number(r.split("|")[2]) < 30 for r in rows) and "this checkout: `" in res.stdout
