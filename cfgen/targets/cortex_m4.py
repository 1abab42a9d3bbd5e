"""Cortex-M4F: hard float, FPv4-SP (single precision), emulated by QEMU's mps2-an386.

The one shipped target, and the model of a new one: a module of cfgen/targets/ whose TARGET is
a `Target` (cfgen.targets finds it; `cfgen build --target NAME` then accepts it).
"""

from __future__ import annotations

from cfgen.targets.base import Target

TARGET = Target(
    name="cortex-m4",
    title="Cortex-M4F",
    cpu_flags=("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"),
    qemu_machine="mps2-an386",
)
