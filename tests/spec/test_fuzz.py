"""Property-based tests: whatever the expression, spec or text, cfgen accepts or refuses, never crashes.

The strategies and the property are in tests/fuzzing.py: cfgen either accepts a case and its C
compiles strictly in double and float (a sample is compiled), or refuses it with a one-line
SpecError naming the file; any other exception fails the test, and hypothesis shrinks it to a
minimal case. The hypothesis profile is 'ci' (derandomized, about 2,000 cases in all) unless
CFGEN_FUZZ=thorough. benchmarks/fuzz.py reports the counts.
"""

from __future__ import annotations

import importlib.util

import fuzzing
import pytest
from conftest import ROOT
from hypothesis import given, settings

settings.load_profile(fuzzing.mode())
pytestmark = pytest.mark.filterwarnings("ignore:Generating overly large repr")




@pytest.fixture(scope="module")
def fuzzer():
    fz = fuzzing.Fuzzer()
    yield fz
    fz.close()


def run_kind(fz: fuzzing.Fuzzer, kind: str) -> None:
    @settings(max_examples=fuzzing.examples(kind))
    @given(fuzzing.STRATEGIES[kind])
    def prop(d):
        fz.attempt(kind, d)

    prop()
    c = fz.counts
    assert c[kind, "accepted"] > 0 and c[kind, "refused"] > 0 and c[kind, "compiled"] > 0, dict(c)


@pytest.mark.slow
def test_random_specs_are_accepted_or_refused_in_one_line(fuzzer):
    run_kind(fuzzer, "spec")


@pytest.mark.slow
def test_random_expressions_are_accepted_or_refused_in_one_line(fuzzer):
    run_kind(fuzzer, "expression")


@pytest.mark.slow
def test_random_text_fields_are_accepted_or_refused_in_one_line(fuzzer):
    run_kind(fuzzer, "text")


@pytest.mark.slow
def test_the_fuzz_report_counts_every_case(tmp_path):
    """benchmarks/fuzz.py at a small scale: its table adds up and it finds no escape."""
    spec = importlib.util.spec_from_file_location("fuzz_bench", ROOT / "benchmarks" / "fuzz.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    counts, unknown = bench.run(scale=0.02)
    assert unknown == []
    for kind in fuzzing.KINDS:
        run = counts[kind, "run"]
        assert run > 0 and run == counts[kind, "accepted"] + counts[kind, "refused"] + counts[kind, "escapes"]
    assert sum(counts[k, "escapes"] for k in fuzzing.KINDS) == 0
    text = bench.table(counts, unknown)
    assert "| kind | run | accepted | refused | escapes | compiled |" in text
    assert "Escapes (first 20)" not in text
