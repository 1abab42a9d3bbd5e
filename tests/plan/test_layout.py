"""cfgen.plan.layout: the one description of the controller state, and a layout with extra state."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from cfgen.oracle import twins
from cfgen.plan import plan
from cfgen.plan.layout import PAPER_BLOCKS, Block, StateLayout


def test_paper_layout_offsets_lvalues_labels():
    lay = StateLayout(2)
    assert lay.size == 9 and lay.linear_size == 7 and lay.size_formula == "4n+1"
    assert [lay.lvalue(k, "s") for k in (0, 1, 2, 4, 6, 7, 8)] == [
        "s->z[0][0]", "s->z[0][1]", "s->z[1][0]", "s->phi[0]", "s->phi[2]", "s->theta[0]", "s->theta[1]"]
    assert lay.labels() == ["z_{1,1}", "z_{1,2}", "z_{2,1}", "z_{2,2}", "phi_1", "phi_2", "phi_3",
                            "theta_1", "theta_2"]
    assert lay.labels(compact=True)[:5] == ["z1,1", "z1,2", "z2,1", "z2,2", "phi1"]
    assert lay.equations() == ["eq. 3"] * 4 + ["eq. 23"] * 3 + ["eq. 16"] * 2
    s = np.arange(9.0)
    assert list(s[lay.slice("z", 0)]) == [0, 2] and list(s[lay.slice("z", 1)]) == [1, 3]
    assert list(s[lay.slice("phi")]) == [4, 5, 6] and list(s[lay.slice("theta")]) == [7, 8]
    assert lay.index("phi", 2) == 6 and lay.index("z", 1, 1) == 3
    assert lay.c_fields("p") == ["z[p_N][2]", "phi[p_N + 1]", "theta[p_N]"]
    assert lay.c_finite_loops("p", "s") == [
        ("i < p_N", "(isfinite(s->z[i][0]) == 0) || (isfinite(s->z[i][1]) == 0) || (isfinite(s->theta[i]) == 0)"),
        ("i <= p_N", "(isfinite(s->phi[i]) == 0)")]


def test_initial_values_come_from_the_spec(paper_dict):
    from cfgen import spec as specmod

    paper_dict["initial"] = {"z": [[1, 2], [3, 4]], "phi": [5, 6, 7], "theta": [8, 9]}
    sp = specmod.from_dict(paper_dict)
    assert plan.layout_of(sp).initial(sp) == [float(v) for v in range(1, 10)]
    assert list(twins.of(sp).initial_state()) == [float(v) for v in range(1, 10)]


def test_a_layout_with_extra_state_changes_in_one_place():
    """A weight vector of 3 per step after theta: every derived fact follows from the block list."""
    lay = StateLayout(2, PAPER_BLOCKS + (Block("w", 0, 3, "eq. W", "weights of step i"),))
    assert lay.size == 15 and lay.size_formula == "7n+1" and lay.linear_size == 7
    assert lay.lvalue(14, "s") == "s->w[1][2]" and lay.labels()[9] == "w_{1,1}"
    assert lay.c_fields("p")[-1] == "w[p_N][3]"
    assert lay.c_doc()[-1] == "w[i][0], w[i][1], w[i][2]  i = 1..n     weights of step i, eq. W"
    cond, test = lay.c_finite_loops("p", "s")[0]
    assert cond == "i < p_N" and test.endswith("(isfinite(s->w[i][1]) == 0) || (isfinite(s->w[i][2]) == 0)")
    spec = SimpleNamespace(initial=SimpleNamespace(z=[(0, 0)] * 2, phi=[0] * 3, theta=[1, 1]))
    assert lay.initial(spec) == [0.0] * 7 + [1.0] * 2 + [0.0] * 6  # w: not in the spec, zeros
    with pytest.raises(ValueError, match="linear blocks must come first"):
        StateLayout(1, (PAPER_BLOCKS[2], PAPER_BLOCKS[0]))
