"""The spec: a plant and its controller's parameters, from TOML or from Python.

`load(path)` reads a TOML file, `from_dict(d)` takes the same content as a
dict; both return a validated, immutable `Spec` in which every per-index
parameter is a tuple of length n and every expression is parsed. A key cfgen
does not know, a list of the wrong length or a parameter out of range raises
`SpecError` naming the key (the ranges and the generation budget are in `limits.py`). `Spec.to_dict()` gives the normalized content
back, which `from_dict` reads unchanged (that is how a generated folder keeps
the spec it was made from).

The structure checks that need the symbolic functions (f_i and g_i depend on
x_1..x_i only, g_i not identically zero) live in `model.py`.
"""

from __future__ import annotations

import keyword
import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from . import expr, integrators, text
from .errors import SpecError
from .limits import (INTEGRATOR_COST, MAX_OPERATIONS, RANGES, WIDTH_PER_SPACING,  # noqa: F401
                     Range, operations_estimate)
from .limits import fmt as _fmt

INTEGRATORS = integrators.names()  # the built-ins; the spec accepts any registered one
SAFE_U = ("zero", "hold")
REALS = ("double", "float")
MAX_ORDER = 32
MAX_NODES = 1000
NETWORKS = ("norm", "weights")  # [design] network, docs/designs.md
THETA_MAX_WEIGHTS = 1000.0  # the default [control] theta_max of network = "weights"
DESIGN_KEYS = ("name",
               "network")  # the network key: cfgen's network term (docs/designs.md)


SHOWN = 60  # characters of a bad value echoed in an error message


@dataclass(frozen=True)
class Plant:
    order: int
    states: tuple[str, ...]
    g: tuple[expr.Expr, ...]
    f: tuple[expr.Expr, ...]
    units: tuple[str, ...] | None = None
    input_unit: str | None = None


@dataclass(frozen=True)
class Filter:  # eq. 3, one per step
    beta: tuple[float, ...]
    gamma: tuple[float, ...]


@dataclass(frozen=True)
class Compensation:  # eq. 23
    a: float
    b: float
    c: float


@dataclass(frozen=True)
class Control:  # eq. 14, 16, one value per step
    k: tuple[float, ...]
    eps: tuple[float, ...]
    sigma: tuple[float, ...]
    h: tuple[float, ...]
    # projection bound of the estimates (docs/designs.md); inf: none (the default of network = "norm")
    theta_max: tuple[float, ...] | None = None

    def theta_bounds(self, n: int) -> tuple[float, ...]:
        return self.theta_max if self.theta_max is not None else (math.inf,) * n


@dataclass(frozen=True)
class Rbf:  # Lemma 1
    nodes: int
    width: float  # the width of every coordinate, unless `widths` gives one per state
    centers: tuple[tuple[float, ...], ...]  # nodes rows of n coordinates; step i uses the first i
    # where the centers came from, if from a range: (lo, hi), or one (lo_k, hi_k) per state
    range: tuple[float, float] | tuple[tuple[float, float], ...] | None = None
    widths: tuple[float, ...] | None = None  # one width per state ([rbf] width = [w_1, ..., w_n])

    def width_of(self, k: int) -> float:
        """The width w_k of coordinate k (0-based)."""
        return self.widths[k] if self.widths is not None else self.width

    def range_values(self) -> tuple[float, ...]:
        """Every number of `range`, flat: (lo, hi) or (lo_1, hi_1, ..., lo_n, hi_n); () without one."""
        if self.range is None:
            return ()
        return tuple(v for r in self.range for v in (r if isinstance(r, tuple) else (r,)))

    @property
    def per_coordinate(self) -> bool:
        """Widths or a range given per state (not the paper's one width and one range)."""
        return self.widths is not None or (self.range is not None and isinstance(self.range[0], tuple))


@dataclass(frozen=True)
class Initial:
    x: tuple[float, ...]
    z: tuple[tuple[float, float], ...]
    phi: tuple[float, ...]
    theta: tuple[float, ...]  # network = "weights": n rows of nodes + 1 weights (tuples)


@dataclass(frozen=True)
class Codegen:
    real: str = "double"
    dt: float = 0.001
    integrator: str = "euler"
    allow_unstable_dt: bool = False  # a dt beyond the integrator's stability limit warns instead
    max_operations: int = MAX_OPERATIONS  # the generation budget (see operations_estimate)


@dataclass(frozen=True)
class Actuator:  # optional limits: u is clamped to [u_min, u_max] and the status reports it
    u_min: float = -math.inf
    u_max: float = math.inf

    @property
    def limited(self) -> bool:
        return math.isfinite(self.u_min) or math.isfinite(self.u_max)


@dataclass(frozen=True)
class Guard:  # runtime input checks of NAME_step and NAME_output
    g_floor: float = 1e-6  # |g_i(x)| below this refuses the sample (the laws divide by g_i)
    safe_u: str = "zero"  # u on a refused sample: "zero" or "hold" (the last good u)
    # plausibility limits per state: x_i outside [x_min_i, x_max_i] refuses the sample (ERR_INPUT);
    # None: no limits (only finiteness)
    x_min: tuple[float, ...] | None = None
    x_max: tuple[float, ...] | None = None
    u_abs_max: float = math.inf  # a computed |u| (before actuator clamping) above this refuses (ERR_U_RANGE)

    @property
    def x_limited(self) -> bool:
        return self.x_min is not None or self.x_max is not None


@dataclass(frozen=True)
class Spec:
    name: str
    plant: Plant
    y_r: expr.Expr
    filter: Filter
    compensation: Compensation
    control: Control
    rbf: Rbf
    initial: Initial
    codegen: Codegen = field(default_factory=Codegen)
    actuator: Actuator = field(default_factory=Actuator)
    guard: Guard = field(default_factory=Guard)
    design: str = "paper"  # [design] name: a cfgen.designs entry (checked there, where the registry is)
    network: str = "norm"  # [design] network: "norm" (the paper, eq. 14, 16) or "weights" (docs/designs.md)
    source: str = field(default="", compare=False, repr=False)  # the file it came from, for error messages

    @property
    def n(self) -> int:
        return self.plant.order

    def with_codegen(self, **changes: Any) -> "Spec":
        """A copy with codegen settings changed (validated like the file's)."""
        d = self.to_dict()
        d["codegen"].update({k: v for k, v in changes.items() if v is not None})
        return from_dict(d, source=self.source)

    def renamed(self, name: str) -> "Spec":
        _check_name(name, "name")
        return replace(self, name=name)

    def to_dict(self) -> dict[str, Any]:
        p = self.plant
        plant: dict[str, Any] = {
            "order": p.order,
            "states": list(p.states),
            "g": [e.text for e in p.g],
            "f": [e.text for e in p.f],
        }
        if p.units is not None:
            plant["units"] = list(p.units)
        if p.input_unit is not None:
            plant["input_unit"] = p.input_unit
        rbf: dict[str, Any] = {"nodes": self.rbf.nodes,
                               "width": list(self.rbf.widths) if self.rbf.widths is not None else self.rbf.width}
        if self.rbf.range is not None:
            rbf["range"] = [list(r) if isinstance(r, tuple) else r for r in self.rbf.range]
        else:
            rbf["centers"] = [list(c) for c in self.rbf.centers]
        return {
            "name": self.name,
            "plant": plant,
            "reference": {"y_r": self.y_r.text},
            "filter": {"beta": list(self.filter.beta), "gamma": list(self.filter.gamma)},
            "compensation": {"a": self.compensation.a, "b": self.compensation.b, "c": self.compensation.c},
            "control": {
                "k": list(self.control.k),
                "eps": list(self.control.eps),
                "sigma": list(self.control.sigma),
                "h": list(self.control.h),
                **({"theta_max": list(self.control.theta_max)} if self.control.theta_max is not None else {}),
            },
            "rbf": rbf,
            "initial": {
                "x": list(self.initial.x),
                "z": [list(z) for z in self.initial.z],
                "phi": list(self.initial.phi),
                "theta": [list(t) if isinstance(t, tuple) else t for t in self.initial.theta],
            },
            "codegen": {"real": self.codegen.real, "dt": self.codegen.dt, "integrator": self.codegen.integrator,
                        "allow_unstable_dt": self.codegen.allow_unstable_dt,
                        **({"max_operations": self.codegen.max_operations}
                           if self.codegen.max_operations != MAX_OPERATIONS else {})},
            "actuator": {k: v for k, v in (("u_min", self.actuator.u_min), ("u_max", self.actuator.u_max))
                         if math.isfinite(v)},
            "guard": self._guard_dict(),
            **self._design_dict(),
        }

    def _design_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {}
        if self.design != "paper":
            d["name"] = self.design
        if self.network != "norm":
            d["network"] = self.network
        return {"design": d} if d else {}

    def _guard_dict(self) -> dict[str, Any]:
        gd = self.guard
        out: dict[str, Any] = {"g_floor": gd.g_floor, "safe_u": gd.safe_u}
        for key in ("x_min", "x_max"):
            if getattr(gd, key) is not None:
                out[key] = list(getattr(gd, key))
        if math.isfinite(gd.u_abs_max):
            out["u_abs_max"] = gd.u_abs_max
        return out


def load(path: str | Path) -> Spec:
    """Read and validate a TOML spec file."""
    path = Path(path)
    where = str(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise SpecError(where, f"cannot read spec file ({exc.strerror or exc})") from None
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise SpecError(where, "spec file is not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(where, f"invalid TOML ({exc})") from None
    return from_dict(data, source=where)


def from_dict(data: dict[str, Any], source: str = "") -> Spec:
    """Validate spec content given as a dict (the TOML file's structure)."""
    return _Reader(data, source).spec()


class _Reader:
    """Walks the raw dict, section by section, with `where` strings for errors."""

    SECTIONS = ("name", "plant", "reference", "filter", "compensation", "control", "rbf", "initial", "codegen",
                "actuator", "guard", "design")

    def __init__(self, data: Any, source: str):
        self.source = source
        if not isinstance(data, dict):
            raise SpecError(source, "spec must be a table")
        self.data = data

    def where(self, key: str) -> str:
        return f"{self.source}: {key}" if self.source else key

    def table(self, d: dict, name: str, allowed: tuple[str, ...], required: bool = True) -> dict:
        t = d.get(name)
        if t is None:
            if required:
                raise SpecError(self.where(name), "missing section" if name != "name" else "missing key")
            return {}
        if not isinstance(t, dict):
            raise SpecError(self.where(name), "expected a table")
        self.known(t, allowed, name)
        return t

    def known(self, t: dict, allowed: tuple[str, ...], prefix: str) -> None:
        for key in t:
            if key not in allowed:
                full = f"{prefix}.{key}" if prefix else key
                raise SpecError(self.where(full), f"unknown key (expected one of: {', '.join(allowed)})")

    def spec(self) -> Spec:
        d = self.data
        self.known(d, self.SECTIONS, "")
        if "name" not in d:
            raise SpecError(self.where("name"), "missing key")
        name = d["name"]
        _check_name(name, self.where("name"))
        p = self.table(d, "plant", ("order", "states", "g", "f", "units", "input_unit"))
        n = self.integer(p, "plant.order", "order", lo=1, hi=MAX_ORDER)
        plant = self.plant(p, n)
        ref = self.table(d, "reference", ("y_r",))
        if "y_r" not in ref:
            raise SpecError(self.where("reference.y_r"), "missing key")
        y_r = expr.parse(ref["y_r"], {"t"}, self.where("reference.y_r"))
        ft = self.table(d, "filter", ("beta", "gamma"))
        filt = Filter(self.per_step(ft, "filter", "beta", n, positive=True),
                      self.per_step(ft, "filter", "gamma", n, positive=True))
        ct = self.table(d, "compensation", ("a", "b", "c"))
        comp = Compensation(self.number(ct, "compensation", "a"), self.number(ct, "compensation", "b"),
                            self.number(ct, "compensation", "c", positive=True))
        network = self.network(d)
        kt = self.table(d, "control", ("k", "eps", "sigma", "h", "theta_max"))
        eps = self.per_step(kt, "control", "eps", n, nonzero=True)
        control = Control(self.per_step(kt, "control", "k", n, positive=True), eps,
                          self.per_step(kt, "control", "sigma", n, nonneg=True),
                          self.per_step(kt, "control", "h", n, positive=True),
                          self.theta_max(kt, n, network))
        rbf = self.rbf(self.table(d, "rbf", ("nodes", "width", "range", "centers")), n)
        initial = self.initial(self.table(d, "initial", ("x", "z", "phi", "theta"), required=False), n,
                               rbf.nodes if network == "weights" else None)
        codegen = self.codegen(self.table(d, "codegen", ("real", "dt", "integrator", "allow_unstable_dt",
                                                         "max_operations"), required=False))
        self.budget(n, rbf.nodes, codegen)
        actuator = self.actuator(self.table(d, "actuator", ("u_min", "u_max"), required=False))
        guard = self.guard(self.table(d, "guard", ("g_floor", "safe_u", "x_min", "x_max", "u_abs_max"),
                                      required=False), n)
        design = self.table(d, "design", DESIGN_KEYS, required=False).get("name", "paper")
        if not isinstance(design, str) or not design:
            raise SpecError(self.where("design.name"), f"expected a design name, got {_show(design)}")
        return Spec(name, plant, y_r, filt, comp, control, rbf, initial, codegen, actuator, guard, design,
                    network, self.source)

    def network(self, d: dict) -> str:
        """[design] network (read before [control] and [initial], whose keys depend on it)."""
        t = d.get("design")
        net = t.get("network", "norm") if isinstance(t, dict) else "norm"
        if net not in NETWORKS:
            raise SpecError(self.where("design.network"), f"expected one of {', '.join(NETWORKS)}, got {_show(net)}")
        return net

    def theta_max(self, t: dict, n: int, network: str) -> tuple[float, ...] | None:
        """[control] theta_max: one bound or one per step; default none (norm) or THETA_MAX_WEIGHTS."""
        if "theta_max" in t:
            return self.per_step(t, "control", "theta_max", n, positive=True)
        return (THETA_MAX_WEIGHTS,) * n if network == "weights" else None

    # -- sections ---------------------------------------------------------------------------
    def plant(self, p: dict, n: int) -> Plant:
        states = tuple(f"x{i + 1}" for i in range(n))
        if "states" in p:
            states = tuple(self.strings(p, "plant.states", "states", n))
            seen: set[str] = set()
            for s in states:
                text.check_name(s, self.where("plant.states"), "state name", text.MAX_STATE, file_name=False)
                if s in expr.RESERVED or keyword.iskeyword(s):
                    raise SpecError(self.where("plant.states"),
                                    f"'{s}' is not usable as a state name (a plain identifier, not t, pi or a function)")
                if s in seen:
                    raise SpecError(self.where("plant.states"), f"state name '{s}' appears twice")
                seen.add(s)
        for key in ("g", "f"):
            if key not in p:
                raise SpecError(self.where(f"plant.{key}"), "missing key")
        g = tuple(expr.parse(t, set(states), self.where(f"plant.g[{i + 1}]"))
                  for i, t in enumerate(self.items(p, "plant.g", "g", n)))
        f = tuple(expr.parse(t, set(states), self.where(f"plant.f[{i + 1}]"))
                  for i, t in enumerate(self.items(p, "plant.f", "f", n)))
        units = None
        if "units" in p:
            units = tuple(text.check_text(u, self.where(f"plant.units[{i + 1}]"))
                          for i, u in enumerate(self.strings(p, "plant.units", "units", n)))
        input_unit = text.check_text(p["input_unit"], self.where("plant.input_unit")) if "input_unit" in p else None
        return Plant(n, states, g, f, units, input_unit)

    def rbf(self, t: dict, n: int) -> Rbf:
        nodes = self.integer(t, "rbf.nodes", "nodes", lo=1, hi=MAX_NODES)
        widths: tuple[float, ...] | None = None
        if isinstance(t.get("width"), list):  # one width per state
            widths = self.per_step(t, "rbf", "width", n, positive=True)
            width = widths[0]
        else:
            width = self.number(t, "rbf", "width", positive=True)
        wk = widths or (width,) * n
        if "range" in t and "centers" in t:
            raise SpecError(self.where("rbf.centers"), "give either range or centers, not both")
        if "centers" in t:
            raw = t["centers"]
            if not isinstance(raw, list) or len(raw) != nodes:
                raise SpecError(self.where("rbf.centers"), f"expected a list of {nodes} centers (one per node)")
            centers = []
            for j, c in enumerate(raw):
                w = self.where(f"rbf.centers[{j + 1}]")
                if isinstance(c, list):
                    if len(c) != n:
                        raise SpecError(w, f"expected {n} coordinates, got {len(c)}")
                    centers.append(tuple(_finite(v, w, "rbf.centers") for v in c))
                else:
                    centers.append((_finite(c, w, "rbf.centers"),) * n)
            self.overlap(wk, nodes, centers)
            return Rbf(nodes, width, tuple(centers), None, widths)
        rg = t.get("range", [-3.0, 3.0])
        per_state = isinstance(rg, list) and len(rg) > 0 and all(isinstance(r, list) for r in rg)
        if per_state and len(rg) != n:
            raise SpecError(self.where("rbf.range"), f"expected [low, high] or a list of {n} [low_k, high_k] (one "
                            f"per state), got a list of {len(rg)}")
        spans = [self.span(r, nodes) for r in rg] if per_state else [self.span(rg, nodes)] * n
        grid = [[lo + (hi - lo) * j / (nodes - 1) for j in range(nodes)] if nodes > 1 else [(lo + hi) / 2]
                for lo, hi in spans]
        centers = [tuple(grid[k][j] for k in range(n)) for j in range(nodes)]
        self.overlap(wk, nodes, centers)
        rng = tuple(spans) if per_state else spans[0]
        return Rbf(nodes, width, tuple(centers), rng, widths)

    def span(self, rg: Any, nodes: int) -> tuple[float, float]:
        """One [low, high] of [rbf] range."""
        if not isinstance(rg, list) or len(rg) != 2:
            raise SpecError(self.where("rbf.range"), "expected [low, high] or one [low_k, high_k] per state")
        lo, hi = (_finite(v, self.where("rbf.range"), "rbf.range") for v in rg)
        if not lo <= hi or (nodes > 1 and lo == hi):
            raise SpecError(self.where("rbf.range"), "expected low < high")
        return lo, hi

    def overlap(self, widths: tuple[float, ...], nodes: int, centers: list[tuple[float, ...]]) -> None:
        """Refuse a width so small against the center spacing that neighbouring kernels do not overlap
        (per coordinate when the widths are given per state)."""
        if nodes < 2:
            return
        dims = range(len(centers[0]))
        spacing = [(max(c[k] for c in centers) - min(c[k] for c in centers)) / (nodes - 1) for k in dims]
        if len(set(widths)) == 1:  # one width: against the largest spacing (the paper's check)
            spacing, widths = [max(spacing)], widths[:1]
        for w, sp in zip(widths, spacing, strict=True):
            if w < WIDTH_PER_SPACING * sp:
                raise SpecError(self.where("rbf.width"), f"{_fmt(w)} is less than {WIDTH_PER_SPACING:g} times the "
                                f"center spacing {sp:.4g}: the kernels would not overlap")

    def initial(self, t: dict, n: int, weights: int | None = None) -> Initial:
        """[initial]; `weights`: the RBF nodes of network = "weights" (theta: n rows of nodes + 1)."""
        x = self.per_step(t, "initial", "x", n) if "x" in t else (0.0,) * n
        phi = self.per_step(t, "initial", "phi", n + 1) if "phi" in t else (0.0,) * (n + 1)
        theta: tuple[Any, ...] = (self.weights(t, n, weights + 1) if weights is not None
                                  else self.per_step(t, "initial", "theta", n) if "theta" in t else (0.0,) * n)
        z = ((0.0, 0.0),) * n
        if "z" in t:
            raw = t["z"]
            w = self.where("initial.z")
            if not isinstance(raw, list) or len(raw) != n or not all(isinstance(r, list) and len(r) == 2 for r in raw):
                raise SpecError(w, f"expected {n} pairs [z_i1, z_i2]")
            z = tuple((_finite(a, w, "initial.z"), _finite(b, w, "initial.z")) for a, b in raw)
        return Initial(x, z, phi, theta)

    def weights(self, t: dict, n: int, cols: int) -> tuple[tuple[float, ...], ...]:
        """[initial] theta of network = "weights": n lists of nodes + 1 weights (default zeros)."""
        if "theta" not in t:
            return ((0.0,) * cols,) * n
        raw, w = t["theta"], self.where("initial.theta")
        if not isinstance(raw, list) or len(raw) != n or not all(isinstance(r, list) and len(r) == cols for r in raw):
            raise SpecError(w, f"expected {n} lists of {cols} weights (rbf.nodes + 1, the last the bias node's)")
        return tuple(tuple(_finite(v, w, "initial.theta") for v in r) for r in raw)

    def codegen(self, t: dict) -> Codegen:
        real = t.get("real", "double")
        if real not in REALS:
            raise SpecError(self.where("codegen.real"), f"expected one of {', '.join(REALS)}, got {_show(real)}")
        integrator = t.get("integrator", "euler")
        if not isinstance(integrator, str) or integrator not in integrators.names():
            raise SpecError(self.where("codegen.integrator"),
                            f"expected one of {', '.join(integrators.names())}, got {_show(integrator)}")
        dt = self.number(t, "codegen", "dt", positive=True) if "dt" in t else 0.001
        allow = t.get("allow_unstable_dt", False)
        if not isinstance(allow, bool):
            raise SpecError(self.where("codegen.allow_unstable_dt"), f"expected true or false, got {_show(allow)}")
        budget = (self.integer(t, "codegen.max_operations", "max_operations", lo=1, hi=10**9)
                  if "max_operations" in t else MAX_OPERATIONS)
        return Codegen(real, dt, integrator, allow, budget)

    def budget(self, n: int, nodes: int, cg: Codegen) -> None:
        est = operations_estimate(n, nodes, cg.integrator)
        if est > cg.max_operations:
            raise SpecError(self.where("rbf.nodes"), (
                f"order {n} with {nodes} nodes and {cg.integrator} is about {est:,} operations to generate "
                f"(n*N*(n+1)/2 RBF terms x {INTEGRATOR_COST[cg.integrator]:g} for {cg.integrator}), beyond the "
                f"budget of {cg.max_operations:,}: lower plant.order or rbf.nodes, change codegen.integrator, "
                "or raise codegen.max_operations"))

    def actuator(self, t: dict) -> Actuator:
        lo = self.number(t, "actuator", "u_min") if "u_min" in t else -math.inf
        hi = self.number(t, "actuator", "u_max") if "u_max" in t else math.inf
        if not lo < hi:
            raise SpecError(self.where("actuator.u_max"), f"expected u_min < u_max, got {_fmt(lo)} and {_fmt(hi)}")
        return Actuator(lo, hi)

    def guard(self, t: dict, n: int) -> Guard:
        w = self.where("guard.g_floor")
        floor = _finite(t["g_floor"], w) if "g_floor" in t else Guard.g_floor
        if floor < 0:
            raise SpecError(w, f"must be >= 0, got {_fmt(floor)}")
        _in_range(floor, "guard.g_floor", w)
        safe = t.get("safe_u", Guard.safe_u)
        if safe not in SAFE_U:
            raise SpecError(self.where("guard.safe_u"), f"expected one of {', '.join(SAFE_U)}, got {_show(safe)}")
        x_min = self.per_step(t, "guard", "x_min", n) if "x_min" in t else None
        x_max = self.per_step(t, "guard", "x_max", n) if "x_max" in t else None
        if x_min is not None and x_max is not None:
            for i, (lo, hi) in enumerate(zip(x_min, x_max, strict=True)):
                if not lo < hi:
                    raise SpecError(self.where("guard.x_max"),
                                    f"expected x_min < x_max, got {_fmt(lo)} and {_fmt(hi)} (index {i + 1})")
        u_abs_max = self.number(t, "guard", "u_abs_max", positive=True) if "u_abs_max" in t else math.inf
        return Guard(floor, safe, x_min, x_max, u_abs_max)

    # -- values -----------------------------------------------------------------------------
    def items(self, t: dict, where: str, key: str, n: int) -> list:
        v = t[key]
        if not isinstance(v, list):
            v = [v] if n == 1 else None
        if v is None or len(v) != n:
            got = f"{len(t[key])} items" if isinstance(t[key], list) else "one value"
            raise SpecError(self.where(where), f"expected a list of {n} items (one per state), got {got}")
        return v

    def strings(self, t: dict, where: str, key: str, n: int) -> list[str]:
        v = self.items(t, where, key, n)
        if not all(isinstance(s, str) for s in v):
            raise SpecError(self.where(where), "expected strings")
        return v

    def integer(self, t: dict, where: str, key: str, lo: int, hi: int) -> int:
        if key not in t:
            raise SpecError(self.where(where), "missing key")
        v = t[key]
        if isinstance(v, bool) or not isinstance(v, int):
            raise SpecError(self.where(where), f"expected an integer, got {_show(v)}")
        if not lo <= v <= hi:
            raise SpecError(self.where(where), f"must be between {lo} and {hi}, got {v}")
        return v

    def number(self, t: dict, section: str, key: str, positive: bool = False) -> float:
        w = self.where(f"{section}.{key}")
        if key not in t:
            raise SpecError(w, "missing key")
        v = _finite(t[key], w)
        if positive and not v > 0:
            raise SpecError(w, f"must be > 0, got {_fmt(v)}")
        _in_range(v, f"{section}.{key}", w)
        return v

    def per_step(self, t: dict, section: str, key: str, n: int, positive: bool = False,
                 nonneg: bool = False, nonzero: bool = False) -> tuple[float, ...]:
        w = self.where(f"{section}.{key}")
        if key not in t:
            raise SpecError(w, "missing key")
        raw = t[key]
        if isinstance(raw, list):
            if len(raw) != n:
                raise SpecError(w, f"expected one value or a list of {n}, got a list of {len(raw)}")
            vals = tuple(_finite(v, w) for v in raw)
        else:
            vals = (_finite(raw, w),) * n
        for i, v in enumerate(vals):
            if positive and not v > 0:
                raise SpecError(w, f"must be > 0, got {_fmt(v)} (index {i + 1})")
            if nonneg and not v >= 0:
                raise SpecError(w, f"must be >= 0, got {_fmt(v)} (index {i + 1})")
            if nonzero and v == 0:
                raise SpecError(w, f"must be non-zero (it divides the adaptive terms), got 0 (index {i + 1})")
            _in_range(v, f"{section}.{key}", w, i + 1 if n > 1 else None)
        return vals


def _finite(v: Any, where: str, key: str | None = None) -> float:
    """v as a float; with `key`, also within RANGES[key]."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise SpecError(where, f"expected a number, got {_show(v)}")
    try:
        f = float(v)
    except OverflowError:  # an integer beyond any float
        raise SpecError(where, f"expected a finite number, got an integer of {len(str(abs(v)))} digits") from None
    if not math.isfinite(f):
        raise SpecError(where, f"expected a finite number, got {_show(v)}")
    if key is not None:
        _in_range(f, key, where)
    return f


def _in_range(v: float, key: str, where: str, index: int | None = None) -> None:
    rg = RANGES.get(key)
    if rg is not None:
        rg.check(v, where, index)


def _show(v: Any) -> str:
    """repr(v) for an error message: one line, at most SHOWN characters."""
    if isinstance(v, (list, dict)) and len(v) > 8:
        return f"a {type(v).__name__} of {len(v)} items"
    r = repr(v)
    return r if len(r) <= SHOWN else r[:SHOWN - 3] + "..."


def _check_name(name: Any, where: str) -> None:
    text.check_name(name, where, "name", text.MAX_NAME)
