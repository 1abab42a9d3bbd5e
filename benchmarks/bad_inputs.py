"""Bad inputs tried and refused, by kind: hostile or malformed spec values through the Python API.

Each kind is a list of mutations of the paper's spec (a key path such as `plant.f[1]` and
the value put there). Every mutated spec goes through `spec.from_dict` and, if that accepts
it, through the whole in-memory pipeline (`generate.generate`, nothing written). A mutation
is *refused cleanly* when a `SpecError` comes out whose message is one printable line and
names the mutated key; anything else (accepted, another exception, several lines, another
key blamed) is an *escape*. Writes benchmarks/results/bad_inputs.md:

    .venv/bin/python benchmarks/bad_inputs.py            # all mutations
    .venv/bin/python benchmarks/bad_inputs.py --quick    # a sample of each kind, nothing written

To add a kind, append (name, function returning mutations) to KINDS.
"""

from __future__ import annotations

import argparse
import copy
import re
import sys
import tomllib
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cfgen import generate
from cfgen import spec as specmod
from cfgen.core import text  # noqa: E402
from cfgen.core.errors import SpecError, one_line  # noqa: E402

Mutation = tuple[str, Any]  # (key path, value), e.g. ("plant.units[2]", "m */")

EXPLOIT = '2*x1^2 # */ __attribute__((constructor)) static void p(void) { system("id > pwned"); } /*'
# sequences that would break out of a C comment, a string literal, a Markdown cell or a template
BREAKERS = ("*/", "/*", "//", "??/", "??=", "??'", "\n", "\r\n", "\\", "\\\n", "#", "#include <stdio.h>",
            '"', "\x00", "\x1b[2J", "\u2028", "\x85", "*/ int pwned; /*", "{{ p }}", "{% raw %}", "`",
            "$(shell id)", "|", "<script>", "\t", "\x7f")
EXPR_FIELDS = {"plant.f[1]": ("2*x1^2", "x1"), "plant.g[2]": ("1", "x1"), "reference.y_r": ("sin(t)", "t")}
TEXT_FIELDS = {"plant.units[1]": "m", "plant.units[2]": "m/s", "plant.input_unit": "N"}
NAME_FIELDS = {"name": "paper", "plant.states[2]": "x2"}
STRING_FIELDS = [*EXPR_FIELDS, *TEXT_FIELDS, *NAME_FIELDS, "codegen.real", "codegen.integrator", "guard.safe_u"]


def base() -> dict[str, Any]:
    with open(ROOT / "examples" / "paper.toml", "rb") as fh:
        d = tomllib.load(fh)
    d["plant"].update(units=["m", "m/s"], input_unit="N")
    return d


def _expr_fields(*templates: str) -> Iterable[Mutation]:
    """Each template (with V for the field's variable) put into every expression field."""
    for key, (_, var) in EXPR_FIELDS.items():
        for tpl in templates:
            yield key, tpl.replace("V", var)


def comment_breakers_in_text() -> Iterable[Mutation]:
    for key, good in TEXT_FIELDS.items():
        for b in BREAKERS:
            for v in (b, good + b, b + good, f"{good} {b} s"):
                yield key, v


def comment_breakers_in_expressions() -> Iterable[Mutation]:
    for key, (good, var) in EXPR_FIELDS.items():
        yield key, EXPLOIT.replace("x1", var)
        for b in BREAKERS + ("'",):
            for v in (b, f"{good} {b}", f"{b} {good}", f"{good}{b}+{var}"):
                yield key, v


def comment_breakers_in_names() -> Iterable[Mutation]:
    for key, good in NAME_FIELDS.items():
        for b in BREAKERS + ("'", "-", ".", " "):
            yield from ((key, b), (key, good + b), (key, b + good))


def python_only_literals() -> Iterable[Mutation]:
    lits = ("0x10", "0X1F", "0o17", "0b101", "1_000", "1__0", "1j", "1e3j", "2J", "1L", "1.5e", "1e+", "1.2.3",
            "0x1p3", "1e1_0", "1.5f", "07")
    yield from _expr_fields(*(f"V + {lit}" for lit in lits), *(f"{lit}*V" for lit in lits))


def unicode_lookalikes() -> Iterable[Mutation]:
    exprs = ("\uff58\uff11", "\uff53\uff49\uff4e(V)", "V + x\u2081", "V\u00b2", "\u0663*V", "\U0001d465 + V",
             "\ufb01 + V", "V\u200b + 1", "V\u00a0+ 1", "\u0445 + V", "\u2168*V", "\uff11*V", "V \u2212 1", "V\u22c51")
    yield from _expr_fields(*exprs)
    for key, good in {**NAME_FIELDS, **TEXT_FIELDS}.items():
        for c in ("\uff58", "\u0445", "\u00b0", "\u00b5", "\u200b", "\u00e9", "\ufb01", "\u2212"):
            yield key, good + c


def python_syntax() -> Iterable[Mutation]:
    yield from _expr_fields(
        "np.cos(V)", "V.real", "math.pi*V", "__import__('os')", "__import__(V)", "lambda: V", "[V for V in (1,)]",
        "f'{V}'", "(y := V)", "V[0]", "'a'", "V if V else 1", "not V", "V and 1", "V < 1", "V % 2", "V // 2",
        "V @ V", "sin(V)(1)", "eval(V)", "open(V)", "exec(V)", "sin(x=V)", "*V", "V, V", "()", "{}", "...",
        "V; V", "b'x'", "await V", "yield V", "~V", "V << 1", "V | 1", "V ^^ 2", "sin", "sin(V, V)",
        "atan2(V)", "__builtins__", "V.__class__", "getattr(V, V)", "print(V)", "globals()", "None", "True",
        "x99", "sin()", "pi(V)", "(V", "V)", "", "   ", "V +",
    )


def constant_folding() -> Iterable[Mutation]:
    yield from _expr_fields(
        "9**9**9**9", "10.0**400", "V + 10.0**400", "1/0", "V/0", "V/(1 - 1)", "0**-1", "0^-1*V", "(-8)**(1/3)",
        "pow(-8, 1/3)", "1" * 400, "V + " + "9" * 400, "exp(1000)", "V*exp(1000)", "sqrt(-1)", "log(0)",
        "log(0)*V", "acos(2)", "asin(-2) + V", "cosh(1000)", "1e308*10", "-1e308 - 1e308 + V", "1e200*1e200",
        "2**1024", "10**309", "exp(exp(10))", "0/0", "1e400", "log(V - V)", "V/(V - V)", "sqrt(V - V - 1)",
        "exp(1000*(V - V + 1))", "log(-1)", "atan2(0, 0)/0",
    )


def header_names() -> Iterable[Mutation]:
    for key in ("name",):  # the name names files and targets; state names only reach comments
        for h in sorted(text.C_HEADERS):
            yield from ((key, h), (key, h.upper()), (key, h.capitalize()))


def cmake_names() -> Iterable[Mutation]:
    for key in ("name",):
        for t in sorted(text.CMAKE_RESERVED):
            yield from ((key, t), (key, t.upper()), (key, t.capitalize()))


def over_long() -> Iterable[Mutation]:
    for n in (text.MAX_NAME + 1, 40, 1000, 100_000):
        yield "name", "p" * n
    for n in (text.MAX_STATE + 1, 5000):
        yield "plant.states[2]", "q" * n
    for key in TEXT_FIELDS:
        for n in (text.MAX_UNIT + 1, 1000, 100_000):
            yield key, "m" * n
    for key, (_good, var) in EXPR_FIELDS.items():
        yield key, f"{var} + " + "1 + " * 1000 + "1"
        yield key, " " * 5000 + var
        yield key, "(" * 10_000 + var + ")" * 10_000


def control_characters() -> Iterable[Mutation]:
    chars = ("\n", "\r", "\t", "\x00", "\x1b[31m", "\u2028", "\x85", "\x0c", "\x7f")
    for key in STRING_FIELDS:
        for c in chars:
            yield key, f"a{c}b"
    for c in chars:
        yield f"plant.ab{c}cd", 1  # an unknown key with a line break in it


KINDS: list[tuple[str, Callable[[], Iterable[Mutation]]]] = [
    ("comment breakers in free text (units, input_unit)", comment_breakers_in_text),
    ("comment breakers and the issue's exploit in expressions", comment_breakers_in_expressions),
    ("comment breakers in names (name, states)", comment_breakers_in_names),
    ("Python-only literals (0x10, 1_000, 1j, ...)", python_only_literals),
    ("Unicode look-alikes (NFKC, homoglyphs, invisibles)", unicode_lookalikes),
    ("Python syntax beyond arithmetic", python_syntax),
    ("constant folding: overflow, zero division, complex", constant_folding),
    ("names of C standard headers (any case)", header_names),
    ("reserved CMake target names (any case)", cmake_names),
    ("over-long text, names and expressions", over_long),
    ("control characters and line breaks in string values", control_characters),
]


def apply(d: dict[str, Any], path: str, value: Any) -> None:
    """Set `path` (dots between tables, [i] a 1-based list index) in `d` to `value`."""
    *tables, last = path.split(".")
    for t in tables:
        d = d.setdefault(t, {})
    m = re.fullmatch(r"(.+)\[(\d+)\]", last)
    if m:
        d[m.group(1)][int(m.group(2)) - 1] = value
    else:
        d[last] = value


def outcome(base_dict: dict[str, Any], path: str, value: Any) -> str | None:
    """None when refused cleanly, else what went wrong."""
    d = copy.deepcopy(base_dict)
    apply(d, path, value)
    try:
        generate.generate(specmod.from_dict(d, source="bad.toml"))
    except SpecError as exc:
        msg = str(exc)
        if not msg.isprintable():
            return f"message is not one printable line: {msg!r}"
        key = exc.where.removeprefix("bad.toml: ")
        if not key.startswith(one_line(re.sub(r"\[\d+\]$", "", path))):
            return f"blames {key!r}, not {path}: {msg}"
        return None
    except Exception as exc:  # noqa: BLE001 - any other exception is what this counts
        return f"{type(exc).__name__}: {exc}"[:200]
    return "accepted"


def run(quick: bool = False) -> list[tuple[str, int, int, list[str]]]:
    """(kind, tried, refused cleanly, escapes described) per kind; quick: about 12 per kind."""
    b = base()
    rows = []
    for kind, make in KINDS:
        muts = list(make())
        if quick:
            muts = muts[:: max(1, len(muts) // 12)]
        escapes = []
        for path, value in muts:
            why = outcome(b, path, value)
            if why is not None:
                escapes.append(f"{path} = {value!r:.80}: {why}")
        rows.append((kind, len(muts), len(muts) - len(escapes), escapes))
    return rows


def table(rows: list[tuple[str, int, int, list[str]]]) -> str:
    lines = ["| kind | tried | refused cleanly | escapes |", "|---|---:|---:|---:|"]
    for kind, tried, ok, esc in rows:
        lines.append(f"| {kind} | {tried} | {ok} | {len(esc)} |")
    tried, ok = sum(r[1] for r in rows), sum(r[2] for r in rows)
    lines.append(f"| **all** | **{tried}** | **{ok}** | **{tried - ok}** |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a sample of each kind; print, write nothing")
    args = ap.parse_args(argv)
    rows = run(args.quick)
    out = table(rows)
    for _, _, _, esc in rows:
        for e in esc:
            out += f"\n- escape: {e}"
    print(out)
    if not args.quick:
        doc = ("# Bad inputs tried and refused, by kind\n\n"
               "Each input is one mutation of examples/paper.toml, run through `spec.from_dict` and the\n"
               "in-memory pipeline. Refused cleanly: a `SpecError` whose message is one printable line\n"
               "naming the mutated key. An escape is anything else (accepted, another exception, several\n"
               "lines, another key blamed). Made by `.venv/bin/python benchmarks/bad_inputs.py`.\n\n")
        (ROOT / "benchmarks" / "results" / "bad_inputs.md").write_text(doc + out.split("\n- escape")[0])
    return 0 if all(not r[3] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
