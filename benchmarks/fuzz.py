"""Fuzz counts: random expressions, specs and text fields through cfgen, by kind.

Runs the strategies of tests/fuzzing.py (the same ones tests/spec/test_fuzz.py checks) and
counts, per kind, the cases run, accepted (generated; every n-th compiled strictly in
double and float), refused with cfgen's one-line SpecError, and escapes (anything else:
must be 0). Writes benchmarks/results/fuzz.md.

    .venv/bin/python benchmarks/fuzz.py               # the CI number of cases (about 2,000)
    CFGEN_FUZZ=thorough .venv/bin/python benchmarks/fuzz.py
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

import fuzzing  # noqa: E402
from hypothesis import given, settings  # noqa: E402


def run_kind(fz: fuzzing.Fuzzer, kind: str, examples: int, unknown: list[str]) -> None:
    @settings(max_examples=examples)
    @given(fuzzing.STRATEGIES[kind])
    def case(d):
        try:
            fz.attempt(kind, d)
        except Exception as exc:  # counted by the fuzzer as an escape
            unknown.append(f"{kind}: {type(exc).__name__}: {str(exc)[:200]!r} for {d!r:.300}")

    case()


def run(scale: float = 1.0) -> tuple[Counter, list[str]]:
    """(counts by (kind, outcome), escapes described)."""
    settings.load_profile(fuzzing.mode())
    fz = fuzzing.Fuzzer()
    unknown: list[str] = []
    try:
        for kind in fuzzing.KINDS:
            run_kind(fz, kind, max(1, int(fuzzing.examples(kind) * scale)), unknown)
    finally:
        fz.close()
    return fz.counts, unknown


def table(counts: Counter, unknown: list[str]) -> str:
    lines = ["# Fuzzing", "",
             "Random cases through the Python API (`spec.from_dict`, `generate.generate`, and the warning "
             "check of `cfgen build`), from the hypothesis strategies in `tests/fuzzing.py`, "
             f"mode `{fuzzing.mode()}` (derandomized: the same cases every run). *compiled*: accepted cases "
             "whose C was compiled with the strict flags in double and float (a sample: compiling is the slow "
             "part). *escapes*: anything but an accepted build or a one-line `SpecError`. Made by "
             "`.venv/bin/python benchmarks/fuzz.py`.", "",
             "| kind | run | accepted | refused | escapes | compiled |", "|---|---:|---:|---:|---:|---:|"]
    tot: Counter = Counter()
    for kind in fuzzing.KINDS:
        row = [counts[kind, k] for k in ("run", "accepted", "refused", "escapes", "compiled")]
        for k, v in zip(("run", "accepted", "refused", "escapes", "compiled"), row, strict=True):
            tot[k] += v
        lines.append(f"| {kind} | " + " | ".join(f"{v:,}" for v in row) + " |")
    lines.append("| **all** | " + " | ".join(f"**{tot[k]:,}**" for k in ("run", "accepted", "refused", "escapes",
                                                                         "compiled")) + " |")
    if unknown:
        lines += ["", "Escapes (first 20):", ""] + [f"- `{u}`" for u in unknown[:20]]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", type=float, default=1.0, help="fraction of the mode's number of cases")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "fuzz.md")
    args = ap.parse_args(argv)
    counts, unknown = run(args.scale)
    text = table(counts, unknown)
    args.out.write_text(text)
    print(text, end="")
    print(f"wrote {args.out}")
    return 1 if unknown else 0


if __name__ == "__main__":
    sys.exit(main())
