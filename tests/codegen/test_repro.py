"""Reproducible output: machine-independent constants, literals that never flush to zero, a gain
check that decides or warns instead of guessing."""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import sys
import tomllib
from importlib import metadata

import mpmath
import numpy as np
import pytest
from conftest import ROOT, STRICT_FLOAT, build, compile_c
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from scipy.linalg import expm

from cfgen import generate
from cfgen import spec as specmod
from cfgen.app import shipped
from cfgen.codegen import cprint, discretize
from cfgen.core.errors import SpecError
from cfgen.design import controller, model


def _blas_repro():
    spec = importlib.util.spec_from_file_location("blas_repro", ROOT / "benchmarks" / "blas_repro.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["blas_repro"] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


# -- the same C under every OpenBLAS core type -------------------------------------------------
@pytest.mark.slow
def test_zoh_builds_are_identical_across_blas_core_types():
    br = _blas_repro()
    here = br.core_types_here()
    runs = br.runs(cases=("compressor (zoh-euler, double)", "paper (zoh-rk4, float)"))
    same = br.identical(runs)
    assert len(same) >= 2 * 8 and all(same.values()), [n for n, ok in same.items() if not ok]
    assert all(len(r.files) == len(same) for r in runs)
    # exactly the core types this CPU can execute ran, and each one really ran a kernel set
    assert tuple(r.core_type for r in runs) == here and "unset" in here
    assert all(r.cores for r in runs), "OpenBLAS reported no core"
    if len(here) > 1:  # forcing a core type had an effect (an x86-64 CPU has at least SSE3)
        assert len({c for r in runs for c in r.cores}) >= 2, [r.cores for r in runs]
    assert {"compressor (zoh-euler, double)/compressor.c", "paper (zoh-rk4, float)/paper.c"} <= set(same)
    assert "zoh-rk4" in br.report(runs) and f"{len(here)} builds: all identical" in br.report(runs)


@pytest.mark.parametrize("flags, expected", [
    # an AMD EPYC with AVX2 and no AVX-512: SkylakeX would die with SIGILL
    ("fpu sse sse2 pni ssse3 fma sse4_1 sse4_2 avx avx2", ("unset", "Haswell", "Prescott", "Sandybridge")),
    # a Skylake-SP: every core type
    ("sse2 pni fma avx avx2 avx512f avx512dq avx512cd avx512bw avx512vl", None),
    # an old Core 2: SSE3 only
    ("fpu sse sse2 pni ssse3", ("unset", "Prescott")),
])
def test_blas_core_types_are_decided_by_the_cpu_flags(flags, expected):
    br = _blas_repro()
    ok = br.runnable(br.cpu_flags(f"processor\t: 0\nflags\t\t: {flags}\n"))
    assert tuple(c for c, why in ok.items() if why is None) == (expected or br.CORE_TYPES)
    if expected and "SkylakeX" not in expected:
        assert "avx512f" in ok["SkylakeX"]


def test_blas_core_types_without_x86_flags_run_only_unset():
    """An ARM or a non-Linux machine: no forced x86 core type, whatever the CPU."""
    br = _blas_repro()
    assert br.cpu_flags("processor\t: 0\nFeatures\t: fp asimd evtstrm aes\n") is None
    ok = br.runnable(None)
    assert [c for c, why in ok.items() if why is None] == ["unset"]


def ctrl_of(source: str):
    return controller.build(model.build(shipped.spec_of(source)))


@pytest.mark.parametrize("tau", [0.02, 1e-4, 0.5])
def test_zoh_matrices_are_the_exact_values_rounded_once(tau):
    A, B = discretize.linear_block(ctrl_of("examples/compressor.toml"))
    P, Q = discretize.zoh_matrices(A, B, tau)
    P2, Q2 = discretize.zoh_matrices(A, B, tau, digits=150)
    assert np.array_equal(P, P2) and np.array_equal(Q, Q2)  # more digits: the same doubles
    m = A.shape[0]
    aug = np.zeros((2 * m, 2 * m))
    aug[:m, :m], aug[:m, m:] = A * tau, np.eye(m) * tau
    G = expm(aug)[:m, m:]
    assert np.allclose(P, A @ G, rtol=1e-13, atol=1e-15) and np.allclose(Q, G @ B, rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("A", [
    [[0.0, 200.0], [-200.0, -800.0]],  # a command filter, gamma = 2: real eigenvalues
    [[0.0, 50.0], [-50.0, -30.0]],  # gamma = 0.3: complex
    [[0.0, 50.0], [-50.0, -100.0]],  # gamma = 1: a repeated eigenvalue
    [[0.0, 50.0], [-50.0, -100.000001]],  # gamma just above 1: the cancellation of delta -> 0
    [[-3.0, 1.0], [0.0, -3.0]],  # a Jordan block
    [[0.0, 1.0], [0.0, 0.0]],  # nilpotent: both eigenvalues 0
    [[0.0, 0.0], [0.0, 0.0]],
    [[1.5, -2.0], [0.7, 4.0]],  # unstable, real
])
@pytest.mark.parametrize("tau", [1e-3, 0.05])
def test_closed_form_2x2_integral_equals_the_expm_path(A, tau):
    """discretize._integral_2x2 (every command filter) against the augmented-matrix exponential it
    replaced, at the precision zoh_matrices settles on: the same doubles."""
    A = np.array(A)
    B = np.array([[0.0], [A[1, 1] or 1.0]])
    P, Q = discretize.zoh_matrices(A, B, tau)
    with mpmath.workdps(120):
        G = discretize._integral_expm(A, tau)
        P2 = discretize._to_double(discretize._mp_matrix(A) * G, 0.0)
        Q2 = discretize._to_double(G * discretize._mp_matrix(B), 0.0)
    assert np.array_equal(P, P2) and np.array_equal(Q, Q2)


def _general_blocks():
    """Blocks that take the general path: every shipped example's linear block under every
    compensation (the paper's couples the filters and phi: one 3n+1 block), and random dense,
    chain, stiff and unstable ones."""
    out = []
    for name in ("paper", "arm", "compressor", "varying_gain"):
        for comp in ("paper", "standard", "none"):
            sp = shipped.spec_of(f"examples/{name}.toml")
            sp = dataclasses.replace(sp, design=dataclasses.replace(sp.design, compensation=comp))
            A, _ = discretize.linear_block(controller.build(model.build(sp)))
            out += [np.ascontiguousarray(A[np.ix_(b, b)]) for b in discretize.diagonal_blocks(A) if len(b) > 2]
    out = list({A.tobytes(): A for A in out}.values())  # the compensations share some blocks
    # a weak link (G's first row beyond its diagonal, about 1e-80 tau^2, is below the fixed-point
    # resolution of 40 and 60 digits alike: more bits), and a stiff filter coupled to phi (transients
    # decayed below any double)
    out.append(np.array([[-50.0, 1e-80, 0.0], [0.0, -40.0, 2.0], [1.0, 0.0, -30.0]]))
    stiff = np.zeros((5, 5))
    stiff[:2, :2] = [[0.0, 1e7], [-1e7, -1.239e8]]
    stiff[2:, 2:] = [[-5e-8, 3.0, 0.0], [-3.0, -5e-8, 3.0], [0.0, -3.0, -5e-8]]
    stiff[2, 0], stiff[3, 1] = 3.0, 3.0
    out.append(stiff)
    rng = np.random.default_rng(11)
    for k in (3, 6):
        out.append(rng.standard_normal((k, k)) * 30 - 40 * np.eye(k))  # dense, stable
        out.append(np.diag(-rng.uniform(1, 1e4, k)) + np.diag(rng.uniform(1, 1e3, k - 1), 1))  # stiff chain
        out.append(rng.standard_normal((k, k)) * 5)  # unstable
    return out


@pytest.mark.slow
@pytest.mark.parametrize("tau", [1e-3, 0.05])
def test_fixed_point_series_equals_the_expm_path(tau):
    """discretize._integral_fixed (every block of more than 2 states) against mpmath's expm of the
    augmented matrix [[A tau, tau I], [0, 0]] at 100 digits to spare: the same doubles for A G and G B, at
    the precision zoh_matrices settles on; a block whose e^{A tau} overflows falls back to expm."""
    for A in _general_blocks():
        B = np.eye(A.shape[0])
        P, Q = discretize.zoh_matrices(A, B, tau)
        cancel = math.ceil(float(np.max(np.sum(np.abs(A), axis=1))) * tau / math.log(10))
        with mpmath.workdps(min(discretize._MAX_DIGITS, 40 + cancel) + 100):  # 100 digits beyond zoh_matrices'
            G = discretize._integral_expm(A, tau)
            P2 = discretize._to_double(discretize._mp_matrix(A) * G, 0.0)
            Q2 = discretize._to_double(G * discretize._mp_matrix(B), 0.0)
        assert np.array_equal(P, P2) and np.array_equal(Q, Q2), A
    with mpmath.workdps(40):
        assert discretize._integral_fixed(np.array([[900.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]), 1.0) is None


def test_zoh_entries_below_the_smallest_normal_are_zero():
    """A stiff filter block: e^{A tau}'s corner entry tau e^{-b tau} = 3.7e-45 is a subnormal float."""
    b, tau = 1000.0, 0.1
    A, B = np.array([[0.0, 1.0], [-b * b, -2 * b]]), np.array([[0.0], [b * b]])
    exact = tau * math.exp(-b * tau)
    P_double, _ = discretize.zoh_matrices(A, B, tau, cprint.smallest_normal("double"))
    P_float, _ = discretize.zoh_matrices(A, B, tau, cprint.smallest_normal("float"))
    assert P_double[0, 1] == pytest.approx(exact, rel=1e-15)
    assert P_float[0, 1] == 0.0 and P_float[0, 0] == P_double[0, 0] == pytest.approx(-1.0)


def test_dt_limit_eigenvalues_are_machine_independent(paper_spec):
    for name, eigs in discretize.blocks(controller.build(model.build(paper_spec))):
        if name.startswith("command filter"):  # beta = 50, gamma = 2: -beta (gamma -+ sqrt(gamma^2 - 1))
            assert eigs == pytest.approx([-50 * (2 + math.sqrt(3)), -50 * (2 - math.sqrt(3))], rel=1e-15)
            assert all(e.imag == 0.0 for e in eigs)


# -- literals that the real type cannot hold ---------------------------------------------------
@pytest.mark.parametrize("value,real,why", [
    (1e-50, "float", "too small for float"), (-1e-46, "float", "too small for float"),
    (1e-39, "float", "too small for float"), (1e-320, "double", "too small for double"),
    (1e39, "float", "overflows float"), (math.inf, "double", "not finite"), (math.nan, "float", "not finite"),
])
def test_literal_refuses_what_the_type_cannot_hold(value, real, why):
    with pytest.raises(cprint.LiteralError, match=why):
        cprint.literal(value, real)


@pytest.mark.parametrize("value,real,text", [
    (0.0, "float", "0.0f"), (1.2e-38, "float", "1.2e-38f"), (-2.5e-300, "double", "-2.5e-300"),
    (3.4e38, "float", "3.4e+38f"), (1e-30, "float", "1e-30f"),
])
def test_literal_keeps_what_the_type_can_hold(value, real, text):
    assert cprint.literal(value, real) == text


def _float_spec(paper_dict, **changes):
    d = paper_dict
    d["codegen"]["real"] = "float"
    for path, v in changes.items():
        sec, key = path.split("__")
        d[sec][key] = v
    return specmod.from_dict(d)


@pytest.mark.parametrize("changes,key,why", [
    ({"plant__g": ["1e-50", "1"]}, "plant.g[1]", "constant 1e-50 is too small for float"),
    ({"plant__f": ["2*x1^2 + 1e-45*x1", "x1 + cos(x2)"]}, "plant.f[1]", "constant 1e-45 is too small for float"),
    # a numeric key's range (limits.RANGES) keeps it inside float: refused before any literal is printed
    ({"codegen__dt": 1e-46}, "codegen.dt", "value must be in [1e-07, 10], got 1e-46"),
    ({"guard__g_floor": 1e-40}, "guard.g_floor", "value must be in [0 or 1e-30, 1e+06], got 1e-40"),
])
def test_float_build_refuses_an_underflowing_constant_naming_its_key(paper_dict, changes, key, why):
    paper_dict.setdefault("guard", {})
    with pytest.raises(SpecError) as exc:
        generate.generate(_float_spec(paper_dict, **changes))
    assert exc.value.where == key
    assert why in exc.value.message and "\n" not in str(exc.value)


def test_small_constants_that_fit_compile_strictly_in_float(paper_dict, tmp_path):
    sp = _float_spec(paper_dict, plant__f=["2*x1^2 + 1e-30*x1", "x1 + cos(x2)"]).renamed("tiny")
    d = build(sp, tmp_path)
    code = (d / "tiny_plant.c").read_text()
    assert "1e-30f" in code and " 0.0f;" not in code.split("tiny_plant_kernel")[1].split("}")[0]
    compile_c([*STRICT_FLOAT, "-c", str(d / "tiny.c"), str(d / "tiny_plant.c")], cwd=tmp_path)


# -- the gain check -----------------------------------------------------------------------------
def _with_g1(paper_dict, g1: str):
    paper_dict["plant"]["g"] = [g1, "1"]
    return specmod.from_dict(paper_dict)


@pytest.mark.parametrize("g1,why", [
    ("(x1+1)**2 - x1**2 - 2*x1 - 1", "numerically zero"),
    ("cosh(x1)^2 - sinh(x1)^2 - 1", "numerically zero"),
    ("(x1+0.1)^2 - x1^2 - 0.2*x1 - 0.01", "numerically zero"),
    ("exp(x1)*exp(-x1) - 1", "numerically zero"),
    ("sin(pi)", "numerically zero and below the guard floor"),
    ("x1 - x1", "identically zero"),
    ("1e-7", "below the guard floor"),
])
def test_gain_that_is_zero_is_refused(paper_dict, g1, why):
    with pytest.raises(SpecError) as exc:
        model.build(_with_g1(paper_dict, g1))
    assert exc.value.where == "plant.g[1]" and why in exc.value.message


@pytest.mark.parametrize("g1,warning", [
    ("max(0, x1 - 5.5)", "vanishes on the whole of the RBF range [-3, 3]"),
    ("max(x1, 0) + min(x1, 0) - x1", "cannot decide"),
    ("1e-10*x1", "below the guard floor"),
    ("max(0, x1)", "on part ("),
    ("2 + sin(x1)", None), ("x1", None), ("abs(x1) + 1e-3", None),
])
def test_gain_that_cfgen_cannot_refuse_is_accepted_with_a_warning(paper_dict, g1, warning):
    m = model.build(_with_g1(paper_dict, g1))
    if warning is None:
        assert m.warnings == ()
    else:
        assert len(m.warnings) == 1 and warning in m.warnings[0], m.warnings
        assert m.warnings[0].startswith("plant.g[1]: ")


def test_gain_warnings_reach_generate(paper_dict):
    gen = generate.generate(_with_g1(paper_dict, "max(0, x1 - 5.5)"))
    assert any("vanishes" in w for w in gen.warnings)


# -- pinned dependencies --------------------------------------------------------------------------
def _pins() -> dict[str, str]:
    lines = (ROOT / "constraints.txt").read_text().splitlines()
    pins = dict(ln.split("==") for ln in lines if ln and not ln.startswith("#"))
    return {canonicalize_name(k): v for k, v in pins.items()}


def test_constraints_pin_every_dependency_to_the_installed_version():
    pins = _pins()
    assert "cfgen" not in pins
    with open(ROOT / "pyproject.toml", "rb") as fh:
        project = tomllib.load(fh)["project"]
    direct = project["dependencies"] + project["optional-dependencies"]["test"]
    for req in map(Requirement, direct):
        assert canonicalize_name(req.name) in pins, f"{req.name} is not pinned: run scripts/freeze-constraints"
    # and, transitively, whatever each pinned distribution needs (outside its extras)
    for name, version in pins.items():
        assert metadata.version(name) == version, f"{name}: installed {metadata.version(name)}, pinned {version}"
        for dep in map(Requirement, metadata.requires(name) or []):
            if dep.marker is None or dep.marker.evaluate({"extra": ""}):
                assert canonicalize_name(dep.name) in pins, f"{dep.name} (needed by {name}) is not pinned"
    for script in ("scripts/setup", ".ci/run"):
        assert "constraints.txt" in (ROOT / script).read_text(), script
