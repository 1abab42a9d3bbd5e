"""The trajectory a closed-loop firmware run prints (templates/cortex_m/main.c.j2), read back exactly.

    tr = trace.parse(output)          # a FirmwareTrace: k, status, x, u, x_final, failures, extra
    tr.deviation(x_ref, u_ref)        # largest difference relative to each signal's range

Reals are printed as their IEEE bit patterns in hex (8 digits: float, 16: double) and decoded
bit for bit, so two runs can be compared for exact equality.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from cfgen.core.numbers import relative_error
from cfgen.core.toolchain import ToolError


@dataclass(frozen=True)
class FirmwareTrace:
    """A printed closed-loop run: rows for k = 0, every, 2*every, ... < steps."""

    k: np.ndarray        # sample index of each row (t = k * dt)
    status: np.ndarray   # NAME_step return value of each row
    x: np.ndarray        # (rows, n): plant state at sample k, before the step
    u: np.ndarray        # (rows,): control computed at sample k
    x_final: np.ndarray  # (n,): plant state after the last sample
    failures: int        # number of samples NAME_step refused (status & NAME_ERR_MASK)
    # "stack": bytes; "instructions_per_step" (mean), "instructions_worst_step": float
    extra: dict[str, Any] = field(default_factory=dict)

    def deviation(self, x_ref: ArrayLike, u_ref: ArrayLike) -> float:
        """Largest |difference| of the x columns and u from a reference run of the same rows, each
        relative to max(1, peak |reference signal|) (numbers.relative_error)."""
        return max(relative_error(self.x, x_ref), relative_error(self.u, u_ref))


def _reals(words: list[str]) -> np.ndarray:
    """Decode hex bit patterns (8 digits: float, 16: double) into float64, exactly."""
    if not words:
        return np.zeros(0)
    width = len(words[0])
    if width not in (8, 16) or any(len(w) != width for w in words):
        raise ToolError(f"unexpected real encoding in {words[:4]}")
    bits = np.array([int(w, 16) for w in words], dtype=np.uint32 if width == 8 else np.uint64)
    return bits.view(np.float32 if width == 8 else np.float64).astype(np.float64)


def parse(text: str) -> FirmwareTrace:
    """Parse the output of a closed-loop run (see templates/cortex_m/main.c.j2).

    Reals are decoded from their bit patterns, exactly (float or double)."""
    ks: list[int] = []
    status: list[int] = []
    words: list[str] = []
    final: np.ndarray | None = None
    failures: int | None = None
    extra: dict[str, Any] = {}
    n: int | None = None
    for line in text.splitlines():
        p = line.split()
        if not p:
            continue
        if p[0] == "CFGEN" and len(p) >= 2:
            if p[1] == "BEGIN":
                n = int(dict(kv.split("=") for kv in p[2:])["n"])
            elif p[1] == "END":
                failures = int(p[2].split("=")[1])
            elif p[1] == "STACK":
                extra["stack"] = int(p[2])
                extra["stack_window"] = int(p[3])
            elif p[1] == "TICKS":
                total, steps, reads, cal, cal_insns = map(int, p[2:7])
                per_tick = cal_insns / cal
                extra["instructions_per_tick"] = per_tick
                extra["instructions_per_step"] = (total / steps - reads) * per_tick
                if len(p) > 7:  # the worst single sample of the run
                    extra["instructions_worst_step"] = (int(p[7]) - reads) * per_tick
        elif p[0] == "S" and n is not None:
            if len(p) != n + 4:
                raise ToolError(f"malformed trajectory line: {line!r}")
            ks.append(int(p[1]))
            status.append(int(p[2]))
            words.extend(p[3:])
        elif p[0] == "F" and n is not None:
            final = _reals(p[2:])
    if n is None or final is None or failures is None:
        raise ToolError("incomplete trajectory output:\n" + "\n".join(text.splitlines()[-10:]))
    vals = _reals(words).reshape(len(ks), n + 1)
    return FirmwareTrace(k=np.array(ks, dtype=np.int64), status=np.array(status, dtype=np.int64),
                         x=vals[:, :n], u=vals[:, n], x_final=final, failures=failures, extra=extra)
