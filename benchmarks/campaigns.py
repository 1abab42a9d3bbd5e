"""The committed campaigns: 10,000 plants of each shipped example under its uncertainty (the spec's
[uncertainty], else the default set), seed 1, 20 s each, with `cfgen robust`'s own code.

    .venv/bin/python benchmarks/campaigns.py            # benchmarks/results/campaigns.md and campaigns/*.json
    .venv/bin/python benchmarks/campaigns.py --quick --out DIR   # 64 plants, 5 s (the tests)
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cfgen.app import shipped
from cfgen.campaign import report, run
from cfgen.spec.folder import load_spec
from cfgen.verify import check


def row(name: str, s: dict) -> str:
    sc, pk = s["success"], s["peak_error"]
    lo, hi = sc["wilson95"]

    def show(v):
        return "diverged" if v is None else f"{v:.3g}"

    return (f"| {name} | {sc['count']:,} of {s['samples']:,} | **{100 * sc['rate']:.1f}%** | "
            f"{100 * lo:.2f}-{100 * hi:.2f}% | {show(s['nominal']['peak_error'])} | {show(pk['p50'])} | "
            f"{show(pk['p99'])} | {show(pk['max'])} | {s['diverged']:,} | {s['refused']['plants']:,} | "
            f"{show(s['threshold'])} |")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--table", action="store_true", help="only re-make campaigns.md from the committed reports")
    ap.add_argument("--only", nargs="*", metavar="NAME", help="re-run these examples, keep the others' reports")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = ap.parse_args(argv)
    samples = 64 if args.quick else 10_000
    command = "benchmarks/campaigns.py" + (" --quick" if args.quick else "")
    lines = header(samples, command)
    if args.table:
        for name in sorted(shipped.SHIPPED):
            lines.append(row(name, json.loads((args.out / "campaigns" / f"{name}.json").read_text())))
        (args.out / "campaigns.md").write_text("\n".join(lines) + "\n")
        return 0
    (args.out / "campaigns").mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="cfgen-campaigns-") as tmp:
        for name in sorted(shipped.SHIPPED):
            if args.only and name not in args.only:
                lines.append(row(name, json.loads((args.out / "campaigns" / f"{name}.json").read_text())))
                continue
            folder = ROOT / "generated" / name
            duration = 5.0 if args.quick else check.duration_of(load_spec(folder))[0]
            c = run.campaign(folder, samples, 1, Path(tmp), duration=duration, progress=run.progress_bar())
            s = report.summary(c, f"cfgen robust generated/{name} --duration {duration:.12g}")
            (args.out / "campaigns" / f"{name}.json").write_bytes(report.to_json(s))
            lines.append(row(name, s))
            print(lines[-1], flush=True)
    (args.out / "campaigns.md").write_text("\n".join(lines) + "\n")
    return 0


def header(samples: int, command: str) -> list[str]:
    return [f"Campaigns of {samples:,} plants per shipped example under its uncertainty (the default set: "
             "f x [0.5, 2], sensor noise sd 1e-3 x each state's scale, 0-1 samples of delay), seed 1, "
             "each over cfgen verify's window (20 s; 125.7 s for the compressor's slow reference), scored on "
             f"the second half. Made by `{command}`; each row's report is in "
             "campaigns/NAME.json (the worst plants, each with the command that re-runs it alone).",
             "",
             "| example | plants that track | success rate | 95% Wilson interval | nominal peak error | "
             "peak error p50 | p99 | max | diverged | with refused samples | threshold (tolerance x amplitude) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]


if __name__ == "__main__":
    sys.exit(main())
