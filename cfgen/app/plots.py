"""The five figures of a simulation, as PNG bytes (matplotlib, Agg; no display, no pyplot state).

    fig1_tracking.png      output y = x_1 and reference y_r, and the error y - y_r
    fig2_filters.png       each command filter's output z_{i,1} and its input v_i: filters 1..n,
                           or 2..n with reference = exact (none for n = 1: the figure says so)
    fig3_control.png       the control signal u
    fig4_compensation.png  the compensation signals: phi_1..phi_{n+1} (eq. 23), xi_1..xi_n
                           (compensation = standard), or a note that there are none
    fig5_estimates.png     the adaptive estimates theta_i (the paper: neural-network norms)

These match the paper's Figures 1-5. Several runs (a comparison, or the C controller next to
the reference) are overlaid: one colour per run, the sampled C loop dashed; runs of different
designs share a figure (a run without a signal says so in the legend). `render` makes every
figure in memory, so a figure that fails leaves nothing half-written (the caller writes them,
cfgen.core.output). The bytes hold no timestamp or version: the same runs give the same bytes.

User text (titles, run labels: `--set` text; units) is escaped for matplotlib's mathtext
(`tex`), and every text that holds some also holds math of cfgen's, so it is parsed as
mathtext, where the escaped text shows as written.

A run is any record with the fields of `Series` (simulate.Run is one): plots reads arrays and
labels only; which filters and estimates a state holds it takes from `metrics` (filter_rows,
estimates), so the figures and the metrics number them alike.
"""

from __future__ import annotations

import io
from collections.abc import Iterable
from typing import Protocol

import numpy as np
from matplotlib.figure import Figure

from cfgen.oracle import metrics
from cfgen.plan import plan
from cfgen.plan.layout import Block, StateLayout
from cfgen.spec.schema import Spec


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


def tex(text: str) -> str:
    """User text for a mathtext string: every "$" escaped (shown as "$" outside cfgen's math)."""
    return str(text).replace("$", r"\$")


def _unit(units, i: int) -> str:
    return f" [{tex(units[i])}]" if units is not None and units[i] else ""


def _state_label(spec, i: int, symbol: str) -> str:
    """An axis label: cfgen's math symbol, then the unit of x_i."""
    return f"{symbol}{_unit(spec.plant.units, i)}"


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


def _png(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, metadata={"Software": None})
    return buf.getvalue()


def _absent(ax, run: Series, style: _Style, what: str) -> None:
    """A legend entry saying the run has no such signal (its design's)."""
    ax.plot([], [], label=f"{what} ({tex(run.label)})", **style(run))


def _empty(ax, runs: list[Series], note: str) -> None:
    """An axis with nothing to plot: the note in its middle, over the runs' time span."""
    ax.text(0.5, 0.5, note, transform=ax.transAxes, ha="center", va="center", fontsize=10)
    ax.set_xlim(0.0, max((float(r.traj.t[-1]) for r in runs if len(r.traj.t)), default=0.0) or 1.0)


def lay(run: Series) -> StateLayout:
    """The state layout of a run's spec (its design's)."""
    return plan.layout_of(run.spec)


def _one_reference(runs: list[Series]) -> bool:
    return len({r.spec.y_r.text for r in runs}) == 1


def tracking(runs: list[Series], title: str) -> Figure:
    spec0 = runs[0].spec
    fig, (ax, ax_err) = _figure(2, f"{tex(title)}: output $y$ and reference $y_r$")
    style = _Style(runs)
    one = _one_reference(runs)
    for j, r in enumerate(runs):
        ax.plot(r.traj.t, r.traj.y, label=f"$y$ ({tex(r.label)})", **style(r))
        if j == 0 or not one:
            ax.plot(r.traj.t, r.traj.y_r, color="black" if one else style(r)["color"], linestyle=":",
                    linewidth=1.5, label="$y_r$" if one else f"$y_r$ ({tex(r.label)})")
        ax_err.plot(r.traj.t, r.traj.y - r.traj.y_r, label=f"$y - y_r$ ({tex(r.label)})", **style(r))
    ax.set_ylabel(_state_label(spec0, 0, "$y$"))
    ax_err.set_ylabel(_state_label(spec0, 0, "$y - y_r$"))
    return fig


def filters(runs: list[Series], title: str) -> Figure:
    """Each command filter any run has, by its number i (filter 1 is absent with reference = exact)."""
    spec0 = runs[0].spec
    rows = [dict(metrics.filter_rows(lay(r))) for r in runs]  # filter number -> its row, per run
    numbers = sorted({i for have in rows for i in have})
    if not numbers:
        fig, (ax,) = _figure(1, f"{tex(title)}: no command filters $z_{{i,1}}$")
        _empty(ax, runs, "reference = exact with n = 1: $y_r$ and $\\dot{y}_r$ are used directly")
        return fig
    fig, axes = _figure(len(numbers), f"{tex(title)}: command filters, output $z_{{i,1}}$ and input $v_i$")
    style = _Style(runs)
    for ax, i in zip(axes, numbers, strict=True):
        source = "y_r" if i == 1 else rf"\alpha_{{{i - 1}}}"
        for r, have in zip(runs, rows, strict=True):
            if i not in have:
                _absent(ax, r, style, f"no filter {i}: $y_r$, $\\dot{{y}}_r$ used directly")
                continue
            st, k = style(r), lay(r).index("z", have[i], 0)
            ax.plot(r.traj.t, r.traj.state[:, k], label=f"$z_{{{i},1}}$ ({tex(r.label)})", **st)
            ax.plot(r.traj.t, r.v[:, have[i]], color=st["color"], linestyle=":", linewidth=1.5, alpha=0.8,
                    label=f"$v_{{{i}}} = {source}$ ({tex(r.label)})")
        ax.set_ylabel(_state_label(spec0, i - 1, f"$z_{{{i},1}}$, $v_{{{i}}}$"))
    return fig


def control(runs: list[Series], title: str) -> Figure:
    spec0 = runs[0].spec
    fig, (ax,) = _figure(1, f"{tex(title)}: control signal $u$")
    style = _Style(runs)
    for r in runs:
        ax.plot(r.traj.t, r.traj.u, label=f"$u$ ({tex(r.label)})", **style(r))
    unit = spec0.plant.input_unit
    ax.set_ylabel(f"$u$ [{tex(unit)}]" if unit else "$u$")
    return fig


_GREEK = ("phi", "xi")  # compensation blocks written as a TeX symbol; any other block by its name


def compensation_block(layout: StateLayout) -> Block | None:
    """The block of compensation signals: phi (eq. 23) or xi (standard), None without (compensation = none).
    Every vector block that is neither the filters nor the estimates is taken as compensation."""
    rest = [b for b in layout.blocks if b.name not in ("z", "theta") and not b.cols]
    return rest[0] if rest else None


def _symbol(b: Block, i: int | str) -> str:
    """phi_i as mathtext: $\\phi_{i}$ (another block name as text, then its index)."""
    return rf"$\{b.name}_{{{i}}}$" if b.name in _GREEK else f"{tex(b.name)}$_{{{i}}}$"


def compensation(runs: list[Series], title: str) -> Figure:
    """The compensation signals of every run, row i holding signal i of each; a note when there are none."""
    spec0, n = runs[0].spec, runs[0].spec.n
    blocks = [compensation_block(lay(r)) for r in runs]
    present = [b for b in blocks if b is not None]
    if not present:
        fig, (ax,) = _figure(1, rf"{tex(title)}: no compensation signals $\phi_i$, $\xi_i$")
        _empty(ax, runs, r"compensation = none: $S_i = x_i - x_i^c$, nothing to compensate")
        return fig
    kinds = list({b.name: b for b in present}.values())  # one of each block, in order
    fig, axes = _figure(max(b.rows(n) for b in present),
                        f"{tex(title)}: compensation signals " + ", ".join(_symbol(b, "i") for b in kinds))
    style = _Style(runs)
    for r, b in zip(runs, blocks, strict=True):
        if b is None:
            _absent(axes[0], r, style, r"no compensation: $S_i = x_i - x_i^c$")
            continue
        for row in range(b.rows(n)):
            axes[row].plot(r.traj.t, r.traj.state[:, lay(r).index(b.name, row)],
                           label=f"{_symbol(b, row + 1)} ({tex(r.label)})", **style(r))
    for row, ax in enumerate(axes):
        symbols = ", ".join(dict.fromkeys(_symbol(b, row + 1) for b in present if row < b.rows(n)))
        ax.set_ylabel(symbols + (_unit(spec0.plant.units, row) if row < n else ""))
    return fig


def estimates(runs: list[Series], title: str) -> Figure:
    n = runs[0].spec.n
    fig, axes = _figure(n, rf"{tex(title)}: adaptive estimates $\theta_i$ (the paper: neural-network norms)")
    style = _Style(runs)
    for r in runs:
        theta = metrics.estimates(lay(r), r.traj.state)  # |theta_i| for a weight vector
        for i, ax in enumerate(axes):
            ax.plot(r.traj.t, theta[:, i], label=rf"$\theta_{{{i + 1}}}$ ({tex(r.label)})", **style(r))
    for i, ax in enumerate(axes):
        ax.set_ylabel(rf"$\theta_{{{i + 1}}}$")
    return fig


def figures(runs: Iterable[Series], title: str) -> list[Figure]:
    """The five figures of `runs` (same plant order), in FILES order, with their legends, not yet drawn."""
    runs = list(runs)
    if len({r.spec.n for r in runs}) != 1:
        raise ValueError("runs of different plant orders cannot share a figure")
    with np.errstate(all="ignore"):
        figs = [make(runs, title) for make in (tracking, filters, control, compensation, estimates)]
    for fig in figs:
        for ax in fig.axes:
            _legend(ax)
    return figs


def render(runs: Iterable[Series], title: str) -> dict[str, bytes]:
    """All five figures of `runs` as PNG bytes, by file name (FILES order); nothing is written."""
    with np.errstate(all="ignore"):
        return {name: _png(fig) for name, fig in zip(FILES, figures(runs, title), strict=True)}
