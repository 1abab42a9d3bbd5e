"""The plant that is not the model: named plant parameters and the spec's [uncertainty] section.

    [plant.parameters]                 # usable in f and g; the controller is built at `nominal`
    m = { nominal = 0.1, range = [0.08, 0.12] }           # drawn uniform on the range
    k = { nominal = 2.0, sd = 0.1, range = [1.5, 2.5] }   # drawn normal, clipped to the range
    [uncertainty]                      # simulation only: the controller never sees any of it
    f_scale = [0.5, 2.0]               # the unknown part of each f_i (f_i - f_model_i) scaled
    noise = 1e-3                       # sensor noise sd: one value, or one per state (state units)
    delay = 1                          # samples of delay on u, at most (0..delay)
    x0_offset = [0.1, 0.0]             # x(0) offset, at most, per state
    disturbance = ["0", "0.2*sin(3*t)"]  # added to each plant equation: an expression in t and states
    tolerance = 0.2                    # a run tracks: peak |y - y_r| on its second half <= this x amplitude

With no [uncertainty] section the default set applies: f x [0.5, 2], a noise sd of 1e-3 times
each state's scale and 1 sample of delay. A state's scale is stated in the spec by [uncertainty]
scale (its typical magnitude, in its units), else it is 1.

A `Scenario` is one plant: values for every uncertain quantity. `corners(spec)` are the fixed
scenarios a robust tune scores and the tables report (nominal, each end of f_scale, seeded noise
runs, the delay, the offsets, the parameters' ends, the disturbance); `draw(spec, seed, i)` is the
i-th Monte-Carlo plant of a campaign, from the seed and i alone (so the same seed gives the same
plants in any order, on any number of workers).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cfgen.core.errors import SpecError
from cfgen.spec import expr
from cfgen.spec.limits import MAX_DELAY, RANGES

DEFAULT_F_SCALE = (0.5, 2.0)
DEFAULT_NOISE = 1e-3      # times each state's scale
DEFAULT_DELAY = 1
DEFAULT_TOLERANCE = 0.2   # of the reference's amplitude (as check's default --max-error-fraction)
NOISE_SEEDS = 3           # seeded noise runs among the corners
KEYS = ("f_scale", "noise", "delay", "x0_offset", "disturbance", "scale", "tolerance")
PARAMETER_KEYS = ("nominal", "range", "sd")


@dataclass(frozen=True)
class Parameter:
    """A named plant parameter: the controller uses `nominal`, a simulated plant a drawn value."""

    name: str
    nominal: float
    range: tuple[float, float] | None = None  # drawn uniform on it (or clipped to it with sd)
    sd: float | None = None                   # drawn normal around nominal

    @property
    def ends(self) -> tuple[float, float]:
        """The lowest and highest value it takes (the range, else nominal +- 3 sd)."""
        if self.range is not None:
            return self.range
        sd = self.sd or 0.0
        return self.nominal - 3 * sd, self.nominal + 3 * sd

    def sample(self, rng: np.random.Generator) -> float:
        lo, hi = self.ends
        if self.sd is None:
            return float(rng.uniform(lo, hi)) if hi > lo else self.nominal
        return float(np.clip(rng.normal(self.nominal, self.sd), lo, hi))


@dataclass(frozen=True)
class Uncertainty:
    """[uncertainty]: what the simulated plant may be; every per-state value has n entries."""

    f_scale: tuple[float, float] = DEFAULT_F_SCALE
    noise: tuple[float, ...] = ()             # sd per state (absolute)
    delay: int = DEFAULT_DELAY
    x0_offset: tuple[float, ...] = ()         # per state
    disturbance: tuple[expr.Expr, ...] | None = None  # per plant equation, in t and the states
    scale: tuple[float, ...] = ()             # per state: the noise default's unit
    tolerance: float = DEFAULT_TOLERANCE
    given: bool = field(default=False, compare=False)  # the spec has the section (else the defaults)


@dataclass(frozen=True)
class Scenario:
    """One plant of the uncertainty: the values a closed-loop run takes as runtime data."""

    label: str
    f_scale: float = 1.0
    noise: tuple[float, ...] = ()             # sd per state; () = none
    noise_seed: int = 0
    delay: int = 0
    x0_offset: tuple[float, ...] = ()         # () = none
    disturbance: float = 0.0                  # factor on the spec's disturbance expressions
    parameters: tuple[float, ...] = ()        # values of the spec's parameters, in their order; () = nominal

    def values(self, names: tuple[str, ...]) -> dict[str, float]:
        """The drawn values by name, for a report: f_scale, delay, noise_seed, disturbance, x0+, p."""
        out = {"f_scale": self.f_scale, "delay": float(self.delay), "noise_seed": float(self.noise_seed),
               "disturbance": self.disturbance}
        out.update({f"x0_offset[{i + 1}]": v for i, v in enumerate(self.x0_offset)})
        out.update(dict(zip(names, self.parameters, strict=False)))
        return out


# -- reading ---------------------------------------------------------------------------------
def _number(v: Any, where: str, key: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise SpecError(where, f"expected a finite number, got {str(v)[:60]!r}")
    RANGES[key].check(float(v), where)
    return float(v)


def _per_state(v: Any, n: int, where: str, key: str) -> tuple[float, ...]:
    if isinstance(v, list):
        if len(v) != n:
            raise SpecError(where, f"expected one value or a list of {n}, got a list of {len(v)}")
        return tuple(_number(x, f"{where}[{i + 1}]" if n > 1 else where, key) for i, x in enumerate(v))
    return (_number(v, where, key),) * n


def read_parameters(t: Any, where: str, reserved: set[str]) -> tuple[Parameter, ...]:
    """[plant.parameters]: name = { nominal = ..., range = [lo, hi], sd = ... }."""
    if not isinstance(t, dict):
        raise SpecError(where, "expected a table of parameters (name = { nominal = ..., range = [lo, hi] })")
    out = []
    for name, spec in t.items():
        w = f"{where}.{name}"
        if not isinstance(name, str) or not name.isidentifier() or name in reserved or len(name) > 32:
            raise SpecError(w, "a parameter name is a plain identifier, not a state, t, pi or a function")
        if not isinstance(spec, dict):
            spec = {"nominal": spec}
        unknown = [k for k in spec if k not in PARAMETER_KEYS]
        if unknown:
            raise SpecError(f"{w}.{unknown[0]}"[:200], f"unknown key (expected one of: {', '.join(PARAMETER_KEYS)})")
        if "nominal" not in spec:
            raise SpecError(f"{w}.nominal", "missing key")
        nominal = _number(spec["nominal"], f"{w}.nominal", "plant.parameters")
        rng = None
        if "range" in spec:
            r = spec["range"]
            if not isinstance(r, list) or len(r) != 2:
                raise SpecError(f"{w}.range", "expected [low, high]")
            lo, hi = (_number(v, f"{w}.range", "plant.parameters") for v in r)
            if not lo <= nominal <= hi:
                raise SpecError(f"{w}.range", f"expected low <= nominal <= high, got [{lo:g}, {hi:g}] "
                                f"around {nominal:g}")
            rng = (lo, hi)
        sd = None
        if "sd" in spec:
            sd = _number(spec["sd"], f"{w}.sd", "plant.parameters")
            if sd < 0:
                raise SpecError(f"{w}.sd", f"must be >= 0, got {sd:g}")
        out.append(Parameter(name, nominal, rng, sd))
    return tuple(out)


def read(t: Any, n: int, states: tuple[str, ...], parameters: tuple[Parameter, ...],
         where: str) -> Uncertainty:
    """[uncertainty], or its defaults when the section is absent (t = None)."""
    scale = _scale_of(n)
    if t is None:
        return Uncertainty(noise=tuple(DEFAULT_NOISE * s for s in scale), x0_offset=(0.0,) * n, scale=scale)
    if not isinstance(t, dict):
        raise SpecError(where, "expected a table")
    for key in t:
        if key not in KEYS:
            raise SpecError(f"{where}.{str(key)[:60]}", f"unknown key (expected one of: {', '.join(KEYS)})")
    if "scale" in t:
        scale = _per_state(t["scale"], n, f"{where}.scale", "uncertainty.scale")
    f_scale = DEFAULT_F_SCALE
    if "f_scale" in t:
        raw = t["f_scale"]
        pair = raw if isinstance(raw, list) else [raw, raw]
        if len(pair) != 2:
            raise SpecError(f"{where}.f_scale", "expected [low, high] or one factor")
        lo, hi = (_number(v, f"{where}.f_scale", "uncertainty.f_scale") for v in pair)
        if lo > hi:
            raise SpecError(f"{where}.f_scale", f"expected low <= high, got [{lo:g}, {hi:g}]")
        f_scale = (lo, hi)
    noise = (_per_state(t["noise"], n, f"{where}.noise", "uncertainty.noise") if "noise" in t
             else tuple(DEFAULT_NOISE * s for s in scale))
    delay = DEFAULT_DELAY
    if "delay" in t:
        d = t["delay"]
        if isinstance(d, bool) or not isinstance(d, int) or not 0 <= d <= MAX_DELAY:
            raise SpecError(f"{where}.delay", f"expected an integer from 0 to {MAX_DELAY} (samples), got {str(d)[:60]}")
        delay = d
    x0 = (_per_state(t["x0_offset"], n, f"{where}.x0_offset", "uncertainty.x0_offset") if "x0_offset" in t
          else (0.0,) * n)
    disturbance = None
    if "disturbance" in t:
        raw = t["disturbance"]
        if not isinstance(raw, list) or len(raw) != n:
            raise SpecError(f"{where}.disturbance", f"expected a list of {n} expressions (one per plant "
                            f"equation, \"0\" for none)")
        names = set(states) | {"t"} | {p.name for p in parameters}
        disturbance = tuple(expr.parse(e, names, f"{where}.disturbance[{i + 1}]") for i, e in enumerate(raw))
    tol = _number(t["tolerance"], f"{where}.tolerance", "uncertainty.tolerance") if "tolerance" in t \
        else DEFAULT_TOLERANCE
    return Uncertainty(f_scale, noise, delay, x0, disturbance, scale, tol, given=True)


def _scale_of(n: int) -> tuple[float, ...]:
    """Each state's scale when the spec states none: 1 (the default noise is then 1e-3 in the
    state's own units)."""
    return (1.0,) * n


def to_toml(u: Uncertainty) -> dict[str, Any] | None:
    """The section as spec.json writes it (None: the defaults, no section)."""
    if not u.given:
        return None
    out: dict[str, Any] = {"f_scale": list(u.f_scale), "noise": list(u.noise), "delay": u.delay,
                           "x0_offset": list(u.x0_offset), "scale": list(u.scale), "tolerance": u.tolerance}
    if u.disturbance is not None:
        out["disturbance"] = [e.text for e in u.disturbance]
    return out


def parameters_to_toml(ps: tuple[Parameter, ...]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for p in ps:
        d: dict[str, Any] = {"nominal": p.nominal}
        if p.range is not None:
            d["range"] = list(p.range)
        if p.sd is not None:
            d["sd"] = p.sd
        out[p.name] = d
    return out


# -- scenarios -------------------------------------------------------------------------------
def corners(u: Uncertainty, parameters: tuple[Parameter, ...]) -> list[Scenario]:
    """The fixed scenarios: nominal, each end of f_scale, NOISE_SEEDS seeded noise runs, the delay,
    the offsets (both signs), every parameter at each end (the others nominal), the disturbance."""
    out = [Scenario("nominal")]
    lo, hi = u.f_scale
    out += [Scenario(f"f x {v:g}", f_scale=v) for v in dict.fromkeys((lo, hi)) if v != 1.0]
    if any(u.noise):
        out += [Scenario(f"noise (seed {s})", noise=u.noise, noise_seed=s) for s in range(1, NOISE_SEEDS + 1)]
    if u.delay:
        out.append(Scenario(f"delay {u.delay}", delay=u.delay))
    if any(u.x0_offset):
        out += [Scenario(f"x0 {sign}offset", x0_offset=tuple(s * v for v in u.x0_offset))
                for sign, s in (("+", 1.0), ("-", -1.0))]
    nominal = tuple(p.nominal for p in parameters)
    for i, p in enumerate(parameters):
        for end in dict.fromkeys(p.ends):
            if end != p.nominal:
                vals = nominal[:i] + (end,) + nominal[i + 1:]
                out.append(Scenario(f"{p.name} = {end:g}", parameters=vals))
    if u.disturbance is not None:
        out.append(Scenario("disturbance", disturbance=1.0))
    return out


def draw(u: Uncertainty, parameters: tuple[Parameter, ...], seed: int, i: int) -> Scenario:
    """The i-th Monte-Carlo plant of the campaign `seed`: a function of (seed, i) alone. f_scale
    uniform on its range; noise at its sd with a seed of its own; delay uniform on 0..delay;
    each offset uniform on +-x0_offset; the disturbance's factor uniform on [0, 1]; each parameter
    as it says."""
    rng = np.random.default_rng([seed, i])
    lo, hi = u.f_scale
    f = float(rng.uniform(lo, hi)) if hi > lo else lo
    noise_seed = int(rng.integers(1, 2**31 - 1))
    delay = int(rng.integers(0, u.delay + 1)) if u.delay else 0
    x0 = tuple(float(rng.uniform(-v, v)) if v else 0.0 for v in u.x0_offset)
    dist = float(rng.uniform(0.0, 1.0)) if u.disturbance is not None else 0.0
    ps = tuple(p.sample(rng) for p in parameters)
    return Scenario(f"sample {i}", f, u.noise if any(u.noise) else (), noise_seed, delay,
                    x0 if any(x0) else (), dist, ps)


def nominal_of(parameters: tuple[Parameter, ...]) -> dict[str, float]:
    return {p.name: p.nominal for p in parameters}
