"""Cost of one controller step: instructions, time, flash, RAM and stack, with three yardsticks.

For each shipped folder of generated/ (cfgen.app.shipped):
  - instructions per step on the host (x86-64), callgrind, gcc -O2: the step replayed over
    recorded closed-loop inputs, counted inside NAME_step only (--toggle-collect), as the
    difference of two run lengths divided by the step difference, so that setup cost (the first
    call's dynamic-linker lookup of exp, say) cancels;
  - median ns per step on the host (noisy: reported, never asserted);
  - instructions per step on the emulated Cortex-M4F (QEMU -icount, SysTick around NAME_step:
    cfgen.targets' firmware harness, count_instructions=True);
  - flash per function (arm-none-eabi-nm --size-sort), total flash and RAM (cfgen.targets.sizes via
    Target.measure: text + rodata, sizeof state + data + bss), and stack (-fstack-usage frames
    and the worst chain from NAME_step).
Next to the paper example: a hand-written C of the same step (benchmarks/handwritten/, double
on the host, float on the M4F), CasADi's own C code generator applied to cfgen's discretized
step function (cfgen.codegen.discretize.step_function), and the Python reference (cfgen.oracle.reference).
Writes OUT/perf.md and OUT/perf.json (OUT defaults to benchmarks/results). See docs/benchmarks.md.

    .venv/bin/python benchmarks/perf.py            # every shipped folder, a few minutes
    .venv/bin/python benchmarks/perf.py --quick    # the paper folder and the yardsticks, short runs
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cfgen.app import shipped
from cfgen.codegen import discretize
from cfgen.core import toolchain
from cfgen.core.numbers import relative_error
from cfgen.design import designs
from cfgen.oracle import twins  # noqa: E402
from cfgen.oracle.reference import REFUSED
from cfgen.oracle.simulation import simulate_sampled
from cfgen.spec import Spec
from cfgen.spec.folder import load_spec
from cfgen.targets import registry, trace

BENCH = ROOT / "benchmarks"
HANDWRITTEN = BENCH / "handwritten"
DRIVER = BENCH / "perf_driver.c"
HOST_FLAGS = ("-std=c99", "-O2", "-D_POSIX_C_SOURCE=199309L")
PAPER, PAPER_FLOAT = "paper", "paper_float"  # the yardsticks stand next to these folders
HW_STEP = "paper_hw_step"                    # the hand-written step (benchmarks/handwritten/paper_step.c)
CASADI_STEP = "paper_casadi"                 # the CasADi-generated step function


@dataclass(frozen=True)
class Plan:
    """Step counts of one run of the benchmark."""

    long: int        # callgrind: the longer run, in samples
    short: int       # and the shorter one
    repeats: int     # timed replays of `long` samples (the median is reported)
    qemu: int        # samples of the counted QEMU run
    reference: int   # samples of the Python reference timed


FULL = Plan(long=2000, short=1000, repeats=21, qemu=2000, reference=300)
QUICK = Plan(long=300, short=150, repeats=5, qemu=300, reference=30)


# -- the machine -----------------------------------------------------------------------------
def machine() -> dict[str, str]:
    """The CPU (from /proc/cpuinfo) and the versions of every tool behind the figures."""
    cpu = "unknown"
    try:
        found = re.search(r"^model name\s*:\s*(.+)$", Path("/proc/cpuinfo").read_text(), re.M)
        cpu = found.group(1).strip() if found else cpu
    except OSError:
        pass
    target = registry.get(registry.DEFAULT)
    return {"cpu": cpu, "host_cc": toolchain.version(Path(toolchain.host_cc()).name),
            "cross_cc": target.compiler_version(), "qemu": toolchain.version(target.qemu),
            "valgrind": toolchain.run([toolchain.tool("valgrind"), "--version"]).strip(),
            "casadi": ca.__version__, "python": sys.version.split()[0]}


# -- closed-loop inputs ----------------------------------------------------------------------
def record_inputs(spec: Spec, steps: int) -> np.ndarray:
    """Rows (x_1..x_n, y_r) of the closed loop of the Python reference (double, RK4 plant with
    4 sub-steps, u held), up to `steps` samples; a loop that diverges or is refused stops early,
    the rows before that sample kept (so every replayed sample is a good one)."""
    tr = simulate_sampled(spec.with_codegen(real="double"), steps * float(spec.codegen.dt), substeps=4)
    m = len(tr.t) - 1 if tr.diverged else len(tr.t)
    if tr.status is not None and np.any(tr.status & REFUSED):
        m = min(m, int(np.flatnonzero(tr.status & REFUSED)[0]))
    m = min(m, steps)
    if m < 4:
        raise SystemExit(f"{spec.name}: the closed loop gives only {m} good samples to replay")
    ref = twins.of(spec)  # the step's reference input: y_r, or (y_r, y_r') with reference = exact
    r = np.array([np.atleast_1d(np.asarray(ref.reference_input(t), dtype=float)) for t in tr.t[:m]])
    return np.column_stack([tr.x[:m], r]).astype(np.float64)


def c_reference(spec: Spec) -> str | tuple[str, str]:
    """The spec's y_r(t) as the C expression the firmware main evaluates (sin -> sinf in float);
    with reference = "exact" the pair (y_r, y_r')."""
    if spec.design.reference == "exact":
        return _c_text(spec, spec.y_r.canonical), _c_text(spec, spec.y_r.derivative("t").canonical)
    return _c_text(spec, spec.y_r.canonical)


def _c_text(spec: Spec, text: str) -> str:
    if not re.fullmatch(r"[0-9t.*+\-/() e]*((sin|cos|exp)\([0-9t.*+\-/() e]*\)[0-9t.*+\-/() e]*)*", text):
        raise SystemExit(f"{spec.name}: y_r = {text} has no C spelling here (benchmarks/perf.py c_reference)")
    return re.sub(r"\b(sin|cos|exp)\(", r"\1f(", text) if spec.codegen.real == "float" else text


# -- the host: callgrind and time ------------------------------------------------------------
ADAPTER = """/* perf.py adapter: {what} */
#include "{header}"
#define BENCH_N {n}
#define BENCH_NR {nr}
typedef {real} bench_real;
{body}
#include "perf_driver.c"
"""


def build_driver(workdir: Path, label: str, header: str, n: int, real: str, body: str,
                 sources: list[Path], includes: list[Path], what: str, nr: int = 1) -> Path:
    """Compile the replay driver (perf_driver.c) around an adapter calling one step function."""
    workdir.mkdir(parents=True, exist_ok=True)
    adapter = workdir / f"adapter_{label}.c"
    adapter.write_text(ADAPTER.format(what=what, header=header, n=n, nr=nr, real=real, body=body))
    exe = workdir / f"driver_{label}"
    inc = [f"-I{p}" for p in (*includes, BENCH)]
    toolchain.run([toolchain.host_cc(), *HOST_FLAGS, *inc, str(adapter), *map(str, sources), "-lm", "-o", str(exe)],
                  cwd=workdir)
    return exe


def generated_driver(folder: Path, workdir: Path) -> tuple[Path, str]:
    """The driver of a generated folder's NAME_step; (executable, the function callgrind counts)."""
    spec = load_spec(folder)
    name = spec.name
    nr = 2 if spec.design.reference == "exact" else 1
    body = (f"static {name}_state bench_s;\n"
            f"static void bench_init(void) {{ {name}_init(&bench_s); }}\n"
            f"static int bench_step(const bench_real x[BENCH_N], const bench_real *r, bench_real *u)\n"
            f"{{ return (int){name}_step(&bench_s, x, {'r' if nr > 1 else 'r[0]'}, u); }}")
    exe = build_driver(workdir, name, f"{name}.h", spec.n, f"{name}_real", body, [folder / f"{name}.c"], [folder],
                       f"{name}_step of {folder.name}", nr)
    return exe, f"{name}_step"


def handwritten_driver(workdir: Path) -> tuple[Path, str]:
    body = ("static paper_hw_state bench_s;\n"
            "static void bench_init(void) { paper_hw_init(&bench_s); }\n"
            "static int bench_step(const bench_real x[BENCH_N], const bench_real *r, bench_real *u)\n"
            "{ return paper_hw_step(&bench_s, x, r[0], u); }")
    exe = build_driver(workdir, "handwritten", "paper_step.h", 2, "hw_real", body, [HANDWRITTEN / "paper_step.c"],
                       [HANDWRITTEN], "the hand-written step, benchmarks/handwritten/paper_step.c, double")
    return exe, HW_STEP


def casadi_function(spec: Spec) -> ca.Function:
    """cfgen's discretized step (state, x, y_r) -> (u, next state), the SX Function of
    cfgen.codegen.discretize.step_function, under the C name CASADI_STEP."""
    f = discretize.step_function(designs.build_controller(spec), float(spec.codegen.dt), spec.codegen.integrator)
    ins = f.sx_in()
    return ca.Function(CASADI_STEP, ins, f.call(ins), f.name_in(), f.name_out(), {"cse": True})


def casadi_driver(spec: Spec, workdir: Path) -> tuple[Path, str]:
    """CasADi's CodeGenerator on the step function, driven like the others (state kept in the adapter)."""
    workdir.mkdir(parents=True, exist_ok=True)
    f = casadi_function(spec)
    gen = ca.CodeGenerator(f"{CASADI_STEP}.c", {"with_header": True, "casadi_real": "double"})
    gen.add(f)
    gen.generate(str(workdir) + "/")
    nw = f.size1_in(0)
    s0 = ", ".join(repr(float(v)) for v in twins.of(spec).initial_state())
    body = (f"#include <string.h>\n"
            f"static const casadi_real bench_s0[{nw}] = {{ {s0} }};\n"
            f"static casadi_real bench_s[{nw}], bench_next[{nw}], bench_w[{f.sz_w() + 1}];\n"
            f"static casadi_int bench_iw[{f.sz_iw() + 1}];\n"
            f"static const casadi_real *bench_arg[{f.sz_arg()}];\n"
            f"static casadi_real *bench_res[{f.sz_res()}];\n"
            "static void bench_init(void) { memcpy(bench_s, bench_s0, sizeof bench_s); }\n"
            "static int bench_step(const bench_real x[BENCH_N], const bench_real *r, bench_real *u)\n"
            "{\n    bench_arg[0] = bench_s; bench_arg[1] = x; bench_arg[2] = r;\n"
            "    bench_res[0] = u; bench_res[1] = bench_next;\n"
            f"    {CASADI_STEP}(bench_arg, bench_res, bench_iw, bench_w, 0);\n"
            "    memcpy(bench_s, bench_next, sizeof bench_s);\n    return 0;\n}")
    exe = build_driver(workdir, "casadi", f"{CASADI_STEP}.h", spec.n, "casadi_real", body,
                       [workdir / f"{CASADI_STEP}.c"], [workdir], "CasADi's CodeGenerator on cfgen's step function",
                       f.size1_in(2))
    return exe, CASADI_STEP


def _drive(exe: Path, inputs: Path, steps: int, mode: str, *extra: str, prefix: tuple[str, ...] = ()) -> str:
    out = toolchain.run([*prefix, str(exe), str(inputs), str(steps), mode, *extra], timeout=600)
    refused = re.search(r"^refused=(\d+)$", out, re.M)
    if refused is None or int(refused.group(1)) != 0:
        raise SystemExit(f"{exe.name}: refused samples in the replay ({out.splitlines()[-1:]})")
    return out


def callgrind_total(exe: Path, inputs: Path, steps: int, function: str) -> int:
    """Instructions executed inside `function` (inclusive) over `steps` replayed samples."""
    out_file = exe.parent / f"callgrind.{exe.name}.{steps}"
    _drive(exe, inputs, steps, "count", prefix=(toolchain.tool("valgrind"), "--tool=callgrind",
                                                 f"--callgrind-out-file={out_file}", f"--toggle-collect={function}"))
    found = re.search(r"^(?:summary|totals):\s*(\d+)", out_file.read_text(), re.M)
    if found is None:
        raise SystemExit(f"no instruction total in {out_file}")
    return int(found.group(1))


def instructions_per_step(exe: Path, inputs: Path, function: str, long: int, short: int) -> float:
    """(count over `long` samples - count over `short`) / (long - short): setup cost cancels."""
    a, b = callgrind_total(exe, inputs, long, function), callgrind_total(exe, inputs, short, function)
    return (a - b) / (long - short)


def ns_per_step(exe: Path, inputs: Path, steps: int, repeats: int) -> float:
    out = _drive(exe, inputs, steps, "time", str(repeats))
    found = re.search(r"median_ns=([0-9.]+)", out)
    assert found is not None, out
    return float(found.group(1))


def trace_u(exe: Path, inputs: Path, steps: int) -> np.ndarray:
    """u of every replayed sample, exactly (printed as %a)."""
    lines = [ln.split() for ln in _drive(exe, inputs, steps, "trace").splitlines() if ln and ln[0].isdigit()]
    return np.array([float.fromhex(p[1]) for p in lines])


@dataclass(frozen=True)
class Replay:
    """The recorded inputs of one folder, written where the drivers read them."""

    path: Path
    rows: int

    @staticmethod
    def of(spec: Spec, steps: int, workdir: Path) -> Replay:
        rows = record_inputs(spec, steps)
        workdir.mkdir(parents=True, exist_ok=True)
        path = workdir / f"inputs_{spec.name}.bin"
        rows.tofile(path)
        return Replay(path, len(rows))

    def counts(self, plan: Plan) -> tuple[int, int]:
        """The two run lengths for callgrind: the plan's, or both halved to fit a short good run."""
        long = min(plan.long, self.rows)
        return long, min(plan.short, long // 2)


def host_figures(exe: Path, function: str, replay: Replay, plan: Plan) -> dict[str, Any]:
    long, short = replay.counts(plan)
    return {"instructions_per_step": instructions_per_step(exe, replay.path, function, long, short),
            "callgrind_steps": [long, short], "ns_per_step": ns_per_step(exe, replay.path, long, plan.repeats)}


# -- the Cortex-M4F: QEMU count, flash, RAM, stack -------------------------------------------
def m4_instructions(folder: Path, workdir: Path, steps: int) -> float:
    """Instructions per NAME_step in QEMU (-icount shift=0, SysTick), over a closed loop of `steps`."""
    spec = load_spec(folder)
    target = registry.get(registry.DEFAULT)
    elf = target.build_firmware(folder, workdir, steps, spec.initial.x, c_reference(spec), every=steps,
                                count_instructions=True)
    run = trace.parse(target.run(elf, timeout=600, icount=True)[0])
    if run.failures:
        raise SystemExit(f"{folder.name}: {run.failures} refused samples in the counted QEMU run")
    return float(run.extra["instructions_per_step"])


def m4_sizes(folder: Path, workdir: Path) -> dict[str, Any]:
    """Target.measure's figures, plus flash per function (nm --size-sort) and each function's
    own stack frame (-fstack-usage)."""
    target = registry.get(registry.DEFAULT)
    r = target.measure(folder, workdir)
    obj = workdir / f"{r.name}.o"
    functions: dict[str, int] = {}
    for line in toolchain.run([target.tool("nm"), "--size-sort", "-S", str(obj)]).splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[2] in "tTrR":
            functions[parts[3]] = int(parts[1], 16)
    frames = {}
    for line in (workdir / f"{r.name}.su").read_text().splitlines():
        parts = line.split("\t")
        if len(parts) >= 2:
            frames[parts[0].rsplit(":", 1)[-1]] = int(parts[1])
    return {"flash": r.flash, "text": r.text, "rodata": r.rodata, "ram": r.ram, "state": r.state,
            "data_bss": r.data + r.bss, "stack": r.stack, "stack_path": list(r.stack_path),
            "functions": dict(sorted(functions.items(), key=lambda kv: -kv[1])), "frames": frames}


def handwritten_firmware_folder(workdir: Path) -> Path:
    """A folder like generated/paper_float whose NAME.c is a shim: NAME_init and NAME_step of the
    generated header, computed by the hand-written step compiled in float. The firmware harness
    and Target.measure then treat it like any folder (the shim's call adds a few instructions)."""
    src = ROOT / "generated" / PAPER_FLOAT
    name = load_spec(src).name
    workdir.mkdir(parents=True, exist_ok=True)
    for f in ("spec.json", f"{name}.h", f"{name}_plant.c", f"{name}_plant.h"):
        shutil.copy(src / f, workdir / f)
    for f in ("paper_step.c", "paper_step.h"):
        shutil.copy(HANDWRITTEN / f, workdir / f)
    header = (src / f"{name}.h").read_text()
    ret = re.search(rf"^(\w[\w ]*?)\s+{name}_step\s*\(", header, re.M)
    if ret is None:
        raise SystemExit(f"no {name}_step declaration in {src / (name + '.h')}")
    (workdir / f"{name}.c").write_text(
        f"/* perf.py shim: {name}_init and {name}_step computed by benchmarks/handwritten/paper_step.c in float */\n"
        f'#include "{name}.h"\n#define PAPER_HW_FLOAT 1\n#include "paper_step.c"\n\n'
        "static paper_hw_state hw;\n\n"
        f"void {name}_init({name}_state *s)\n{{\n    (void)s;\n    paper_hw_init(&hw);\n}}\n\n"
        f"{ret.group(1)} {name}_step({name}_state *s, const {name}_real x[2], {name}_real y_r, {name}_real *u)\n"
        f"{{\n    (void)s;\n    return ({ret.group(1)})paper_hw_step(&hw, x, y_r, u);\n}}\n")
    return workdir


# -- the Python reference --------------------------------------------------------------------
def reference_ns(spec: Spec, replay: Replay, steps: int, repeats: int = 3) -> float:
    """Median ns per `NumpyTwin.step` over the replayed inputs."""
    rows = np.fromfile(replay.path).reshape(replay.rows, spec.n + 1)[:steps]
    ref = twins.of(spec)
    per = []
    for _ in range(repeats):
        ref.reset()
        s = ref.initial_state()
        t0 = time.perf_counter()
        for row in rows:
            _, s = ref.step(s, row[:-1], float(row[-1]))
        per.append((time.perf_counter() - t0) * 1e9 / len(rows))
    return float(np.median(per))


# -- one run ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class HostRun:
    """A folder's replay on the host: its inputs, its driver, the function counted, the figures."""

    replay: Replay
    exe: Path
    function: str
    figures: dict[str, Any]


def host_run(folder: Path, plan: Plan, workdir: Path) -> HostRun:
    replay = Replay.of(load_spec(folder), plan.long, workdir)
    exe, fn = generated_driver(folder, workdir / "host")
    return HostRun(replay, exe, fn, host_figures(exe, fn, replay, plan))


def measure_folder(folder: Path, plan: Plan, workdir: Path) -> tuple[dict[str, Any], HostRun]:
    spec = load_spec(folder)
    host = host_run(folder, plan, workdir)
    row: dict[str, Any] = {"name": spec.name, "real": spec.codegen.real, "n": spec.n, "nodes": spec.rbf.nodes,
                           "integrator": spec.codegen.integrator, "dt": float(spec.codegen.dt), "host": host.figures}
    qemu_steps = min(plan.qemu, host.replay.rows)
    row["m4"] = {"instructions_per_step": m4_instructions(folder, workdir / "qemu", qemu_steps),
                 "qemu_steps": qemu_steps, **m4_sizes(folder, workdir / "sizes")}
    return row, host


def agreement(u: np.ndarray, u_generated: np.ndarray) -> dict[str, Any]:
    """The largest |u - u_generated| / max(1, |u_generated|) over a replay."""
    return {"steps": len(u_generated), "u_relative_error": relative_error(u, u_generated, per="value")}


def measure_yardsticks(plan: Plan, workdir: Path, gen: HostRun | None, gen_float_m4: float | None) -> dict[str, Any]:
    """The yardsticks on the paper folder's replay; `gen` and `gen_float_m4` (the generated
    paper and paper_float figures) are measured here unless the folders' run already has them."""
    paper = ROOT / "generated" / PAPER
    spec = load_spec(paper)
    wd = workdir / "yardsticks"
    gen = gen or host_run(paper, plan, wd / "gen")
    replay = gen.replay
    hw_exe, hw_fn = handwritten_driver(wd / "hw")
    cas_exe, cas_fn = casadi_driver(spec, wd / "casadi")
    u_gen = trace_u(gen.exe, replay.path, replay.rows)
    u_hw, u_cas = trace_u(hw_exe, replay.path, replay.rows), trace_u(cas_exe, replay.path, replay.rows)
    qemu_steps = min(plan.qemu, replay.rows)
    if gen_float_m4 is None:
        gen_float_m4 = m4_instructions(ROOT / "generated" / PAPER_FLOAT, wd / "gen_m4", qemu_steps)
    hw_folder = handwritten_firmware_folder(wd / "hw_m4")
    return {
        "handwritten": {"source": "benchmarks/handwritten/paper_step.c", "function": hw_fn,
                        "host": host_figures(hw_exe, hw_fn, replay, plan),
                        "m4": {"instructions_per_step": m4_instructions(hw_folder, wd / "hw_qemu", qemu_steps),
                               "qemu_steps": qemu_steps, **m4_sizes(hw_folder, wd / "hw_sizes")},
                        "agreement": agreement(u_hw, u_gen)},
        "casadi": {"function": cas_fn, "host": host_figures(cas_exe, cas_fn, replay, plan),
                   "agreement": agreement(u_cas, u_gen)},
        "reference": {"ns_per_step": reference_ns(spec, replay, plan.reference),
                      "steps": min(plan.reference, replay.rows)},
        "generated": {"host": gen.figures, "m4_float": gen_float_m4},
    }


def measure(plan: Plan, folders: list[str], workdir: Path) -> dict[str, Any]:
    results: dict[str, Any] = {"machine": machine(), "plan": asdict(plan), "folders": {}}
    hosts = {}
    for name in folders:
        print(f"measuring {name} ...", flush=True)
        results["folders"][name], hosts[name] = measure_folder(ROOT / "generated" / name, plan, workdir / name)
    print("measuring the yardsticks ...", flush=True)
    pf = results["folders"].get(PAPER_FLOAT)
    y = measure_yardsticks(plan, workdir, hosts.get(PAPER), pf["m4"]["instructions_per_step"] if pf else None)
    results["yardsticks"] = y
    hw = y["handwritten"]
    results["ratios"] = {
        "host_double_generated_over_handwritten":
            y["generated"]["host"]["instructions_per_step"] / hw["host"]["instructions_per_step"],
        "m4_float_generated_over_handwritten": y["generated"]["m4_float"] / hw["m4"]["instructions_per_step"],
        "host_double_casadi_over_handwritten":
            y["casadi"]["host"]["instructions_per_step"] / hw["host"]["instructions_per_step"],
        "cost_bar": 0.25,
    }
    return results


# -- the report ------------------------------------------------------------------------------
def _functions(m4: dict[str, Any], top: int = 4) -> str:
    """The largest functions and tables of an object: "paper_step 2,816; paper_output 1,204"."""
    items = list(m4["functions"].items())
    shown = "; ".join(f"`{k}` {v:,}" for k, v in items[:top])
    return shown + (f"; {len(items) - top} more" if len(items) > top else "")


def markdown(r: dict[str, Any], command: str) -> str:
    m, y, q = r["machine"], r["yardsticks"], r["ratios"]
    hw, cas, gen = y["handwritten"], y["casadi"], y["generated"]
    gen_flash = f"{r['folders'][PAPER_FLOAT]['m4']['flash']:,}" if PAPER_FLOAT in r["folders"] else ""
    lines = [
        "# Cost of one controller step", "",
        f"Made by `{command}` (docs/benchmarks.md says what each column means).", "",
        f"Machine: {m['cpu']}; host compiler {m['host_cc']} (`-std=c99 -O2`); {m['valgrind']}; "
        f"cross compiler {m['cross_cc']}; {m['qemu']} (`-M mps2-an386 -icount shift=0`); CasADi {m['casadi']}; "
        f"Python {m['python']}.", "",
        "## Shipped folders", "",
        "| folder | real | n | N | integrator | x86-64 instr/step | x86-64 ns/step | M4F instr/step "
        "| M4F flash (B) | largest functions (B) | RAM (B) | stack of step (B) |",
        "|---|---|---:|---:|---|---:|---:|---:|---:|---|---:|---:|",
    ]
    for name, f in r["folders"].items():
        h, a = f["host"], f["m4"]
        lines.append(f"| {name} | {f['real']} | {f['n']} | {f['nodes']} | {f['integrator']} | "
                     f"{h['instructions_per_step']:,.0f} | {h['ns_per_step']:,.0f} | "
                     f"{a['instructions_per_step']:,.0f} | {a['flash']:,} | {_functions(a)} | {a['ram']:,} | "
                     f"{a['stack']:,} |")
    short = [f"{n} ({f['host']['callgrind_steps'][0]}/{f['host']['callgrind_steps'][1]} host, "
             f"{f['m4']['qemu_steps']} QEMU)" for n, f in r["folders"].items()
             if f["host"]["callgrind_steps"][0] < r["plan"]["long"]]
    if short:
        lines += ["", "Shorter runs (the closed loop leaves the good samples earlier): " + ", ".join(short) + "."]
    lines += [
        "", "## The paper example against its yardsticks", "",
        "| implementation | x86-64 instr/step (double) | x86-64 ns/step | M4F instr/step (float) | M4F flash (B) "
        "| u vs generated (relative) |",
        "|---|---:|---:|---:|---:|---:|",
        f"| generated `paper_step` / `paper_float_step` | {gen['host']['instructions_per_step']:,.0f} | "
        f"{gen['host']['ns_per_step']:,.0f} | {gen['m4_float']:,.0f} | {gen_flash} |  |",
        f"| hand-written C (`benchmarks/handwritten/paper_step.c`) | {hw['host']['instructions_per_step']:,.0f} | "
        f"{hw['host']['ns_per_step']:,.0f} | {hw['m4']['instructions_per_step']:,.0f} | {hw['m4']['flash']:,} | "
        f"{hw['agreement']['u_relative_error']:.1e} |",
        f"| CasADi `CodeGenerator` on `discretize.step_function` | {cas['host']['instructions_per_step']:,.0f} | "
        f"{cas['host']['ns_per_step']:,.0f} |  |  | {cas['agreement']['u_relative_error']:.1e} |",
        f"| Python reference (`cfgen.oracle.reference`, `NumpyTwin.step`) |  | {y['reference']['ns_per_step']:,.0f} "
        "|  |  |  |",
        "",
        f"Generated / hand-written instructions per step: **{q['host_double_generated_over_handwritten']:.2f}** "
        f"in double on x86-64, **{q['m4_float_generated_over_handwritten']:.2f}** in float on the M4F "
        f"(the cost bar of issue 9 is {q['cost_bar']:g}); CasADi / hand-written "
        f"{q['host_double_casadi_over_handwritten']:.2f}.",
        "",
        "ns per step is one host's wall clock (median of replays): noisy, for orientation only. "
        "The hand-written C has no runtime guard; its M4F count includes the one call of the shim "
        "that gives it the generated header's API.",
    ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help=f"short runs of the {PAPER} folder and the yardsticks only (the test's mode)")
    ap.add_argument("--out", type=Path, default=BENCH / "results", help="where perf.md and perf.json go")
    ap.add_argument("--folders", nargs="*", help="shipped folders to measure (default: all; --quick: paper)")
    args = ap.parse_args(argv)
    plan = QUICK if args.quick else FULL
    folders = args.folders if args.folders is not None else ([PAPER] if args.quick else list(shipped.SHIPPED))
    unknown = sorted(set(folders) - set(shipped.SHIPPED))
    if unknown:
        print(f"perf.py: no shipped folder {', '.join(unknown)} (known: {', '.join(shipped.SHIPPED)})",
              file=sys.stderr)
        return 2
    command = ".venv/bin/python benchmarks/perf.py" + (" --quick" if args.quick else "")
    with tempfile.TemporaryDirectory() as tmp:
        results = measure(plan, folders, Path(tmp))
    results["command"] = command
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "perf.json").write_text(json.dumps(results, indent=1) + "\n")
    text = markdown(results, command)
    (args.out / "perf.md").write_text(text)
    print(text + f"wrote {args.out / 'perf.md'} and {args.out / 'perf.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
