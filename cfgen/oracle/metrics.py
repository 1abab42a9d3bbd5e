"""Numbers that summarize one closed-loop run, for the metrics file and the printed table.

All from a `simulation.Trajectory` and its spec:

    peak_abs_error, rms_error                    |y - y_r| over the whole run
    peak_abs_error_2nd_half, rms_error_2nd_half  the same on t >= duration/2 (after start-up)
    peak_abs_u                                   max |u|
    peak_abs_y_r                                 max |y_r| (the reference's amplitude)
    peak_filter_error                            per filter i = 1..n: max |z_{i,1} - v_i| (filter output
                                                 vs input); None for filter 1 with reference = exact,
                                                 which does not exist (the list is still indexed by i)
    final_theta                                  per i: theta_i at the end of the run (|theta_i|, the
                                                 Euclidean norm, for a weight vector: network = "weights")
    peak_abs_x                                   per i: max |x_i|; largest_abs_x = their max
    diverged, message, t_end                     whether the run diverged, why, and where it ended
    refused_samples, saturated_samples           samples the runtime guard refused (status &
                                                 ERR_MASK) and samples whose u the actuator
                                                 limits clamped (SATURATED); None (JSON null,
                                                 "-") for a continuous run, which has no guard

A sampled run is diverged when it stopped early (non-finite, |x| or the controller state beyond
the limits of `simulation`) or when the controller refused any sample.

A value that cannot be computed (a second half the run never reached) is None (JSON null).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from cfgen.oracle import twins
from cfgen.oracle.trajectory import Trajectory
from cfgen.plan import plan
from cfgen.plan.layout import StateLayout
from cfgen.spec.schema import Spec

FIELDS = ("diverged", "message", "t_end", "refused_samples", "saturated_samples", "peak_abs_error", "rms_error",
          "peak_abs_error_2nd_half", "rms_error_2nd_half", "peak_abs_u", "peak_abs_y_r", "peak_filter_error",
          "final_theta", "peak_abs_x", "largest_abs_x")


def filter_inputs(spec: Spec, traj: Trajectory) -> np.ndarray:
    """v_i along the run, shape (K, n): the input of command filter i (v_1 = y_r, v_i = alpha_{i-1})."""
    ref = twins.of(spec)
    def r(y: float, t: float):  # the run's own y_r (and, with reference = exact, y_r'(t))
        return np.array([y, ref.reference_input(t)[1]]) if ref.exact else y

    with np.errstate(all="ignore"):
        return np.array([ref.signals(s, x, r(y, t))["v"]
                         for s, x, y, t in zip(traj.state, traj.x, traj.y_r, traj.t, strict=True)])


def _num(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def _peak(a: np.ndarray) -> float | None:
    return _num(float(np.max(np.abs(a)))) if a.size else None


def _rms(a: np.ndarray) -> float | None:
    return _num(float(np.sqrt(np.mean(a * a)))) if a.size else None


def compute(spec: Spec, traj: Trajectory, duration: float, v: np.ndarray | None = None) -> dict[str, Any]:
    """The metrics of one run of `duration` seconds (v: filter_inputs, computed if not given)."""
    n = spec.n
    if v is None:
        v = filter_inputs(spec, traj)
    err = traj.y - traj.y_r
    late = traj.t >= duration / 2
    lay = plan.layout_of(spec)
    theta = estimates(lay, traj.state[-1]) if len(traj.t) else np.full(n, np.nan)
    with np.errstate(all="ignore"):
        peak_x = [_peak(traj.x[:, i]) for i in range(n)]
        out = {
            "diverged": bool(traj.diverged),
            "message": traj.message,
            "t_end": float(traj.t[-1]) if len(traj.t) else 0.0,
            "refused_samples": traj.refused,
            "saturated_samples": traj.saturated,
            "peak_abs_error": _peak(err),
            "rms_error": _rms(err),
            "peak_abs_error_2nd_half": _peak(err[late]),
            "rms_error_2nd_half": _rms(err[late]),
            "peak_abs_u": _peak(traj.u),
            "peak_abs_y_r": _peak(traj.y_r),
            "peak_filter_error": _filter_errors(lay, traj.state, v),
            "final_theta": [_num(float(t)) for t in theta],
            "peak_abs_x": peak_x,
            "largest_abs_x": None if None in peak_x else max(v for v in peak_x if v is not None),
        }
    return out


def filter_rows(lay: StateLayout) -> list[tuple[int, int]]:
    """(filter number i, 1-based, and its row in the z block) of each command filter the layout has:
    1..n, or 2..n with reference = exact (row r is filter r + 2), none for reference = exact, n = 1."""
    if "z" not in [b.name for b in lay.blocks]:
        return []
    b = lay.block("z")
    return [(r + b.first, r) for r in range(b.rows(lay.n))]


def _filter_errors(lay: StateLayout, state: np.ndarray, v: np.ndarray) -> list[float | None]:
    """max |z_{i,1} - v_i| per filter number i = 1..n (None for a filter the design does not have);
    v: the filter inputs, one column per z row (filter_inputs)."""
    out: list[float | None] = [None] * lay.n
    for i, r in filter_rows(lay):
        out[i - 1] = _peak(state[:, lay.index("z", r, 0)] - v[:, r])
    return out


def estimates(lay: StateLayout, state: np.ndarray) -> np.ndarray:
    """theta_i per i of a state (..., size), shape (..., n): the estimate, or |theta_i| (the
    Euclidean norm) for a weight vector (network = "weights")."""
    cols = lay.block("theta").cols
    theta = np.asarray(state, dtype=float)[..., lay.slice("theta")]
    return theta if not cols else np.linalg.norm(theta.reshape(*theta.shape[:-1], lay.n, cols), axis=-1)


def _cell(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def rows(m: dict[str, Any]) -> list[tuple[str, str]]:
    """(label, formatted value) pairs, list-valued metrics one row per index."""
    out = [("diverged", _cell(m["diverged"])), ("t_end", _cell(m["t_end"]))]
    for key in FIELDS[3:]:
        v = m[key]
        if isinstance(v, list):
            out += [(f"{key}[{i + 1}]", _cell(e)) for i, e in enumerate(v)]
        else:
            out.append((key, _cell(v)))
    return out


def table(columns: list[tuple[str, dict[str, Any]]]) -> str:
    """Metrics of several runs side by side: columns of (label, metrics)."""
    cols = [(label, dict(rows(m))) for label, m in columns]
    names = [name for name, _ in rows(columns[0][1])]
    for _, r in cols[1:]:
        names += [k for k in r if k not in names]
    w0 = max(len(s) for s in names + ["metric"])
    widths = [max(len(label), *(len(r.get(k, "-")) for k in names)) for label, r in cols]
    lines = ["  ".join([f"{'metric':<{w0}}", *(f"{label:>{w}}" for (label, _), w in zip(cols, widths, strict=True))])]
    for k in names:
        cells = (f"{r.get(k, '-'):>{w}}" for (_, r), w in zip(cols, widths, strict=True))
        lines.append("  ".join([f"{k:<{w0}}", *cells]))
    return "\n".join(lines)
