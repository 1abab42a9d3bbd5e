"""The lean RBF evaluation (cfgen.codegen.rbf, docs/rbf.md): NAME_rbf of the compiled C against the direct
formulas of the independent NumPy reference, over a wide random sweep (|x| up to 1e3 and beyond),
for the grid recurrence (norm and weights, one and per-coordinate ranges and widths, restarts),
explicit irregular centers (unrolled) and a large explicit network (a loop over a static table)."""

from __future__ import annotations

import copy
import re
import subprocess
import sys
from pathlib import Path

if __name__ == "__main__":  # run as a script (docs/rbf.md): the tests' conftest is one folder up
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from conftest import STRICT, STRICT_FLOAT, build, compile_c  # noqa: E402

from cfgen import family  # noqa: E402
from cfgen import spec as specmod  # noqa: E402
from cfgen.oracle.reference import NumpyTwin  # noqa: E402

DRIVER = r"""
#include "NAME.c"
#include <stdio.h>
#include <stdlib.h>

int main(void)
{
    NAME_real x[NAME_N];
    NAME_real psi[SIZE];
    double v;
    int i;

    for (;;) {
        for (i = 0; i < NAME_N; i++) {
            if (scanf("%lf", &v) != 1) {
                return 0;
            }
            x[i] = (NAME_real)v;
        }
        NAME_rbf(x, psi);
        for (i = 0; i < SIZE; i++) {
            printf("%.17g ", (double)psi[i]);
        }
        printf("\n");
    }
}
"""


def rbf_of(folder: Path, name: str, size: str, xs: np.ndarray, real: str) -> np.ndarray:
    """NAME_rbf(x) of the compiled folder at each row of xs."""
    src = folder / "rbf_driver.c"
    src.write_text(DRIVER.replace("NAME_N", f"{name.upper()}_N").replace("NAME", name).replace("SIZE", size))
    exe = folder / "rbf_driver"
    compile_c([*(STRICT_FLOAT if real == "float" else STRICT), "-O2", "-I", str(folder), str(src), "-lm",
               "-o", str(exe)])
    stdin = "\n".join(" ".join(repr(float(v)) for v in row) for row in xs) + "\n"
    out = subprocess.run([str(exe)], input=stdin, capture_output=True, text=True, check=True).stdout
    return np.array([[float(v) for v in line.split()] for line in out.splitlines()])


def sweep(n: int, count: int, seed: int) -> np.ndarray:
    """Points from the grid's scale to |x| = 1e3 (log-uniform magnitudes, random signs), some exactly
    on nodes and some at +-1e3, +-1e30."""
    rng = np.random.default_rng(seed)
    mags = 10.0 ** rng.uniform(-3, 3, (count, n))
    xs = mags * rng.choice([-1.0, 1.0], (count, n))
    xs[: count // 4] = rng.uniform(-4, 4, (count // 4, n))  # within and around the grid
    xs[-6:] = [[s * m] * n for s in (-1, 1) for m in (1e3, 1e30, 3.0)]
    return xs


def direct(sp, xs: np.ndarray) -> np.ndarray:
    """The direct formulas (cfgen.oracle.reference): Psi_1..Psi_n, or the nodes, row by row."""
    ref = NumpyTwin(sp)
    if sp.design.network == "weights":
        return np.array([ref.net.nodes(x)[:, :-1].ravel() for x in xs])
    s0 = ref.initial_state()
    return np.array([ref.signals(s0, x, 0.0)["Psi"] for x in xs])


def agree(c: np.ndarray, ref: np.ndarray, real: str, nodes: int) -> float:
    """Largest error relative to the reference, with an absolute floor where terms underflow."""
    assert np.all(np.isfinite(c)) and np.all(c >= 0.0)
    floor = nodes * (1e-290 if real == "double" else 1e-35)
    return float(np.max(np.abs(c - ref) / np.maximum(np.abs(ref), floor)))


# 3.1e-5: a few float roundings of exponents up to ~80 (beyond it the terms fall below the floor of
# `agree`); measured up to 150 FLT_EPSILON (docs/rbf.md), the direct sum in float up to 100
FLOAT_TOL = 256 * float(np.finfo(np.float32).eps)


def spec_of(paper: dict, name: str, real: str = "double", **rbf) -> specmod.Spec:
    d = copy.deepcopy(paper)
    d["name"] = name
    d["codegen"]["real"] = real
    d["rbf"].update(rbf)
    if "centers" in rbf:
        d["rbf"].pop("range", None)
        d["rbf"]["nodes"] = len(rbf["centers"])
    return specmod.from_dict(d)


def edge(sp, count: int, seed: int) -> np.ndarray:
    """Points where the float error is largest: beyond the grid [lo, hi] (one range), with the exponent
    sum_k a (|x_k| - hi)^2 of the nearest corner spread over all n coordinates between 40 and 95 (the
    terms underflow near 87), and as many with every |x_k| in 4..10 (the band of issue #18)."""
    rng = np.random.default_rng(seed)
    n, hi, a = sp.n, max(abs(v) for v in sp.rbf.range), 2.0 / sp.rbf.width ** 2
    shares = rng.dirichlet(np.ones(n), count)
    beyond = np.sqrt(shares * rng.uniform(40.0, 95.0, (count, 1)) / a)
    band = rng.uniform(4.0, 10.0, (count, n))
    return np.vstack([hi + beyond, band]) * rng.choice([-1.0, 1.0], (2 * count, n))


def points(sp, count: int, seed: int, edges: int = 0) -> np.ndarray:
    """The sweep, and `edges` edge points of each kind; in float rounded to float, as the C sees x."""
    xs = np.vstack([sweep(sp.n, count, seed), edge(sp, edges, seed)]) if edges else sweep(sp.n, count, seed)
    return xs.astype(np.float32).astype(np.float64) if sp.codegen.real == "float" else xs


def measure(sp, tmp_path: Path, count: int = 1500, seed: int = 1, edges: int = 0) -> tuple[float, str]:
    """The largest relative error of the compiled NAME_rbf over the sweep (and `edges` edge points
    of each kind), and the text of NAME.c."""
    folder = build(sp, tmp_path)
    weights = sp.design.network == "weights"
    mp = sp.name.upper()  # the macros' prefix
    size = f"{mp}_N * {mp}_NODES" if weights else f"{mp}_N"
    xs = points(sp, count, seed, edges)
    c = rbf_of(folder, sp.name, size, xs, sp.codegen.real)
    return agree(c, direct(sp, xs), sp.codegen.real, sp.rbf.nodes), (folder / f"{sp.name}.c").read_text()


def check(sp, tmp_path: Path, count: int = 1500, seed: int = 1, edges: int = 0) -> str:
    err, text = measure(sp, tmp_path, count, seed, edges)
    tol = 1e-12 if sp.codegen.real == "double" else FLOAT_TOL
    assert err <= tol, f"{sp.name}: relative error {err:.3g} > {tol:.3g}"
    return text


def exp_calls(text: str) -> int:
    """exp calls in the code (not the comments)."""
    return len(re.findall(r"\bexpf?\(", re.sub(r"/\*.*?\*/", "", text, flags=re.S)))


@pytest.mark.parametrize("real", ["double", "float"])
def test_paper_grid_recurrence_agrees_with_the_direct_sum(paper_dict, tmp_path, real):
    text = check(spec_of(paper_dict, f"lg_{real[0]}", real), tmp_path)
    assert "_rbf_walk" in text
    assert exp_calls(text) <= 4  # the helper's few exp calls, not n N unrolled ones


@pytest.mark.parametrize("real", ["double", "float"])
def test_per_coordinate_grid_with_restarts(paper_dict, tmp_path, real):
    """Three coordinates' worth of nodes with wide kernels: long walks, so the restarts matter."""
    sp = spec_of(paper_dict, f"lpc_{real[0]}", real, nodes=120, range=[[-2, 3], [-5, 1]], width=[2.0, 4.5])
    check(sp, tmp_path, count=800, seed=2)


@pytest.mark.slow
def test_weights_design_grid(paper_dict, tmp_path):
    d = copy.deepcopy(paper_dict)
    d["design"] = {"network": "weights"}
    d["control"]["h"] = [5, 1]
    d["rbf"].update(nodes=40)
    d["name"] = "lw"
    check(specmod.from_dict(d), tmp_path, count=800, seed=3)


def test_explicit_irregular_centers_keep_the_direct_sum(paper_dict, tmp_path):
    sp = spec_of(paper_dict, "lirr", centers=[[-2.5, 0.3], [-0.4, 1.9], [0.1, -2.2], [1.7, 0.8], [2.9, -0.6]])
    text = check(sp, tmp_path, count=600, seed=4)
    assert "_rbf_walk" not in text and exp_calls(text) == 2 * 5  # unrolled: one exp per term


def test_large_explicit_network_loops_over_a_table(paper_dict, tmp_path):
    rng = np.random.default_rng(5)
    centers = [[float(v) for v in rng.uniform(-3, 3, 2)] for _ in range(60)]
    text = check(spec_of(paper_dict, "ltab", centers=centers), tmp_path, count=600, seed=5)
    assert "static const ltab_real centers[60][LTAB_N]" in text
    assert exp_calls(text) == 1  # the loop's one call


ORDERS = (2, 4, 8, specmod.MAX_ORDER)  # issue #18: 2, 4, 8 and the largest order a spec may have


def order_spec(n: int, real: str) -> specmod.Spec:
    """The built-in order-n plant (cfgen/family/rule.py) with the paper's design and RBF grid, Euler."""
    d = family.spec(n).to_dict()
    d["name"] = f"lo{n}_{real[0]}"
    d.pop("design", None)
    d["codegen"] = {"real": real, "dt": 0.001, "integrator": "euler"}
    d["initial"].pop("xi", None)
    return specmod.from_dict(d)


@pytest.mark.slow
@pytest.mark.parametrize("real", ["double", "float"])
@pytest.mark.parametrize("n", ORDERS)
def test_grid_recurrence_bound_holds_at_every_order(tmp_path, n, real):
    """Issue #18: in float the error grows with n (1.7e-5 at n = 8 in |x_k| = 4..10, over the 64
    FLT_EPSILON docs/rbf.md stated): the stated bound, FLOAT_TOL, at n = 2, 4, 8 and the largest order,
    with the points where it is largest."""
    sp = order_spec(n, real)
    assert sp.rbf.range is not None and "_rbf_walk" in check(sp, tmp_path, count=600, seed=n, edges=EDGES)


EDGES = 1500  # edge points of each kind per order


def order_table(orders: tuple[int, ...] = ORDERS) -> str:
    """The errors docs/rbf.md quotes: the largest over the sweep and the edge points, per order and real."""
    import tempfile

    eps = float(np.finfo(np.float32).eps)
    rows = ["| n | double | float | float / FLT_EPSILON | direct sum in float / FLT_EPSILON |",
            "|---:|---:|---:|---:|---:|"]
    with tempfile.TemporaryDirectory(prefix="cfgen-rbf-") as tmp:
        for n in orders:
            errs = {real: measure(order_spec(n, real), Path(tmp) / real, count=600, seed=n, edges=EDGES)[0]
                    for real in ("double", "float")}
            sp = order_spec(n, "float")
            xs = points(sp, 600, n, EDGES)
            plain = agree(direct_float(sp, xs), direct(sp, xs), "float", sp.rbf.nodes)
            rows.append(f"| {n} | {errs['double']:.2g} | {errs['float']:.2g} | {errs['float'] / eps:.0f} "
                        f"| {plain / eps:.0f} |")
    return "\n".join(rows)


def direct_float(sp, xs: np.ndarray) -> np.ndarray:
    """Psi_1..Psi_n by the direct sum (N exp calls each) in NumPy float32: the yardstick of the float error."""
    f = np.float32
    mu, a = np.array(sp.rbf.centers, dtype=f), f(2.0) / f(sp.rbf.width) ** 2
    out = []
    for x in xs.astype(f):
        with np.errstate(over="ignore"):  # x = 1e30: the square is inf, the term 0, as in the reference
            cum = np.cumsum((x[None, :] - mu) ** 2, axis=1, dtype=f)  # |xbar_i - mu_j|^2 for i = 1..n
        out.append(np.sum(np.exp(-a * cum), axis=0, dtype=f))
    return np.array(out, dtype=np.float64)


if __name__ == "__main__":  # .venv/bin/python tests/codegen/test_rbf_lean.py [N ...]: the table of docs/rbf.md
    import sys

    print(order_table(tuple(int(a) for a in sys.argv[1:]) or ORDERS))
