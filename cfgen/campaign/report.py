"""The report of a campaign: a summary (the JSON), its text, and the figures.

    s = summary(c, command)          # dict: success rate and Wilson interval, percentiles, counts, worst
    text(s)                          # what `cfgen robust` prints
    write(c, s, out_dir)             # report.json and robust-*.png (output's rules: atomic, never foreign)

A diverged plant's error is infinite; the JSON writes it as null (JSON has no infinity), its
`diverged` flag says why. The same campaign gives the same JSON, byte for byte.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from cfgen.campaign import run as runmod
from cfgen.campaign import stats
from cfgen.core import output
from cfgen.spec.folder import spec_hash

WORST = 5


def _num(v: float) -> float | None:
    """A figure for the JSON: finite numbers to 6 significant digits, inf as None."""
    return None if not math.isfinite(v) else float(f"{v:.6g}")


def _pct(values: np.ndarray) -> dict[str, float | None]:
    return {k: _num(v) for k, v in stats.percentiles(values).items()}


def _names(c: runmod.Campaign) -> tuple[str, ...]:
    return tuple(q.name for q in c.spec.plant.parameters)


def worst_cases(c: runmod.Campaign, count: int = WORST) -> list[int]:
    """The plants that tracked worst: diverged first (the earliest first), then by peak error."""
    r = c.results
    key = [(-r[i, 5], r[i, 6] if r[i, 5] else 0.0, -r[i, 0], i) for i in range(c.samples)]
    return [k[-1] for k in sorted(key)[:count]]


def _case(c: runmod.Campaign, i: int, command: str) -> dict[str, Any]:
    f = dict(zip(runmod.RESULT, c.results[i], strict=True))
    return {"case": i, "values": {k: _num(v) for k, v in c.scenarios[i].values(_names(c)).items()},
            "peak_error": _num(f["peak_error"]), "rms_error": _num(f["rms_error"]), "peak_u": _num(f["peak_u"]),
            "refused": int(f["refused"]), "diverged": bool(f["diverged"]),
            "diverged_at_s": _num(f["steps"] * c.spec.codegen.dt) if f["diverged"] else None,
            "reproduce": f"{command} --seed {c.seed} --case {i}"}


def summary(c: runmod.Campaign, command: str) -> dict[str, Any]:
    r, ok = c.results, c.success()
    lo, hi = stats.wilson(int(ok.sum()), c.samples)
    nom = c.nominal.figures
    return {
        "spec": c.spec.name, "spec_hash": spec_hash(c.spec),
        "controller_sha256": hashlib.sha256((c.folder / f"{c.spec.name}.c").read_bytes()).hexdigest(),
        "samples": c.samples, "seed": c.seed,
        "duration_s": c.duration, "dt": c.spec.codegen.dt, "scored_from_s": _num(c.tail_from * c.spec.codegen.dt),
        "amplitude": _num(c.amplitude), "tolerance": c.spec.uncertainty.tolerance, "threshold": _num(c.threshold),
        "uncertainty": {"given": c.spec.uncertainty.given, "f_scale": list(c.spec.uncertainty.f_scale),
                        "noise": list(c.spec.uncertainty.noise), "delay": c.spec.uncertainty.delay,
                        "x0_offset": list(c.spec.uncertainty.x0_offset),
                        "disturbance": c.spec.uncertainty.disturbance is not None,
                        "parameters": {q.name: {"nominal": q.nominal, "ends": list(q.ends),
                                                "distribution": "uniform" if q.sd is None else "normal"}
                                       for q in c.spec.plant.parameters}},
        "success": {"count": int(ok.sum()), "rate": _num(ok.mean()) if c.samples else None,
                    "wilson95": [_num(lo), _num(hi)]},
        "peak_error": _pct(r[:, 0]), "rms_error": _pct(r[:, 1]), "peak_u": _pct(r[:, 2]),
        "refused": {"plants": int((r[:, 3] > 0).sum()), "samples": int(r[:, 3].sum())},
        "saturated": {"plants": int((r[:, 4] > 0).sum()), "samples": int(r[:, 4].sum())},
        "diverged": int(r[:, 5].sum()),
        "nominal": {"peak_error": _num(nom["peak_error"]), "rms_error": _num(nom["rms_error"]),
                    "peak_u": _num(nom["peak_u"]), "refused": int(nom["refused"]), "diverged": bool(nom["diverged"])},
        "worst": [_case(c, i, command) for i in worst_cases(c)],
    }


def to_json(s: dict[str, Any]) -> bytes:
    return (json.dumps(s, indent=2, sort_keys=True) + "\n").encode()


def _show(v: float | None, digits: int = 4) -> str:
    return "diverged" if v is None else f"{v:.{digits}g}"


def text(s: dict[str, Any]) -> str:
    sc = s["success"]
    rate = "n/a" if sc["rate"] is None else f"{100 * sc['rate']:.2f}%"
    lines = [
        f"cfgen robust: {s['spec']}: {s['samples']} plants of its uncertainty (seed {s['seed']}), "
        f"{s['duration_s']:g} s each, scored from {s['scored_from_s']:g} s",
        f"  tracks (no divergence, no refused sample, peak |y - y_r| <= {s['tolerance']:g} x amplitude "
        f"{_show(s['amplitude'])} = {_show(s['threshold'])}): {sc['count']} of {s['samples']}, {rate} "
        f"(95% Wilson interval {100 * (sc['wilson95'][0] or 0):.2f}% to {100 * (sc['wilson95'][1] or 0):.2f}%)",
        f"  nominal plant: peak error {_show(s['nominal']['peak_error'])}, RMS {_show(s['nominal']['rms_error'])}, "
        f"peak |u| {_show(s['nominal']['peak_u'])}",
        "  percentile        p50          p90          p99          max",
    ]
    for key, label in (("peak_error", "peak error"), ("rms_error", "RMS error"), ("peak_u", "peak |u|")):
        p = s[key]
        lines.append(f"  {label:<14}" + "".join(f"{_show(p[q]):>13}" for q in ("p50", "p90", "p99", "max")))
    lines.append(f"  diverged: {s['diverged']} plants; refused samples: {s['refused']['samples']} in "
                 f"{s['refused']['plants']} plants; saturated samples: {s['saturated']['samples']} in "
                 f"{s['saturated']['plants']} plants")
    lines.append("  worst plants:")
    for w in s["worst"]:
        vals = ", ".join(f"{k} = {_show(v)}" for k, v in w["values"].items()
                         if v not in (0.0, None) and k != "noise_seed")
        at = f" at {w['diverged_at_s']:g} s" if w["diverged"] else ""
        lines.append(f"    case {w['case']}: peak error {_show(w['peak_error'])}{at}; {vals or 'nominal values'}")
        lines.append(f"      reproduce: {w['reproduce']}")
    return "\n".join(lines) + "\n"


# -- figures -----------------------------------------------------------------------------------
def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, metadata={"Software": None})
    return buf.getvalue()


def figures(c: runmod.Campaign, s: dict[str, Any]) -> dict[str, bytes]:
    """robust-hist.png (the peak error's histogram), robust-worst.png (the worst plants' error
    against the nominal's), robust-drivers.png (the peak error against each uncertain quantity)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = {}
    with plt.rc_context({"text.usetex": False, "text.parse_math": False}):
        for name, draw in (("robust-hist.png", _histogram), ("robust-worst.png", _worst),
                           ("robust-drivers.png", _drivers)):
            fig = draw(plt, c, s)
            out[name] = _png(fig)
            plt.close(fig)
    return out


def _histogram(plt, c: runmod.Campaign, s: dict[str, Any]):
    """The peak error's histogram (log bins when it spreads), the tolerance marked."""
    peak = c.results[:, 0]
    finite = peak[np.isfinite(peak)]
    fig, ax = plt.subplots(figsize=(6, 3.6))
    if finite.size:
        lo, hi = max(float(finite.min()), 1e-12), max(float(finite.max()), 1e-11)
        bins = list(np.logspace(math.log10(lo), math.log10(hi * 1.0001), 40)) if hi > lo else 10
        ax.hist(finite, bins=bins, color="tab:blue")
        if hi > lo:
            ax.set_xscale("log")
    ax.axvline(c.threshold, color="tab:red", label="tolerance")
    ax.set_xlabel("peak |y - y_r| on the second half")
    ax.set_ylabel("plants")
    ax.set_title(f"{c.spec.name}: {c.samples} plants, {s['diverged']} diverged (not shown)")
    ax.legend()
    return fig


def _worst(plt, c: runmod.Campaign, s: dict[str, Any]):
    """The worst plants' tracking error against the nominal plant's, each run again with its trace."""
    fig, ax = plt.subplots(figsize=(6, 3.6))
    tr = c.nominal.trace
    if tr is not None:
        ax.plot(tr[:, 0], tr[:, 1] - tr[:, 2], color="black", lw=1.2, label="nominal")
    for w in s["worst"]:
        one = c.trace(w["case"])
        if one.trace is not None and len(one.trace):
            err = np.clip(one.trace[:, 1] - one.trace[:, 2], -1e3, 1e3)
            ax.plot(one.trace[:, 0], err, lw=0.8, label=f"case {w['case']}")
    ax.set_yscale("symlog", linthresh=max(c.threshold, 1e-9))
    ax.set_xlabel("t (s)")
    ax.set_ylabel("y - y_r")
    ax.set_title("the worst plants against the nominal")
    ax.legend(fontsize=7)
    return fig


def _drivers(plt, c: runmod.Campaign, s: dict[str, Any]):
    """The peak error against each quantity the plants drew differently (a diverged plant at the top, red)."""
    peak = c.results[:, 0]
    names = list(c.scenarios[0].values(_names(c))) if c.samples else []
    varying = [k for k in names if len({sc.values(_names(c))[k] for sc in c.scenarios}) > 1 and k != "noise_seed"]
    cols = max(1, min(3, len(varying)))
    rows_ = max(1, math.ceil(len(varying) / cols))
    fig, axes = plt.subplots(rows_, cols, figsize=(3.2 * cols, 2.6 * rows_), squeeze=False)
    shown = np.where(np.isfinite(peak), peak, np.nan)
    top = float(np.nanmax(shown)) * 2 if np.isfinite(shown).any() else 1.0
    for ax, k in zip(axes.flat, varying, strict=False):
        v = np.array([sc.values(_names(c))[k] for sc in c.scenarios])
        ax.scatter(v, np.where(np.isfinite(peak), peak, top), s=3,
                   c=np.where(np.isfinite(peak), 0, 1), cmap="coolwarm", vmin=0, vmax=1)
        ax.axhline(c.threshold, color="tab:red", lw=0.8)
        ax.set_yscale("log")
        ax.set_xlabel(k)
    for ax in list(axes.flat)[len(varying):]:
        ax.axis("off")
    fig.suptitle("peak error against each uncertain quantity (diverged at the top, red)")
    fig.tight_layout()
    return fig


def write(c: runmod.Campaign, s: dict[str, Any], out_dir: Path) -> list[Path]:
    """report.json, report.txt and the figures, as a folder of cfgen's written whole (output's rules:
    a folder that is not cfgen's is refused, nothing is half-written)."""
    files = {"report.json": to_json(s), "report.txt": text(s).encode(), **figures(c, s)}
    return output.write_folder(files, Path(out_dir)).files
