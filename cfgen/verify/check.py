"""`cfgen check`: what to know about a spec before a controller built from it is flashed.

One report, five parts:
  1. structure: the strict-feedback checks of `model.build` (a failure is a user error);
  2. sample time: the spec's dt against the stability limit of its integrator on the linear
     blocks (`discretize.stability_limit`);
  3. the continuous closed loop (plant and controller, u = alpha_n) linearized at the spec's
     initial state, y_r held at y_r(0), the adaptive estimates theta frozen at their initial
     values: the Jacobian over w = [x; z; phi] (4n+1 variables) of [x'; z'; phi'], by CasADi
     from the same SX functions the C is generated from, and its eigenvalues. One with a
     positive real part means the loop leaves that state: the design (or its tuning) is
     locally unstable there, whatever the adaptation does later;
  4. the same for the sampled-data loop: one sample of the controller's step (the spec's dt
     and integrator, as generated) and of the plant (RK4, u held), linearized the same way;
     stable when every eigenvalue is inside the unit circle. This also sees what the limit of
     part 2 does not: the feedback through alpha_{i-1} into filter i, held over the sample.
     The sample-time line of part 2 says ok only when this loop is stable too;
  5. a simulation of the sampled-data loop and its metrics (`metrics`), judged by `Thresholds`:
     the peak tracking error on its second half against a fraction of the reference's amplitude
     (half its peak-to-peak), the share of saturated samples, the peak |u| and each peak |x_i|
     against plausible bounds. Its window (`window`, unless given) is 2 x the larger of y_r's
     period and the settling time of the loop's slowest mode (SETTLE time constants, from the
     eigenvalues of part 3), at least CHECK_WINDOW = 5 s and at most MAX_WINDOW_SAMPLES samples:
     the first half sees the start-up settle, the second a whole period of y_r.

Before 3 and 4, each g_i is evaluated at the initial state: one that is not finite or below the
guard's g_floor there is named (the laws divide by g_i, the linearization is not defined).

The verdict is OK when every part passes; UNSTABLE when a linearized loop is unstable, else
WARNING (dt beyond the limit, a marginal loop, a vanishing g_i, divergence or a refused sample,
a large tracking error, many saturated samples, an implausible u or x), each with its reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from cfgen.codegen import discretize
from cfgen.design import controller, designs
from cfgen.numerics import integrators
from cfgen.oracle import metrics, twins
from cfgen.oracle.simulation import simulate_sampled
from cfgen.spec.schema import Spec

MARGIN = 1e-9  # within MARGIN * max(1, |eigenvalue|) of the stability boundary counts as marginal
SHOWN = 8  # eigenvalues listed in the report (the least stable)
SUBSTEPS = 10  # RK4 sub-steps of the plant over one sample, as in simulation.simulate_sampled
MAX_ERROR_FRACTION = 0.2  # default: peak |y - y_r| on the 2nd half above 0.2 x the amplitude of y_r warns
MAX_SATURATED_FRACTION = 0.1  # default: more than 10 % of the samples with u clamped warns
MAX_U = 1e4  # default bound on a plausible |u| (or less, see Thresholds.u_bound)
MAX_X = 1e4  # default bound on a plausible |x_i|


@dataclass(frozen=True)
class Thresholds:
    """When the simulation of `check` warns (docs/tuning.md, "What the verdicts mean").

    - error: peak |y - y_r| on t >= T/2 above `error_fraction` x the amplitude of y_r, half its
      peak-to-peak over the run (1 in its place when y_r is constant: the offset of 10 + 2 sin(t)
      is not amplitude);
    - saturation: u clamped to the actuator limits on more than `saturated_fraction` of the samples;
    - u: peak |u| above `u_max`, by default the least of 1e4, the spec's [guard] u_abs_max and
      10 x the largest finite actuator limit;
    - x: some peak |x_i| above `x_max` (default 1e4; the [guard] x limits refuse a sample, which
      is a divergence already).
    """

    error_fraction: float = MAX_ERROR_FRACTION
    u_max: float | None = None  # None: the default above
    x_max: float = MAX_X
    saturated_fraction: float = MAX_SATURATED_FRACTION

    def u_bound(self, spec: Spec) -> float:
        if self.u_max is not None:
            return float(self.u_max)
        act = [abs(v) for v in (spec.actuator.u_min, spec.actuator.u_max) if math.isfinite(v)]
        return min(MAX_U, float(spec.guard.u_abs_max), *(10.0 * max(act),) if act else ())


@dataclass(frozen=True)
class Linearization:
    """The loop linearized at the initial state: continuous (x' = A x) or sampled (x_{k+1} = A x_k)."""

    variables: tuple[str, ...]  # names of w = [x; z; phi]
    A: np.ndarray
    eigenvalues: np.ndarray  # least stable first
    sampled: bool = False

    def _distance(self, lam: complex) -> float:
        """Signed distance from the stability boundary, positive outside (unstable)."""
        return _mag(lam) - 1.0 if self.sampled else lam.real

    @property
    def worst(self) -> complex:
        return complex(self.eigenvalues[0])

    @property
    def stable(self) -> bool:
        lam = self.worst
        return self._distance(lam) < -MARGIN * max(1.0, _mag(lam))

    @property
    def unstable(self) -> bool:
        lam = self.worst
        return not self._distance(lam) <= MARGIN * max(1.0, _mag(lam))  # NaN counts as unstable

    def describe(self) -> str:
        lam = self.worst
        if self.sampled:
            return f"spectral radius {_mag(lam):.6g} (eigenvalue {_fmt(lam)})"
        return f"rightmost eigenvalue {_fmt(lam)}"


def _mag(lam: complex) -> float:
    """|lam| without OverflowError (abs() of a complex raises near 1e308; hypot gives inf)."""
    return math.hypot(lam.real, lam.imag)


def _fmt(lam: complex) -> str:
    if abs(lam.imag) < 1e-12 * max(1.0, _mag(lam)):
        return f"{lam.real:.4g}"
    return f"{lam.real:.4g}{lam.imag:+.4g}j"


def _linearization(spec: Spec, ctrl: controller.Controller, sampled: bool) -> Linearization:
    lay = ctrl.layout
    m = lay.offset("theta")  # every state but the estimates (filters, phi or xi), theta frozen
    # 2-D slices below: CasADi slices a 1-by-1 SX (order 1, nothing but theta) as s[:0] into a 1-by-0 row
    s, x = ctrl.state, ctrl.x
    yr0 = ctrl.reference_input(0.0)  # y_r(0), or (y_r(0), y_r'(0)) with reference = exact
    if not sampled:  # [x'; z'; phi'] with u = alpha_n, theta held
        out = ca.vertcat(ctrl.plant(x, ctrl.output(s, x, yr0)), ctrl.derivative(s, x, yr0)[:m, :])
    else:  # one sample: the controller's step, the plant by RK4 with u held
        cg = spec.codegen
        u, s_next = discretize.step_function(ctrl, cg.dt, cg.integrator)(s, x, yr0)
        h, xk = cg.dt / SUBSTEPS, x
        for _ in range(SUBSTEPS):
            xk = integrators.explicit_rk(lambda c, q: ctrl.plant(q, u), xk, h, integrators.RK4)
        out = ca.vertcat(xk, s_next[:m, :])
    jac = ca.Function("loop_jacobian", [x, s], [ca.jacobian(out, ca.vertcat(x, s[:m, :]))])
    A = np.array(jac(np.array(spec.initial.x, dtype=float), np.array(lay.initial(spec), dtype=float)))
    eig = np.linalg.eigvals(A) if np.all(np.isfinite(A)) else np.array([complex(math.nan)])
    key = np.abs(eig) if sampled else eig.real
    eig = eig[np.lexsort((-eig.imag, -key))]
    names = list(spec.plant.states) + lay.labels(compact=True)[:m]
    return Linearization(tuple(names), A, eig, sampled)


def linearize(spec: Spec, ctrl: controller.Controller | None = None) -> Linearization:
    """The continuous-time loop linearized at the spec's initial state, theta frozen."""
    return _linearization(spec, ctrl or designs.build_controller(spec), sampled=False)


def linearize_sampled(spec: Spec, ctrl: controller.Controller | None = None) -> Linearization:
    """The sampled-data loop (the spec's dt and integrator) linearized at the initial state, theta frozen."""
    return _linearization(spec, ctrl or designs.build_controller(spec), sampled=True)


# -- the simulation window (of check, and of verify's closed loop) ---------------------------

CHECK_WINDOW = 5.0  # seconds: the shortest simulation of check
SETTLE = 5.0  # time constants of the slowest mode: e^-5 (0.7 %) of a start-up transient is left
MAX_WINDOW_SAMPLES = 50_000  # a derived window is capped at this many samples (the run's work)
PEAK_FLOOR = 0.1  # a spectral peak below this fraction of the largest one does not set the period


@dataclass(frozen=True)
class Window:
    """How long a run is, and why (said in the output)."""

    duration: float
    why: str

    def text(self) -> str:
        return f"{self.duration:.4g} s ({self.why})"


def reference_period(spec: Spec, horizon: float) -> tuple[float | None, str]:
    """The period of y_r's slowest component, from the spectrum of y_r sampled at dt on [0, horizon)
    (Hann window, the lowest-frequency peak above PEAK_FLOOR of the largest, refined by a parabola on
    the log magnitude), with a word on it: (None, why) when y_r is constant or not finite, and
    (inf, why) when that peak is slower than horizon / 4 (a non-periodic y_r, a ramp or a transient,
    looks so too)."""
    dt = spec.codegen.dt
    k = max(8, int(horizon / dt))
    with np.errstate(all="ignore"):
        y = twins.of(spec).reference_array(np.arange(k) * dt)
    if not np.all(np.isfinite(y)):
        return None, "y_r is not finite on the horizon"
    y = y - np.mean(y)
    if np.ptp(y) <= 1e-12 * max(1.0, float(np.max(np.abs(y)))):
        return None, "y_r is constant"
    mag = np.abs(np.fft.rfft(y * np.hanning(k)))
    mag[0] = 0.0
    inner = mag[1:-1]
    peaks = np.flatnonzero((inner > mag[:-2]) & (inner >= mag[2:]) & (inner >= PEAK_FLOOR * mag.max())) + 1
    if not peaks.size:
        return math.inf, f"y_r has no spectral peak up to {horizon / 4:.4g} s"
    b = int(peaks[0])
    lo, mid, hi = np.log(mag[b - 1:b + 2] + 1e-300)
    curve = lo - 2.0 * mid + hi
    shift = 0.5 * (lo - hi) / curve if curve < 0 else 0.0
    period = k * dt / (b + shift)
    if period > horizon / 4:
        return math.inf, f"y_r varies more slowly than a period of {horizon / 4:.4g} s"
    return period, f"y_r's period {period:.4g} s"


def settling_time(lin: Linearization) -> float | None:
    """SETTLE time constants of the slowest decaying mode of the linearized continuous loop (None
    when no mode decays: the loop is unstable or marginal everywhere)."""
    rates = [-complex(e).real for e in lin.eigenvalues if complex(e).real < -MARGIN]
    return SETTLE / min(rates) if rates else None


def window(spec: Spec, default: float, lin: Linearization) -> Window:
    """The run that sees the loop settle and then one whole period of y_r: 2 x the larger of y_r's
    period and `settling_time`, at least `default`, at most MAX_WINDOW_SAMPLES samples."""
    cap = MAX_WINDOW_SAMPLES * spec.codegen.dt
    period, said = reference_period(spec, 2.0 * cap)
    settle = settling_time(lin)
    parts = [said, f"the slowest loop mode's settling time {settle:.4g} s" if settle is not None
             else "no decaying loop mode"]
    need = 2.0 * max(period or 0.0, settle or 0.0)
    if need <= default:
        return Window(default, f"the default; {', '.join(parts)}")
    if cap <= default:
        return Window(default, f"the default: 2 x the larger of y_r's period and the settling time is beyond "
                               f"{MAX_WINDOW_SAMPLES:,} samples; {', '.join(parts)}")
    if need > cap:
        return Window(cap, f"capped at {MAX_WINDOW_SAMPLES:,} samples; {', '.join(parts)}")
    return Window(need, f"2 x the larger of {' and '.join(parts)}")


VERIFY_WINDOW = 20.0  # seconds: the shortest closed loop of verify, robust and tune


def closed_loop_window(spec: Spec, duration: float | None):
    """The closed loop's duration of cfgen verify, robust and tune, and why: `duration` as given, else
    `window` (y_r's period and the loop's slowest mode) of at least VERIFY_WINDOW."""
    if duration is not None:
        return Window(float(duration), "as given")
    return window(spec, VERIFY_WINDOW, linearize(spec))


def duration_of(spec: Spec) -> tuple[float, str]:
    """A closed loop's duration when none is given, and why, as cfgen robust and tune run a plant: cfgen
    verify's window (2 x the larger of y_r's period and the loop's slowest settling time, at least 20 s),
    so a slow reference is scored over whole periods."""
    w = closed_loop_window(spec, None)
    return float(w.duration), w.text()


@dataclass
class CheckReport:
    spec: Spec
    limit: discretize.Limit
    linear: Linearization
    sampled: Linearization
    window: Window
    sim: dict[str, Any]
    problems: list[str] = field(default_factory=list)
    unstable: bool = False  # a linearized loop is unstable (else the problems are warnings)
    gains: list[str] = field(default_factory=list)  # g_i that vanish at the initial state

    @property
    def duration(self) -> float:
        return self.window.duration

    @property
    def ok(self) -> bool:
        return not self.problems

    @property
    def verdict(self) -> str:
        if self.ok:
            return "verdict: OK"
        return f"verdict: {'UNSTABLE' if self.unstable else 'WARNING'}: " + "; ".join(self.problems)

    def text(self) -> str:
        sp, lim = self.spec, self.limit
        cg = sp.codegen
        lines = [f"cfgen check '{sp.name}': order {sp.n}, dt = {cg.dt:g} s, {cg.integrator}",
                 "  structure: strict-feedback form, g_i not identically zero: ok"]
        if math.isinf(lim.dt_max):
            lines.append(f"  sample time: {cg.integrator} is unconditionally stable on the linear blocks: "
                         f"{self._sample_time_verdict()}")
        else:
            lines.append(f"  sample time: dt = {cg.dt:g} s, limit of {cg.integrator} on the linear blocks "
                         f"{lim.dt_max:.4g} s (set by the {lim.block}, eigenvalue {_fmt(lim.eigenvalue)}): "
                         f"{self._sample_time_verdict()}")
        for g in self.gains:
            lines.append(f"  gain: {g}")
        for lin, what in ((self.linear, "continuous loop"), (self.sampled, f"sampled loop at dt = {cg.dt:g} s")):
            if self.gains:
                lines.append(f"  {what} linearized at the initial state: not defined (a g_i vanishes there)")
                continue
            state = "stable" if lin.stable else ("UNSTABLE" if lin.unstable else "marginal")
            lines.append(f"  {what} linearized at the initial state (theta frozen, {len(lin.variables)} states): "
                         f"{state}, {lin.describe()}")
        shown = self.linear.eigenvalues[:SHOWN]
        hidden = len(self.linear.eigenvalues) - SHOWN
        more = f" (+{hidden} further left)" if hidden > 0 else ""
        lines.append("    continuous eigenvalues: " + ", ".join(_fmt(complex(e)) for e in shown) + more)
        lines.append(f"  simulation, {self.window.text()}, sampled loop (reference controller at dt): "
                     + (f"DIVERGED ({self.sim['message']})" if self.sim["diverged"] else "bounded"))
        lines += ["    " + row for row in metrics.table([("value", self.sim)]).splitlines()[1:]]
        lines.append(f"    amplitude of y_r (half its peak-to-peak): {self.sim['amplitude_y_r']:.4g}")
        lines.append(f"  {self.verdict}")
        return "\n".join(lines)

    def _sample_time_verdict(self) -> str:
        """ok only when dt is within the limit on the linear blocks and the sampled loop is stable."""
        if not self.limit.allows(self.spec.codegen.dt):
            return "BEYOND THE LIMIT"
        lin = self.sampled
        if self.gains or lin.stable:
            return "ok" if not self.gains else "ok on the linear blocks (the sampled loop is not defined)"
        kind = "UNSTABLE" if lin.unstable else "MARGINAL"
        cause = ("where the continuous loop is stable: dt is too large for this loop" if self.linear.stable
                 else "as the continuous loop is not stable: not the sample time alone")
        return f"{kind}: the sampled loop at this dt has {lin.describe()}, {cause}"


def _loop_problem(lin: Linearization, what: str) -> str | None:
    if lin.stable:
        return None
    kind = "unstable" if lin.unstable else "marginally stable"
    return f"the {what} linearized at the initial state is {kind} ({lin.describe()})"


def vanishing_gains(spec: Spec) -> list[str]:
    """Each g_i that is not finite or below the guard's g_floor at the initial state, by name."""
    states, x0 = list(spec.plant.states), [float(v) for v in spec.initial.x]
    point = ", ".join(f"{name} = {v:g}" for name, v in zip(states, x0, strict=True))
    out = []
    for i, g in enumerate(spec.plant.g):
        with np.errstate(all="ignore"):
            val = float(np.asarray(g.numpy(states)(*(np.float64(v) for v in x0)), dtype=float))
        if not math.isfinite(val) or abs(val) < spec.guard.g_floor:
            what = f"{val:g}" if not math.isfinite(val) else ("0" if val == 0 else f"{val:.3g}, below g_floor "
                                                                f"= {spec.guard.g_floor:g}")
            out.append(f"g_{i + 1} = {g.text} is {what} at the initial state ({point}): the control laws "
                       f"divide by g_{i + 1}")
    return out


def simulation_problems(spec: Spec, sim: dict[str, Any], thresholds: Thresholds) -> list[str]:
    """The warnings of the simulation's metrics (`metrics.compute`) against `thresholds`."""
    out = []
    if sim["diverged"]:
        out.append(f"the simulation diverged ({sim['message']})")
    amp = sim["amplitude_y_r"] or 1.0  # y_r constant (or not finite): 1
    err = sim["peak_abs_error_2nd_half"]
    limit = thresholds.error_fraction * amp
    if err is not None and err > limit:
        out.append(f"large tracking error: peak |y - y_r| = {err:.4g} on the second half, above "
                   f"{thresholds.error_fraction:g} x the amplitude of y_r (half its peak-to-peak) = {limit:.4g}")
    sat, samples = sim["saturated_samples"] or 0, sim["samples"]
    if sat > thresholds.saturated_fraction * samples:
        out.append(f"u saturated on {sat:,} of {samples:,} samples ({100 * sat / samples:.3g} %), above "
                   f"{100 * thresholds.saturated_fraction:g} %: the actuator limits shape the loop (no anti-windup)")
    u, u_lim = sim["peak_abs_u"], thresholds.u_bound(spec)
    if u is not None and u > u_lim:
        out.append(f"implausible u: peak |u| = {u:.4g} above {u_lim:.4g}")
    for name, x in zip(spec.plant.states, sim["peak_abs_x"], strict=True):
        if x is not None and x > thresholds.x_max:
            out.append(f"implausible x: peak |{name}| = {x:.4g} above {thresholds.x_max:.4g}")
    return out


def amplitude(spec: Spec, duration: float) -> float:
    """Half the peak-to-peak of y_r at the samples of a run of `duration` seconds (NaN if not finite)."""
    with np.errstate(all="ignore"):
        y = twins.of(spec).reference_array(np.arange(int(round(duration / spec.codegen.dt)) + 1)
                                                    * spec.codegen.dt)
    return 0.5 * float(np.ptp(y)) if np.all(np.isfinite(y)) else math.nan


def check(spec: Spec, duration: float | None = None, thresholds: Thresholds | None = None) -> CheckReport:
    """The whole report for `spec` (a structure error raises SpecError, as in `cfgen build`).

    The simulation is the sampled-data loop with the reference controller at the spec's dt and
    integrator (`simulation.simulate_sampled`): what the target will run, and a fixed amount of
    work even when the loop diverges. `duration` None: the `window` from y_r's period and the
    loop's slowest mode, at least CHECK_WINDOW.
    """
    thresholds = thresholds or Thresholds()
    ctrl = designs.build_controller(spec)
    limit = discretize.stability_limit(ctrl)
    gains = vanishing_gains(spec)
    lin, lin_s = linearize(spec, ctrl), linearize_sampled(spec, ctrl)
    win = window(spec, CHECK_WINDOW, lin) if duration is None else Window(float(duration), "as given")
    traj = simulate_sampled(spec, win.duration)
    sim = {**metrics.compute(spec, traj, win.duration), "samples": len(traj.t),
           "amplitude_y_r": amplitude(spec, win.duration)}
    problems = list(gains)
    if not gains:  # else the linearization is NaN: the gain is the reason
        problems += [p for p in (_loop_problem(lin, "continuous loop"), _loop_problem(lin_s, "sampled loop")) if p]
    unstable = not gains and (lin.unstable or lin_s.unstable)
    if not limit.allows(spec.codegen.dt):
        problems.append(f"dt = {spec.codegen.dt:g} s is beyond the {spec.codegen.integrator} limit "
                        f"{limit.dt_max:.4g} s on the linear blocks")
    problems += simulation_problems(spec, sim, thresholds)
    return CheckReport(spec, limit, lin, lin_s, win, sim, problems, unstable, gains)


def build_warning(spec: Spec, ctrl: controller.Controller | None = None) -> str | None:
    """For `cfgen build`: a one-line warning when a g_i vanishes at the initial state or the
    linearized loop is not stable, else None (`ctrl`: the spec's controller, when already built)."""
    gains = vanishing_gains(spec)
    if gains:
        return "; ".join(gains)
    return _loop_problem(linearize(spec, ctrl), "continuous loop")
