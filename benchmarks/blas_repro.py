"""Builds compared across BLAS core types: the generated files must not depend on the machine.

Each build runs in its own Python process under another OpenBLAS kernel set
(OPENBLAS_CORETYPE = Haswell, Prescott, SkylakeX, Sandybridge, or unset, whatever the
calling environment says), with NumPy's own SIMD dispatch narrowed to match the CPU
generation (NPY_DISABLE_CPU_FEATURES) and another PYTHONHASHSEED, and renders the
zero-order-hold examples (compressor: zoh-euler; zoh-rk4 variants in double and float).
Every rendered file must be byte-identical across the processes.

Only the core types this CPU can execute run: OpenBLAS makes no fallback when a forced core
type needs instructions the CPU lacks (SkylakeX on an AVX2-only AMD EPYC dies with SIGILL), so
each core type's instruction sets are checked against the CPU's flags (/proc/cpuinfo) first.
The report says which ran and which were left out, and why. On a CPU that is not x86-64, or
whose flags cannot be read, only the unset core type runs.

So that the comparison means something, each process also reports the OpenBLAS core it
really ran (OPENBLAS_VERBOSE=2) and the bits of scipy.linalg.expm on the compressor's ZOH
matrix, the computation cfgen used to do: when those bits differ between processes, the core
types really change the arithmetic, and the generated files still must not.

    .venv/bin/python benchmarks/blas_repro.py    # writes benchmarks/results/blas_repro.md
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULT = ROOT / "benchmarks" / "results" / "blas_repro.md"
CORE_TYPES = ("unset", "Haswell", "Prescott", "SkylakeX", "Sandybridge")
# the x86-64 instruction sets each forced core type's kernels execute (/proc/cpuinfo flag names;
# SSE3 is "pni" there)
NEEDS = {
    "unset": frozenset(),
    "Prescott": frozenset({"sse2", "pni"}),
    "Sandybridge": frozenset({"sse2", "pni", "avx"}),
    "Haswell": frozenset({"sse2", "pni", "avx", "avx2", "fma"}),
    "SkylakeX": frozenset({"sse2", "pni", "avx", "avx2", "fma", "avx512f", "avx512bw", "avx512vl", "avx512dq",
                           "avx512cd"}),
}
# NumPy dispatch groups a CPU of that generation lacks (AVX-512: X86_V4; AVX2/FMA: X86_V3)
_AVX512 = "X86_V4 AVX512_SKX AVX512_CLX AVX512_CNL AVX512_ICL AVX512_SPR"
NUMPY_OFF = {"Haswell": _AVX512, "Sandybridge": f"X86_V3 {_AVX512}", "Prescott": f"X86_V3 {_AVX512}"}
# label -> (spec source as in cfgen.app.shipped, integrator override, real override)
CASES = {
    "compressor (zoh-euler, double)": ("examples/compressor.toml", None, None),
    "compressor (zoh-rk4, double)": ("examples/compressor.toml", "zoh-rk4", None),
    "paper (zoh-rk4, float)": ("examples/paper.toml", "zoh-rk4", "float"),
    "order3 (zoh-rk4, double)": ("order:3", "zoh-rk4", None),
}


@dataclass(frozen=True)
class Run:
    core_type: str           # what was asked for
    cores: tuple[str, ...]   # what OpenBLAS reported (one per loaded OpenBLAS: NumPy's, SciPy's)
    expm_bits: str           # hash of scipy.linalg.expm on the compressor's ZOH matrix (the old way)
    files: dict[str, str]    # "case/file" -> sha256 of the rendered bytes


def child(labels: list[str]) -> None:
    """In the subprocess: render the cases and print the hashes as JSON."""
    import numpy as np
    from scipy.linalg import expm

    from cfgen import generate
    from cfgen.app import shipped
    from cfgen.codegen import discretize
    from cfgen.design import controller, model

    out: dict[str, str] = {}
    for label in labels:
        source, integrator, real = CASES[label]
        sp = shipped.spec_of(source)
        changes = {k: v for k, v in (("integrator", integrator), ("real", real)) if v}
        if changes:
            sp = sp.with_codegen(**changes)
        for name, data in generate.generate(sp).rendered.files.items():
            out[f"{label}/{name}"] = hashlib.sha256(data).hexdigest()
    sp = shipped.spec_of("examples/compressor.toml")
    A, _ = discretize.linear_block(controller.build(model.build(sp)))
    m, tau = A.shape[0], sp.codegen.dt
    aug = np.zeros((2 * m, 2 * m))
    aug[:m, :m], aug[:m, m:] = A * tau, np.eye(m) * tau
    old = expm(aug)
    print(json.dumps({"files": out, "expm": hashlib.sha256(np.ascontiguousarray(old).tobytes()).hexdigest()}))


def cpu_flags(cpuinfo: str | None = None) -> frozenset[str] | None:
    """The CPU's instruction-set flags, or None when they cannot be read (not Linux, not x86)."""
    if cpuinfo is None:
        try:
            cpuinfo = Path("/proc/cpuinfo").read_text()
        except OSError:
            return None
    m = re.search(r"^flags\s*:(.*)$", cpuinfo, re.M)  # x86's name; ARM's "Features" has other names
    return frozenset(m.group(1).split()) if m else None


def runnable(flags: frozenset[str] | None) -> dict[str, str | None]:
    """Per core type: None when this CPU can execute it, else why it is left out."""
    out: dict[str, str | None] = {}
    for core_type in CORE_TYPES:
        if not NEEDS[core_type]:
            out[core_type] = None
        elif flags is None:
            out[core_type] = "the CPU's x86 flags cannot be read"
        else:
            lacking = sorted(NEEDS[core_type] - flags)
            out[core_type] = f"the CPU lacks {', '.join(lacking)}" if lacking else None
    return out


def core_types_here() -> tuple[str, ...]:
    """The core types this CPU can execute, in CORE_TYPES's order."""
    return tuple(c for c, why in runnable(cpu_flags()).items() if why is None)


def environment(core_type: str, seed: int) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("OPENBLAS_", "NPY_", "PYTHONHASHSEED"))}
    if core_type != "unset":
        env["OPENBLAS_CORETYPE"] = core_type
        if core_type in NUMPY_OFF:
            env["NPY_DISABLE_CPU_FEATURES"] = NUMPY_OFF[core_type]
    env["OPENBLAS_VERBOSE"] = "2"  # prints "Core: NAME", the kernels really used
    env["OPENBLAS_NUM_THREADS"] = "1"
    env["PYTHONHASHSEED"] = str(seed)
    return env


def _one(core_type: str, seed: int, cases: tuple[str, ...]) -> Run:
    p = subprocess.run([sys.executable, __file__, "--child", *cases], env=environment(core_type, seed), cwd=ROOT,
                       capture_output=True, text=True, timeout=300)
    if p.returncode != 0:
        raise RuntimeError(f"build under OPENBLAS_CORETYPE={core_type} failed:\n{p.stderr[-2000:]}")
    res = json.loads(p.stdout.strip().splitlines()[-1])
    return Run(core_type, tuple(re.findall(r"^Core: (\S+)", p.stderr, re.M)), res["expm"], res["files"])


def runs(core_types: tuple[str, ...] | None = None, cases: tuple[str, ...] = tuple(CASES), jobs: int = 2) -> list[Run]:
    """One subprocess per core type (`jobs` at a time; by default those this CPU can execute), each
    rendering the cases (labels of CASES)."""
    core_types = core_types_here() if core_types is None else core_types
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        return list(pool.map(_one, core_types, range(1, len(core_types) + 1), [cases] * len(core_types)))


def identical(rs: list[Run]) -> dict[str, bool]:
    """Per compared file: the same bytes in every run."""
    names = sorted(set().union(*(r.files for r in rs)))
    return {n: len({r.files.get(n) for r in rs}) == 1 for n in names}


def report(rs: list[Run]) -> str:
    same = identical(rs)
    per_case = {label: [n for n in same if n.startswith(label + "/")] for label in CASES
                if any(n.startswith(label + "/") for n in same)}
    lines = [
        "Builds compared across BLAS core types: each build in its own process with OPENBLAS_CORETYPE set "
        "(NumPy's SIMD dispatch narrowed to the same CPU generation, another PYTHONHASHSEED). "
        "Made by `benchmarks/blas_repro.py`.",
        "",
        "| OPENBLAS_CORETYPE | core OpenBLAS ran | NPY_DISABLE_CPU_FEATURES | scipy expm bits (the old ZOH) |",
        "|---|---|---|---|",
    ]
    for r in rs:
        cores = ", ".join(sorted(set(r.cores))) or "not reported"
        lines.append(f"| {r.core_type} | {cores} | {NUMPY_OFF.get(r.core_type, '-')} | {r.expm_bits[:12]} |")
    distinct = len({r.expm_bits for r in rs})
    left_out = {c: why for c, why in runnable(cpu_flags()).items() if why and c not in {r.core_type for r in rs}}
    if left_out:
        lines += ["", "Left out on this CPU (a forced core type it cannot execute dies with SIGILL): "
                  + "; ".join(f"{c} ({why})" for c, why in left_out.items()) + "."]
    lines += [
        "",
        f"The old computation (scipy.linalg.expm) gave {distinct} different results over these {len(rs)} builds; "
        "cfgen's ZOH constants now come from mpmath and are rounded to double once.",
        "",
        "| case | files compared | identical |",
        "|---|---|---|",
    ]
    for label, names in per_case.items():
        lines.append(f"| {label} | {len(names)} | {'yes' if all(same[n] for n in names) else 'no'} |")
    total = len(same)
    lines += ["", f"{total} files x {len(rs)} builds: {'all identical' if all(same.values()) else 'DIFFERENT'}."]
    return "\n".join(lines) + "\n"


def main() -> int:
    rs = runs()
    RESULT.write_text(report(rs))
    print(RESULT.read_text(), end="")
    return 0 if all(identical(rs).values()) else 1


if __name__ == "__main__":
    if sys.argv[1:2] == ["--child"]:
        child(sys.argv[2:])
        sys.exit(0)
    sys.exit(main())
