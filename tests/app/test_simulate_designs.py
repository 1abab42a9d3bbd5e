"""`cfgen simulate` with figures for every design: the product of the [design] options
(compensation paper/standard/none x reference filter/exact x network norm/weights, docs/designs.md),
over 0.1 s each. A combination the spec refuses is refused with one line; every other one writes
the five figures and metrics whose filter numbers are the filters that exist."""

from __future__ import annotations

import copy
import itertools
import json

import pytest
from matplotlib.figure import Figure

from cfgen import family
from cfgen import spec as specmod
from cfgen.app import plots, simulate
from cfgen.core.errors import SpecError

PRODUCT = list(itertools.product(("paper", "standard", "none"), ("filter", "exact"), ("norm", "weights")))
IMPLEMENTED = {("paper", "filter", "norm"), ("paper", "filter", "weights"), ("standard", "filter", "norm"),
               ("standard", "exact", "norm"), ("none", "filter", "norm"), ("none", "exact", "norm"),
               ("paper", "exact", "norm")}  # docs/designs.md: weights with paper/filter only


def design_spec(base: dict, compensation: str, reference: str, network: str) -> specmod.Spec:
    d = copy.deepcopy(base)
    d["design"] = {"compensation": compensation, "reference": reference, "network": network}
    d.get("initial", {}).pop("theta", None)  # the default fits every network
    return specmod.from_dict(d, source="t.toml")


def ylabels(fig: Figure) -> list[str]:
    return [ax.get_ylabel() for ax in fig.axes]


def texts(fig: Figure) -> str:
    """Every text of a figure (title, axis labels, legends, notes), joined: what a reader sees."""
    return " | ".join(t.get_text() for t in fig.findobj(match=lambda a: hasattr(a, "get_text")))


@pytest.mark.slow
@pytest.mark.parametrize("design", PRODUCT, ids=["/".join(d) for d in PRODUCT])
def test_simulate_writes_every_figure_for_every_design(tmp_path, paper_dict, design):
    compensation, reference, network = design
    if design not in IMPLEMENTED:
        with pytest.raises(SpecError) as info:
            design_spec(paper_dict, *design)
        assert info.value.where == "t.toml: design.network" and "\n" not in str(info.value)
        return
    sp = design_spec(paper_dict, *design)
    res = simulate.simulate(sp, 0.1, tmp_path / "out")
    assert sorted(p.name for p in res.files) == sorted(("metrics.json",) + plots.FILES)
    for name in plots.FILES:
        assert (tmp_path / "out" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())["runs"][0]["metrics"]
    # per-i metrics are indexed by i = 1..n whatever the design: filter 1 is absent with the exact reference
    assert len(m["peak_filter_error"]) == len(m["final_theta"]) == sp.n == 2
    assert (m["peak_filter_error"][0] is None) == (reference == "exact")
    assert isinstance(m["peak_filter_error"][1], float)
    fig1, fig2, _, fig4, _ = plots.figures(res.runs, "t")
    numbers = [2] if reference == "exact" else [1, 2]
    assert ylabels(fig2) == [f"$z_{{{i},1}}$, $v_{{{i}}}$" for i in numbers]
    symbol = {"paper": r"\phi", "standard": r"\xi", "none": None}[compensation]
    if symbol is None:
        assert len(fig4.axes) == 1 and "compensation = none" in texts(fig4)
    else:
        rows = 3 if compensation == "paper" else 2
        assert [y.split(" ")[0] for y in ylabels(fig4)] == [f"${symbol}_{{{i}}}$" for i in range(1, rows + 1)]


@pytest.mark.slow
def test_filters_figure_without_filters_says_so(tmp_path):
    """reference = exact with n = 1: no command filter at all; the figure says so, the metric is None."""
    d = family.spec(1).to_dict()
    d["design"] = {"compensation": "standard", "reference": "exact"}
    sp = specmod.from_dict(d)
    res = simulate.simulate(sp, 0.1, tmp_path / "out")
    m = res.runs[0].metrics
    assert m["peak_filter_error"] == [None] and len(m["final_theta"]) == 1
    fig2 = plots.figures(res.runs, "t")[1]
    assert len(fig2.axes) == 1 and "reference = exact with n = 1" in texts(fig2)


@pytest.mark.slow
def test_designs_compared_in_one_figure_set(tmp_path, paper_spec):
    """--compare across designs: each run shows the signals it has, and says which it lacks."""
    res = simulate.simulate(paper_spec, 0.1, tmp_path / "out", ["design.compensation=none",
                            "design.compensation=standard", "design.reference=exact"], compare=True)
    assert len(res.runs) == 4 and (tmp_path / "out" / "fig4_compensation.png").is_file()
    _, fig2, _, fig4, _ = plots.figures(res.runs, "t")
    assert ylabels(fig2) == ["$z_{1,1}$, $v_{1}$", "$z_{2,1}$, $v_{2}$"]
    assert "no filter 1" in texts(fig2) and "(design.reference=exact, reference)" in texts(fig2)
    assert ylabels(fig4) == [r"$\phi_{1}$, $\xi_{1}$", r"$\phi_{2}$, $\xi_{2}$", r"$\phi_{3}$"]
    assert "no compensation" in texts(fig4)
    table = res.table()
    assert "peak_filter_error[1]" in table and "peak_filter_error[2]" in table
