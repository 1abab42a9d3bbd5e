"""The five figures of a simulation, as PNG files (matplotlib, Agg; no display, no pyplot state).

    fig1_tracking.png      output y = x_1 and reference y_r, and the error y - y_r
    fig2_filters.png       each command filter's output z_{i,1} and its input v_i
    fig3_control.png       the control signal u
    fig4_compensation.png  the compensation signals phi_1..phi_{n+1}
    fig5_estimates.png     the adaptive estimates theta_i (the paper: neural-network norms)

These match the paper's Figures 1-5. Several runs (a comparison, or the C controller next to
the reference) are overlaid: one colour per run, the sampled C loop dashed. The files are
written without a timestamp or version, so the same runs give the same bytes.

A run is any record with the fields of `Series` (simulate.Run is one): plots reads arrays and
labels only, and imports nothing of the simulation.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Protocol

import numpy as np
from matplotlib.figure import Figure

from . import designs
from .layout import StateLayout
from .spec import Spec


class Signals(Protocol):
    """The sampled signals of one run (reference.Trajectory is one)."""

    @property
    def t(self) -> np.ndarray: ...     # (K,) seconds
    @property
    def y(self) -> np.ndarray: ...     # (K,) output x_1
    @property
    def y_r(self) -> np.ndarray: ...   # (K,) reference
    @property
    def u(self) -> np.ndarray: ...     # (K,) control
    @property
    def state(self) -> np.ndarray: ...  # (K, 4n+1) controller state


class Series(Protocol):
    """One run as the figures read it: its signals, filter inputs, labels and spec (names, units)."""

    @property
    def variant(self) -> str: ...      # runs of one variant share a colour
    @property
    def label(self) -> str: ...        # legend
    @property
    def sampled(self) -> bool: ...     # the sampled C loop: dashed
    @property
    def spec(self) -> Spec: ...
    @property
    def traj(self) -> Signals: ...
    @property
    def v(self) -> np.ndarray: ...     # (K, n) filter inputs

FILES = ("fig1_tracking.png", "fig2_filters.png", "fig3_control.png", "fig4_compensation.png",
         "fig5_estimates.png")
_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink",
            "tab:olive", "tab:cyan", "tab:gray")
DPI = 100


def _unit(units, i: int) -> str:
    return f" [{units[i]}]" if units is not None and units[i] else ""


def _state_label(spec, i: int, symbol: str | None = None) -> str:
    return f"{symbol or spec.plant.states[i]}{_unit(spec.plant.units, i)}"


class _Style:
    """Colour per spec variant (one variant: per run), dashed for the sampled C loop."""

    def __init__(self, runs: list[Series]):
        variants: list[str] = []
        for r in runs:
            if r.variant not in variants:
                variants.append(r.variant)
        self._colour = {v: _COLOURS[j % len(_COLOURS)] for j, v in enumerate(variants)}
        self._single = len(variants) == 1  # then the C run gets a colour of its own, to be seen

    def __call__(self, run: Series) -> dict:
        colour = _COLOURS[1] if self._single and run.sampled else self._colour[run.variant]
        return {"color": colour, "linestyle": "--" if run.sampled else "-", "linewidth": 1.2}


def _figure(rows: int, title: str) -> tuple[Figure, list]:
    fig = Figure(figsize=(8.0, 1.2 + 2.1 * rows), layout="constrained")
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0].tolist()
    fig.suptitle(title, fontsize=11)
    axes[-1].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return fig, axes


def _legend(ax) -> None:
    handles = ax.get_legend_handles_labels()[0]
    if len(handles) > 4:  # many runs: beside the axes, not over the curves
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    elif handles:
        ax.legend(loc="best", fontsize=8)


def _save(fig: Figure, path: Path) -> Path:
    for ax in fig.axes:
        _legend(ax)
    fig.savefig(path, dpi=DPI, metadata={"Software": None})
    return path


def lay(run: Series) -> StateLayout:
    """The state layout of a run's spec (its design's)."""
    return designs.layout(run.spec)


def _one_reference(runs: list[Series]) -> bool:
    return len({r.spec.y_r.text for r in runs}) == 1


def tracking(runs: list[Series], title: str, path: Path) -> Path:
    spec0 = runs[0].spec
    fig, (ax, ax_err) = _figure(2, f"{title}: output and reference")
    style = _Style(runs)
    one = _one_reference(runs)
    for j, r in enumerate(runs):
        ax.plot(r.traj.t, r.traj.y, label=f"$y$ ({r.label})", **style(r))
        if j == 0 or not one:
            ax.plot(r.traj.t, r.traj.y_r, color="black" if one else style(r)["color"], linestyle=":",
                    linewidth=1.5, label="$y_r$" if one else f"$y_r$ ({r.label})")
        ax_err.plot(r.traj.t, r.traj.y - r.traj.y_r, label=r.label, **style(r))
    ax.set_ylabel(_state_label(spec0, 0, "$y$"))
    ax_err.set_ylabel(_state_label(spec0, 0, "$y - y_r$"))
    return _save(fig, path)


def filters(runs: list[Series], title: str, path: Path) -> Path:
    spec0, n = runs[0].spec, runs[0].spec.n
    fig, axes = _figure(n, f"{title}: command filters, output $z_{{i,1}}$ and input $v_i$")
    style = _Style(runs)
    for i, ax in enumerate(axes):
        source = "y_r" if i == 0 else rf"\alpha_{{{i}}}"
        for r in runs:
            st = style(r)
            ax.plot(r.traj.t, r.traj.state[:, lay(r).index("z", i, 0)], label=f"$z_{{{i + 1},1}}$ ({r.label})", **st)
            ax.plot(r.traj.t, r.v[:, i], color=st["color"], linestyle=":", linewidth=1.5, alpha=0.8,
                    label=f"$v_{{{i + 1}}} = {source}$ ({r.label})")
        ax.set_ylabel(_state_label(spec0, i, f"filter {i + 1}"))
    return _save(fig, path)


def control(runs: list[Series], title: str, path: Path) -> Path:
    spec0 = runs[0].spec
    fig, (ax,) = _figure(1, f"{title}: control signal")
    style = _Style(runs)
    for r in runs:
        ax.plot(r.traj.t, r.traj.u, label=f"$u$ ({r.label})", **style(r))
    unit = spec0.plant.input_unit
    ax.set_ylabel(f"$u$ [{unit}]" if unit else "$u$")
    return _save(fig, path)


def compensation(runs: list[Series], title: str, path: Path) -> Path:
    spec0, n = runs[0].spec, runs[0].spec.n
    fig, axes = _figure(n + 1, f"{title}: compensation signals")
    style = _Style(runs)
    for i, ax in enumerate(axes):
        for r in runs:
            k = lay(r).index("phi", i)
            ax.plot(r.traj.t, r.traj.state[:, k], label=rf"$\phi_{{{i + 1}}}$ ({r.label})", **style(r))
        ax.set_ylabel(rf"$\phi_{{{i + 1}}}${_unit(spec0.plant.units, i) if i < n else ''}")
    return _save(fig, path)


def _estimate(r: Series, i: int) -> np.ndarray:
    """theta_i over the run: the estimate, or |theta_i| for a weight vector (network = "weights")."""
    lo = lay(r)
    cols = lo.block("theta").cols
    if not cols:
        return r.traj.state[:, lo.index("theta", i)]
    k = lo.index("theta", i, 0)
    return np.linalg.norm(r.traj.state[:, k:k + cols], axis=1)


def estimates(runs: list[Series], title: str, path: Path) -> Path:
    n = runs[0].spec.n
    fig, axes = _figure(n, rf"{title}: adaptive estimates $\theta_i$ (the paper: neural-network norms)")
    style = _Style(runs)
    for i, ax in enumerate(axes):
        for r in runs:
            ax.plot(r.traj.t, _estimate(r, i), label=rf"$\theta_{{{i + 1}}}$ ({r.label})", **style(r))
        ax.set_ylabel(rf"$\theta_{{{i + 1}}}$")
    return _save(fig, path)


def write(runs: Iterable[Series], out_dir: Path, title: str) -> list[Path]:
    """All five figures of `runs` (same plant order) into out_dir; returns the paths, in FILES order."""
    runs = list(runs)
    if len({r.spec.n for r in runs}) != 1:
        raise ValueError("runs of different plant orders cannot share a figure")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    makers = (tracking, filters, control, compensation, estimates)
    with np.errstate(all="ignore"):
        return [make(runs, title, out_dir / name) for make, name in zip(makers, FILES, strict=True)]
