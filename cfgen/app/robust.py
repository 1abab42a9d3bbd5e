"""`cfgen robust SPEC_OR_FOLDER`: the command line of a campaign (cli.py registers it).

A folder is used as it ships (refused when stale or edited by hand, as `verify` refuses it); a
spec is built into a temporary folder first. The report is printed and written to --out
(report.json, report.txt, robust-*.png). Exit status: 0, or 1 when the success rate is below
--require, or 2 on a user error. `--case I` runs plant I of the seed alone and prints its figures
(what the report's "reproduce" line gives).
"""

from __future__ import annotations

import shlex
import sys
import tempfile
from pathlib import Path

from cfgen.app.argtypes import fraction, ranged
from cfgen.core.errors import SpecError

DEFAULT_SAMPLES = 1000
_COUNT = ranged(int, 1, 10_000_000, "a whole number")
_SEED = ranged(int, 0, 2**63, "a whole number", open_high=True)
_SECONDS = ranged(float, 0.0, 1e5, "seconds", open_low=True)


def add_parser(sub) -> None:
    r = sub.add_parser(
        "robust", help="Monte-Carlo campaign of the closed loop over the plant's uncertainty",
        description="Draw N plants from the spec's [uncertainty] and [plant.parameters] (or their defaults), run "
        "each closed loop with the generated controller's own C and the spec's plant, and report the success "
        "rate (95%% Wilson interval), percentiles of the error and of |u|, refused and saturated samples and "
        "the worst plants, each with the command that re-runs it alone (docs/robustness.md). Exit status 1 "
        "when the success rate is below --require, 2 on a user error.")
    r.add_argument("source", type=Path, metavar="SPEC_OR_FOLDER", help="a TOML spec or a folder cfgen generated")
    r.add_argument("--samples", type=_COUNT, default=DEFAULT_SAMPLES, metavar="N",
                   help=f"plants to draw (default {DEFAULT_SAMPLES})")
    r.add_argument("--seed", type=_SEED, default=1, metavar="S",
                   help="the campaign's seed (default 1)")
    r.add_argument("--jobs", type=_COUNT, metavar="J", help="threads on this machine (default: the CPU count)")
    r.add_argument("--scheduler", metavar="ADDRESS",
                   help="a running Dask scheduler, tcp://host:port (pip install 'cfgen[cluster]')")
    r.add_argument("--out", type=Path, metavar="DIR", help="report folder (default: robust/NAME)")
    r.add_argument("--require", type=fraction, metavar="P",
                   help="exit 1 when the success rate is below P (a fraction, 0.95, or a percentage, 95%%)")
    r.add_argument("--duration", type=_SECONDS, default=None, metavar="T",
                   help="seconds per plant (default: cfgen verify's window, 2 x the larger of y_r's period and "
                        "the loop's slowest settling time, at least 20 s)")
    r.add_argument("--case", type=int, metavar="I", help="run plant I of --seed alone and print its figures")
    r.add_argument("--no-plots", action="store_true", help="report.json and report.txt only")
    r.add_argument("--max-work", type=float, default=None, metavar="UNITS",
                   help="refuse a campaign whose estimated work exceeds UNITS (default: cfgen's budget, "
                        "docs/limits.md)")


def _folder(source: Path, tmp: Path) -> Path:
    """The folder to run: the given one, checked fresh, or a build of the given spec."""
    from cfgen import generate
    from cfgen.spec import folder as folders
    from cfgen.spec import schema as specmod

    if source.is_dir():
        folders.check_fresh(source)
        return source
    sp = specmod.load(source)
    out = tmp / sp.name
    generate.build(sp, out)
    return out


def run(args) -> int:
    from cfgen.campaign import report
    from cfgen.campaign import run as runmod
    from cfgen.spec import budget
    from cfgen.spec.folder import load_spec
    from cfgen.verify import check

    if args.case is not None and args.case < -1:
        raise SpecError("--case", f"expected -1 (the nominal plant) or a plant index >= 0, got {args.case}")
    with tempfile.TemporaryDirectory(prefix="cfgen-robust-") as tmpdir:
        tmp = Path(tmpdir)
        folder = _folder(args.source, tmp)
        if args.duration is None:
            args.duration, why = check.duration_of(load_spec(folder))  # the linearization: here, not on workers
            print(f"cfgen robust: each plant over {why}")
        command = f"cfgen robust {shlex.quote(str(args.source))} --duration {args.duration:.12g}"
        if args.case is not None:
            one = runmod.case(folder, args.seed, args.case, tmp / "work", args.duration, trace=False)
            names = tuple(q.name for q in load_spec(folder).plant.parameters)
            vals = ", ".join(f"{k} = {v:.6g}" for k, v in one.scenario.values(names).items())
            print(f"cfgen robust: case {args.case} of seed {args.seed}: {vals}")
            print("  " + ", ".join(f"{k} = {v:.6g}" for k, v in one.figures.items()))
            return 0
        limit = budget.MAX_WORK if args.max_work is None else args.max_work
        with budget.within(budget.robust_work(load_spec(folder), args.samples, args.duration), limit):
            c = runmod.campaign(folder, args.samples, args.seed, tmp / "work", jobs=args.jobs,
                                scheduler=args.scheduler, duration=args.duration, progress=runmod.progress_bar())
        s = report.summary(c, command)
        print(report.text(s), end="")
        out = args.out if args.out is not None else Path("robust") / c.spec.name
        if args.no_plots:
            from cfgen.core import output

            output.write_folder({"report.json": report.to_json(s), "report.txt": report.text(s).encode()}, out)
        else:
            report.write(c, s, out)
        print(f"  wrote {out}/report.json")
        rate = s["success"]["rate"] or 0.0
        if args.require is not None and rate < args.require:
            print(f"cfgen robust: the success rate {100 * rate:.2f}% is below the required "
                  f"{100 * args.require:.2f}%", file=sys.stderr)
            return 1
    return 0
