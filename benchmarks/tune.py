"""What `cfgen tune` reaches, and how fast its parametric C loop is: writes benchmarks/results/tune.md.

    .venv/bin/python benchmarks/tune.py [--budget SECONDS] [--evaluations N]
    .venv/bin/python benchmarks/tune.py --timing      # only 3.: writes benchmarks/results/tune_time.md
    .venv/bin/python benchmarks/tune.py --robust      # only 4.: writes benchmarks/results/tune_robust.md

1. Evaluations per second of the parametric C loop (one compile, one call per candidate) against
   the Python reference's sampled loop (reference.simulate_sampled), on examples/paper.toml, 20 s.
2. `cfgen tune --nominal` (the nominal tune, as the table was measured; 1500 evaluations, 3 starts, seed 1,
   the design options searched) on
   examples/paper.toml with --u-max 15, the same with --keep-design (the paper's design, numbers
   only), and on the order-3 and order-4 members of `cfgen build --order N` (cfgen/family/rule.py) with
   --u-max 100 (their specs written to benchmarks/results/tuned/inputs/), and on the other shipped
   examples within their own actuator limits (compressor: a 200 s run); the tuned specs go to
   benchmarks/results/tuned/.
3. --timing: the wall and CPU time of `cfgen tune` as a user runs it (a process of its own, every default:
   1500 evaluations, no time limit, the default --jobs) on examples/paper.toml --u-max 15 and on the
   `--order 3` member with --u-max 100, with the load average around each run (the machine may be shared).
4. --robust: the robust tune (the default: every candidate scored on the corners of [uncertainty]) of
   examples/paper.toml --u-max 15 with the default budget, timed as a process (wall, CPU, closed loops, the
   robust verdict and the exit status), beside the same with --nominal; and the compile of the search loop of
   the `--order 9` member at the search loop's flags (-O1, parametric.FLAGS) and at -O2.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import tomli_w

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cfgen import family
from cfgen import spec as specmod  # noqa: E402
from cfgen.core.errors import SpecError  # noqa: E402
from cfgen.oracle.simulation import simulate_sampled  # noqa: E402
from cfgen.tune import parametric  # noqa: E402
from cfgen.tune import search as tune

OUT = ROOT / "benchmarks" / "results"


def speed(sp) -> tuple[float, float]:
    loop = parametric.Loop(sp, sp.codegen.integrator)
    p = loop.layout.values(sp)
    t = time.perf_counter()
    for _ in range(10):
        loop.run(p, 20.0)
    c = 10 / (time.perf_counter() - t)
    t = time.perf_counter()
    simulate_sampled(sp, 20.0)
    return c, 1 / (time.perf_counter() - t)


def params(conf: tune.Confirmation) -> str:
    d = conf.spec.to_dict()
    keys = [("filter", "beta"), ("filter", "gamma"), ("compensation", "a"), ("compensation", "b"),
            ("compensation", "c"), ("control", "k"), ("control", "eps"), ("control", "sigma"), ("control", "h"),
            ("rbf", "width"), ("rbf", "range")]
    return ", ".join(f"{k} = {d[s][k]}" for s, k in keys if k in d[s])


def order_input(n: int) -> Path:
    """The spec of `cfgen build --order n`, written to benchmarks/results/tuned/inputs/ (relative to ROOT)."""
    path = Path(f"benchmarks/results/tuned/inputs/order{n}.toml")
    (ROOT / path).parent.mkdir(parents=True, exist_ok=True)
    (ROOT / path).write_text(f"# cfgen.family.member({n}), the spec of `cfgen build --order {n}`\n"
                             + tomli_w.dumps(family.member(n)))
    return path


def _timed(argv: list[str]) -> tuple[subprocess.CompletedProcess[str], float, float, float, float]:
    """(the process, wall s, CPU s, load average before, after) of `cfgen ARGV` run as its own process."""
    load0 = os.getloadavg()[0]
    cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "cfgen", *argv], capture_output=True, text=True)
    wall = time.perf_counter() - t
    cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
    return res, wall, cpu, load0, os.getloadavg()[0]


def timing() -> None:
    """3. of the module: `cfgen tune` with its defaults, timed as a process, into tune_time.md."""
    os.chdir(ROOT)
    cases = [("examples/paper.toml --u-max 15", Path("examples/paper.toml"), 15.0),
             ("--order 3 --u-max 100", order_input(3), 100.0)]
    lines = ["# cfgen tune: time of the defaults", "",
             f"Written by `.venv/bin/python benchmarks/tune.py --timing` ({os.cpu_count()} cores). Each row is one "
             "`cfgen tune SPEC --out ... --u-max U` with every other option at its default (1500 evaluations, "
             "3 starts, seed 1, the designs searched, no time limit, default --jobs), run as its own process; "
             "CPU is user + system of that process. The load average is the machine's (1 minute) before and "
             "after the run: above 2 (the run's own two threads) means other work shared the cores.", "",
             "| spec | wall | CPU | evaluations, stopped by | load average before, after |", "|---|---|---|---|---|"]
    for label, path, u in cases:
        with tempfile.TemporaryDirectory() as tmp:
            res, wall, cpu, load0, load1 = _timed(["tune", str(path), "--out", f"{tmp}/t.toml", "--u-max", f"{u:g}"])
        if res.returncode != 0:
            raise SystemExit(f"cfgen tune {path} failed:\n{res.stderr}")
        head = next(ln for ln in res.stdout.splitlines() if " evaluations, " in ln)  # after the window line
        stopped = head[head.index("(") + 1:head.rindex(")")]
        lines.append(f"| {label} | {wall:.0f} s | {cpu:.0f} s | {stopped} | {load0:.1f}, {load1:.1f} |")
        print(lines[-1], flush=True)
    (OUT / "tune_time.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {OUT / 'tune_time.md'}")


def compile_seconds(sp, flags: tuple[str, ...]) -> float:
    """The wall time of building one parametric loop of sp (SX, printing, compile) at `flags`, cache empty."""
    saved, parametric.FLAGS = parametric.FLAGS, flags
    try:
        with tempfile.TemporaryDirectory() as tmp:
            saved_tmp, parametric._TMP = parametric._TMP, tempfile.TemporaryDirectory(dir=tmp)
            t = time.perf_counter()
            parametric.Loop(sp, "rk4")
            secs = time.perf_counter() - t
            parametric._TMP = saved_tmp
    finally:
        parametric.FLAGS = saved
    return secs


def robust_timing() -> None:
    """4. of the module: the robust tune's time with the default budget, into tune_robust.md."""
    os.chdir(ROOT)
    lines = ["# cfgen tune: the robust tune's time", "",
             f"Written by `.venv/bin/python benchmarks/tune.py --robust` ({os.cpu_count()} cores). Each row is one "
             "`cfgen tune examples/paper.toml --out ... --u-max 15` with every other option at its default (1500 "
             "evaluations, 3 starts: the spec, cfgen's design rule, a random point; seed 1, the designs searched, "
             "no time limit, default --jobs), run as its own process; CPU is user + system of that process: it "
             "waits for nothing but the CPU, so on 2 idle cores its wall time is at most that. The load average is "
             "the machine's (1 minute) before and after: above 2 means other work shared the cores.", "",
             "| mode | wall | CPU | closed loops | exit status | verdict | load average before, after |",
             "|---|---|---|---|---|---|---|"]
    for mode, extra in (("robust (default)", []), ("--nominal", ["--nominal"])):
        with tempfile.TemporaryDirectory() as tmp:
            res, wall, cpu, load0, load1 = _timed(["tune", "examples/paper.toml", "--out", f"{tmp}/t.toml",
                                                   "--u-max", "15", *extra])
        if res.returncode not in (0, 3):
            raise SystemExit(f"cfgen tune failed:\n{res.stderr}")
        head = next(ln for ln in res.stdout.splitlines() if " evaluations, " in ln)  # after the window line
        loops = head.split(" evaluations, ")[1].split(" closed loops")[0]
        said = [ln.strip() for ln in res.stdout.splitlines() if "Robust verdict" in ln]
        verdict = said[0].split(": ", 1)[-1].split(" (")[0] if said else "none (a nominal tune)"
        lines.append(f"| {mode} | {wall:.0f} s | {cpu:.0f} s | {loops} | {res.returncode} | {verdict} | "
                     f"{load0:.1f}, {load1:.1f} |")
        print(lines[-1], flush=True)
    nine = specmod.from_dict(family.member(9))
    lines += ["", "## Compiling the search loop of `--order 9` (one design, rk4; SX, printing and compile)", "",
              "| flags | seconds |", "|---|---|"]
    for flags in (parametric.FLAGS, ("-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-shared")):
        lines.append(f"| `{' '.join(flags)}` | {compile_seconds(nine, flags):.1f} |")
        print(lines[-1], flush=True)
    (OUT / "tune_robust.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {OUT / 'tune_robust.md'}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--budget", type=float, default=None, help="seconds (default: no time limit, as cfgen tune)")
    ap.add_argument("--evaluations", type=int, default=1500)
    ap.add_argument("--timing", action="store_true", help="only time the defaults (tune_time.md)")
    ap.add_argument("--robust", action="store_true", help="only time the robust tune (tune_robust.md)")
    args = ap.parse_args()
    if args.timing:
        timing()
        return
    if args.robust:
        robust_timing()
        return
    paper = ROOT / "examples" / "paper.toml"
    c, py = speed(specmod.load(paper))
    limit = "no time limit" if args.budget is None else f"at most {args.budget:g} s each"
    lines = ["# cfgen tune", "", f"Written by `.venv/bin/python benchmarks/tune.py` ({os.cpu_count()} cores; "
             f"budget {args.evaluations} evaluations, {limit}).", "",
             "## Speed of one evaluation (examples/paper.toml, 20 s closed loop, euler, dt = 1 ms)", "",
             "| loop | evaluations per second |", "|---|---|",
             f"| parametric C (one compile for all candidates, one ctypes call per run) | {c:.3g} |",
             f"| Python reference, sampled (`reference.simulate_sampled`) | {py:.3g} |",
             f"| ratio | {c / py:.0f} |", "",
             "## What tune reaches", "",
             "cost = rms_2nd_half + 0.001 peak|u| / u_max; errors on the second half of a 20 s run (200 s for "
             "the compressor), peak |u| over the whole run; u bound: --u-max, or the spec's actuator limits; "
             "by the reference (sampled at dt) confirming the tuned spec.", "",
             "| spec | u bound | own: peak / RMS err, peak abs(u) | design won (compensation/reference[/weights]) "
             "| tuned: peak / RMS err, peak abs(u) | evaluations, stopped by | time | chosen parameters |",
             "|---|---|---|---|---|---|---|---|"]
    (OUT / "tuned" / "inputs").mkdir(parents=True, exist_ok=True)
    os.chdir(ROOT)  # the tuned files name their input by its path in the repository
    paper_rel = Path("examples/paper.toml")
    cases = [("examples/paper.toml", paper_rel, 15.0, False, 20.0),
             ("examples/paper.toml --keep-design", paper_rel, 15.0, True, 20.0)]
    for n in (3, 4):  # the family members as `cfgen build --order N` makes them
        cases.append((f"--order {n}", order_input(n), 100.0, False, 20.0))
    for name, seconds in (("varying_gain", 20.0), ("arm", 20.0), ("compressor", 200.0)):
        cases.append((f"examples/{name}.toml", Path(f"examples/{name}.toml"), None, False, seconds))
    for label, path, u, keep, seconds in cases:
        t = time.perf_counter()
        stem = specmod.load(path).name + ("_keep_design" if keep else "")
        bound = "the actuator" if u is None else f"{u:g}"
        try:
            out, conf, prob = tune.tune_file(path, OUT / "tuned" / f"{stem}.toml", u, args.budget, args.evaluations,
                                             keep_design=keep, force=True, duration=seconds, robust=False)
        except SpecError as exc:  # tune's own one-line refusal, e.g. no candidate the reference confirms
            (OUT / "tuned" / f"{stem}.toml").unlink(missing_ok=True)
            lines.append(f"| {label} | {bound} | | | **not confirmed**: {exc.message} | | "
                         f"{time.perf_counter() - t:.0f} s | |")
            print(lines[-1], flush=True)
            continue
        secs = time.perf_counter() - t
        ref, own = conf.reference, out.own
        own_txt = (f"{own.run.peak:.4g} / {own.run.rms:.4g}, {own.run.peak_u:.4g}" if own.feasible
                   else own.reason)
        lines.append(f"| {label} | {bound} | {own_txt} | {conf.design} | {ref['peak_abs_error_2nd_half']:.4g} / "
                     f"{ref['rms_error_2nd_half']:.4g}, {ref['peak_abs_u']:.4g} | {out.evaluations}, "
                     f"{out.stopped_by} | {secs:.0f} s | {params(conf)} |")
        print(lines[-1], flush=True)
    (OUT / "tune.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {OUT / 'tune.md'}")


if __name__ == "__main__":
    main()
