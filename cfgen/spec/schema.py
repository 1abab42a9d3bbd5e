"""The spec: a plant and its controller's parameters, from TOML or from Python.

`load(path)` reads a TOML file, `from_dict(d)` takes the same content as a
dict; both return a validated, immutable `Spec` in which every per-index
parameter is a tuple of length n and every expression is parsed. A key cfgen
does not know, a list of the wrong length or a parameter out of range raises
`SpecError` naming the key (the ranges and the generation budget are in
`limits.py`). Each default is written once, as the dataclass field's default,
and the reader takes it from there (`default`). `Spec.to_dict()` gives the
normalized content back, which `from_dict` reads unchanged (that is how a
generated folder keeps the spec it was made from).

The structure checks that need the symbolic functions (f_i and g_i depend on
x_1..x_i only, g_i not identically zero) live in `model.py`.
"""

from __future__ import annotations

import keyword
import math
from collections.abc import Iterator
from dataclasses import MISSING, Field, dataclass, field, fields, is_dataclass, replace
from pathlib import Path
from typing import Any

from cfgen.core import text
from cfgen.core.errors import SpecError
from cfgen.numerics import integrators
from cfgen.numerics.integrators import COSTS as INTEGRATOR_COST
from cfgen.spec import expr, limits, options, uncertainty
from cfgen.spec.limits import (  # noqa: F401
    MAX_OPERATIONS,
    RANGES,
    WIDTH_PER_SPACING,
    Range,
    narrow_width,
    operations_estimate,
)
from cfgen.spec.limits import fmt as _fmt

INTEGRATORS = integrators.names()  # the built-ins; the spec accepts any registered one
SAFE_U = ("zero", "hold")
REALS = ("double", "float")
MAX_ORDER = 32
MAX_NODES = 1000
# the default [control] theta_max (cfgen.spec.options): of a weight vector, and of a scalar estimate, chosen by
# measurement (docs/faults.md, the fault scenarios of benchmarks/robustness.py); above every estimate of the
# shipped examples' fault-free runs but arm's
THETA_MAX_NORM, THETA_MAX_WEIGHTS = options.THETA_MAX_NORM, options.THETA_MAX_WEIGHTS
# the default [guard] x_min, x_max: the box of the RBF centers and x(0), this many times as wide about its
# middle (docs/limits.md); one finite 1e30 sample is then refused (ERR_INPUT), not run on
X_LIMIT_FACTOR = 1000.0
# the default [guard] restart_after: this many of the loop's slowest designed error time constants,
# 1 / min_i k_i, in samples (at least RESTART_MIN_SAMPLES); chosen by measurement (docs/faults.md)
RESTART_TIME_CONSTANTS = 1.0
RESTART_MIN_SAMPLES = 10
NO_X_LIMIT = {"x_min": -math.inf, "x_max": math.inf}  # [guard] x_min = -inf, x_max = inf: no limit


SHOWN = 60  # characters of a bad value echoed in an error message
DEFAULT_RANGE = (-3.0, 3.0)  # rbf.range when the spec gives neither range nor centers

# Field metadata read by `Spec.to_dict` and the reader (every other key maps to itself):
OMIT_DEFAULT = {"omit_default": True}  # to_dict leaves the key out while it has its default


@dataclass(frozen=True)
class Plant:
    order: int
    states: tuple[str, ...]
    g: tuple[expr.Expr, ...]
    f: tuple[expr.Expr, ...]
    units: tuple[str, ...] | None = None
    input_unit: str | None = None
    # [plant.parameters]: named parameters of f and g, which hold them at their nominal values
    # (cfgen.spec.uncertainty; the simulated plant of a campaign draws them)
    parameters: tuple[uncertainty.Parameter, ...] = field(
        default=(), metadata={"writer": uncertainty.parameters_to_toml})
    # [plant] f_model: the part of each f_i the controller knows; alpha_i cancels it through g_i and the
    # network learns only f_i - f_model_i (docs/designs.md). None: 0, the paper's design.
    f_model: tuple[expr.Expr, ...] | None = None


@dataclass(frozen=True)
class Filter:  # eq. 3, one per step
    beta: tuple[float, ...]
    gamma: tuple[float, ...]


@dataclass(frozen=True)
class Compensation:  # eq. 23
    a: float
    b: float
    c: float


def grid_point(lo: Any, hi: Any, j: Any, nodes: int) -> Any:
    """Coordinate j (0-based) of `nodes` points evenly spaced on [lo, hi], the middle for one node: the one
    formula of the RBF grid of a [rbf] range (the reader's centers, the tune loop's centers as SX)."""
    return lo + (hi - lo) * j / (nodes - 1) if nodes > 1 else (lo + hi) / 2


def grid_spacing(lo: Any, hi: Any, nodes: int) -> Any:
    """The spacing of that grid (nodes > 1)."""
    return (hi - lo) / (nodes - 1)


@dataclass(frozen=True)
class Control:  # eq. 14, 16, one value per step
    k: tuple[float, ...]
    eps: tuple[float, ...]
    sigma: tuple[float, ...]
    h: tuple[float, ...]
    # projection bound of the estimates (docs/designs.md); None: none (written as inf). The reader's default
    # when the spec gives none: THETA_MAX_NORM (network = "norm") or THETA_MAX_WEIGHTS (network = "weights")
    theta_max: tuple[float, ...] | None = field(default=None, metadata={"none": math.inf})

    def theta_bounds(self, n: int) -> tuple[float, ...]:
        return self.theta_max if self.theta_max is not None else (math.inf,) * n


@dataclass(frozen=True)
class Rbf:  # Lemma 1
    nodes: int
    width: float = field(metadata={"derived_from": "widths"})  # of every coordinate, unless `widths` is set
    # where the centers came from, if from a range: (lo, hi), or one (lo_k, hi_k) per state
    range: tuple[float, float] | tuple[tuple[float, float], ...] | None
    # nodes rows of n coordinates; step i uses the first i. Written by to_dict only when they
    # are not derived from a range.
    centers: tuple[tuple[float, ...], ...] = field(metadata={"derived_from": "range"})
    # one width per state ([rbf] width = [w_1, ..., w_n]); None: `width` for every coordinate
    widths: tuple[float, ...] | None = field(default=None, metadata={"key": "width"})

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
    xi: tuple[float, ...] | None = None  # compensation = "standard": xi_1..xi_n (None: zeros)


@dataclass(frozen=True)
class Codegen:
    real: str = "double"
    dt: float = 0.001
    integrator: str = "euler"
    allow_unstable_dt: bool = False  # a dt beyond the integrator's stability limit warns instead
    max_operations: int = field(default=MAX_OPERATIONS, metadata=OMIT_DEFAULT)  # the generation budget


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
    # None: no limits (only finiteness; written as -inf / inf). The reader's default when the spec gives
    # neither key: derived from the RBF centers and x(0) (`derived_x_limits`, docs/limits.md)
    x_min: tuple[float, ...] | None = field(default=None, metadata={"none": NO_X_LIMIT["x_min"]})
    x_max: tuple[float, ...] | None = field(default=None, metadata={"none": NO_X_LIMIT["x_max"]})
    u_abs_max: float = math.inf  # a computed |u| (before actuator clamping) above this refuses (ERR_U_RANGE)
    # after this many refused samples in a row, NAME_step restarts the controller by NAME_init_at from the
    # next plausible measurement (0: never; refusals latch until NAME_init, docs/faults.md). The reader's
    # default when the spec leaves it out: derived from k and dt (`derived_restart_after`, docs/faults.md)
    restart_after: int = field(default=0, metadata={"derived_by": lambda sp: derived_restart_after(sp.control.k,
                                                                                               sp.codegen.dt)})
    # a measurement x bit-identical to the last good sample's for this many samples in a row while y_r
    # changes is refused as stale (ERR_INPUT; 0: never). The reader's default when the spec leaves it out:
    # restart_after's derived value (`derived_restart_after`, docs/faults.md, "A frozen sensor")
    stale_after: int = field(default=0, metadata={"derived_by": lambda sp: derived_restart_after(sp.control.k,
                                                                                             sp.codegen.dt)})

    @property
    def x_limited(self) -> bool:
        return self.x_min is not None or self.x_max is not None


# the built-in values of the [design] options (docs/designs.md); the spec accepts any registered one
COMPENSATIONS, REFERENCES, NETWORKS = (options.names(o) for o in ("compensation", "reference", "network"))


@dataclass(frozen=True)
class Design:  # [design]: which controller (docs/designs.md); the defaults are the paper's
    # spec.json leaves out a key at its default, and the section when all are
    name: str = field(default="paper", metadata=OMIT_DEFAULT)  # a cfgen.design.designs entry (checked there)
    compensation: str = field(default="paper", metadata=OMIT_DEFAULT)  # "paper" | "standard" | "none"
    reference: str = field(default="filter", metadata=OMIT_DEFAULT)  # "filter" | "exact" (y_r, y_r' directly)
    network: str = field(default="norm", metadata=OMIT_DEFAULT)  # "norm" (the paper's one scalar per step) | "weights"


@dataclass(frozen=True)
class Spec:
    name: str
    plant: Plant
    y_r: expr.Expr = field(metadata={"section": "reference"})  # [reference] y_r
    filter: Filter
    compensation: Compensation
    control: Control
    rbf: Rbf
    initial: Initial
    codegen: Codegen = field(default_factory=Codegen)
    actuator: Actuator = field(default_factory=Actuator)
    guard: Guard = field(default_factory=Guard)
    design: Design = field(default_factory=Design, metadata={"omit_empty": True})  # [design]
    # [uncertainty]: the plant that may be (simulation only); its defaults when the spec has none
    uncertainty: uncertainty.Uncertainty = field(default_factory=uncertainty.Uncertainty,
                                                 metadata={"writer": uncertainty.to_toml})
    # the file it came from, for error messages; not part of the content
    source: str = field(default="", compare=False, repr=False, metadata={"toml": False})

    @property
    def n(self) -> int:
        return self.plant.order

    def with_codegen(self, **changes: Any) -> Spec:
        """A copy with codegen settings changed (validated like the file's)."""
        d = self.to_dict()
        d["codegen"].update({k: v for k, v in changes.items() if v is not None})
        return from_dict(d, source=self.source)

    def renamed(self, name: str) -> Spec:
        _check_name(name, "name")
        return replace(self, name=name)

    def to_dict(self) -> dict[str, Any]:
        """The normalized content as the TOML file's structure, which `from_dict` reads back unchanged.

        A walk over the dataclasses: a dataclass field is a section, any other field a top-level
        key or, with metadata `section`, a key of that section; keys are the field names. Left out
        is what the reader treats as absent: None, an infinite number (no limit), a key marked
        OMIT_DEFAULT at its default, a key `derived_from` another that is set, and a key at the value its
        metadata `derived_by` (a function of the spec) gives, which the reader derives again: [guard]
        restart_after and stale_after from k and dt, so that a spec whose k changes (cfgen tune's) derives its own.
        """
        out: dict[str, Any] = {}
        for f, v in _content(self):
            if "section" in f.metadata:
                out.setdefault(f.metadata["section"], {})[f.metadata.get("key", f.name)] = _toml(v)
            elif "writer" in f.metadata:
                out[f.name] = f.metadata["writer"](v)
            elif is_dataclass(v):
                section = {g.metadata.get("key", g.name): _written(g, w) for g, w in _content(v)
                           if "derived_by" not in g.metadata or w != g.metadata["derived_by"](self)}
                if section or not f.metadata.get("omit_empty"):
                    out[f.name] = section
            else:
                out[f.name] = _toml(v)
        return out


def _content(obj: Any) -> Iterator[tuple[Field, Any]]:
    """(field, value) of each key of dataclass `obj` that to_dict writes (a field with a `writer`
    is left out when its writer gives nothing)."""
    for f in fields(obj):
        v = getattr(obj, f.name)
        derived = f.metadata.get("derived_from")
        if (not f.metadata.get("toml", True) or (v is None and "none" not in f.metadata)
                or (isinstance(v, float) and not math.isfinite(v))
                or (f.metadata.get("omit_default") and v == f.default)
                or (derived is not None and getattr(obj, derived) is not None)
                or ("writer" in f.metadata and not f.metadata["writer"](v))):
            continue
        yield f, v


def _written(f: Field, v: Any) -> Any:
    """A section key's TOML content: its writer's, the value written for None (metadata `none`), or the value's."""
    if v is None:
        return f.metadata["none"]
    return f.metadata["writer"](v) if "writer" in f.metadata else _toml(v)


def _toml(v: Any) -> Any:
    """A field's value as TOML content: tuples as lists, an expression as its text."""
    if isinstance(v, tuple):
        return [_toml(x) for x in v]
    return v.text if isinstance(v, expr.Expr) else v


def default(cls: type, name: str) -> Any:
    """The default of field `name` of dataclass `cls` (the one place each default is written)."""
    f = cls.__dataclass_fields__[name]  # type: ignore[attr-defined]
    if f.default is not MISSING:
        return f.default
    if f.default_factory is not MISSING:
        return f.default_factory()
    raise KeyError(f"{cls.__name__}.{name} has no default")


def keys(cls: type, section: str | None = None, key: bool = False) -> tuple[str, ...]:
    """The keys of a section: the fields of its dataclass, or of Spec with metadata `section`
    (`key`: with metadata `key` as the field's key, once)."""
    return tuple(dict.fromkeys(f.metadata.get("key", f.name) if key else f.name for f in fields(cls)
                               if section is None or f.metadata.get("section") == section))


def load(path: str | Path) -> Spec:
    """Read and validate a TOML spec file."""
    path = Path(path)
    where = str(path)
    import tomllib  # here: `cfgen build --order N` reads no file (10 ms of import)

    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise SpecError(where, f"cannot read spec file ({exc.strerror or exc})") from None
    try:
        data = tomllib.loads(text.check_nesting(raw.decode("utf-8"), where))  # no RecursionError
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

    SECTIONS = tuple(dict.fromkeys(f.metadata.get("section", f.name) for f in fields(Spec)
                                   if f.metadata.get("toml", True)))  # name, plant, reference, filter, ...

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

    def design(self, t: dict) -> Design:
        name = t.get("name", default(Design, "name"))
        if not isinstance(name, str) or not name:
            raise SpecError(self.where("design.name"), f"expected a design name, got {_show(name)}")
        chosen = {key: self.option(t, key) for key in options.OPTIONS}
        for key, value in chosen.items():
            needs = options.get(key, value).requires
            if any(chosen[other] != needed for other, needed in needs.items()):
                raise SpecError(self.where(f"design.{key}"), "is implemented with " + " and ".join(
                    f'{o} = "{v}"' for o, v in needs.items()) + " only (docs/designs.md)")
        return Design(name, **chosen)

    def option(self, t: dict, key: str) -> str:
        """[design] KEY: one of the option's registered values (cfgen.spec.options)."""
        v, allowed = t.get(key, default(Design, key)), options.names(key)
        if v not in allowed:
            raise SpecError(self.where(f"design.{key}"),
                            f"expected one of {', '.join(map(repr, allowed))}, got {_show(v)}")
        return v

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
        p = self.table(d, "plant", keys(Plant))
        n = self.integer(p, "plant.order", "order", lo=1, hi=MAX_ORDER)
        plant = self.plant(p, n)
        ref = self.table(d, "reference", keys(Spec, "reference"))
        if "y_r" not in ref:
            raise SpecError(self.where("reference.y_r"), "missing key")
        y_r = expr.parse(ref["y_r"], {"t"}, self.where("reference.y_r"))
        ft = self.table(d, "filter", keys(Filter))
        filt = Filter(self.per_step(ft, "filter", "beta", n, positive=True),
                      self.per_step(ft, "filter", "gamma", n, positive=True))
        ct = self.table(d, "compensation", keys(Compensation))
        comp = Compensation(self.number(ct, "compensation", "a"), self.number(ct, "compensation", "b"),
                            self.number(ct, "compensation", "c", positive=True))
        design = self.design(self.table(d, "design", keys(Design), required=False))
        kt = self.table(d, "control", keys(Control))
        eps = self.per_step(kt, "control", "eps", n, nonzero=True)
        control = Control(self.per_step(kt, "control", "k", n, positive=True), eps,
                          self.per_step(kt, "control", "sigma", n, nonneg=True),
                          self.per_step(kt, "control", "h", n, positive=True),
                          self.theta_max(kt, n, options.get("network", design.network)))
        rbf = self.rbf(self.table(d, "rbf", keys(Rbf, key=True)), n)
        initial = self.initial(self.table(d, "initial", keys(Initial), required=False), n,
                               rbf.nodes if options.get("network", design.network).vector else None,
                               design.compensation)
        codegen = self.codegen(self.table(d, "codegen", keys(Codegen), required=False))
        self.budget(n, rbf.nodes, codegen)
        actuator = self.actuator(self.table(d, "actuator", keys(Actuator), required=False))
        guard = self.guard(self.table(d, "guard", keys(Guard), required=False), n,
                           derived_x_limits(rbf, initial.x), derived_restart_after(control.k, codegen.dt))
        unc = uncertainty.read(d.get("uncertainty"), n, plant.states, plant.parameters, self.where("uncertainty"))
        return Spec(name, plant, y_r, filt, comp, control, rbf, initial, codegen, actuator, guard, design,
                    unc, self.source)

    def theta_max(self, t: dict, n: int, network: options.Value) -> tuple[float, ...] | None:
        """[control] theta_max: one bound or one per step, inf for none; default the network's (options.Value)."""
        if "theta_max" in t:
            if isinstance(t["theta_max"], float) and t["theta_max"] == math.inf:
                return None
            return self.per_step(t, "control", "theta_max", n, positive=True)
        return (network.theta_max,) * n

    # -- sections ---------------------------------------------------------------------------
    def plant(self, p: dict, n: int) -> Plant:
        states = tuple(f"x{i + 1}" for i in range(n))
        if "states" in p:
            states = tuple(self.strings(p, "plant.states", "states", n))
            seen: set[str] = set()
            for s in states:
                text.check_name(s, self.where("plant.states"), "state name", text.MAX_STATE, file_name=False)
                if s in expr.RESERVED or keyword.iskeyword(s):
                    raise SpecError(self.where("plant.states"), f"'{s}' is not usable as a state name "
                                    "(a plain identifier, not t, pi or a function)")
                if s in seen:
                    raise SpecError(self.where("plant.states"), f"state name '{s}' appears twice")
                seen.add(s)
        for key in ("g", "f"):
            if key not in p:
                raise SpecError(self.where(f"plant.{key}"), "missing key")
        params = (uncertainty.read_parameters(p["parameters"], self.where("plant.parameters"),
                                              set(states) | set(expr.RESERVED)) if "parameters" in p else ())
        names, nominal = set(states) | {q.name for q in params}, uncertainty.nominal_of(params)
        g, f = (self.plant_expressions(p, key, n, names, nominal) for key in ("g", "f"))
        f_model = (self.plant_expressions(p, "f_model", n, names, nominal) if "f_model" in p
                   else default(Plant, "f_model"))
        units = default(Plant, "units")
        if "units" in p:
            units = tuple(text.check_text(u, self.where(f"plant.units[{i + 1}]"))
                          for i, u in enumerate(self.strings(p, "plant.units", "units", n)))
        input_unit = (text.check_text(p["input_unit"], self.where("plant.input_unit")) if "input_unit" in p
                      else default(Plant, "input_unit"))
        return Plant(n, states, g, f, units, input_unit, params, f_model)

    def plant_expressions(self, p: dict, key: str, n: int, names: set[str],
                          nominal: dict[str, float]) -> tuple[expr.Expr, ...]:
        """[plant] g, f or f_model: one expression per state in the states and the named parameters,
        these bound to their nominal values (the controller sees numbers; the text keeps the names)."""
        return tuple(expr.bind(expr.parse(t, names, self.where(f"plant.{key}[{i + 1}]")), nominal)
                     for i, t in enumerate(self.items(p, f"plant.{key}", key, n)))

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
            return Rbf(nodes, width, None, tuple(centers), widths)
        rg = t.get("range", list(DEFAULT_RANGE))
        per_state = isinstance(rg, list) and len(rg) > 0 and all(isinstance(r, list) for r in rg)
        if per_state and len(rg) != n:
            raise SpecError(self.where("rbf.range"), f"expected [low, high] or a list of {n} [low_k, high_k] (one "
                            f"per state), got a list of {len(rg)}")
        spans = [self.span(r, nodes) for r in rg] if per_state else [self.span(rg, nodes)] * n
        grid = [[grid_point(lo, hi, j, nodes) for j in range(nodes)] for lo, hi in spans]
        centers = [tuple(grid[k][j] for k in range(n)) for j in range(nodes)]
        self.overlap(wk, nodes, centers)
        rng = tuple(spans) if per_state else spans[0]
        return Rbf(nodes, width, rng, tuple(centers), widths)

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
        spacing = [grid_spacing(min(c[k] for c in centers), max(c[k] for c in centers), nodes) for k in dims]
        bad = narrow_width(widths, spacing)
        if bad is not None:
            w, sp = bad
            raise SpecError(self.where("rbf.width"), f"{_fmt(w)} is less than {WIDTH_PER_SPACING:g} times the "
                            f"center spacing {sp:.4g}: the kernels would not overlap")

    def initial(self, t: dict, n: int, weights: int | None = None, compensation: str = "paper") -> Initial:
        """[initial]; `weights`: the RBF nodes of a weight-vector network (theta: n rows of nodes + 1);
        xi only with a compensation whose state it is (options.Value.state: "standard")."""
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
        xi = None
        if "xi" in t:
            owners = [v for v in options.names("compensation") if options.get("compensation", v).state == "xi"]
            if compensation not in owners:
                raise SpecError(self.where("initial.xi"), "the compensation signals xi belong to [design] "
                                "compensation = " + " or ".join(f'"{o}"' for o in owners) + f', not "{compensation}"')
            xi = self.per_step(t, "initial", "xi", n)
        return Initial(x, z, phi, theta, xi)

    def weights(self, t: dict, n: int, cols: int) -> tuple[tuple[float, ...], ...]:
        """[initial] theta of network = "weights": n lists of nodes + 1 weights (default zeros)."""
        if "theta" not in t:
            return ((0.0,) * cols,) * n
        raw, w = t["theta"], self.where("initial.theta")
        if not isinstance(raw, list) or len(raw) != n or not all(isinstance(r, list) and len(r) == cols for r in raw):
            raise SpecError(w, f"expected {n} lists of {cols} weights (rbf.nodes + 1, the last the bias node's)")
        return tuple(tuple(_finite(v, w, "initial.theta") for v in r) for r in raw)

    def codegen(self, t: dict) -> Codegen:
        real = t.get("real", default(Codegen, "real"))
        if real not in REALS:
            raise SpecError(self.where("codegen.real"), f"expected one of {', '.join(REALS)}, got {_show(real)}")
        integrator = t.get("integrator", default(Codegen, "integrator"))
        known = integrators.names()  # the registry now: an integrator registered at run time counts
        if integrator not in known:
            raise SpecError(self.where("codegen.integrator"),
                            f"expected one of {', '.join(known)}, got {_show(integrator)}")
        dt = self.number(t, "codegen", "dt", positive=True) if "dt" in t else default(Codegen, "dt")
        allow = t.get("allow_unstable_dt", default(Codegen, "allow_unstable_dt"))
        if not isinstance(allow, bool):
            raise SpecError(self.where("codegen.allow_unstable_dt"), f"expected true or false, got {_show(allow)}")
        budget = (self.integer(t, "codegen.max_operations", "max_operations", lo=1, hi=limits.MAX_OPERATIONS_CAP)
                  if "max_operations" in t else default(Codegen, "max_operations"))
        return Codegen(real, dt, integrator, allow, budget)

    def budget(self, n: int, nodes: int, cg: Codegen) -> None:
        est = operations_estimate(n, nodes, INTEGRATOR_COST[cg.integrator])
        if est > cg.max_operations:
            raise SpecError(self.where("rbf.nodes"), (
                f"order {n} with {nodes} nodes and {cg.integrator} is about {est:,} operations to generate "
                f"(n*N*(n+1)/2 RBF terms x {INTEGRATOR_COST[cg.integrator]:g} for {cg.integrator}), beyond the "
                f"budget of {cg.max_operations:,}: lower plant.order or rbf.nodes, change codegen.integrator, "
                "or raise codegen.max_operations"))

    def actuator(self, t: dict) -> Actuator:
        lo = self.number(t, "actuator", "u_min") if "u_min" in t else default(Actuator, "u_min")
        hi = self.number(t, "actuator", "u_max") if "u_max" in t else default(Actuator, "u_max")
        if not lo < hi:
            raise SpecError(self.where("actuator.u_max"), f"expected u_min < u_max, got {_fmt(lo)} and {_fmt(hi)}")
        return Actuator(lo, hi)

    def guard(self, t: dict, n: int, derived: tuple[tuple[float, ...], tuple[float, ...]],
              derived_restart: int) -> Guard:
        w = self.where("guard.g_floor")
        floor = _finite(t["g_floor"], w) if "g_floor" in t else default(Guard, "g_floor")
        if floor < 0:
            raise SpecError(w, f"must be >= 0, got {_fmt(floor)}")
        _in_range(floor, "guard.g_floor", w)
        safe = t.get("safe_u", default(Guard, "safe_u"))
        if safe not in SAFE_U:
            raise SpecError(self.where("guard.safe_u"), f"expected one of {', '.join(SAFE_U)}, got {_show(safe)}")
        x_min: tuple[float, ...] | None
        x_max: tuple[float, ...] | None
        if "x_min" not in t and "x_max" not in t:  # the spec gives no limits: the derived ones
            x_min, x_max = derived
        else:  # the spec's own; a side it leaves out has none
            x_min, x_max = (self.x_limit(t, key, n) for key in ("x_min", "x_max"))
        if x_min is not None and x_max is not None:
            for i, (lo, hi) in enumerate(zip(x_min, x_max, strict=True)):
                if not lo < hi:
                    raise SpecError(self.where("guard.x_max"),
                                    f"expected x_min < x_max, got {_fmt(lo)} and {_fmt(hi)} (index {i + 1})")
        u_abs_max = (self.number(t, "guard", "u_abs_max", positive=True) if "u_abs_max" in t
                     else default(Guard, "u_abs_max"))
        restart, stale = (self.integer(t, f"guard.{key}", key, lo=0, hi=limits.MAX_RESTART_AFTER)
                          if key in t else derived_restart for key in ("restart_after", "stale_after"))
        return Guard(floor, safe, x_min, x_max, u_abs_max, restart, stale)

    def x_limit(self, t: dict, key: str, n: int) -> tuple[float, ...] | None:
        """[guard] x_min or x_max as the spec gives it: one value or one per state; absent, or -inf (x_min)
        or inf (x_max): no limit."""
        if key not in t or (isinstance(t[key], float) and t[key] == NO_X_LIMIT[key]):
            return None
        return self.per_step(t, "guard", key, n)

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


def derived_restart_after(k: tuple[float, ...], dt: float) -> int:
    """The default [guard] restart_after (docs/faults.md): RESTART_TIME_CONSTANTS of the slowest designed
    error time constant, 1 / min_i k_i, in samples of dt, rounded up, at least RESTART_MIN_SAMPLES (and at
    most limits.MAX_RESTART_AFTER). After that long open loop the controller's filters and compensation
    signals no longer describe the plant: NAME_step restarts from the measurement."""
    samples = RESTART_TIME_CONSTANTS / (min(k) * dt)
    return int(min(max(RESTART_MIN_SAMPLES, math.ceil(samples * (1 - 1e-12))), limits.MAX_RESTART_AFTER))


def derived_x_limits(rbf: Rbf, x0: tuple[float, ...]) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The default [guard] x_min, x_max (docs/limits.md): per state, the interval spanned by the RBF
    centers' coordinate and x_i(0), at least one kernel width either side of its middle, widened
    X_LIMIT_FACTOR times about its middle (within the accepted range of the keys)."""
    lo, hi = [], []
    for k, x in enumerate(x0):
        vals = [c[k] for c in rbf.centers] + [x]
        mid = (min(vals) + max(vals)) / 2
        half = X_LIMIT_FACTOR * max((max(vals) - min(vals)) / 2, rbf.width_of(k))
        lo.append(max(mid - half, RANGES["guard.x_min"].lo))
        hi.append(min(mid + half, RANGES["guard.x_max"].hi))
    return tuple(lo), tuple(hi)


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
