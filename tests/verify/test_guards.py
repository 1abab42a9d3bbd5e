"""Runtime guards of NAME_step and NAME_output, tested in C (status codes, state, safe u, limits).

One C test program (GUARDS below) is compiled against each generated folder, with the
folder's prefix as a macro, and run once per case: `./guards CASE` prints what failed and
exits non-zero. The folders are built in a temporary directory from the paper's example:
  gh  / ghf  actuator limits [-10, 10], safe_u = "hold" (double / float), with the twins
  gn  / gnf  the same spec without limits: saturation must advance the state bit for bit
             as the unclamped controller does;
  gz  / gzf  g_1 = x1, g_2 = exp(x2), g_floor = 1e-3, safe_u = "zero": a gain below the
             floor (x1 near 0) and a non-finite gain (exp overflow) are reachable;
  gp         limits [1, 30], safe_u = "zero": 0 is outside the limits, the safe u is 1.
"""

from __future__ import annotations

import math
import subprocess
import tomllib

import pytest
from conftest import ROOT, STRICT, STRICT_FLOAT, build, cc, compile_c

from cfgen import spec as specmod
from cfgen.verify.binding import CController

# one worker runs the whole module: its module fixture is built once, not once per worker
pytestmark = [pytest.mark.xdist_group("guards"), pytest.mark.slow]  # slow: its module fixtures build and run C

GUARDS = r"""
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <string.h>
#include HEADER
#ifdef TWIN_HEADER
#include TWIN_HEADER
#endif

#define CAT(a, b) a##b
#define XCAT(a, b) CAT(a, b)
#define P(name) XCAT(PREFIX, name)
#define T(name) XCAT(TWIN, name)
#define M(name) XCAT(MPREFIX, name)   /* the macros: upper-case prefix */
#define TM(name) XCAT(MTWIN, name)

typedef P(_real) real;
typedef P(_state) state;

#ifdef FLOAT
#define BIG ((real)1e30f)      /* S^2 overflows in the adaptive law: next state not finite */
#define HUGE_X (FLT_MAX / 2)   /* k S overflows: u not finite */
#else
#define BIG ((real)1e300)
#define HUGE_X (DBL_MAX / 2)
#endif

static int failures;
#define CHECK(c) do { if (!(c)) { printf("FAIL line %d: %s\n", __LINE__, #c); failures++; } } while (0)

static const real X_GOOD[M(_N)] = {(real)0.1, (real)-0.2};   /* u = 5.75 at y_r = 0 from init */

static int state_finite(const state *s)
{
    const real *v = (const real *)(const void *)s;
    int i;
    for (i = 0; i < M(_NW); i++)
        if (!isfinite(v[i])) return 0;
    return isfinite(s->u_last);
}

/* A good sample: u and u_last from it, the state advanced. */
static real good_step(state *s)
{
    state before = *s;
    real u = (real)-99, uo = (real)-99;
    CHECK(P(_output)(s, X_GOOD, (real)0, &uo) == M(_OK));
    CHECK(P(_step)(s, X_GOOD, (real)0, &u) == M(_OK));
    CHECK(u == uo && isfinite(u) && u != (real)0);
    CHECK(s->u_last == u);
    CHECK(memcmp(&before, s, sizeof before) != 0);
    CHECK(state_finite(s));
    return u;
}

/* x, y_r must be refused with `status` by both calls: state untouched, u the safe value. */
static void refused(const real x[M(_N)], real y_r, unsigned status)
{
    state s, before;
    real u = (real)-99, u_good;
    P(_init)(&s);
    u_good = good_step(&s);
    before = s;
    CHECK(P(_step)(&s, x, y_r, &u) == status);
    CHECK(memcmp(&before, &s, sizeof s) == 0);
#if HOLD
    CHECK(u == u_good);
#else
    CHECK(u == (real)ZERO_U);
    (void)u_good;
#endif
    u = (real)-99;
    CHECK(P(_output)(&s, x, y_r, &u) == status);
#if HOLD
    CHECK(u == u_good);
#else
    CHECK(u == (real)ZERO_U);
#endif
    CHECK(memcmp(&before, &s, sizeof s) == 0);
}

static void case_good(void)
{
    state s;
    real u = (real)0;
    int k;
    P(_init)(&s);
    CHECK(s.u_last == (real)ZERO_U);
    good_step(&s);
    for (k = 0; k < 100; k++)   /* good samples: OK, or SATURATED where there are limits */
        CHECK((P(_step)(&s, X_GOOD, (real)0.5, &u) & M(_ERR_MASK)) == 0);
    CHECK(state_finite(&s) && s.u_last == u);
}

static void case_nan_x(void)
{
    int i;
    for (i = 0; i < M(_N); i++) {
        real x[M(_N)] = {(real)0.1, (real)-0.2};
        x[i] = (real)NAN;
        refused(x, (real)0, M(_ERR_INPUT));
    }
}

static void case_inf_x(void)
{
    int i, sign;
    for (i = 0; i < M(_N); i++)
        for (sign = -1; sign <= 1; sign += 2) {
            real x[M(_N)] = {(real)0.1, (real)-0.2};
            x[i] = (real)sign * (real)INFINITY;
            refused(x, (real)0, M(_ERR_INPUT));
        }
}

static void case_bad_yr(void)
{
    refused(X_GOOD, (real)NAN, M(_ERR_INPUT));
    refused(X_GOOD, (real)INFINITY, M(_ERR_INPUT));
    refused(X_GOOD, -(real)INFINITY, M(_ERR_INPUT));
}

static void case_nonfinite(void)
{
    const real big[M(_N)] = {BIG, (real)0}, huge[M(_N)] = {HUGE_X, (real)0};
    state s;
    real u;
    refused(huge, (real)0, M(_ERR_NONFINITE));   /* u itself overflows */
    P(_init)(&s);                                /* u finite, the next state not */
    good_step(&s);
    {
        state before = s;
        CHECK(P(_step)(&s, big, (real)0, &u) == M(_ERR_NONFINITE));
        CHECK(memcmp(&before, &s, sizeof s) == 0);
    }
}

static void case_hold_from_init(void)
{
    state s, before;
    real u = (real)-99, x[M(_N)] = {(real)NAN, (real)0};
    P(_init)(&s);
    before = s;
    CHECK(P(_step)(&s, x, (real)0, &u) == M(_ERR_INPUT));
    CHECK(u == (real)ZERO_U);   /* the last good u is still the initial u_last */
    CHECK(memcmp(&before, &s, sizeof s) == 0);
}

static void case_safe_value(void)
{
    /* several refusals in a row keep giving the same safe u; the next good sample resumes */
    state s;
    real u = (real)-99, u_good, x[M(_N)] = {(real)0.1, (real)NAN};
    int k;
    P(_init)(&s);
    u_good = good_step(&s);
    for (k = 0; k < 3; k++) {
        CHECK(P(_step)(&s, x, (real)0, &u) == M(_ERR_INPUT));
#if HOLD
        CHECK(u == u_good);
#else
        CHECK(u == (real)ZERO_U);
#endif
    }
    CHECK(s.u_last == u_good);   /* u_last is the last good u in either mode */
    CHECK(P(_step)(&s, X_GOOD, (real)0, &u) == M(_OK) && s.u_last == u);
}

#ifdef GAIN
static void case_gain(void)
{
    const real zero[M(_N)] = {(real)0, (real)0.1}, small[M(_N)] = {(real)5e-4, (real)0.1};
    const real neg[M(_N)] = {(real)-5e-4, (real)0.1}, inf_g[M(_N)] = {(real)0.5, (real)800};
    const real ok[M(_N)] = {(real)2e-3, (real)0.1};
    state s;
    real u;
    refused(zero, (real)0, M(_ERR_GAIN));    /* g_1 = x1 = 0 */
    refused(small, (real)0, M(_ERR_GAIN));   /* |g_1| < G_FLOOR */
    refused(neg, (real)0, M(_ERR_GAIN));
    refused(inf_g, (real)0, M(_ERR_GAIN));   /* g_2 = exp(800) is not finite */
    P(_init)(&s);
    CHECK(P(_step)(&s, ok, (real)0, &u) == M(_OK) && isfinite(u));   /* just above the floor */
}
#endif

#ifdef TWIN_HEADER
/* Saturation: u is the limit, the status has the flag, the state advances exactly as the
 * unclamped twin's, u_last is the clamped u. */
static void saturated(const real x[M(_N)], real limit, int high)
{
    state s, before;
    T(_state) t;
    real u = (real)0, ut = (real)0, uo = (real)0;
    P(_init)(&s);
    T(_init)(&t);
    before = s;
    CHECK(T(_step)(&t, x, (real)0, &ut) == TM(_OK));
    CHECK(high ? ut > limit : ut < limit);
    CHECK(P(_output)(&s, x, (real)0, &uo) == M(_SATURATED) && uo == limit);
    CHECK(P(_step)(&s, x, (real)0, &u) == M(_SATURATED));
    CHECK((M(_SATURATED) & M(_ERR_MASK)) == 0);
    CHECK(u == limit && s.u_last == limit);
    CHECK(memcmp(&before, &s, sizeof s) != 0);
    CHECK(memcmp(&s, &t, M(_NW) * sizeof(real)) == 0);
}

static void case_sat_high(void)
{
    const real x[M(_N)] = {(real)0, (real)-1};   /* u = 20.5 unclamped */
    saturated(x, M(_U_MAX), 1);
}

static void case_sat_low(void)
{
    const real x[M(_N)] = {(real)0, (real)1};    /* u = -20.5 unclamped */
    saturated(x, M(_U_MIN), 0);
}
#endif

int main(int argc, char **argv)
{
    static const struct { const char *name; void (*run)(void); } cases[] = {
        {"good", case_good}, {"nan_x", case_nan_x}, {"inf_x", case_inf_x}, {"bad_yr", case_bad_yr},
        {"nonfinite", case_nonfinite}, {"hold_from_init", case_hold_from_init},
        {"safe_value", case_safe_value},
#ifdef GAIN
        {"gain", case_gain},
#endif
#ifdef TWIN_HEADER
        {"sat_high", case_sat_high}, {"sat_low", case_sat_low},
#endif
    };
    size_t i;
    if (argc != 2) return 2;
    for (i = 0; i < sizeof cases / sizeof cases[0]; i++)
        if (strcmp(argv[1], cases[i].name) == 0) {
            cases[i].run();
            printf("%s: %d failures\n", argv[1], failures);
            return failures != 0;
        }
    printf("unknown case %s\n", argv[1]);
    return 2;
}
"""

COMMON = ["good", "nan_x", "inf_x", "bad_yr", "nonfinite", "hold_from_init", "safe_value"]
# folder -> (spec changes, real, twin folder, extra macros, cases beyond COMMON)
FOLDERS = {
    "gh": ({"actuator": {"u_min": -10, "u_max": 10}, "guard": {"safe_u": "hold"}}, "double", "gn",
           ["-DHOLD=1", "-DZERO_U=0"], ["sat_high", "sat_low"]),
    "ghf": ({"actuator": {"u_min": -10, "u_max": 10}, "guard": {"safe_u": "hold"}}, "float", "gnf",
            ["-DHOLD=1", "-DZERO_U=0"], ["sat_high", "sat_low"]),
    "gz": ({"plant": {"g": ["x1", "exp(x2)"]}, "guard": {"g_floor": 1e-3, "safe_u": "zero"}}, "double", None,
           ["-DHOLD=0", "-DZERO_U=0", "-DGAIN"], ["gain"]),
    "gzf": ({"plant": {"g": ["x1", "exp(x2)"]}, "guard": {"g_floor": 1e-3, "safe_u": "zero"}}, "float", None,
            ["-DHOLD=0", "-DZERO_U=0", "-DGAIN"], ["gain"]),
    "gp": ({"actuator": {"u_min": 1, "u_max": 30}, "guard": {"safe_u": "zero"}}, "double", None,
           ["-DHOLD=0", "-DZERO_U=1"], []),
}
CASES = [(f, c) for f, (_, _, _, _, extra) in FOLDERS.items() for c in COMMON + extra]


def make_spec(paper_dict, name: str, changes: dict, real: str) -> specmod.Spec:
    d = {k: (dict(v) if isinstance(v, dict) else v) for k, v in paper_dict.items()}
    # no plausibility limits: the cases reach the other checks; no restart: a refused sample leaves the whole
    # state untouched (the restart, on by default, is tested in test_faults.py and test_init_at.py)
    d["guard"] = {"x_min": -math.inf, "x_max": math.inf, "restart_after": 0}
    d["control"] = {**d["control"], "theta_max": math.inf}  # no projection: an overflowing theta stays non-finite
    for section, values in changes.items():
        d.setdefault(section, {}).update(values)
    d["name"] = name
    d.setdefault("codegen", {})["real"] = real
    return specmod.from_dict(d)


@pytest.fixture(scope="module")
def programs(tmp_path_factory):
    with open(ROOT / "examples" / "paper.toml", "rb") as fh:
        paper = tomllib.load(fh)
    work = tmp_path_factory.mktemp("guards")
    (work / "guards.c").write_text(GUARDS)
    folders, exes = {}, {}
    for name, (changes, real, twin, _macros, _) in FOLDERS.items():
        folders[name] = build(make_spec(paper, name, changes, real), work)
        if twin:
            no_limits = {k: v for k, v in changes.items() if k != "actuator"}
            folders[twin] = build(make_spec(paper, twin, no_limits, real), work)
    for name, (_, real, twin, macros, _) in FOLDERS.items():
        flags = STRICT_FLOAT if real == "float" else STRICT
        srcs = [str(folders[name] / f"{name}.c")]
        defs = [f"-DPREFIX={name}", f"-DMPREFIX={name.upper()}", f'-DHEADER="{name}.h"', f"-I{folders[name]}", *macros]
        if real == "float":
            defs.append("-DFLOAT")
        if twin:
            defs += [f"-DTWIN={twin}", f"-DMTWIN={twin.upper()}", f'-DTWIN_HEADER="{twin}.h"', f"-I{folders[twin]}"]
            srcs.append(str(folders[twin] / f"{twin}.c"))
        exe = work / f"guards_{name}"
        compile_c([*flags, "-O2", *defs, "guards.c", *srcs, "-lm", "-o", str(exe)], cwd=work)
        exes[name] = exe
    return {"exes": exes, "folders": folders}


@pytest.mark.slow
@pytest.mark.parametrize("folder,case", CASES)
def test_guard_case(programs, folder, case):
    res = subprocess.run([str(programs["exes"][folder]), case], capture_output=True, text=True, timeout=30)
    assert res.returncode == 0, f"{folder} {case}:\n{res.stdout}{res.stderr}"


@pytest.mark.slow
def test_fast_math_is_refused(programs, tmp_path):
    src = programs["folders"]["gh"] / "gh.c"
    res = subprocess.run([cc(), "-std=c99", "-ffast-math", "-c", str(src), "-o", str(tmp_path / "gh.o")],
                         capture_output=True, text=True)
    assert res.returncode != 0 and "-ffast-math" in res.stderr


def test_header_documents_limits_and_status(programs):
    h = (programs["folders"]["gh"] / "gh.h").read_text()
    for macro in ("GH_OK 0u", "GH_SATURATED 1u", "GH_ERR_INPUT 2u", "GH_ERR_GAIN 4u", "GH_ERR_NONFINITE 8u",
                  "GH_U_MIN (-10.0)", "GH_U_MAX (10.0)", "GH_G_FLOOR 1e-06"):
        assert f"#define {macro}" in h, macro
    assert "gh_real u_last;" in h and 'safe_u = "hold"' in h
    hz = (programs["folders"]["gz"] / "gz.h").read_text()
    assert "GZ_U_MIN" not in hz and "never returned here" in hz and "#define GZ_G_FLOOR 0.001" in hz
    hf = (programs["folders"]["ghf"] / "ghf.h").read_text()
    assert "#define GHF_U_MAX (10.0f)" in hf


def test_binding_reports_status(programs):
    """The Python binding gives the status of the last call, and step keeps u_last across calls."""
    c = CController(programs["folders"]["gh"])
    s = c.initial_state()
    u, s1 = c.step(s, [0.1, -0.2], 0.0)
    assert c.status == 0 and not c.refused and c.u_last == u == 5.75
    u2, s2 = c.step(s1, [float("nan"), 0.0], 0.0)
    assert c.status == 2 and c.refused and u2 == u and (s2 == s1).all()
    u3, _ = c.step(s1, [0.0, -1.0], 0.0)
    assert c.status == 1 and not c.refused and u3 == 10.0 == c.u_last
    assert c.output(s1, [0.0, 0.0], float("inf")) == 0.0 and c.status == 2  # output: fresh struct, u_last 0
    c.derivative(s1, [0.1, -0.2], 0.0)
    assert c.status == 0
