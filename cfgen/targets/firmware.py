"""The closed-loop firmware main of a generated folder, and its host build.

    write_main(folder, path, steps, x0, y_r)       # templates/<harness>/main.c.j2, rendered
    exe = build_host(folder, workdir, steps, x0, y_r)
    out, seconds = run_host(exe)                   # then targets.trace.parse(out)

The main runs NAME_step in closed loop with the plant NAME_plant (RK4, u held over the sample)
and prints the trajectory (see targets.trace). The same main builds for a target's image
(`Target.build_firmware`, with the harness's startup code and linker script) and, with
-DCFGEN_HOST, for the host with the host C compiler (toolchain.host_cc), so both print the
same trajectory. Both builds use -ffp-contract=off (GCC otherwise fuses a*b+c into FMA on the
M4F), so + - * / and sqrt give the same bits on both; the libm transcendental functions
(newlib's expf vs glibc's) may differ by an ulp. The folder's facts (name, order) come from
its spec.json.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from cfgen.core.templating import render_template
from cfgen.core.toolchain import host_cc, run, run_timed
from cfgen.plan import plan
from cfgen.spec.folder import load_spec

HOST_FLAGS = ["-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror"]
HARNESS = "cortex_m"  # the templates folder of the Cortex-M harness (main, startup, linker script, fault handler)


def _c_literal(v: float) -> str:
    """An exact C99 literal of a double (hex float); cast to NAME_real at compile time."""
    return f"(real){float(v).hex()}"


def write_main(folder: Path | str, path: Path | str, steps: int, x0: Sequence[float],
               y_r: str | Sequence[str] | None, *, every: int = 1, substeps: int = 4, measure_stack: bool = False,
               count_instructions: bool = False, stack_window: int = 4096, harness: str = HARNESS,
               reference: str | None = None) -> Path:
    """Render the closed-loop main (templates/<harness>/main.c.j2) of the folder to `path`.

    y_r is a C expression in t (NAME_real, t = k * NAME_DT) and k (long),
    e.g. "sinf(t)" for a float build; for a folder with [design] reference = "exact" (whose step
    takes r = (y_r, y_r')) it is the pair of expressions (y_r, y_r'), e.g. ("sinf(t)", "cosf(t)").
    y_r = None takes the reference from `reference`, the C text of the folder's reference kernel
    (`printed.Kernels.reference`: `reference_kernel(t, r)` in NAME_real, as example/main.c has it)."""
    spec = load_spec(folder)
    exact = plan.of(spec).exact
    if y_r is None:
        if reference is None:
            raise ValueError("y_r = None needs the reference kernel's C text")
        y_r = ("cfgen_r(t, 0)", "cfgen_r(t, 1)") if exact else "cfgen_r(t, 0)"
    pair = (y_r,) if isinstance(y_r, str) else tuple(y_r)
    if len(pair) != (2 if exact else 1):
        raise ValueError(f"y_r: expected {'(y_r, dy_r)' if exact else 'one C expression'} for the reference "
                         f"input of {spec.name}_step (reference = {spec.design.reference!r})")
    if len(x0) != spec.n:
        raise ValueError(f"x0 has {len(x0)} entries, the plant order is {spec.n}")
    if steps < 1 or every < 1 or substeps < 1:
        raise ValueError("steps, every and substeps must be positive")
    text = render_template(f"{harness}/main.c.j2", name=spec.name, steps=int(steps), every=int(every),
                  substeps=int(substeps), x0=[_c_literal(v) for v in x0], r=pair, measure_stack=measure_stack,
                  count_instructions=count_instructions, stack_window=int(stack_window), reference=reference)
    path = Path(path)
    path.write_text(text)
    return path


def build_host(folder: Path | str, workdir: Path | str, steps: int, x0: Sequence[float], y_r: str | Sequence[str], *,
               every: int = 1, substeps: int = 4, cc: str | None = None) -> Path:
    """Build the same closed-loop main for the host (-DCFGEN_HOST); returns the executable."""
    folder, workdir = Path(folder).resolve(), Path(workdir).resolve()
    workdir.mkdir(parents=True, exist_ok=True)
    name = load_spec(folder).name
    main = write_main(folder, workdir / "main.c", steps, x0, y_r, every=every, substeps=substeps)
    exe = workdir / f"{name}_host"
    run([cc or host_cc(), *HOST_FLAGS, "-DCFGEN_HOST", "-I", str(folder), str(main),
         str(folder / f"{name}.c"), str(folder / f"{name}_plant.c"), "-lm", "-o", str(exe)], cwd=workdir)
    return exe


def run_host(exe: Path | str, timeout: float = 60) -> tuple[str, float]:
    """Run a host build; returns (output, wall-clock seconds)."""
    return run_timed([str(exe)], timeout, "host program")
