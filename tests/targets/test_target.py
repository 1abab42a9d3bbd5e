"""Cortex-M4F cross-build and closed-loop run in QEMU, with the real toolchain.

Needs arm-none-eabi-gcc (+ newlib), qemu-system-arm and gcc on PATH; without
them these tests fail (they do not skip). The controller under test is the
`controller` fixture; the detector and exactness tests use their own stand-in.
"""

from __future__ import annotations

import json
import re
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from cfgen import family, generate, targets
from cfgen import spec as specmod
from cfgen.app import cli, shipped
from cfgen.core import toolchain
from cfgen.core.numbers import relative_error
from cfgen.oracle.simulation import simulate_sampled
from cfgen.targets import firmware, registry, sizes, trace

M4 = registry.get("cortex-m4")

STEPS = 20_000     # 20 s at dt = 1 ms

# A hand-written controller with the generated API (order 2: command filters z,
# RBF features phi, weights theta; a static helper GCC does not inline, so the
# stack is a two-function chain) and its plant, in float or double.
_H = """\
#ifndef {M}_H
#define {M}_H
#define {M}_N 2
#define {M}_NW (4 * {M}_N + 1)
#define {M}_ERR_MASK 14
typedef {R} {N}_real;
#define {M}_DT (({N}_real)0.001{F})
typedef struct {{
    {N}_real z[{M}_N][2];
    {N}_real phi[{M}_N + 1];
    {N}_real theta[{M}_N];
}} {N}_state;
void {N}_init({N}_state *s);
int {N}_output(const {N}_state *s, const {N}_real x[{M}_N], {N}_real y_r, {N}_real *u);
int {N}_step({N}_state *s, const {N}_real x[{M}_N], {N}_real y_r, {N}_real *u);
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
    for (i = 0; i < {M}_N; ++i) {{ s->z[i][0] = 0; s->z[i][1] = 0; s->theta[i] = 0; }}
    for (i = 0; i <= {M}_N; ++i) s->phi[i] = 0;
}}
static int ctl(const {N}_state *s, const {N}_real x[{M}_N], {N}_real y_r,
               {N}_real *u, {N}_real *a1, {N}_real ph[{M}_N + 1])
{{
    {N}_real e1, e2;
    int i;
    if (!isfinite(x[0]) || !isfinite(x[1]) || !isfinite(y_r)) return 1;
    for (i = 0; i <= {M}_N; ++i) {{
        {N}_real d = x[0] - ({N}_real)(i - 1);
        ph[i] = act(-d * d / 3.0{F});
    }}
    e1 = x[0] - s->z[0][0];
    *a1 = -5.0{F} * e1 - 2.0{F} * x[0] * x[0] + s->z[0][1];
    e2 = x[1] - s->z[1][0];
    *u = -20.0{F} * e2 + s->z[1][1] - x[0] - trig(x[1]) - e1;
    for (i = 0; i < {M}_N; ++i) *u -= s->theta[i] * ph[i] * {SMALL};
    return 0;
}}
int {N}_output(const {N}_state *s, const {N}_real x[{M}_N], {N}_real y_r, {N}_real *u)
{{
    {N}_real a1, ph[{M}_N + 1];
    return ctl(s, x, y_r, u, &a1, ph);
}}
int {N}_step({N}_state *s, const {N}_real x[{M}_N], {N}_real y_r, {N}_real *u)
{{
    {N}_real a1, ph[{M}_N + 1], in[{M}_N], e2;
    int i, rc = ctl(s, x, y_r, u, &a1, ph);
    if (rc) return rc;
    in[0] = y_r;
    in[1] = a1;
    e2 = x[1] - s->z[1][0];
    for (i = 0; i < {M}_N; ++i) {{
        {N}_real z0 = s->z[i][0], z1 = s->z[i][1];
        s->z[i][0] = z0 + {M}_DT * z1;
        s->z[i][1] = z1 + {M}_DT * (-100.0{F} * z1 - 2500.0{F} * (z0 - in[i]));
        s->theta[i] += {M}_DT * (2.0{F} * e2 * ph[i] - 0.1{F} * s->theta[i]);
    }}
    for (i = 0; i <= {M}_N; ++i) s->phi[i] = ph[i];
    return 0;
}}
"""
_PH = """\
#ifndef {M}_PLANT_H
#define {M}_PLANT_H
#include "{N}.h"
void {N}_plant(const {N}_real x[{M}_N], {N}_real u, {N}_real dx[{M}_N]);
#endif
"""
_PC = """\
#include <math.h>
#include "{N}_plant.h"
void {N}_plant(const {N}_real x[{M}_N], {N}_real u, {N}_real dx[{M}_N])
{{
    {N}_real v = x[1];
    dx[0] = 2.0{F} * x[0] * x[0] + x[1];
    dx[1] = x[0] + {TRIG} + u;
}}
"""


def write_standin(root: Path, name: str, real: str = "float", *, transcendental: bool = True,
                  leak_double: bool = False) -> Path:
    """Write the stand-in to root/name/ and return that folder (with the spec.json of an order-2
    spec of that name and real type, where the tools read the folder's facts).

    transcendental=False replaces exp/cos by expressions in + - * / sqrt only;
    leak_double=True leaves one unsuffixed literal in a float build (the
    mistake CasADi's code generator makes everywhere)."""
    f = "f" if real == "float" else ""
    if transcendental:
        act, trig = f"exp{f}(v)", f"cos{f}(v)"
    else:
        act, trig = f"1.0{f} / (1.0{f} - v + 0.5{f} * v * v)", f"sqrt{f}(1.0{f} + v * v) - 1.0{f}"
    sub = dict(N=name, M=name.upper(), R=real, F=f, ACT=act, TRIG=trig, SMALL="0.01" if leak_double else f"0.01{f}")
    out = root / name
    out.mkdir(parents=True, exist_ok=True)
    for fname, text in ((f"{name}.h", _H), (f"{name}.c", _C), (f"{name}_plant.h", _PH), (f"{name}_plant.c", _PC)):
        (out / fname).write_text(text.format(**sub))
    spec = specmod.load(ROOT / "examples" / "paper.toml").renamed(name).with_codegen(real=real)  # y_r as a scalar
    (out / "spec.json").write_text(json.dumps(spec.to_dict()))
    return out


@dataclass(frozen=True)
class Controller:
    folder: Path     # the generated folder
    name: str
    y_r: str         # the spec's reference as a C expression in t (and k)
    x0: tuple        # the plant's initial state


ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def controller() -> Controller:
    """The controller under test: the paper example's float build, as committed in generated/."""
    return Controller(ROOT / "generated" / "paper_float", "paper_float", "sinf(t)", (0.0, 0.0))


@pytest.fixture(scope="module")
def size_report(controller, tmp_path_factory) -> sizes.SizeReport:
    return M4.measure(controller.folder, tmp_path_factory.mktemp("cc"))


def test_toolchain_is_installed():
    for tool in ("arm-none-eabi-gcc", "arm-none-eabi-size", "arm-none-eabi-nm", "qemu-system-arm", "gcc"):
        assert shutil.which(tool), f"{tool} not on PATH ({toolchain.INSTALL_HINT})"


def test_size_report(controller, size_report):
    r = size_report
    print("\n" + sizes.format_size_report(r))
    assert r.real == "float"
    assert r.text > 0 and r.flash >= r.text
    assert r.state >= 4 * (2 * 2 + 3 + 2)          # at least z, phi, theta in float
    assert r.ram == r.state + r.data + r.bss
    assert r.stack > 0 and r.stack_bounded
    assert r.stack_path[0] == f"{controller.name}_step"
    assert r.plant_flash > 0
    assert sizes.double_precision_symbols(r.undefined) == []
    assert sizes.double_precision_symbols(r.plant_undefined) == []
    assert (r.target, r.title) == ("cortex-m4", "Cortex-M4F")


@pytest.mark.slow
def test_double_symbol_detector(tmp_path):
    ok = ["expf", "sqrtf", "cosf", "__aeabi_fmul", "__aeabi_f2iz", "memcpy", "isfinite"]
    bad = ["exp", "sqrt", "cos", "atan2", "fabs", "__aeabi_dmul", "__aeabi_d2f", "__aeabi_f2d",
           "__aeabi_i2d", "__aeabi_ui2d", "__adddf3", "__extendsfdf2", "__floatsidf"]
    assert sizes.double_precision_symbols(ok + bad) == sorted(bad)
    builds = {
        "double": write_standin(tmp_path / "d", "toy", "double"),
        "leak": write_standin(tmp_path / "l", "toy", "float", leak_double=True),
        "float": write_standin(tmp_path / "f", "toy", "float"),
    }
    found = {k: sizes.double_precision_symbols(M4.measure(f, tmp_path / k).undefined)
             for k, f in builds.items()}
    assert {"exp", "cos", "__aeabi_dmul", "__aeabi_dadd"} <= set(found["double"])
    assert {"__aeabi_f2d", "__aeabi_dmul", "__aeabi_d2f"} <= set(found["leak"])
    assert found["float"] == []


def _compare(q: trace.FirmwareTrace, h: trace.FirmwareTrace, rtol: float) -> float:
    """Largest difference relative to each signal's range; asserts the runs line up."""
    assert np.array_equal(q.k, h.k) and q.failures == h.failures == 0
    assert np.all(q.status == 0) and np.all(h.status == 0)
    assert all(np.all(np.isfinite(a)) for a in (q.x, q.u, q.x_final, h.x, h.u, h.x_final))
    worst = max(q.deviation(h.x, h.u), relative_error(q.x_final, h.x_final))
    assert worst <= rtol, f"QEMU and host differ by {worst:.3g} of the signal range (tolerance {rtol:.3g})"
    return worst


@pytest.mark.slow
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
    elf = M4.build_firmware(c.folder, tmp_path / "fw", STEPS, c.x0, c.y_r)
    out, seconds = M4.run(elf, timeout=60)
    exe = firmware.build_host(c.folder, tmp_path / "host", STEPS, c.x0, c.y_r)
    host_out, _ = firmware.run_host(exe)
    q, h = trace.parse(out), trace.parse(host_out)
    assert len(q.k) == STEPS and q.x.shape == (STEPS, 2) == h.x.shape
    worst = _compare(q, h, rtol=1024 * float(np.finfo(np.float32).eps))
    same = np.mean(np.all(q.x == h.x, axis=1) & (q.u == h.u))
    print(f"\nQEMU: {STEPS} steps in {seconds:.2f} s; largest deviation {worst:.2g} of range; "
          f"{same:.0%} of samples bit-identical")


@pytest.mark.slow
@pytest.mark.parametrize("real", ["float", "double"])
def test_bit_identical_without_transcendentals(real, tmp_path):
    """Without libm transcendentals, QEMU and host agree bit for bit."""
    f = write_standin(tmp_path, "toy", real, transcendental=False)
    y_r = "sqrtf(t) / (1.0f + t)" if real == "float" else "sqrt(t) / (1.0 + t)"
    steps = STEPS if real == "float" else 2_000    # soft double is slow on the M4F
    runs = []
    for build, run in ((M4.build_firmware, M4.run), (firmware.build_host, firmware.run_host)):
        exe = build(f, tmp_path / build.__name__, steps, (0.1, -0.2), y_r, every=7)
        runs.append(trace.parse(run(exe)[0]))
    q, h = runs
    assert len(q.k) == len(range(0, steps, 7))
    assert np.array_equal(q.x, h.x) and np.array_equal(q.u, h.u) and np.array_equal(q.x_final, h.x_final)


@pytest.mark.slow
def test_stack_and_instruction_count(controller, size_report, tmp_path):
    """Stack high-water mark of NAME_step in QEMU (includes libm, which the static
    figure leaves out) and instructions per step (-icount shift=0, SysTick)."""
    c = controller
    elf = M4.build_firmware(c.folder, tmp_path / "stack", STEPS, c.x0, c.y_r, every=1000, measure_stack=True)
    stack = trace.parse(M4.run(elf, timeout=60)[0]).extra
    assert 0 < stack["stack"] < stack["stack_window"]
    elf = M4.build_firmware(c.folder, tmp_path / "count", STEPS, c.x0, c.y_r, every=1000, count_instructions=True)
    count = trace.parse(M4.run(elf, timeout=60, icount=True)[0]).extra
    assert count["instructions_per_tick"] == 40.0      # 25 MHz SysTick, 1 instruction per ns
    assert 10 < count["instructions_per_step"] < 1e6
    print(f"\n{c.name}_step: stack {size_report.stack} B static (own code), {stack['stack']} B measured; "
          f"{count['instructions_per_step']:.0f} instructions per step")


def test_fault_is_reported(controller, tmp_path):
    """With the FPU left disabled the first float instruction faults: the run
    must end with a clear error, not hang."""
    c = controller
    elf = M4.build_firmware(c.folder, tmp_path, 10, c.x0, c.y_r, enable_fpu=False)
    with pytest.raises(toolchain.ToolError, match=r"CFGEN FAULT ipsr=00000003 .*cfsr=00080000"):
        M4.run(elf, timeout=20)


@pytest.mark.slow
def test_qemu_run_matches_double_reference(controller, tmp_path):
    """The emulated float run against cfgen's double-precision reference, same loop (RK4 plant with
    4 sub-steps, u held), 20 s at 1 ms.

    Tolerance: 1e-3 of each signal's range (max |.|, at least 1), the float tolerance of
    `cfgen verify`'s closed loop. Float rounding (6e-8) enters at each sample and the stable
    loop keeps its effect bounded; measured on the host float build against the reference:
    about 6e-6 of the range."""
    c = controller
    elf = M4.build_firmware(c.folder, tmp_path / "fw", STEPS, c.x0, c.y_r)
    out, seconds = M4.run(elf, timeout=120)
    q = trace.parse(out)
    spec = shipped.spec_of(shipped.SHIPPED[c.name])
    ref = simulate_sampled(spec.with_codegen(real="double"), STEPS * spec.codegen.dt, substeps=4)
    assert not ref.diverged and len(q.k) == STEPS
    worst = q.deviation(ref.x[:STEPS], ref.u[:STEPS])
    print(f"\nQEMU {STEPS} steps in {seconds:.2f} s; largest deviation from the double reference "
          f"{worst:.2g} of range")
    assert worst < 1e-3


@pytest.mark.slow
def test_exact_reference_design_on_qemu(tmp_path):
    """A [design] reference = "exact" firmware (step takes r = (y_r, y_r')) in the emulator: it
    runs the same loop as the double reference, to the float tolerance of the test above."""
    d = shipped.spec_of(shipped.SHIPPED["paper_float"]).to_dict()
    d["name"], d["design"] = "pexact", {"compensation": "none", "reference": "exact"}
    d["initial"].pop("z"), d["initial"].pop("phi")
    spec = specmod.from_dict(d)
    folder = tmp_path / "pexact"
    generate.build(spec, folder)
    with pytest.raises(ValueError, match="y_r, dy_r"):
        M4.build_firmware(folder, tmp_path / "bad", 10, (0.0, 0.0), "sinf(t)")
    elf = M4.build_firmware(folder, tmp_path / "fw", 5000, (0.0, 0.0), ("sinf(t)", "cosf(t)"))
    q = trace.parse(M4.run(elf, timeout=120)[0])
    ref = simulate_sampled(spec.with_codegen(real="double"), 5000 * spec.codegen.dt, substeps=4)
    assert not ref.diverged and len(q.k) == 5000
    assert q.deviation(ref.x[:5000], ref.u[:5000]) < 1e-3


@pytest.mark.slow
@pytest.mark.parametrize("target", registry.names())
@pytest.mark.parametrize("order", [2, 3, 5])
def test_float_builds_use_no_double_precision(order, target, tmp_path):
    """What `cfgen build --real float --target T` checks, for every target and the family's orders 2, 3, 5."""
    sp = family.spec(order).with_codegen(real="float")
    gen, _ = generate.build(sp, tmp_path / sp.name, target=target)
    r = gen.sizes
    assert r.real == "float" and r.flash > 0 and r.stack > 0 and r.stack_bounded
    assert sizes.double_precision_symbols(r.undefined) == [], r.undefined
    assert sizes.double_precision_symbols(r.plant_undefined) == [], r.plant_undefined
    assert f"| {r.flash} B |" in (tmp_path / sp.name / "README.md").read_text()


# A new target is one new module of cfgen/targets/ holding a TARGET record. This one (a
# Cortex-M7 with the double-precision FPv5-D16, emulated by QEMU's mps2-an500) is written into
# a folder added to the package's path, as if it were cfgen/targets/cortex_m7.py.
CORTEX_M7 = '''\
"""Cortex-M7: hard float, FPv5-D16 (single and double precision), emulated by QEMU's mps2-an500."""
from cfgen.targets.base import Target

TARGET = Target(name="cortex-m7", title="Cortex-M7",
                cpu_flags=("-mcpu=cortex-m7", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv5-d16"),
                qemu_machine="mps2-an500")
'''


@pytest.fixture
def cortex_m7(tmp_path, monkeypatch):
    extra = tmp_path / "more_targets"
    extra.mkdir()
    (extra / "cortex_m7.py").write_text(CORTEX_M7)
    monkeypatch.setattr(targets, "__path__", [*targets.__path__, str(extra)])
    registry.reset()
    yield registry.get("cortex-m7")
    sys.modules.pop("cfgen.targets.cortex_m7", None)
    registry.reset()


@pytest.mark.slow
def test_a_new_target_is_one_file(cortex_m7, tmp_path, capsys):
    """The toy Cortex-M7: found by the registry, accepted by `cfgen build --target`, measured and
    reported under its own name and flags, its image built for FPv5 (the M4F's is not), and its
    closed loop run in QEMU (mps2-an500) agrees with the M4F's."""
    assert registry.names() == ("cortex-m4", "cortex-m7")
    out = tmp_path / "order2"
    assert cli.main(["build", "--order", "2", "--real", "float", "--target", "cortex-m7", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "order2 for cortex-m7 (float):" in printed and "double-precision symbols: none" in printed
    readme = (out / "README.md").read_text()
    assert ("Cortex-M7, compiled by `arm-none-eabi-gcc" in readme
            and "(`arm-none-eabi-gcc -mcpu=cortex-m7 -mthumb -mfloat-abi=hard -mfpu=fpv5-d16 -O2`)" in readme
            and "`cfgen build --target cortex-m7` measures yours" in readme)
    spec = family.spec(2)
    r = ("sinf(t)", "cosf(t)")  # the family's reference = "exact": r = (y_r, y_r')
    elfs = [t.build_firmware(out, tmp_path / f"fw_{t.name}", 500, spec.initial.x, r) for t in (cortex_m7, M4)]
    readelf = M4.tool("readelf")
    fp_arch = [re.search(r"Tag_FP_arch: (.*)", toolchain.run([readelf, "-A", str(e)])).group(1) for e in elfs]
    assert fp_arch[0].startswith("FPv5") and not fp_arch[1].startswith("FPv5"), fp_arch
    runs = [trace.parse(t.run(e, timeout=30)[0]) for t, e in zip((cortex_m7, M4), elfs, strict=True)]
    m7, m4 = runs
    assert len(m7.k) == 500 and m7.failures == 0
    assert m7.deviation(m4.x, m4.u) <= 1024 * float(np.finfo(np.float32).eps)
