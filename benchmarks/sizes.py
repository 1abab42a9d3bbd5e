"""Flash, RAM and stack on a Cortex-M4F, and instructions per step in QEMU.

For the paper example and the family's orders 3 and 5, in float and in double:
`cfgen build --target cortex-m4` figures (flash = text + rodata of NAME.c, RAM = sizeof
state + data + bss, worst-case static stack of NAME_step without libm), and the average
instruction count of NAME_step over a 2 s closed-loop run in QEMU (-icount, SysTick in
40-instruction ticks). Writes benchmarks/results/sizes.md.

    .venv/bin/python benchmarks/sizes.py
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from cfgen import family, generate
from cfgen import spec as specmod
from cfgen.targets import registry, sizes, trace

ROOT = Path(__file__).resolve().parent.parent
STEPS = 2000  # 2 s


def main() -> int:
    target = registry.get(registry.DEFAULT)
    cases = [("paper", specmod.load(ROOT / "examples" / "paper.toml")), ("order3", family.spec(3)),
             ("order5", family.spec(5))]
    lines = ["| controller | real | flash (B) | RAM (B) | stack of step, own code (B) | instructions per step (QEMU) "
             "| double-precision symbols |", "|---|---|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as tmp:
        for label, base in cases:
            for real in ("float", "double"):
                sp = base.with_codegen(real=real)
                folder = Path(tmp) / f"{sp.name}_{real}"
                gen, _ = generate.build(sp, folder, target=target.name)
                r = gen.sizes
                # the count covers good samples only (a refused one skips the kernel: checked below)
                steps = STEPS
                sin, cos = ("sinf(t)", "cosf(t)") if real == "float" else ("sin(t)", "cos(t)")
                y_r = (sin, cos) if sp.design.reference == "exact" else sin  # exact: r = (y_r, y_r')
                elf = target.build_firmware(folder, folder / "count", steps, sp.initial.x, y_r, every=steps,
                                            count_instructions=True)
                out, _ = target.run(elf, timeout=300, icount=True)
                run = trace.parse(out)
                if run.failures:
                    raise SystemExit(f"{label} {real}: {run.failures} refused samples in the counted run")
                ips = run.extra["instructions_per_step"]
                dbl = sizes.double_precision_symbols(r.undefined)
                lines.append(f"| {label} | {real} | {r.flash} | {r.ram} | {r.stack} | {ips:,.0f} | "
                             f"{', '.join(dbl) if dbl else 'none'} |")
                print(lines[-1], flush=True)
    out = ROOT / "benchmarks" / "results" / "sizes.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(f"{target.title} ({target.command}), Euler integrator, dt = 1 ms. Made by `benchmarks/sizes.py`.\n"
                   "Stack: NAME_step's worst call chain within NAME.c; the C library's expf (float) or its\n"
                   "software double routines (double) add their own.\n\n"
                   + "\n".join(lines) + "\n")
    print(f"wrote {out.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
