"""Hypothesis strategies for fuzzing cfgen, and the one property they are checked against.

Three kinds of case, each a whole spec dict (what `spec.from_dict` takes):
  expression  grammar-driven random expressions (numbers incl. extremes, state names, every
              function, every operator, deep nesting, a few foreign tokens) as f_i, g_i or y_r;
  spec        random specs: every parameter drawn within its range, and up to three of them
              replaced by an extreme or a wrong type (NaN, 1e308, 1e-320, 10**400, strings,
              booleans, None, tables, nested or huge lists);
  text        random text fields (name, states, units, input_unit) with comment-breaking
              sequences, quotes, backslashes, newlines and non-ASCII characters.

The property (`attempt`): cfgen either accepts the spec (`generate.generate`, and the
linearized-loop warning `cfgen build` prints) and its C compiles strictly in double and
float, or refuses it with a one-line SpecError; any other exception is an escape. Compiling
is the slow part, so only every COMPILE_EVERY-th accepted case of a kind is compiled.

Used by tests/spec/test_fuzz.py (the properties, quick in CI) and benchmarks/fuzz.py (the counts).
"""

from __future__ import annotations

import functools
import keyword
import math
import os
import shutil
import subprocess
import tempfile
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from cfgen import generate
from cfgen import spec as specmod
from cfgen.core import output, toolchain
from cfgen.core.errors import SpecError
from cfgen.oracle import twins
from cfgen.spec import expr, limits
from cfgen.verify import check

STRICT = ["-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", "-Wshadow", "-Wstrict-prototypes",
          "-Wmissing-prototypes", "-Wcast-qual", "-Wundef"]  # as tests/conftest.py
STRICT_FLOAT = STRICT + ["-Wdouble-promotion", "-Wconversion", "-Wfloat-conversion"]
KINDS = ("expression", "spec", "text")
COMPILE_EVERY = {"expression": 50, "spec": 50, "text": 25}  # text lands in C comments: compile more of it

# Examples per kind: 'ci' (the default, about 2,000 in all) or CFGEN_FUZZ=thorough.
EXAMPLES = {"ci": {"expression": 1100, "spec": 600, "text": 300},
            "thorough": {"expression": 11000, "spec": 6000, "text": 3000}}
_COMMON = dict(deadline=None, derandomize=True, database=None, print_blob=True,
               suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                      HealthCheck.data_too_large, HealthCheck.large_base_example])
settings.register_profile("ci", **_COMMON)
settings.register_profile("thorough", **_COMMON)


def mode() -> str:
    m = os.environ.get("CFGEN_FUZZ", "ci")
    if m not in EXAMPLES:
        raise ValueError(f"CFGEN_FUZZ must be one of {', '.join(EXAMPLES)}, got {m!r}")
    return m


def examples(kind: str) -> int:
    return EXAMPLES[mode()][kind]


# -- numbers ----------------------------------------------------------------------------------
EXTREMES = [0, 0.0, -0.0, 1, -1, 1e-320, 5e-324, 1e-308, 1e-200, 1e-50, 1e-40, 1e-12, 1e-9, 1e-7, 1e-6, 1e6, 1e7,
            1e9, 1e10, 1e12, 1e13, 1e30, 3.5e38, 1e39, 1e300, 1e308, -1e308, 1.7976931348623157e308,
            math.nan, math.inf, -math.inf, 2**53 + 1, 2**63, -(2**63), 10**30, 10**400]
WRONG = [None, True, False, "1", "", "x", "nan", [], [1], [[1, 2]], {}, {"a": 1}, [None], ["1", 2],
         [1.0] * 5000, [[0.0] * 3] * 3]


@functools.cache
def log_uniform(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda e: float(10**e))


@functools.cache
def in_range(key: str) -> st.SearchStrategy[float]:
    """A value inside RANGES[key]: one of its ends, or log-uniform within (either sign if allowed)."""
    rg = specmod.RANGES[key]
    ends = st.sampled_from([rg.lo, rg.hi] + ([-rg.lo, -rg.hi] if rg.magnitude else []))
    if rg.magnitude:
        inside = st.tuples(log_uniform(rg.lo, rg.hi), st.booleans()).map(lambda t: -t[0] if t[1] else t[0])
        return st.one_of(ends, inside, inside)
    if rg.lo > 0:
        return st.one_of(ends, log_uniform(rg.lo, rg.hi), log_uniform(rg.lo, rg.hi))
    hi = rg.hi
    options = [ends, st.just(0.0), log_uniform(1e-9 * hi, hi)]
    if rg.lo < 0:
        options.append(log_uniform(1e-9 * hi, -rg.lo).map(lambda v: -v))
    return st.one_of(*options)


@functools.cache
def weird() -> st.SearchStrategy[Any]:
    return st.one_of(st.sampled_from(EXTREMES), st.sampled_from(WRONG),
                     st.floats(allow_nan=True, allow_infinity=True), st.integers(-(10**20), 10**20))


# -- expressions -----------------------------------------------------------------------------
NUMBER_TEXTS = ["0", "1", "2", "0.5", "2.5", "10.0", "1e-3", "1e3", "1e38", "1e39", "3.5e38", "1e308", "1e-308",
                "1e-320", "1e-50", "1e400", "9" * 400, "0" * 50 + "1", "1_000", "0x10", "1j", "1e", ".5", "5."]
UNARY = [f for f, (k, _, _) in expr.FUNCTIONS.items() if k == 1]
BINARY = [f for f, (k, _, _) in expr.FUNCTIONS.items() if k == 2]
OPS = ["+", "-", "*", "/", "^", "**"]
FOREIGN = ["y", "foo(x1)", "x1.real", "__import__('os')", "lambda: 1", "[1]", "x1 if x1 else 1", "x1 # c",
           "x1 // 2", "x1 % 2", "x1 < 1", "not x1", "'s'", "sin", "sin(x1, x1)", "np.cos(x1)", "ｘ1", "ｓｉｎ(x1)",
           "x1 @ x1", "(", ")", "", " ", "x1\n+1", "x1;", "*/", "/*", "??/", "\\"]


@functools.cache
def expressions(names: tuple[str, ...]) -> st.SearchStrategy[str]:
    """Random expression text over `names` from the grammar (and now and then outside it)."""
    leaf = st.one_of(st.sampled_from(NUMBER_TEXTS), st.sampled_from([*names, "pi"]),
                     st.floats(-1e3, 1e3).map(repr), st.integers(0, 12).map(str))

    def grow(children: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
        return st.one_of(
            st.tuples(children, st.sampled_from(OPS), children).map(lambda t: f"{t[0]} {t[1]} {t[2]}"),
            st.tuples(children, st.sampled_from(OPS), children).map(lambda t: f"({t[0]}){t[1]}({t[2]})"),
            children.map(lambda e: f"-({e})"),
            st.tuples(st.sampled_from(UNARY), children).map(lambda t: f"{t[0]}({t[1]})"),
            st.tuples(st.sampled_from(BINARY), children, children).map(lambda t: f"{t[0]}({t[1]}, {t[2]})"),
        )

    tree = st.recursive(leaf, grow, max_leaves=24)
    deep = st.tuples(st.integers(1, 300), tree).map(lambda t: "(" * t[0] + t[1] + ")" * t[0])
    towers = st.tuples(st.sampled_from(["9", "2", "10.0", "x1", "-8", "0", "1e10"]), st.integers(2, 6),
                       st.sampled_from(["^", "**"])).map(lambda t: t[2].join([t[0]] * t[1]))
    tricky = st.sampled_from(["1/0", "0**-1", "(-8)**(1/3)", "(-1)^0.5", "10.0**400", "9**9**9**9", "exp(1000)",
                              "sqrt(-1)", "log(0)", "x1/0", "0/0", "1e308*10", "-(1e308)*1e308", "asin(2)",
                              "pow(-2, 0.5)", "1 - 1", "x1 - x1", "sin(pi)", "cosh(x1)^2 - sinh(x1)^2 - 1",
                              # issue #18: what CasADi simplifies where it has no value, NaN through min/max
                              "1 + x1/x1", "0*exp(x1)", "log(exp(x1))", "x1*(1/x1)", "sqrt(x1^2)", "0/x1",
                              "max(0.5, sqrt(x1))", "min(sqrt(-x1), 2) + 1", "max(log(x1), -1)"])
    # min/max nested to any depth: each level uses the one below once (its derivative must stay that size)
    nested = st.tuples(st.sampled_from([*names, "pi"]), st.integers(1, 40)).map(lambda t: nested_min_max(*t))
    foreign = st.tuples(tree, st.sampled_from(FOREIGN)).map(lambda t: f"{t[0]} + {t[1]}")
    return st.one_of(tree, tree, tree, deep, towers, tricky, nested, foreign, st.sampled_from(FOREIGN))


def nested_min_max(name: str, depth: int) -> str:
    """min(max(min(...sin(name)..., 0.1*name), 0.2*name), ...), `depth` levels."""
    e = f"sin({name})"
    for i in range(depth):
        e = f"{'max' if i % 2 else 'min'}({e}, {0.1 * (i + 1):g}*{name})"
    return e


def base_spec(n: int = 2, nodes: int = 3) -> dict[str, Any]:
    """A small valid spec (fast to generate): the paper's parameters, few nodes, a stable dt."""
    return {
        "name": "fz",
        "plant": {"order": n, "states": [f"x{i + 1}" for i in range(n)], "g": ["1"] * n,
                  "f": ["2*x1^2"] + [f"x{i} + cos(x{i + 1})" for i in range(1, n)]},
        "reference": {"y_r": "sin(t)"},
        "filter": {"beta": 50, "gamma": 2},
        "compensation": {"a": 3, "b": 3, "c": 5},
        "control": {"k": 5, "eps": 1, "sigma": 0.1, "h": 20},
        "rbf": {"nodes": nodes, "width": 3, "range": [-3, 3]},
        "codegen": {"dt": 0.001, "integrator": "euler", "allow_unstable_dt": True},
    }


@st.composite
def expression_specs(draw) -> dict[str, Any]:
    d = base_spec(draw(st.integers(1, 2)))
    n = d["plant"]["order"]
    where = draw(st.sampled_from(["f", "g", "y_r"]))
    if where == "y_r":
        d["reference"]["y_r"] = draw(expressions(("t",)))
        if draw(st.booleans()):  # y_r' too: CasADi's in the C, the reference's own (expr.derivative)
            d["design"] = {"reference": "exact"}
    else:
        i = draw(st.integers(0, n - 1))
        d["plant"][where][i] = draw(expressions(tuple(d["plant"]["states"][: i + 1])))
    return d


# -- random specs ----------------------------------------------------------------------------
PER_STEP = ["filter.beta", "filter.gamma", "control.k", "control.eps", "control.sigma", "control.h"]
SCALARS = ["compensation.a", "compensation.b", "compensation.c", "rbf.width", "codegen.dt", "guard.g_floor"]
OTHER = ["plant.order", "rbf.nodes", "rbf.range", "rbf.centers", "initial.x", "initial.z", "initial.phi",
         "initial.theta", "actuator.u_min", "actuator.u_max", "codegen.real", "codegen.integrator",
         "codegen.allow_unstable_dt", "codegen.max_operations", "guard.safe_u", "plant.g", "plant.f",
         "plant.states", "name", "plant", "filter", "rbf", "codegen", "bogus", "control.bogus"]


def _set(d: dict, path: str, value: Any) -> None:
    *parents, last = path.split(".")
    t = d
    for p in parents:
        if not isinstance(t.get(p), dict):
            t[p] = {}
        t = t[p]
    t[last] = value


@st.composite
def random_specs(draw) -> dict[str, Any]:
    n = draw(st.integers(1, 3))
    d = base_spec(n, draw(st.integers(1, 4)))
    for key in PER_STEP:
        per = draw(st.booleans())
        v = [draw(in_range(key)) for _ in range(n)] if per else draw(in_range(key))
        _set(d, key, v)
    for key in SCALARS:
        if draw(st.booleans()):
            _set(d, key, draw(in_range(key)))
    if draw(st.booleans()):
        lo = draw(in_range("rbf.range"))
        _set(d, "rbf.range", [lo, lo + draw(log_uniform(1e-3, 1e5))])
    _set(d, "codegen.integrator", draw(st.sampled_from(specmod.INTEGRATORS)))
    _set(d, "codegen.real", draw(st.sampled_from(specmod.REALS)))
    if draw(st.booleans()):
        _set(d, "initial.x", [draw(in_range("initial.x")) for _ in range(n)])
        _set(d, "initial.theta", draw(in_range("initial.theta")))
    if draw(st.integers(0, 3)) == 0:
        lo = draw(in_range("actuator.u_min"))
        _set(d, "actuator.u_min", lo)
        _set(d, "actuator.u_max", lo + draw(log_uniform(1e-6, 1e12)))
    # up to three keys get an extreme or a wrong value
    for key in draw(st.lists(st.sampled_from(PER_STEP + SCALARS + OTHER), max_size=3, unique=True)):
        _set(d, key, draw(st.one_of(weird(), st.lists(weird(), max_size=4))))
    return d


# -- valid specs, every optional key ---------------------------------------------------------
SIMPLE = {"f": ("2*{x}^2", "-{x} + sin({x})", "0", "tanh({x})*3"), "g": ("1", "2 + cos({x})", "-0.5", "1.5"),
          "y_r": ("sin(t)", "0.5*cos(2*t) - 1", "1", "atan(t)"), "units": ("rad", "", "m/s", "N m"),
          "input_unit": ("V", "N", "")}
# the strategies are built once (hypothesis validates each new strategy object, which is slow)
pick = functools.lru_cache(maxsize=None)(st.sampled_from)


@functools.cache
def number(key: str) -> st.SearchStrategy[Any]:
    """A value within RANGES[key], now and then written as a TOML integer."""
    rg = specmod.RANGES[key]
    whole = in_range(key).filter(lambda v: abs(v) < 1e15).map(round).filter(
        lambda v: (rg.zero and v == 0) or rg.lo <= (abs(v) if rg.magnitude else v) <= rg.hi)
    return st.one_of(in_range(key), whole)


@functools.cache
def vector(key: str, size: int) -> st.SearchStrategy[list[Any]]:
    return st.lists(number(key), min_size=size, max_size=size)


@functools.cache
def per_step(key: str, n: int) -> st.SearchStrategy[Any]:
    return st.one_of(number(key), vector(key, n))


@functools.cache
def state_names(n: int) -> st.SearchStrategy[list[str]]:
    name = st.from_regex(r"[a-z][a-z0-9_]{0,6}", fullmatch=True).filter(
        lambda s: s not in expr.RESERVED and not keyword.iskeyword(s))
    return st.lists(name, min_size=n, max_size=n, unique=True)


@functools.cache
def centers(n: int, nodes: int) -> st.SearchStrategy[list[Any]]:
    point = st.one_of(in_range("rbf.centers"), st.lists(in_range("rbf.centers"), min_size=n, max_size=n))
    return st.lists(point, min_size=nodes, max_size=nodes)


CODEGEN = {"real": pick(specmod.REALS), "dt": number("codegen.dt"), "integrator": pick(specmod.INTEGRATORS),
           "allow_unstable_dt": st.booleans(),
           "max_operations": pick((10**4, specmod.MAX_OPERATIONS, limits.MAX_OPERATIONS_CAP))}


@st.composite
def valid_specs(draw) -> dict[str, Any]:
    """Random specs that cfgen's reader accepts, each optional key present or absent (for to_dict)."""
    n, nodes = draw(st.integers(1, 3)), draw(st.integers(1, 5))
    d = base_spec(n, nodes)
    states = draw(state_names(n)) if draw(st.booleans()) else [f"x{i + 1}" for i in range(n)]
    d["plant"] = {"order": n, "states": states, "f": [draw(pick(SIMPLE["f"])).format(x=s) for s in states],
                  "g": [draw(pick(SIMPLE["g"])).format(x=s) for s in states]}
    if draw(st.booleans()):
        d["plant"]["units"] = [draw(pick(SIMPLE["units"])) for _ in range(n)]
    if draw(st.booleans()):
        d["plant"]["input_unit"] = draw(pick(SIMPLE["input_unit"]))
    d["reference"] = {"y_r": draw(pick(SIMPLE["y_r"]))}
    for key in PER_STEP:
        _set(d, key, draw(per_step(key, n)))
    for key in ("compensation.a", "compensation.b", "compensation.c"):
        _set(d, key, draw(number(key)))
    rbf: dict[str, Any] = {"nodes": nodes}
    how = draw(pick(("default", "range", "centers")))
    span = 6.0
    if how == "range":
        lo = min(draw(in_range("rbf.range")), 1e5)
        hi = min(lo + draw(log_uniform(1e-3, 1e5)), 1e6)
        rbf["range"], span = [lo, hi], hi - lo
    elif how == "centers":
        rbf["centers"] = draw(centers(n, nodes))
        rows = [c if isinstance(c, list) else [c] * n for c in rbf["centers"]]
        span = max(max(col) - min(col) for col in zip(*rows, strict=True))
    rbf["width"] = max(draw(in_range("rbf.width")), min(span, 1e6))  # wide enough for the kernels to overlap
    d["rbf"] = rbf
    initial: dict[str, Any] = {}
    for key, size in (("x", n), ("phi", n + 1), ("theta", n)):
        if draw(st.booleans()):
            initial[key] = draw(vector(f"initial.{key}", size))
    if draw(st.booleans()):
        initial["z"] = [draw(vector("initial.z", 2)) for _ in range(n)]
    if initial or draw(st.booleans()):
        d["initial"] = initial
    d["codegen"] = {key: draw(values) for key, values in CODEGEN.items() if draw(st.booleans())}
    act = draw(pick(("none", "u_min", "u_max", "both")))
    if act != "none":
        lo = min(draw(in_range("actuator.u_min")), 1e11)
        hi = min(max(lo + draw(log_uniform(1e-6, 1e12)), math.nextafter(lo, 2e12)), 1e12)
        d["actuator"] = {"u_min": lo, "u_max": hi} if act == "both" else {act: lo}
    guard: dict[str, Any] = {}
    for key, values in (("g_floor", number("guard.g_floor")), ("safe_u", pick(specmod.SAFE_U)),
                        ("u_abs_max", number("guard.u_abs_max"))):
        if draw(st.booleans()):
            guard[key] = draw(values)
    limits = draw(pick(("none", "x_min", "x_max", "both")))
    if limits != "none":
        lows = [min(draw(in_range("guard.x_min")), 1e11) for _ in range(n)]
        guard["x_max" if limits == "x_max" else "x_min"] = lows
        if limits == "both":
            guard["x_max"] = [min(v + draw(log_uniform(1e-3, 1e6)), 1e12) for v in lows]
    if guard or draw(st.booleans()):
        d["guard"] = guard
    return d


# -- text fields -----------------------------------------------------------------------------
EVIL = ["*/", "/*", "//", "??/", "??=", "\\", "\\\n", "\n", "\r", "\t", '"', "'", "#", "#include <stdio.h>",
        "*/ int pwned; /*", "%s", "{{", "}}", "{%", "\x00", "\u202e", "µ", "°C", "Ω", "ｘ1", "m/s^2", "N·m",
        "a" * 300]


@st.composite
def text_specs(draw) -> dict[str, Any]:
    d = base_spec(2)
    pieces = st.lists(st.one_of(st.sampled_from(EVIL), st.text(max_size=8)), max_size=4).map("".join)
    field = draw(st.sampled_from(["units", "input_unit", "states", "name"]))
    if field == "units":
        d["plant"]["units"] = [draw(pieces), draw(st.sampled_from(["rad", "", "m/s"]))]
    elif field == "input_unit":
        d["plant"]["input_unit"] = draw(pieces)
    elif field == "states":
        s = draw(st.one_of(pieces, st.from_regex(r"[A-Za-z][A-Za-z0-9_]{0,12}", fullmatch=True)))
        d["plant"]["states"] = [s, "x2"] if draw(st.booleans()) else ["x1", s]
        d["plant"]["f"] = ["2", "1"]  # uses no state names
    else:
        d["name"] = draw(st.one_of(pieces, st.from_regex(r"[A-Za-z][A-Za-z0-9_]{0,45}", fullmatch=True)))
    return d


STRATEGIES = {"expression": expression_specs(), "spec": random_specs(), "text": text_specs()}


# -- the property ----------------------------------------------------------------------------
class Escape(AssertionError):
    """cfgen failed in a way other than a one-line SpecError."""


class Fuzzer:
    """Runs cases, counts them by kind, and compiles every COMPILE_EVERY-th accepted one."""

    def __init__(self) -> None:
        self.counts: Counter[tuple[str, str]] = Counter()
        self.tmp = Path(tempfile.mkdtemp(prefix="cfgen-fuzz-"))

    def close(self) -> None:
        shutil.rmtree(self.tmp, ignore_errors=True)

    def attempt(self, kind: str, d: dict[str, Any]) -> str:
        """'accepted' or 'refused'; raises Escape (or the escaping exception) otherwise."""
        self.counts[kind, "run"] += 1
        try:
            sp = specmod.from_dict(d, source="fuzz.toml")
            gen = generate.generate(sp)
            check.build_warning(sp, gen.controller)  # as `cfgen build`: the controller built once
            if sp.design.reference == "exact":  # the reference's y_r' (expr.derivative), at one time
                with np.errstate(all="ignore"):
                    twins.of(sp).reference_input(0.5)
        except SpecError as exc:
            if "\n" in str(exc) or "\r" in str(exc) or not exc.where.startswith("fuzz.toml"):
                self.counts[kind, "escapes"] += 1
                raise Escape(f"{kind}: not one line naming the file: {str(exc)!r}") from None
            self.counts[kind, "refused"] += 1
            return "refused"
        except BaseException:
            self.counts[kind, "escapes"] += 1
            raise
        self.counts[kind, "accepted"] += 1
        if self.counts[kind, "accepted"] % COMPILE_EVERY[kind] == 1:
            try:
                self.compile(kind, gen)
            except Escape:
                self.counts[kind, "accepted"] -= 1  # counted as an escape instead
                raise
        return "accepted"

    def compile(self, kind: str, gen: generate.Generated) -> None:
        """Strict compile of the folder in double and in float (a float build may refuse, in one line)."""
        builds = [gen]
        try:
            other = "float" if gen.spec.codegen.real == "double" else "double"
            builds.append(generate.generate(gen.spec.with_codegen(real=other)))
        except SpecError:
            pass
        for g in builds:
            real = g.spec.codegen.real
            flags = STRICT_FLOAT if real == "float" else STRICT
            out = self.tmp / f"{kind}{self.counts[kind, 'compiled']}{real}"
            output.write_folder(g.rendered.files, out)
            p = g.spec.name
            res = subprocess.run([toolchain.host_cc(), *flags, "-c", f"{p}.c", f"{p}_sim.c", f"{p}_plant.c",
                                  "example/main.c", "-I."], cwd=out, capture_output=True, text=True)
            if res.returncode != 0:
                self.counts[kind, "escapes"] += 1
                raise Escape(f"{kind}: strict {real} compile failed:\n{res.stderr[:2000]}")
            shutil.rmtree(out, ignore_errors=True)
        self.counts[kind, "compiled"] += 1
