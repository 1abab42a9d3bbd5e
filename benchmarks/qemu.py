"""The paper example's float controller on an emulated Cortex-M4F: time and agreement.

Runs the closed loop (generated C step and plant, RK4 plant with 4 sub-steps, u held) for
20 s at 1 ms in qemu-system-arm (mps2-an386), and the same program built for the host; compares
the emulated trajectory with the host float build and with cfgen's double-precision reference.
Writes benchmarks/results/qemu.md.

    .venv/bin/python benchmarks/qemu.py
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cfgen.app import shipped
from cfgen.oracle.simulation import simulate_sampled
from cfgen.targets import firmware, registry, trace

ROOT = Path(__file__).resolve().parent.parent
NAME, STEPS = "paper_float", 20_000


def main() -> int:
    folder = ROOT / "generated" / NAME
    spec = shipped.spec_of(shipped.SHIPPED[NAME])
    target = registry.get(registry.DEFAULT)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.time()
        elf = target.build_firmware(folder, Path(tmp) / "fw", STEPS, (0.0, 0.0), "sinf(t)")
        build_s = time.time() - t0
        out, run_s = target.run(elf, timeout=300)
        exe = firmware.build_host(folder, Path(tmp) / "host", STEPS, (0.0, 0.0), "sinf(t)")
        host_out, _ = firmware.run_host(exe)
    q, h = trace.parse(out), trace.parse(host_out)
    ref = simulate_sampled(spec.with_codegen(real="double"), STEPS * spec.codegen.dt, substeps=4)
    vs_host = q.deviation(h.x, h.u)
    same = float(np.mean(np.all(q.x == h.x, axis=1) & (q.u == h.u)))
    vs_ref = q.deviation(ref.x[:STEPS], ref.u[:STEPS])
    text = (f"`{NAME}` closed loop, {STEPS} samples (20 s at 1 ms), qemu-system-arm -M mps2-an386. "
            "Made by `benchmarks/qemu.py`.\n\n"
            "| build + link | QEMU run | vs host float build | bit-identical samples | vs double reference |\n"
            "|---|---|---|---|---|\n"
            f"| {build_s:.2f} s | {run_s:.2f} s | {vs_host:.1e} | {same:.0%} | {vs_ref:.1e} |\n\n"
            "Deviations: largest |difference| of x1, x2 and u, each relative to max(1, peak |signal|).\n")
    out_path = ROOT / "benchmarks" / "results" / "qemu.md"
    out_path.write_text(text)
    print(text + f"wrote {out_path.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
