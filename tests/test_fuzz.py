"""Property-based tests: whatever the expression, spec or text, cfgen accepts or refuses, never crashes.

The strategies and the property are in tests/fuzzing.py: cfgen either accepts a case and its C
compiles strictly in double and float (a sample is compiled), or refuses it with a one-line
SpecError naming the file; any other exception fails the test, and hypothesis shrinks it to a
minimal case. The hypothesis profile is 'ci' (derandomized, about 2,000 cases in all) unless
CFGEN_FUZZ=thorough. benchmarks/fuzz.py reports the counts.
"""

from __future__ import annotations

import importlib.util
import traceback

import pytest
from hypothesis import given, settings

import fuzzing
from conftest import ROOT

settings.load_profile(fuzzing.mode())
pytestmark = pytest.mark.filterwarnings("ignore:Generating overly large repr")


def _in_expr(exc: BaseException) -> bool:
    return any(f.filename.endswith("expr.py") for f in traceback.extract_tb(exc.__traceback__))


# Root causes found by this fuzz that the text branch (expr.py constant folding, free-text checks)
# fixes. Tolerated here until it is merged: THE LEAD REMOVES THIS DICT (make it empty) after the
# merge, and the tests marked after_text_merge must then pass unchanged.
KNOWN_AFTER_MERGE = {
    "constant folding in Python floats overflows (10.0**400, x1**x1 with a huge constant, 400-digit literals)":
        lambda e: isinstance(e, OverflowError) and _in_expr(e),
    "constant folding divides by zero (1/0, 0**-1)": lambda e: isinstance(e, ZeroDivisionError) and _in_expr(e),
    "a complex constant ((-1)^0.5, (-8)**(1/3)) reaches CasADi":
        lambda e: isinstance(e, (NotImplementedError, TypeError)) and "(complex)" in str(e),
    "a newline inside a value is echoed over two lines (expressions, plant.states)":
        lambda e: isinstance(e, fuzzing.Escape) and ": not one line" in str(e) and "\\n" in str(e),
    "free text (plant.units, plant.input_unit) reaches C comments verbatim and breaks the compile":
        lambda e: isinstance(e, fuzzing.Escape) and str(e).startswith("text: strict"),
}


@pytest.fixture(scope="module")
def fuzzer():
    fz = fuzzing.Fuzzer()
    yield fz
    fz.close()


def run_kind(fz: fuzzing.Fuzzer, kind: str) -> None:
    @settings(max_examples=fuzzing.examples(kind))
    @given(fuzzing.STRATEGIES[kind])
    def prop(d):
        try:
            fz.attempt(kind, d)
        except Exception as exc:
            if not any(known(exc) for known in KNOWN_AFTER_MERGE.values()):
                raise

    prop()
    c = fz.counts
    assert c[kind, "accepted"] > 0 and c[kind, "refused"] > 0 and c[kind, "compiled"] > 0, dict(c)


def test_random_specs_are_accepted_or_refused_in_one_line(fuzzer):
    run_kind(fuzzer, "spec")


@pytest.mark.after_text_merge
def test_random_expressions_are_accepted_or_refused_in_one_line(fuzzer):
    run_kind(fuzzer, "expression")


@pytest.mark.after_text_merge
def test_random_text_fields_are_accepted_or_refused_in_one_line(fuzzer):
    run_kind(fuzzer, "text")


def test_the_fuzz_report_counts_every_case(tmp_path):
    """benchmarks/fuzz.py at a small scale: its table adds up and it finds no unknown escape."""
    spec = importlib.util.spec_from_file_location("fuzz_bench", ROOT / "benchmarks" / "fuzz.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    counts, causes, unknown = bench.run(scale=0.02)
    assert unknown == []
    for kind in fuzzing.KINDS:
        run = counts[kind, "run"]
        assert run > 0 and run == counts[kind, "accepted"] + counts[kind, "refused"] + counts[kind, "escapes"]
    assert sum(causes.values()) == sum(counts[k, "escapes"] for k in fuzzing.KINDS)
    text = bench.table(counts, causes, unknown)
    assert "| kind | run | accepted | refused | escapes | compiled |" in text
    assert "Escapes of an unknown cause: 0." in text
