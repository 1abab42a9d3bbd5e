"""Long runs, model error and run-time faults of the shipped examples, in the compiled C loop.

    .venv/bin/python benchmarks/robustness.py            # 10^6 steps: writes benchmarks/results/
    .venv/bin/python benchmarks/robustness.py --quick    # 10^4 steps a run, prints only (the CI test)

Every shipped example is built in double and in float and run with cfgen.verify.harness (NAME_step
against NAME_plant, the plant in double by RK4 with 4 sub-steps, u held). robustness.md:
nominal, f_i scaled by 0.5 and by 2, measurement noise (uniform +-0.01 on every state) and an
input disturbance (0.5 (0.5 + sin 2t) added to u at the plant); for each, bounded or not and the
tracking error over the last 10 % of the run (RMS, and its ratio to the nominal run's).
faults.md: one sensor fault at t = 10 s of a 40 s run (double builds): NaN, infinity or 1e30 on
x_1 for one sample, a one-sample glitch on x_1, dropouts of 1 to 500 samples (sensor frozen, or
NaN: refused by the guard). Survived: bounded, no refused sample in the last 4 s and a final
tracking error within twice the fault-free run's plus 1e-3. --quick runs the same scenarios over
10^4 steps (the fault a quarter of the way in), to show the benchmark still runs, not its verdicts.

    .venv/bin/python benchmarks/robustness.py --theta-max 40 70 100 1e9   # prints only

runs the fault scenarios of every example whose spec leaves [control] theta_max at its default
(network = "norm": spec.THETA_MAX_NORM) with each bound in its place (1e9: none to speak of), the
measurement that chose the default (docs/faults.md).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cfgen import generate
from cfgen import spec as specmod  # noqa: E402
from cfgen.app import shipped  # noqa: E402
from cfgen.verify import harness

EXAMPLES = [f for f, src in shipped.SHIPPED.items() if not src.endswith(":float")]
MODEL_ERROR = {"nominal": {}, "f x 0.5": {"fscale": 0.5}, "f x 2": {"fscale": 2.0},
               "noise 0.01": {"noise": 0.01}, "disturbance 0.5": {"dist": 0.5}}
GLITCH = {"compressor": 0.5, "arm": 1.5, "order3": 3.0}  # the amplitudes; others +1


def faults(folder: str) -> dict[str, dict]:
    g = GLITCH.get(folder, 1.0)
    out = {"NaN x1, 1 sample": {"fault": "set", "val": "nan", "len": 1},
           "inf x1, 1 sample": {"fault": "set", "val": "inf", "len": 1},
           "1e30 x1, 1 sample": {"fault": "set", "val": 1e30, "len": 1},
           f"glitch x1 +{g:g}, 1 sample": {"fault": "add", "val": g, "len": 1}}
    for n in (1, 10, 100, 500):
        out[f"frozen {n}"] = {"fault": "freeze", "len": n}
        out[f"refused (NaN) {n}"] = {"fault": "nan", "len": n}
    return out


def at_default_bound(sp: specmod.Spec) -> bool:
    """The spec's estimates have the default projection of network = "norm"."""
    return sp.design.network == "norm" and sp.control.theta_max == (specmod.THETA_MAX_NORM,) * sp.n


# SEQUENTIAL: the builds run one at a time (only the compiled runs in the pool): two generate.build calls on
# two threads at once failed in CasADi ("start::init: ... variables [p, p] are free")
def build(folder: str, real: str, work: Path, theta_max: float | None = None) -> Path:
    """The closed loop of a shipped example; `theta_max`: in place of the default projection bound."""
    sp = shipped.spec_of(shipped.SHIPPED[folder])
    sp = sp.renamed(f"{folder}_{real}").with_codegen(real=real)
    if theta_max is not None:
        d = sp.to_dict()
        d["control"]["theta_max"] = theta_max
        sp = specmod.from_dict(d)
    out = work / sp.name
    generate.build(sp, out)
    return harness.compile_loop(out, work)


def survived(r: harness.Result, nominal: harness.Result) -> bool:
    return r.bounded and r.tail_refused == 0 and r.tail_max <= 2 * nominal.tail_max + 1e-3


def submit_faults(pool: ThreadPoolExecutor, exes: dict[str, Path], quick_steps: int | None) -> dict:
    """(example, scenario) -> the future of its run: the fault-free run ("none") and every fault, 40 s
    with the fault at 10 s (quick_steps: that many steps, the fault a quarter of the way in)."""
    out = {}
    for f, exe in exes.items():
        dt = shipped.spec_of(shipped.SHIPPED[f]).codegen.dt
        k40, k10 = (quick_steps, quick_steps // 4) if quick_steps else (int(round(40 / dt)), int(round(10 / dt)))
        out[f, "none"] = pool.submit(harness.run, exe, steps=k40)
        for name, kw in faults(f).items():
            out[f, name] = pool.submit(harness.run, exe, steps=k40, at=k10, **kw)
    return out


def theta_sweep(bounds: list[float]) -> int:
    """The fault scenarios of the examples at the default projection, with each bound in its place."""
    chosen = [f for f in EXAMPLES if at_default_bound(shipped.spec_of(shipped.SHIPPED[f]))]
    print("| theta_max | example | survived | fault-free peak error | not survived (peak error) |")
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory(prefix="cfgen-theta-") as tmp, ThreadPoolExecutor(2) as pool:
        for i, bound in enumerate(bounds):
            (Path(tmp) / str(i)).mkdir()
            exes = {f: build(f, "double", Path(tmp) / str(i), bound) for f in chosen}  # one at a time: SEQUENTIAL
            runs = submit_faults(pool, exes, None)
            res = {k: v.result() for k, v in runs.items()}
            for f in chosen:
                nom = res[f, "none"]
                bad = [f"{name} ({res[f, name].tail_max:.3g})" if res[f, name].bounded else f"{name} (unbounded)"
                       for name in faults(f) if not survived(res[f, name], nom)]
                print(f"| {bound:g} | {f} | {len(faults(f)) - len(bad)} of {len(faults(f))} | {nom.tail_max:.3g} | "
                      f"{', '.join(bad) or '-'} |")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="10^4 steps, print only")
    ap.add_argument("--steps", type=int, default=None)
    ap.add_argument("--theta-max", type=float, nargs="+", default=None,
                    help="the fault scenarios with each bound in place of the default theta_max (prints only)")
    args = ap.parse_args()
    if args.theta_max:
        return theta_sweep(args.theta_max)
    steps = args.steps or (10_000 if args.quick else 1_000_000)
    with tempfile.TemporaryDirectory(prefix="cfgen-robust-") as tmp, ThreadPoolExecutor(2) as pool:
        work = Path(tmp)
        exes = {(f, r): build(f, r, work) for f in EXAMPLES for r in ("double", "float")}  # SEQUENTIAL
        runs = {(f, r, name): pool.submit(harness.run, exes[f, r], steps=steps, **kw)
                for (f, r) in exes for name, kw in MODEL_ERROR.items()}
        fault_runs = submit_faults(pool, {f: exes[f, "double"] for f in EXAMPLES}, steps if args.quick else None)
        res = {k: v.result() for k, v in runs.items()}
        fres = {k: v.result() for k, v in fault_runs.items()}
    robust = [f"# Long runs and model error ({steps:,} steps per run)", "",
              "Made by `.venv/bin/python benchmarks/robustness.py`: each shipped example in double and float,",
              "C closed loop (cfgen.verify.harness). Each cell: bounded or not, and the RMS tracking error over the",
              "last 10 % of the run with, in brackets, its ratio to the nominal run's of the same build.", "",
              "| example | real | " + " | ".join(MODEL_ERROR) + " |", "|---|---|" + "---|" * len(MODEL_ERROR)]
    longest = 0
    for f in EXAMPLES:
        for r in ("double", "float"):
            nom = res[f, r, "nominal"]
            cells = []
            for name in MODEL_ERROR:
                x = res[f, r, name]
                if not (x.bounded and x.steps == steps):
                    cells.append(f"no (step {int(x.steps):,})")
                    continue
                longest = max(longest, int(x.steps))
                ratio = f" ({x.tail_rms / nom.tail_rms:.2f})" if nom.bounded and nom.tail_rms > 0 else ""
                cells.append(f"yes, {x.tail_rms:.3g}{ratio}")
            robust.append(f"| {f} | {r} | " + " | ".join(cells) + " |")
    robust += ["", f"Longest bounded run: {longest:,} steps."]
    stable = [f for f in EXAMPLES if fres[f, "none"].bounded]  # order5 is unstable without faults
    total = sum(1 for (f, name) in fres if name != "none" and f in stable)
    ok_count = sum(1 for (f, name), x in fres.items()
                   if name != "none" and f in stable and survived(x, fres[f, "none"]))
    kinds = list(faults(EXAMPLES[0]))
    fl = [f"# Fault scenarios: {ok_count} of {total} survived", "",
          "Made by `.venv/bin/python benchmarks/robustness.py` (double builds, one sensor fault on x1 at",
          "t = 10 s of a 40 s run). Survived (yes): bounded, nothing refused in the last 4 s, final error",
          "within 2x the fault-free run + 1e-3; no: it ends refusing samples or tracking worse; unbounded:",
          "it diverges. Glitch amplitudes: +1, except compressor +0.5, arm +1.5 rad, order3 +3.", "",
          "| example | " + " | ".join(k.replace("glitch x1 +1", "glitch x1") for k in kinds) + " |",
          "|---|" + "---|" * len(kinds)]
    fl += [f"| {f} | " + " | ".join("(unbounded without a fault)" if j == 0 else "-" for j in range(len(kinds)))
           + " |" for f in EXAMPLES if f not in stable]
    for f in stable:
        nom = fres[f, "none"]
        cells = []
        for name in faults(f):
            x = fres[f, name]
            cells.append(("yes" if survived(x, nom) else "no") if x.bounded else "unbounded")
        fl.append(f"| {f} | " + " | ".join(cells) + " |")
    text_r, text_f = "\n".join(robust) + "\n", "\n".join(fl) + "\n"
    if args.quick:
        print(text_r + "\n" + text_f)
        return 0
    out = ROOT / "benchmarks" / "results"
    (out / "robustness.md").write_text(text_r)
    (out / "faults.md").write_text(text_f)
    print(f"wrote benchmarks/results/robustness.md and faults.md ({ok_count}/{total} fault scenarios survived)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
