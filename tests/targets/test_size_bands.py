"""Every shipped folder's firmware size stays within its committed band (tests/data/size_bands.toml):
Cortex-M4F flash and static stack of NAME.c, and the line count of NAME.c."""

from __future__ import annotations

import tomllib

import pytest
from conftest import ROOT

from cfgen.targets import registry

BANDS = tomllib.loads((ROOT / "tests" / "data" / "size_bands.toml").read_text())
FOLDERS = sorted(p.name for p in (ROOT / "generated").iterdir() if p.is_dir())


def test_every_shipped_folder_has_a_band():
    assert sorted(BANDS["folders"]) == FOLDERS


@pytest.mark.slow
@pytest.mark.parametrize("name", FOLDERS)
def test_size_within_band(name, tmp_path):
    band, lo, hi = BANDS["folders"][name], BANDS["low"], BANDS["high"]
    r = registry.get("cortex-m4").measure(ROOT / "generated" / name, tmp_path)
    lines = len((ROOT / "generated" / name / f"{name}.c").read_text().splitlines())
    assert lo * band["flash"] <= r.flash <= hi * band["flash"], (name, "flash", r.flash, band["flash"])
    assert lo * band["stack"] <= r.stack <= hi * band["stack"], (name, "stack", r.stack, band["stack"])
    assert lo * band["lines"] <= lines <= BANDS["lines_high"] * band["lines"], (name, "lines", lines, band["lines"])
