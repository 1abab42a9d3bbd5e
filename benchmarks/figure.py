"""One figure of log-scale panels over the order n, for the benchmark scripts (matplotlib, Agg)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

Series = tuple[str, Sequence[float], Sequence[float]]  # label, x, y


def log_panels(panels: Sequence[tuple[str, Sequence[Series]]], title: str, dest: Path,
               shape: tuple[int, int], size: tuple[float, float]) -> None:
    """Panels (y label, series) on a rows x columns grid, log y, x = order n; written to dest as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    fig = Figure(figsize=size)
    for k, (label, series) in enumerate(panels):
        ax = fig.add_subplot(shape[0], shape[1], k + 1)
        for name, xs, ys in series:
            ax.plot(xs, ys, marker="o", ms=3, label=name)
        ax.set_yscale("log")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel("order n")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
    fig.axes[0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    dest.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(dest, dpi=110)
