"""Cortex-M4F cross-build and closed-loop run in QEMU, with the real toolchain.

Needs arm-none-eabi-gcc (+ newlib), qemu-system-arm and gcc on PATH; without
them these tests fail (they do not skip). The controller under test is the
`controller` fixture; the detector and exactness tests use their own stand-in.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from cfgen import family, generate, shipped, target
from cfgen.simulation import simulate_sampled

STEPS = 20_000     # 20 s at dt = 1 ms

# A hand-written controller with the generated API (order 2: command filters z,
# RBF features phi, weights theta; a static helper GCC does not inline, so the
# stack is a two-function chain) and its plant, in float or double.
_H = """\
#ifndef {N}_H
#define {N}_H
#define {N}_N 2
#define {N}_NW (4 * {N}_N + 1)
#define {N}_ERR_MASK 14
typedef {R} {N}_real;
#define {N}_DT (({N}_real)0.001{F})
typedef struct {{
    {N}_real z[{N}_N][2];
    {N}_real phi[{N}_N + 1];
    {N}_real theta[{N}_N];
}} {N}_state;
void {N}_init({N}_state *s);
int {N}_output(const {N}_state *s, const {N}_real x[{N}_N], {N}_real y_r, {N}_real *u);
int {N}_step({N}_state *s, const {N}_real x[{N}_N], {N}_real y_r, {N}_real *u);
#endif
"""
_C = """\
#include <math.h>
#include "{N}.h"
static {N}_real act({N}_real v) {{ return {ACT}; }}
static {N}_real trig({N}_real v) {{ return {TRIG}; }}
void {N}_init({N}_state *s)
{{
    int i;
    for (i = 0; i < {N}_N; ++i) {{ s->z[i][0] = 0; s->z[i][1] = 0; s->theta[i] = 0; }}
    for (i = 0; i <= {N}_N; ++i) s->phi[i] = 0;
}}
static int ctl(const {N}_state *s, const {N}_real x[{N}_N], {N}_real y_r,
               {N}_real *u, {N}_real *a1, {N}_real ph[{N}_N + 1])
{{
    {N}_real e1, e2;
    int i;
    if (!isfinite(x[0]) || !isfinite(x[1]) || !isfinite(y_r)) return 1;
    for (i = 0; i <= {N}_N; ++i) {{
        {N}_real d = x[0] - ({N}_real)(i - 1);
        ph[i] = act(-d * d / 3.0{F});
    }}
    e1 = x[0] - s->z[0][0];
    *a1 = -5.0{F} * e1 - 2.0{F} * x[0] * x[0] + s->z[0][1];
    e2 = x[1] - s->z[1][0];
    *u = -20.0{F} * e2 + s->z[1][1] - x[0] - trig(x[1]) - e1;
    for (i = 0; i < {N}_N; ++i) *u -= s->theta[i] * ph[i] * {SMALL};
    return 0;
}}
int {N}_output(const {N}_state *s, const {N}_real x[{N}_N], {N}_real y_r, {N}_real *u)
{{
    {N}_real a1, ph[{N}_N + 1];
    return ctl(s, x, y_r, u, &a1, ph);
}}
int {N}_step({N}_state *s, const {N}_real x[{N}_N], {N}_real y_r, {N}_real *u)
{{
    {N}_real a1, ph[{N}_N + 1], in[{N}_N], e2;
    int i, rc = ctl(s, x, y_r, u, &a1, ph);
    if (rc) return rc;
    in[0] = y_r;
    in[1] = a1;
    e2 = x[1] - s->z[1][0];
    for (i = 0; i < {N}_N; ++i) {{
        {N}_real z0 = s->z[i][0], z1 = s->z[i][1];
        s->z[i][0] = z0 + {N}_DT * z1;
        s->z[i][1] = z1 + {N}_DT * (-100.0{F} * z1 - 2500.0{F} * (z0 - in[i]));
        s->theta[i] += {N}_DT * (2.0{F} * e2 * ph[i] - 0.1{F} * s->theta[i]);
    }}
    for (i = 0; i <= {N}_N; ++i) s->phi[i] = ph[i];
    return 0;
}}
"""
_PH = """\
#ifndef {N}_PLANT_H
#define {N}_PLANT_H
#include "{N}.h"
void {N}_plant(const {N}_real x[{N}_N], {N}_real u, {N}_real dx[{N}_N]);
#endif
"""
_PC = """\
#include <math.h>
#include "{N}_plant.h"
void {N}_plant(const {N}_real x[{N}_N], {N}_real u, {N}_real dx[{N}_N])
{{
    {N}_real v = x[1];
    dx[0] = 2.0{F} * x[0] * x[0] + x[1];
    dx[1] = x[0] + {TRIG} + u;
}}
"""


def write_standin(root: Path, name: str, real: str = "float", *, transcendental: bool = True,
                  leak_double: bool = False) -> Path:
    """Write the stand-in to root/name/ and return that folder.

    transcendental=False replaces exp/cos by expressions in + - * / sqrt only;
    leak_double=True leaves one unsuffixed literal in a float build (the
    mistake CasADi's code generator makes everywhere)."""
    f = "f" if real == "float" else ""
    if transcendental:
        act, trig = f"exp{f}(v)", f"cos{f}(v)"
    else:
        act, trig = f"1.0{f} / (1.0{f} - v + 0.5{f} * v * v)", f"sqrt{f}(1.0{f} + v * v) - 1.0{f}"
    sub = dict(N=name, R=real, F=f, ACT=act, TRIG=trig, SMALL="0.01" if leak_double else f"0.01{f}")
    out = root / name
    out.mkdir(parents=True, exist_ok=True)
    for fname, text in ((f"{name}.h", _H), (f"{name}.c", _C), (f"{name}_plant.h", _PH), (f"{name}_plant.c", _PC)):
        (out / fname).write_text(text.format(**sub))
    return out


@dataclass(frozen=True)
class Controller:
    folder: Path     # the generated folder
    name: str
    y_r: str         # the spec's reference as a C expression in t (and k)
    x0: tuple        # the plant's initial state


ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def controller() -> Controller:
    """The controller under test: the paper example's float build, as committed in generated/."""
    return Controller(ROOT / "generated" / "paper_float", "paper_float", "sinf(t)", (0.0, 0.0))


@pytest.fixture(scope="module")
def size_report(controller, tmp_path_factory) -> target.SizeReport:
    return target.cross_compile(controller.folder, controller.name, tmp_path_factory.mktemp("cc"))


def test_toolchain_is_installed():
    for tool in ("arm-none-eabi-gcc", "arm-none-eabi-size", "arm-none-eabi-nm", "qemu-system-arm", "gcc"):
        assert shutil.which(tool), f"{tool} not on PATH: install gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm"


def test_size_report(controller, size_report):
    r = size_report
    print("\n" + target.format_size_report(r))
    assert r.real == "float"
    assert r.text > 0 and r.flash >= r.text
    assert r.state >= 4 * (2 * 2 + 3 + 2)          # at least z, phi, theta in float
    assert r.ram == r.state + r.data + r.bss
    assert r.stack > 0 and r.stack_bounded
    assert r.stack_path[0] == f"{controller.name}_step"
    assert r.plant_flash > 0
    assert target.double_precision_symbols(r.undefined) == []
    assert target.double_precision_symbols(r.plant_undefined) == []


def test_double_symbol_detector(tmp_path):
    ok = ["expf", "sqrtf", "cosf", "__aeabi_fmul", "__aeabi_f2iz", "memcpy", "isfinite"]
    bad = ["exp", "sqrt", "cos", "atan2", "fabs", "__aeabi_dmul", "__aeabi_d2f", "__aeabi_f2d",
           "__aeabi_i2d", "__aeabi_ui2d", "__adddf3", "__extendsfdf2", "__floatsidf"]
    assert target.double_precision_symbols(ok + bad) == sorted(bad)
    builds = {
        "double": write_standin(tmp_path / "d", "toy", "double"),
        "leak": write_standin(tmp_path / "l", "toy", "float", leak_double=True),
        "float": write_standin(tmp_path / "f", "toy", "float"),
    }
    found = {k: target.double_precision_symbols(target.cross_compile(f, "toy", tmp_path / k).undefined)
             for k, f in builds.items()}
    assert {"exp", "cos", "__aeabi_dmul", "__aeabi_dadd"} <= set(found["double"])
    assert {"__aeabi_f2d", "__aeabi_dmul", "__aeabi_d2f"} <= set(found["leak"])
    assert found["float"] == []


def _compare(q: target.Trajectory, h: target.Trajectory, rtol: float) -> float:
    """Largest difference relative to each signal's range; asserts the runs line up."""
    assert np.array_equal(q.k, h.k) and q.failures == h.failures == 0
    assert np.all(q.status == 0) and np.all(h.status == 0)
    worst = 0.0
    for a, b in [*zip(q.x.T, h.x.T), (q.u, h.u), (q.x_final, h.x_final)]:
        assert np.all(np.isfinite(a)) and np.all(np.isfinite(b))
        worst = max(worst, float(np.max(np.abs(a - b))) / max(1.0, float(np.max(np.abs(b)))))
    assert worst <= rtol, f"QEMU and host differ by {worst:.3g} of the signal range (tolerance {rtol:.3g})"
    return worst


def test_qemu_run_matches_host(controller, tmp_path):
    """20 s at 1 ms in closed loop, on the emulated Cortex-M4F and on the host.

    Tolerance: with -ffp-contract=off, + - * / and sqrt are bit-identical on both
    (test_bit_identical_without_transcendentals), so differences come only from
    libm: newlib's expf/cosf/sinf differ from glibc's by 1 ulp on some inputs.
    Each such difference is a perturbation of about one float ulp fed into an
    exponentially stable loop, so the deviation stays bounded by a modest
    multiple of the loop's gain times eps. We allow 1024 float ulp (1.2e-4)
    of each signal's range (max |.|, at least 1); the stand-in shows about
    5e-6 (about 40 ulp), an error in the build (FMA, a double routine, a
    different algorithm) would show 1e-3 or more."""
    c = controller
    elf = target.build_firmware(c.folder, c.name, tmp_path / "fw", STEPS, c.x0, c.y_r)
    out, seconds = target.run_qemu(elf, timeout=60)
    exe = target.build_host(c.folder, c.name, tmp_path / "host", STEPS, c.x0, c.y_r)
    host_out, _ = target.run_host(exe)
    q, h = target.parse_trajectory(out), target.parse_trajectory(host_out)
    assert len(q.k) == STEPS and q.x.shape == (STEPS, 2) == h.x.shape
    worst = _compare(q, h, rtol=1024 * float(np.finfo(np.float32).eps))
    same = np.mean(np.all(q.x == h.x, axis=1) & (q.u == h.u))
    print(f"\nQEMU: {STEPS} steps in {seconds:.2f} s; largest deviation {worst:.2g} of range; "
          f"{same:.0%} of samples bit-identical")


@pytest.mark.parametrize("real", ["float", "double"])
def test_bit_identical_without_transcendentals(real, tmp_path):
    """Without libm transcendentals, QEMU and host agree bit for bit."""
    f = write_standin(tmp_path, "toy", real, transcendental=False)
    y_r = "sqrtf(t) / (1.0f + t)" if real == "float" else "sqrt(t) / (1.0 + t)"
    steps = STEPS if real == "float" else 2_000    # soft double is slow on the M4F
    runs = []
    for build, run in ((target.build_firmware, target.run_qemu), (target.build_host, target.run_host)):
        exe = build(f, "toy", tmp_path / build.__name__, steps, (0.1, -0.2), y_r, every=7)
        runs.append(target.parse_trajectory(run(exe)[0]))
    q, h = runs
    assert len(q.k) == len(range(0, steps, 7))
    assert np.array_equal(q.x, h.x) and np.array_equal(q.u, h.u) and np.array_equal(q.x_final, h.x_final)


def test_stack_and_instruction_count(controller, size_report, tmp_path):
    """Stack high-water mark of NAME_step in QEMU (includes libm, which the static
    figure leaves out) and instructions per step (-icount shift=0, SysTick)."""
    c = controller
    elf = target.build_firmware(c.folder, c.name, tmp_path / "stack", STEPS, c.x0, c.y_r,
                                every=1000, measure_stack=True)
    stack = target.parse_trajectory(target.run_qemu(elf, timeout=60)[0]).extra
    assert 0 < stack["stack"] < stack["stack_window"]
    elf = target.build_firmware(c.folder, c.name, tmp_path / "count", STEPS, c.x0, c.y_r,
                                every=1000, count_instructions=True)
    count = target.parse_trajectory(target.run_qemu(elf, timeout=60, icount=True)[0]).extra
    assert count["instructions_per_tick"] == 40.0      # 25 MHz SysTick, 1 instruction per ns
    assert 10 < count["instructions_per_step"] < 1e6
    print(f"\n{c.name}_step: stack {size_report.stack} B static (own code), {stack['stack']} B measured; "
          f"{count['instructions_per_step']:.0f} instructions per step")


def test_fault_is_reported(controller, tmp_path):
    """With the FPU left disabled the first float instruction faults: the run
    must end with a clear error, not hang."""
    c = controller
    elf = target.build_firmware(c.folder, c.name, tmp_path, 10, c.x0, c.y_r, enable_fpu=False)
    with pytest.raises(target.TargetError, match=r"CFGEN FAULT ipsr=00000003 .*cfsr=00080000"):
        target.run_qemu(elf, timeout=20)


def test_qemu_run_matches_double_reference(controller, tmp_path):
    """The emulated float run against cfgen's double-precision reference, same loop (RK4 plant with
    4 sub-steps, u held), 20 s at 1 ms.

    Tolerance: 1e-3 of each signal's range (max |.|, at least 1), the float tolerance of
    `cfgen verify`'s closed loop. Float rounding (6e-8) enters at each sample and the stable
    loop keeps its effect bounded; measured on the host float build against the reference:
    about 6e-6 of the range."""
    c = controller
    elf = target.build_firmware(c.folder, c.name, tmp_path / "fw", STEPS, c.x0, c.y_r)
    out, seconds = target.run_qemu(elf, timeout=120)
    q = target.parse_trajectory(out)
    spec = shipped.spec_of(shipped.SHIPPED[c.name])
    ref = simulate_sampled(spec.with_codegen(real="double"), STEPS * spec.codegen.dt, substeps=4)
    assert not ref.diverged and len(q.k) == STEPS
    worst = target.deviation(q.x, q.u, ref.x[:STEPS], ref.u[:STEPS])
    print(f"\nQEMU {STEPS} steps in {seconds:.2f} s; largest deviation from the double reference "
          f"{worst:.2g} of range")
    assert worst < 1e-3


@pytest.mark.parametrize("order", [2, 3, 5])
def test_float_builds_use_no_double_precision(order, tmp_path):
    """What `cfgen build --real float --target cortex-m4` checks, for the family's orders 2, 3, 5."""
    sp = family.spec(order).with_codegen(real="float")
    gen, _ = generate.build(sp, tmp_path / sp.name, target="cortex-m4")
    r = gen.sizes
    assert r.real == "float" and r.flash > 0 and r.stack > 0 and r.stack_bounded
    assert target.double_precision_symbols(r.undefined) == [], r.undefined
    assert target.double_precision_symbols(r.plant_undefined) == [], r.plant_undefined
    assert f"| {r.flash} B |" in (tmp_path / sp.name / "README.md").read_text()
