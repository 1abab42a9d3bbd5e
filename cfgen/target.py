"""Cortex-M4F cross-build of a generated controller and a closed-loop run in QEMU.

Works on a generated folder `folder` holding NAME.h, NAME.c (the controller) and
NAME_plant.h, NAME_plant.c (the plant model, for simulation).

- `cross_compile` compiles NAME.c and NAME_plant.c with arm-none-eabi-gcc for a
  Cortex-M4F (hard float, FPv4-SP) and returns a `SizeReport`: flash, RAM,
  worst-case stack of NAME_step and the undefined symbols of the controller.
- `double_precision_symbols` picks, from undefined symbols, those that reveal
  double precision (software double routines, double libm functions).
- `build_firmware` renders and links a bare-metal image (templates/cortex_m/)
  that runs NAME_step in closed loop with the plant (RK4, u held) and prints
  the trajectory through semihosting; `build_host` builds the very same main
  for the host with the system gcc; `run_qemu` / `run_host` run them.
- `parse_trajectory` reads the printed trajectory back, bit for bit.

Both builds use -ffp-contract=off (GCC otherwise fuses a*b+c into FMA on the
M4F), so + - * / and sqrt give the same bits on both; the libm transcendental
functions (newlib's expf vs glibc's) may differ by an ulp.
Tool failures raise `TargetError` with the command and its output.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

CPU_FLAGS = ["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"]
C_FLAGS = ["-std=c99", *CPU_FLAGS, "-O2", "-ffp-contract=off", "-fstack-usage",
           "-Wall", "-Wextra", "-Werror"]
HOST_FLAGS = ["-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror"]
QEMU_MACHINE = "mps2-an386"

# C99 <math.h> functions in their double form (the float forms end in 'f').
_DOUBLE_LIBM = frozenset("""
    acos asin atan atan2 cos sin tan acosh asinh atanh cosh sinh tanh
    exp exp2 expm1 frexp ldexp log log10 log1p log2 logb ilogb modf scalbn scalbln
    cbrt fabs hypot pow sqrt erf erfc lgamma tgamma ceil floor nearbyint rint lrint
    llrint round lround llround trunc fmod remainder remquo copysign nan nextafter
    nexttoward fdim fmax fmin fma
""".split())
# Software double routines: ARM EABI names (__aeabi_dadd, __aeabi_f2d, __aeabi_i2d, ...)
# and the generic libgcc names (__adddf3, __extendsfdf2, __floatsidf, __fixdfsi, ...).
_DOUBLE_RUNTIME = re.compile(r"^__aeabi_(d\w+|\w+2d)$|^__[a-z]+df[a-z0-9]*$")


class TargetError(RuntimeError):
    """A cross-build, link or emulated run failed, or a tool is missing."""


@dataclass(frozen=True)
class SizeReport:
    """Sizes of a controller built for the Cortex-M4F, in bytes."""

    name: str
    real: str                     # "float" or "double", from NAME.h
    text: int                     # controller object (NAME.o)
    rodata: int
    data: int
    bss: int
    state: int                    # sizeof(NAME_state) on the target
    stack: int                    # worst-case stack of NAME_step over the code of NAME.c
    stack_path: tuple[str, ...]   # the call chain giving it, NAME_step first
    stack_bounded: bool           # False: dynamic stack, recursion or an indirect call
    external_calls: tuple[str, ...]  # called from NAME_step, not in NAME.c: stack not included
    undefined: tuple[str, ...]    # arm-none-eabi-nm -u NAME.o
    plant_flash: int              # NAME_plant.o text + rodata (simulation only)
    plant_undefined: tuple[str, ...]
    compiler: str = ""            # `arm-none-eabi-gcc --version`, first line: the figures depend on it

    @property
    def flash(self) -> int:
        return self.text + self.rodata

    @property
    def ram(self) -> int:
        return self.state + self.data + self.bss


@dataclass(frozen=True)
class Trajectory:
    """A printed closed-loop run: rows for k = 0, every, 2*every, ... < steps."""

    k: np.ndarray        # sample index of each row (t = k * dt)
    status: np.ndarray   # NAME_step return value of each row
    x: np.ndarray        # (rows, n): plant state at sample k, before the step
    u: np.ndarray        # (rows,): control computed at sample k
    x_final: np.ndarray  # (n,): plant state after the last sample
    failures: int        # number of samples NAME_step refused (status & NAME_ERR_MASK)
    extra: dict = field(default_factory=dict)  # "stack": bytes, "instructions_per_step": float


# ---------------------------------------------------------------- tools

def _tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        raise TargetError(f"{name} not found on PATH (Debian: apt-get install gcc-arm-none-eabi "
                          "libnewlib-arm-none-eabi qemu-system-arm)")
    return path


def compiler_version() -> str:
    """The first line of `arm-none-eabi-gcc --version`: every size figure is of this compiler."""
    line = _run([_tool("arm-none-eabi-gcc"), "--version"]).splitlines()[0]
    return re.sub(r"-{2,}", "-", re.sub(r"[^\w .,()+:~/-]", "", line)).strip()  # safe in Markdown and <!-- -->


def _run(cmd: list[str], cwd: Path | None = None, timeout: float = 120) -> str:
    try:
        res = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as e:
        raise TargetError(f"timed out after {timeout} s: {' '.join(cmd)}") from e
    if res.returncode != 0:
        raise TargetError(f"failed (exit {res.returncode}): {' '.join(cmd)}\n{res.stdout}{res.stderr}")
    return res.stdout


def _sections(obj: Path) -> dict[str, int]:
    """{"text", "rodata", "data", "bss"} sizes of an object, from `size -A`."""
    out = _run([_tool("arm-none-eabi-size"), "-A", str(obj)])
    sizes = dict.fromkeys(("text", "rodata", "data", "bss"), 0)
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[0].startswith(".") and parts[1].isdigit():
            kind = parts[0][1:].split(".")[0]
            if kind in sizes:
                sizes[kind] += int(parts[1])
    return sizes


def _undefined(obj: Path) -> tuple[str, ...]:
    out = _run([_tool("arm-none-eabi-nm"), "-u", str(obj)])
    return tuple(sorted({line.split()[-1] for line in out.splitlines() if line.strip()}))


def _real_type(folder: Path, name: str) -> str:
    m = re.search(rf"typedef\s+(float|double)\s+{name}_real\s*;", (folder / f"{name}.h").read_text())
    return m.group(1) if m else "unknown"


# ---------------------------------------------------------------- stack

_CI_NODE = re.compile(r'node:\s*\{\s*title:\s*"([^"]*)"\s*label:\s*"([^"]*)"')
_CI_EDGE = re.compile(r'edge:\s*\{\s*sourcename:\s*"([^"]*)"\s*targetname:\s*"([^"]*)"')
_CI_STACK = re.compile(r"\\n(\d+) bytes \(([a-z,]+)\)")


def worst_stack(ci_text: str, root: str) -> tuple[int, tuple[str, ...], bool, tuple[str, ...]]:
    """Worst-case stack of `root` from a GCC `-fcallgraph-info=su` (.ci) file.

    Each function of the translation unit has its own frame size (the same
    number as in the .su file: locals, saved registers and return address);
    the worst case of f is its frame plus the largest worst case among the
    functions it calls. Static functions GCC did not inline appear as their
    own nodes, so a call chain step -> helper is summed. Returns (bytes,
    chain, bounded, external callees); external callees (libm, ...) have no
    frame size here and are not included; a dynamic frame, a recursion or an
    indirect call makes the result unbounded (bounded=False).
    """
    frames: dict[str, tuple[int, str]] = {}
    labels: dict[str, str] = {}
    for title, label in _CI_NODE.findall(ci_text):
        labels[title] = label.split("\\n")[0]
        m = _CI_STACK.search(label)
        if m:
            frames[title] = (int(m.group(1)), m.group(2))
    calls: dict[str, list[str]] = {}
    for src, dst in _CI_EDGE.findall(ci_text):
        calls.setdefault(src, []).append(dst)
    root_title = next((t for t in frames if labels[t] == root), None)
    if root_title is None:
        raise TargetError(f"{root} not found in the call graph")
    bounded = True
    external: set[str] = set()
    memo: dict[str, tuple[int, tuple[str, ...]]] = {}

    def visit(title: str, active: frozenset[str]) -> tuple[int, tuple[str, ...]]:
        nonlocal bounded
        if title in memo:
            return memo[title]
        size, kind = frames[title]
        if kind != "static":
            bounded = False     # "dynamic" or "dynamic,bounded": alloca or a VLA
        best: tuple[int, tuple[str, ...]] = (0, ())
        for callee in calls.get(title, []):
            if callee in active:
                bounded = False  # recursion
            elif callee in frames:
                best = max(best, visit(callee, active | {callee}))
            else:
                if callee == "__indirect_call":
                    bounded = False
                external.add(labels.get(callee, callee))
        memo[title] = (size + best[0], (labels[title],) + best[1])
        return memo[title]

    total, chain = visit(root_title, frozenset({root_title}))
    return total, chain, bounded, tuple(sorted(external))


# ---------------------------------------------------------------- cross build

def cross_compile(folder: Path | str, name: str, workdir: Path | str) -> SizeReport:
    """Compile NAME.c and NAME_plant.c for the Cortex-M4F and measure them.

    Flash is text + rodata of NAME.o; RAM is sizeof(NAME_state) (measured on
    the target ABI by compiling a one-line probe) plus NAME.o's data and bss;
    the stack of NAME_step comes from `-fcallgraph-info=su` (see worst_stack).
    """
    folder, workdir = Path(folder).resolve(), Path(workdir).resolve()
    workdir.mkdir(parents=True, exist_ok=True)
    gcc = _tool("arm-none-eabi-gcc")
    inc = ["-I", str(folder)]

    def compile_(src: Path, obj: Path, extra: tuple[str, ...] = ()) -> Path:
        _run([gcc, *C_FLAGS, *extra, *inc, "-c", str(src), "-o", str(obj)], cwd=workdir)
        return obj

    ctl = compile_(folder / f"{name}.c", workdir / f"{name}.o", ("-fcallgraph-info=su",))
    plant = compile_(folder / f"{name}_plant.c", workdir / f"{name}_plant.o")
    probe_src = workdir / "cfgen_sizeof_state.c"
    probe_src.write_text(f'#include "{name}.h"\n{name}_state cfgen_sizeof_state;\n')
    probe = compile_(probe_src, workdir / "cfgen_sizeof_state.o")
    nm = _run([_tool("arm-none-eabi-nm"), "-S", str(probe)])
    m = re.search(r"^[0-9a-f]+ ([0-9a-f]+) [BbCD] cfgen_sizeof_state$", nm, re.M)
    if m is None:
        raise TargetError(f"cannot read sizeof({name}_state) from:\n{nm}")

    sec, psec = _sections(ctl), _sections(plant)
    stack, chain, bounded, external = worst_stack((workdir / f"{name}.ci").read_text(), f"{name}_step")
    return SizeReport(
        name=name, real=_real_type(folder, name),
        text=sec["text"], rodata=sec["rodata"], data=sec["data"], bss=sec["bss"],
        state=int(m.group(1), 16), stack=stack, stack_path=chain, stack_bounded=bounded,
        external_calls=external, undefined=_undefined(ctl),
        plant_flash=psec["text"] + psec["rodata"], plant_undefined=_undefined(plant),
        compiler=compiler_version())


def double_precision_symbols(undefined) -> list[str]:
    """The undefined symbols that reveal double precision: software double
    arithmetic and conversions (__aeabi_dmul, __aeabi_f2d, __adddf3, ...) and
    double libm functions (exp, sqrt, cos, ...; expf, sqrtf, cosf are fine)."""
    return sorted(s for s in set(undefined) if s in _DOUBLE_LIBM or _DOUBLE_RUNTIME.match(s))


def format_size_report(r: SizeReport) -> str:
    """The size report as printed by the CLI."""
    stack = f"{r.stack} B" + ("" if r.stack_bounded else " (UNBOUNDED)")
    lines = [
        f"{r.name} for cortex-m4 ({r.real}):",
        f"  flash  {r.flash:6d} B   (text {r.text} + rodata {r.rodata}; plant model not included)",
        f"  RAM    {r.ram:6d} B   (sizeof({r.name}_state) {r.state} + data {r.data} + bss {r.bss})",
        f"  stack  {stack:>8s}   ({r.name}_step worst case: {' -> '.join(r.stack_path)})",
    ]
    if r.external_calls:
        lines.append(f"         plus the stack of {', '.join(r.external_calls)}")
    dbl = double_precision_symbols(r.undefined)
    lines.append(f"  double-precision symbols: {', '.join(dbl) if dbl else 'none'}")
    return "\n".join(lines)


# ---------------------------------------------------------------- closed-loop images

def _copy_template(name: str, workdir: Path) -> Path:
    """A harness file used as is (templates/cortex_m/NAME), copied into workdir for the compiler."""
    from .render import template_bytes  # render imports this module's flags

    path = workdir / name
    path.write_bytes(template_bytes(f"cortex_m/{name}"))
    return path


def _render(template: str, **params) -> str:
    from .render import environment

    return environment().get_template(f"cortex_m/{template}").render(**params)


def _c_literal(v: float) -> str:
    """An exact C99 literal of a double (hex float); cast to NAME_real at compile time."""
    return f"(real){float(v).hex()}"


def write_main(folder: Path | str, name: str, path: Path | str, steps: int, x0, y_r: str, *,
               every: int = 1, substeps: int = 4, measure_stack: bool = False,
               count_instructions: bool = False, stack_window: int = 4096) -> Path:
    """Render the closed-loop main (templates/cortex_m/main.c.j2) to `path`.

    y_r is a C expression in t (NAME_real, t = k * NAME_DT) and k (long),
    e.g. "sinf(t)" for a float build."""
    n = int(re.search(rf"#define\s+{name}_N\s+(\d+)", (Path(folder) / f"{name}.h").read_text()).group(1))
    if len(x0) != n:
        raise ValueError(f"x0 has {len(x0)} entries, the plant order is {n}")
    if steps < 1 or every < 1 or substeps < 1:
        raise ValueError("steps, every and substeps must be positive")
    text = _render("main.c.j2", name=name, steps=int(steps), every=int(every), substeps=int(substeps),
                   x0=[_c_literal(v) for v in x0], y_r=y_r, measure_stack=measure_stack,
                   count_instructions=count_instructions, stack_window=int(stack_window))
    path = Path(path)
    path.write_text(text)
    return path


def build_firmware(folder: Path | str, name: str, workdir: Path | str, steps: int, x0, y_r: str, *,
                   every: int = 1, substeps: int = 4, measure_stack: bool = False,
                   count_instructions: bool = False, enable_fpu: bool = True) -> Path:
    """Build the bare-metal closed-loop image for QEMU mps2-an386; returns the ELF.

    Startup code, vector table, fault handler and linker script come from
    templates/cortex_m/; the controller and plant are compiled with the flags
    of `cross_compile`; newlib with semihosting (rdimon) provides printf/exit.
    measure_stack adds a stack high-water mark of NAME_step; count_instructions
    counts instructions per NAME_step with SysTick (run with icount=True).
    enable_fpu=False leaves the FPU off, for testing the fault path."""
    folder, workdir = Path(folder).resolve(), Path(workdir).resolve()
    workdir.mkdir(parents=True, exist_ok=True)
    if measure_stack and count_instructions:
        raise ValueError("measure_stack and count_instructions are separate runs")
    gcc = _tool("arm-none-eabi-gcc")
    link, fault = _copy_template("link.ld", workdir), _copy_template("fault.c", workdir)
    (workdir / "startup.S").write_text(_render("startup.S.j2", enable_fpu=enable_fpu))
    main = write_main(folder, name, workdir / "main.c", steps, x0, y_r, every=every, substeps=substeps,
                      measure_stack=measure_stack, count_instructions=count_instructions)
    elf = workdir / f"{name}_qemu.elf"
    flags = [f for f in C_FLAGS if f != "-fstack-usage"]
    _run([gcc, *flags, "--specs=rdimon.specs", "-nostartfiles", "-T", str(link),
          f"-Wl,-Map={workdir / (name + '_qemu.map')}", "-I", str(folder),
          str(workdir / "startup.S"), str(fault), str(main),
          str(folder / f"{name}.c"), str(folder / f"{name}_plant.c"), "-lm", "-o", str(elf)], cwd=workdir)
    return elf


def build_host(folder: Path | str, name: str, workdir: Path | str, steps: int, x0, y_r: str, *,
               every: int = 1, substeps: int = 4, cc: str = "gcc") -> Path:
    """Build the same closed-loop main for the host (system gcc, -DCFGEN_HOST)."""
    folder, workdir = Path(folder).resolve(), Path(workdir).resolve()
    workdir.mkdir(parents=True, exist_ok=True)
    main = write_main(folder, name, workdir / "main.c", steps, x0, y_r, every=every, substeps=substeps)
    exe = workdir / f"{name}_host"
    _run([_tool(cc), *HOST_FLAGS, "-DCFGEN_HOST", "-I", str(folder), str(main),
          str(folder / f"{name}.c"), str(folder / f"{name}_plant.c"), "-lm", "-o", str(exe)], cwd=workdir)
    return exe


def _run_timed(cmd: list[str], timeout: float, what: str) -> tuple[str, float]:
    t0 = time.monotonic()
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as e:
        raise TargetError(f"{what} did not finish within {timeout} s: {' '.join(cmd)}") from e
    seconds = time.monotonic() - t0
    out = res.stdout + res.stderr    # semihosting output may arrive on either
    if res.returncode != 0:
        tail = "\n".join(out.splitlines()[-20:])
        raise TargetError(f"{what} exited with status {res.returncode}: {' '.join(cmd)}\n{tail}")
    return out, seconds


def run_qemu(elf: Path | str, timeout: float = 60, icount: bool = False) -> tuple[str, float]:
    """Run an image in qemu-system-arm -M mps2-an386 with semihosting.

    Returns (output, wall-clock seconds); output is stdout followed by stderr.
    icount=True runs with -icount shift=0 (deterministic, SysTick counts
    instructions). A non-zero exit (fault, exit(rc != 0)) raises TargetError."""
    cmd = [_tool("qemu-system-arm"), "-M", QEMU_MACHINE, "-nographic", "-monitor", "none",
           "-serial", "none", "-semihosting-config", "enable=on,target=native"]
    if icount:
        cmd += ["-icount", "shift=0"]
    return _run_timed(cmd + ["-kernel", str(elf)], timeout, "QEMU")


def run_host(exe: Path | str, timeout: float = 60) -> tuple[str, float]:
    """Run a host build; returns (output, wall-clock seconds)."""
    return _run_timed([str(exe)], timeout, "host program")


# ---------------------------------------------------------------- trajectory

def _reals(words: list[str]) -> np.ndarray:
    """Decode hex bit patterns (8 digits: float, 16: double) into float64, exactly."""
    if not words:
        return np.zeros(0)
    width = len(words[0])
    if width not in (8, 16) or any(len(w) != width for w in words):
        raise TargetError(f"unexpected real encoding in {words[:4]}")
    bits = np.array([int(w, 16) for w in words], dtype=np.uint32 if width == 8 else np.uint64)
    return bits.view(np.float32 if width == 8 else np.float64).astype(np.float64)


def deviation(x, u, x_ref, u_ref) -> float:
    """Largest |a - b| of the x columns and u, each relative to max(1, max |reference signal|)."""
    worst = 0.0
    for a, b in [*zip(np.asarray(x).T, np.asarray(x_ref).T), (u, u_ref)]:
        worst = max(worst, float(np.max(np.abs(np.asarray(a) - b))) / max(1.0, float(np.max(np.abs(b)))))
    return worst


def parse_trajectory(text: str) -> Trajectory:
    """Parse the output of a closed-loop run (see templates/cortex_m/main.c.j2).

    Reals are decoded from their bit patterns, exactly (float or double)."""
    ks, status, words = [], [], []
    final, failures, extra, n = None, None, {}, None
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
        elif p[0] == "S" and n is not None:
            if len(p) != n + 4:
                raise TargetError(f"malformed trajectory line: {line!r}")
            ks.append(int(p[1]))
            status.append(int(p[2]))
            words.extend(p[3:])
        elif p[0] == "F" and n is not None:
            final = _reals(p[2:])
    if n is None or final is None or failures is None:
        raise TargetError("incomplete trajectory output:\n" + "\n".join(text.splitlines()[-10:]))
    vals = _reals(words).reshape(len(ks), n + 1)
    return Trajectory(k=np.array(ks, dtype=np.int64), status=np.array(status, dtype=np.int64),
                      x=vals[:, :n], u=vals[:, n], x_final=final, failures=failures, extra=extra)
