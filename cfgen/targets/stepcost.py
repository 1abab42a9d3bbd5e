"""The cost of one NAME_step on a target: instructions per sample and the CPU load at the spec's dt.

`Target.step_cost` runs the folder's closed loop (controller and plant, from the spec's initial
state) on the target's emulator and counts the instructions of every NAME_step call (QEMU
-icount shift=0 with SysTick around the call: a count, the same on every run). `StepCost` holds
the mean and the worst sample of that run; `load` is the worst at one instruction per cycle,
against the time one sample has at the stated clock. That is a lower bound of the real load:
on a Cortex-M4F a floating-point divide or square root takes 14 cycles, a load 2, and flash
wait states add more at high clocks.

    cost = target.step_cost(folder, workdir, reference=kernels.reference.text, clock_hz=168e6)
    cost.load                    # worst instructions / (clock_hz * dt)
    format_cost_report(cost)     # the lines `cfgen build --target` prints
    target_json(sizes, cost)     # the folder's target.json, for a firmware CI to gate on
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass

from cfgen.targets.sizes import SizeReport

DEFAULT_CLOCK_HZ = 168e6  # an STM32F4's Cortex-M4F at its full clock; `cfgen build --clock-hz` changes it
MAX_STEPS = 1000          # samples counted: the first second at dt = 1 ms


@dataclass(frozen=True)
class StepCost:
    """Instructions of NAME_step over the first `steps` samples of the closed loop on a target."""

    real: str          # the build's real type
    steps: int         # samples counted
    mean: float        # instructions per NAME_step, mean over the samples
    worst: float       # the worst single sample
    refused: int       # samples NAME_step refused in that run (their path is shorter)
    dt: float          # the spec's sample time, s
    clock_hz: float    # the clock the load is stated for
    float_worst: float | None = None  # a double build on a single-precision FPU: the float build's worst
    float_note: str = ""  # why there is no float figure, when there is none

    @property
    def load(self) -> float:
        """The worst sample's share of one sample period at one instruction per cycle (a lower bound)."""
        return self.worst / (self.clock_hz * self.dt)

    @property
    def float_load(self) -> float | None:
        return None if self.float_worst is None else self.float_worst / (self.clock_hz * self.dt)


def steps_for(dt: float) -> int:
    """The samples counted: one second of the loop, at most MAX_STEPS."""
    return max(1, min(MAX_STEPS, int(round(1.0 / dt))))


def _mhz(hz: float) -> str:
    return f"{hz / 1e6:g} MHz"


def format_cost_report(cost: StepCost, title: str) -> str:
    """The lines `cfgen build --target` prints under the size report."""
    lines = [f"  step on the emulated {title}: {cost.worst:,.0f} instructions worst, {cost.mean:,.0f} mean, over "
             f"{cost.steps} samples of the closed loop; CPU load at dt = {cost.dt:g} s and {_mhz(cost.clock_hz)}: "
             f"at least {100 * cost.load:.1f}% (one instruction per cycle)"]
    if cost.refused:
        lines.append(f"  note: {cost.refused} of those samples were refused (a shorter path): the figure is of "
                     f"the rest")
    return "\n".join(lines)


def double_warning(cost: StepCost, title: str) -> str | None:
    """The warning for a double build on a single-precision FPU, with the float figure beside it."""
    if cost.real != "double" or (cost.float_worst is None and not cost.float_note):
        return None
    head = (f"a double build on the {title}'s single-precision FPU runs in software: {cost.worst:,.0f} "
            f"instructions per step worst (load at least {100 * cost.load:.1f}%)")
    if cost.float_worst is None:
        return f"{head}; no float build to compare: {cost.float_note}"
    return (f"{head}, against {cost.float_worst:,.0f} in float (at least {100 * (cost.float_load or 0):.1f}%); "
            f"`--real float` builds it")


def target_json(sizes: SizeReport, cost: StepCost | None) -> bytes:
    """target.json: the size and cost figures of the folder on its target, machine-readable."""
    doc = {
        "target": sizes.target, "title": sizes.title, "compiler": sizes.compiler, "command": sizes.command,
        "real": sizes.real,
        "flash_bytes": sizes.flash, "ram_bytes": sizes.ram, "state_bytes": sizes.state,
        "stack_bytes": sizes.stack, "stack_bounded": sizes.stack_bounded,
        "step": None if cost is None else {
            **{k: v for k, v in asdict(cost).items() if k not in ("float_note",)},
            "mean": round(cost.mean, 1), "worst": round(cost.worst, 1),
            "float_worst": None if cost.float_worst is None else round(cost.float_worst, 1),
            "load": float(f"{cost.load:.6g}"),
            "float_load": None if cost.float_load is None else float(f"{cost.float_load:.6g}"),
            "unit": "instructions per NAME_step (QEMU -icount shift=0); load at one instruction per cycle",
        },
    }
    return (json.dumps(doc, indent=2, sort_keys=True) + "\n").encode()
