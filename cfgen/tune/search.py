"""`cfgen tune`: search a spec's parameters for a closed loop that tracks within its actuator.

The cost of a candidate (stated in the output file, docs/tuning.md) on one scenario of the plant:

    cost = rms_2nd_half + w_u * peak|u| / u_ref

and, in a robust tune (the default), the worst of it over the scenarios of the spec's uncertainty
(`tunescore.scenarios`: the corners of [uncertainty]), every constraint below holding in every scenario;
the tune ends with a robust verdict (`robust_verdict`: within tolerance x amplitude under every
scenario, or not: exit status NOT_TRACKED = 3). --nominal scores the nominal plant alone.

rms_2nd_half: RMS of y - y_r over the samples t_k >= duration/2 of the sampled-data loop at the
spec's dt; peak|u|: the largest |u| over the whole run; u_ref: the actuator bound max(|u_min|,
|u_max|) when there is one, else the spec's own peak |u| (1 if its run fails). A candidate is
feasible when (checked in this order, the first failure ranks it):

    1. the integrator is stable at dt on the linear blocks (|R(dt lambda)| < 1 for the filters'
       and compensation's eigenvalues and -sigma_i; cost 1e4 + ...);
    2. the continuous loop linearized at the initial state, theta frozen (as `cfgen check`),
       has every eigenvalue in the open left half-plane (cost 1e3 + ...);
    3. the C loop completes: no refused sample, |x_i| < x_bound, all finite (cost 1e2 + the
       fraction of the run not reached);
    4. u_min <= u <= u_max at every sample (cost + 1 + 10 x the relative excess): the commanded
       alpha_n, before any clamp, or the applied u when the design absorbs the clamp (the standard
       compensation with [actuator] limits, `absorbs_saturation`).

Of the feasible candidates, only those that track no worse than the spec's own (rms_2nd_half) may
replace it (`candidates`); when none does, the spec's own parameters and design are kept.

The search (CMA-ES, pycma, fixed seeds) works in scaled coordinates: decades for the positive
parameters, a zero plateau then decades for a and b (so a = 0 or b = 0 is reachable), the RBF
range (each, when per coordinate) as a center and a half-span. The design options ([design]
compensation in paper, standard, none; reference in filter, exact; and network = "weights" with
the paper's compensation and filter, labelled "paper/filter/weights") are a categorical choice: an arm is one CMA-ES run
of one design from one start (the spec's own values, then seeded random points, the same
points for every design), and successive halving shares the evaluations among the arms: each
round gives every surviving arm the same number of whole generations and keeps the better half
(by the best cost each has found), until one arm has the rest of the budget. A design's
parameters that it does not read (a, b, c without the paper's compensation; beta_1, gamma_1
with the exact reference; eps with weights) stay at the spec's values. --keep-design searches the spec's own
design only. Every candidate's numbers are rounded to 6 significant digits before it is
evaluated, so the file holds exactly what was measured. The budget counts evaluations (the
result is a function of spec, seed and evaluations); --budget seconds, when given, stops it early
(by default there is no time limit, so the evaluations always finish).
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from cfgen import family
from cfgen.campaign import loop as campaign_loop
from cfgen.core.errors import SpecError
from cfgen.spec import options
from cfgen.spec.schema import Spec
from cfgen.tune import parametric
from cfgen.tune import score as tunescore
from cfgen.tune.file import api_changes, check_out, comment_text, tuned_dict, unread, write_atomic
from cfgen.tune.outcome import Confirmation, Outcome, candidates, confirmation_ranks, figures, number_text, verdict
from cfgen.tune.parameters import Evaluation, Run
from cfgen.tune.score import NOT_TRACKED, Scenarios, dt_failure, rbf_overlap, scenarios  # noqa: F401
from cfgen.tune.space import DIGITS, Space, design_choices, label, round_sig, rule_point, unused, with_network  # noqa: F401

W_U = 1e-3  # default weight of peak|u| / u_ref in the cost
SIGMA0 = 0.3  # CMA-ES initial step, in scaled units (decades)
X_BOUND = 1e4  # |x_i| above X_BOUND * max(1, |x0|, |rbf range|) counts as diverged
MARGIN = 1e-9  # an eigenvalue with real part above -MARGIN * max(1, |lambda|) is not stable


def absorbs_saturation(spec: Spec) -> bool:
    """The design absorbs the actuator clamp: the standard compensation's xi_n' = ... + g_n (sat(u0) - u0)
    (docs/designs.md) takes up u0 beyond the [actuator] limits, so only the applied u is bounded. Without
    limits the C does not clamp, and the applied u is the commanded one."""
    return options.of(spec, "compensation").absorbs_saturation and spec.actuator.limited


def refuse_unsupported(spec: Spec) -> None:
    """A one-line SpecError for a spec whose design the parametric loop cannot search: a registered design
    other than the built-in one."""
    ds, where = spec.design, spec.source or spec.name
    if ds.name != "paper":
        raise SpecError(f"{where}: design.name", f"cfgen tune searches the built-in design only, not {ds.name!r}")


# -- one candidate -----------------------------------------------------------------------------
@dataclass
class TuneProblem:
    """The tuning problem of one design: a spec, its parametric loop, the plants a candidate is scored on and
    the cost's settings."""

    spec: Spec
    loop: parametric.Loop
    duration: float
    u_lo: float  # bounds of alpha_n; -inf / inf when none
    u_hi: float
    w_u: float = W_U
    u_ref: float = 1.0
    x_bound: float = 1e6
    integrators: tuple[str, ...] = ()
    scen: Scenarios | None = None  # the plants a candidate is scored on (None: the nominal alone)
    substeps: int = 10  # RK4 sub-steps of the plant per sample (the reference's 10; cfgen robust's 4 when robust)
    hard: int = 0  # the scenario that set the cost of the last best candidate: run first after the nominal
    loops: int = 0  # closed loops run so far (an evaluation runs one per scenario, fewer when it stops early)

    @property
    def rows(self) -> tuple[np.ndarray | None, ...]:
        return self.scen.rows if self.scen is not None else (None,)

    def label(self, j: int) -> str:
        return self.scen.labels[j] if self.scen is not None else "nominal"

    def hardest(self, ev: Evaluation) -> int:
        """The index of the scenario that set ev's cost (the nominal's, 0, when unknown)."""
        labels = self.scen.labels if self.scen is not None else ()
        return labels.index(ev.worst) if ev.worst in labels else 0

    @property
    def bounded(self) -> bool:
        return math.isfinite(self.u_lo) or math.isfinite(self.u_hi)

    @property
    def absorbs(self) -> bool:
        """The bound holds for the applied u (after the actuator clamp), not the commanded alpha_n: the
        design absorbs the clamp (`absorbs_saturation`)."""
        return absorbs_saturation(self.spec)

    def screen(self, p: np.ndarray) -> Evaluation | None:
        """The cheap checks (dt, linearization) in Python; None when the C loop should run."""
        layout, n = self.loop.layout, self.spec.n
        A = self.loop.linear_block(p)
        fail = dt_failure(np.linalg.eigvals(A) if A.size else np.zeros(0, complex), self.loop.explicit_rates(p),
                          float(self.spec.codegen.dt), self.integrators)
        if fail > 0:
            return Evaluation(p, 1e4 + min(fail, 1e3), False, "dt beyond the integrator's stability limit")
        if layout.ranged and self.spec.rbf.nodes > 1 and not rbf_overlap(layout, p, self.spec.rbf.nodes):
            return Evaluation(p, 2e4, False, "rbf width below the accepted fraction of the center spacing")
        J = self.loop.jacobian(p)
        eig = np.linalg.eigvals(J) if np.all(np.isfinite(J)) else np.array([complex(math.inf)])
        worst = eig[np.argmax(eig.real)]
        right = float(worst.real)
        if not right < -MARGIN * max(1.0, abs(worst)):
            return Evaluation(p, 1e3 + right / (1 + abs(right)) if math.isfinite(right) else 1e3 + 1, False,
                              f"linearized loop unstable (eigenvalue real part {right:.4g})", None, right)
        del n
        return Evaluation(p, math.nan, True, "", None, right)

    def finish(self, pre: Evaluation, by: dict[int, Run]) -> Evaluation:
        """The cost of a candidate that passed `screen`, from its C runs (the scenarios in order, as far as they
        were run): the worst scenario's, every constraint holding in every scenario; when one fails, the
        largest cost of those that fail (named by their scenario). `by`: the runs by scenario index."""
        order = sorted(by)
        evs = {j: self.finish_one(pre, by[j]) for j in order}
        bad = [j for j in order if not evs[j].feasible]
        j = max(bad or order, key=lambda i: (evs[i].cost, -i))
        e = evs[j]
        reason = e.reason if e.feasible or self.scen is None or len(self.scen) == 1 else \
            f"{self.label(j)}: {e.reason}"
        return replace(e, reason=reason, run=by[order[0]], runs=tuple(by[i] for i in order), worst=self.label(j))

    def finish_one(self, pre: Evaluation, run: Run) -> Evaluation:
        """The cost of a candidate that passed `screen`, from one C run."""
        p, steps = pre.p, int(round(self.duration / float(self.spec.codegen.dt)))
        if not run.completed:
            return Evaluation(p, 1e2 + 1.0 - run.samples / (steps + 1), False, f"C loop {run.what}", run,
                              pre.rightmost)
        cost = run.rms + self.w_u * run.peak_u / self.u_ref
        which, lo, hi = ("applied", run.applied_min, run.applied_max) if self.absorbs else \
            ("commanded", run.u_min, run.u_max)
        excess = max(0.0, hi - self.u_hi, self.u_lo - lo) / self.u_ref if self.bounded else 0.0
        if excess > 0:
            return Evaluation(p, cost + 1.0 + 10.0 * excess, False,
                              f"u beyond [{self.u_lo:g}, {self.u_hi:g}] ({which} {lo:.4g}..{hi:.4g})",
                              run, pre.rightmost)
        return Evaluation(p, cost, True, "", run, pre.rightmost)

    def u_stop(self) -> float:
        """|alpha_n| at which a run is stopped (hopelessly infeasible; never when only the applied u counts)."""
        return 100.0 * max(abs(self.u_lo), abs(self.u_hi)) if self.bounded and not self.absorbs else 1e12

    def _runs(self, pairs: list[tuple[np.ndarray, int]], pool: ThreadPoolExecutor) -> list[Run]:
        rows = self.rows
        self.loops += len(pairs)
        return list(pool.map(lambda q: self.loop.run(q[0], self.duration, self.substeps, x_bound=self.x_bound,
                                                     u_bound=self.u_stop(), row=rows[q[1]]), pairs))

    def _stage(self, pre: list[Evaluation | None], ps: list[np.ndarray], todo: list[int], js: list[int],
               runs: dict[int, dict[int, Run]], pool: ThreadPoolExecutor) -> list[int]:
        """Run scenarios js of the candidates todo (into runs); those still feasible in every scenario run."""
        pairs = [(i, j) for i in todo for j in js if j not in runs.setdefault(i, {})]
        for (i, j), r in zip(pairs, self._runs([(ps[i], j) for i, j in pairs], pool), strict=True):
            runs[i][j] = r
        return [i for i in todo if self.finish(pre[i], runs[i]).feasible]  # type: ignore[arg-type]

    def evaluate_many(self, ps: list[np.ndarray], pool: ThreadPoolExecutor,
                      bound: float = math.inf) -> list[Evaluation]:
        """Screen in order, run the C loops in parallel (ctypes releases the GIL); same results at any pool size.
        The nominal scenario and the `hard` one first: a candidate that fails either is not run on the others
        (it is infeasible), nor one whose cost there is at least `bound` (the least cost its arm has seen: its
        worst case is no smaller, so it cannot improve on it; its cost is that lower bound, and it is marked
        "not scored on every scenario" so that it is never chosen)."""
        pre = [self.screen(p) for p in ps]
        todo = [i for i, e in enumerate(pre) if e is not None and e.feasible]
        runs: dict[int, dict[int, Run]] = {}
        more = self._stage(pre, ps, todo, [0], runs, pool)
        more = self._stage(pre, ps, more, [self.hard], runs, pool)
        more = [i for i in more if self.finish(pre[i], runs[i]).cost < bound]  # type: ignore[arg-type]
        self._stage(pre, ps, more, list(range(len(self.rows))), runs, pool)
        out: list[Evaluation] = []
        for i, e in enumerate(pre):
            if i in runs:
                e = self.finish(e, runs[i])  # type: ignore[arg-type]
                if e.feasible and len(runs[i]) < len(self.rows):
                    e = replace(e, feasible=False, reason=f"not scored on every scenario (cost at least {e.cost:.4g})")
            out.append(e)  # type: ignore[arg-type]
        return out


def problem(spec: Spec, duration: float, u_max: float | None, w_u: float = W_U,
            u_ref: float | None = None, robust: bool = False) -> TuneProblem:
    """The tuning problem of a spec with its design: its loop (the product's step, the spec's integrator),
    its scenarios (the corners of its uncertainty when robust, else the nominal plant)
    and cost (u_ref: given, so that the costs of several designs compare, else as the module states)."""
    integ = spec.codegen.integrator
    tuning = integ  # the product's own step, zoh-* included (its ZOH matrices per candidate)
    loop = parametric.Loop(spec, tuning)
    lo, hi = spec.actuator.u_min, spec.actuator.u_max
    if u_max is not None:
        lo, hi = max(lo, -u_max), min(hi, u_max)
    rb = spec.rbf.range_values() or (0.0, 0.0)
    scale = max(1.0, *(abs(v) for v in spec.initial.x), *(abs(v) for v in rb))
    prob = TuneProblem(spec, loop, duration, lo, hi, w_u, 1.0, X_BOUND * scale, tuple(dict.fromkeys((integ, tuning))),
                   scenarios(spec, duration, robust), campaign_loop.SUBSTEPS if robust else 10)
    if prob.bounded:
        prob.u_ref = max(abs(v) for v in (lo, hi) if math.isfinite(v))
    elif u_ref is not None:
        prob.u_ref = u_ref
    else:
        run = loop.run(loop.layout.values(spec), duration, x_bound=prob.x_bound, u_bound=prob.u_stop())
        prob.u_ref = run.peak_u if run.completed and run.peak_u > 0 else 1.0
    return prob


# -- the search --------------------------------------------------------------------------------
@dataclass
class Arm:
    """One CMA-ES run: one design from one start."""

    index: int
    design: str
    start: int
    prob: TuneProblem
    space: Space
    y0: np.ndarray
    seed: int
    best: float = math.inf  # the least cost it has seen (infeasible ones too: their cost ranks them)
    best_y: np.ndarray | None = None
    restarts: int = 0
    es: Any = None
    ruled: bool = False  # start 1 is cfgen's design rule

    def strategy(self) -> Any:
        """The arm's CMA-ES, made anew (from its best point so far) when the last one stopped."""
        import cma

        if self.es is None or self.es.stop():
            y = self.y0 if self.best_y is None else self.best_y
            opts = {"bounds": [list(self.space.lower), list(self.space.upper)], "verbose": -9, "maxfevals": 10**9,
                    "seed": self.seed + 7919 * self.restarts}
            self.es = cma.CMAEvolutionStrategy(list(y), SIGMA0, opts)
            self.restarts += 1
        return self.es

    @property
    def name(self) -> str:
        if self.start == 0:
            return f"{self.design} from the spec"
        return f"{self.design} from " + ("the design rule" if self.ruled and self.start == 1
                                         else f"random point {self.start}")


def search(spec: Spec, duration: float = 20.0, u_max: float | None = None, evaluations: int = 1500,
           seconds: float | None = None, seed: int = 1, starts: int = 3, keep_design: bool = False, w_u: float = W_U,
           jobs: int | None = None, log: Callable[[str], None] | None = None,
           robust: bool = True) -> tuple[Outcome, dict[str, TuneProblem]]:
    """Minimize the cost over designs x starts by successive halving; stop at `evaluations` (deterministic)
    or, when given, `seconds` (not reproducible). Robust: every candidate scored on the corners of the spec's
    uncertainty, and the second start is cfgen's own design rule for the spec's order (`rule_point`)."""
    say = log or (lambda s: print(f"cfgen: tune: {s}", file=sys.stderr, flush=True))
    refuse_unsupported(spec)
    t0 = time.monotonic()
    choices = design_choices(spec, keep_design)
    own_name = choices[0][0]
    problems = _problems(choices, duration, u_max, w_u, robust)
    first = problems[own_name]
    sc = first.scen
    assert sc is not None
    say(f"{len(choices)} design{'s' if len(choices) > 1 else ''} ({', '.join(problems)}) x {starts} "
        f"start{'s' if starts > 1 else ''} x {len(sc)} scenario{'s' if len(sc) > 1 else ''} "
        f"({', '.join(sc.labels)}), compiled in {time.monotonic() - t0:.1f} s")
    pool = ThreadPoolExecutor(max_workers=max(1, jobs or min(2, os.cpu_count() or 1)))
    own = first.evaluate_many([first.loop.layout.values(spec)], pool)[0]
    say(f"the spec's own parameters ({own_name}): {own.summary()}")
    tally = _Tally(evaluations, seconds, t0, say, pool)
    if own.feasible:
        tally.best, tally.feasible = (own, own_name), [(own.cost, 0, own, own_name)]
    kept = tally.halve(_arms(spec, choices, problems, first, starts, seed, robust and starts > 1))
    pool.shutdown()
    stopped = tally.stopped or f"the evaluation budget ({evaluations} evaluations)"
    if tally.best is None:
        raise SpecError(str(spec.source or spec.name), f"cfgen tune found no feasible candidate in {tally.used} "
                        f"evaluations (the spec's own: {own.reason}); raise --evaluations, relax --u-max, or "
                        "start from a spec whose loop is stable")
    best, design = tally.best
    feasible = sorted(tally.feasible, key=lambda t: (t[0], t[1]))
    loops = sum(p.loops for p in problems.values())
    return (Outcome(best, own, design, tally.used, stopped, starts, seed, feasible, tuple(problems), kept, spec,
                    loops), problems)


def _problems(choices: list[tuple[str, Spec]], duration: float, u_max: float | None, w_u: float,
              robust: bool) -> dict[str, TuneProblem]:
    """The tuning problem of each design choice, by label; the others' costs on the spec's own u_ref."""
    own_name, own_spec = choices[0]
    problems = {own_name: problem(own_spec, duration, u_max, w_u, robust=robust)}
    for name, sp in choices[1:]:
        problems[name] = problem(sp, duration, u_max, w_u, problems[own_name].u_ref, robust)
    return problems


def _arms(spec: Spec, choices: list[tuple[str, Spec]], problems: dict[str, TuneProblem], first: TuneProblem,
          starts: int, seed: int, ruled: bool) -> list[Arm]:
    """One arm per start and design, the same points for every design: the spec's own values, then (`ruled`)
    cfgen's design rule for the spec's order, then seeded random points in the middle half of the space."""
    sc = first.scen
    assert sc is not None
    rng = np.random.default_rng(seed)
    full = Space(spec, first.loop.layout)  # every coordinate: the random starts, shared by the designs
    rule = rule_point(spec, first.loop.layout, family.design(spec.n), sc.center, sc.amplitude) if ruled else None
    points = [full.y0] + ([full.pick(full.to_y(rule))] if rule is not None else [])
    points += [rng.uniform(full.lower + (full.upper - full.lower) / 4, full.upper - (full.upper - full.lower) / 4)
               for _ in range(starts - len(points))]
    arms: list[Arm] = []
    for s, y in enumerate(points):
        for name, sp in choices:
            space = Space(spec, first.loop.layout, unused(sp))
            arms.append(Arm(len(arms), name, s, problems[name], space, space.pick(y), seed * 1000 + len(arms) + 1,
                            ruled=ruled))
    return arms


@dataclass
class _Tally:
    """A search's evaluations as they run: how many are used (the spec's own first), the order they were met
    in, every feasible one (cost, order, evaluation, design), the best, and what stopped it, if anything."""

    evaluations: int
    seconds: float | None
    t0: float
    say: Callable[[str], None]
    pool: ThreadPoolExecutor
    used: int = 1
    order: int = 0
    best: tuple[Evaluation, str] | None = None
    feasible: list[tuple[float, int, Evaluation, str]] = field(default_factory=list)
    stopped: str = ""

    def halve(self, arms: list[Arm]) -> list[str]:
        """Successive halving: each round gives every surviving arm the same number of whole generations and
        keeps the better half (by the best cost each has found), until one arm has the rest of the budget.
        Returns what each round kept."""
        rounds = math.ceil(math.log2(len(arms))) + 1
        alive, kept = list(arms), []
        for rnd in range(rounds):
            last = len(alive) == 1
            share = (self.evaluations - self.used) / ((rounds - rnd) * len(alive))
            self.say(f"round {rnd + 1}/{rounds}: {len(alive)} arm{'s' if len(alive) > 1 else ''}, "
                     + ("the rest of the budget" if last else f"about {share:.0f} evaluations each"))
            for arm in alive:
                self.spend(arm, self.evaluations - self.used if last else None, share)
                if self.stopped:
                    break
            if self.stopped or self.used >= self.evaluations or last:
                break
            alive = sorted(alive, key=lambda a: (a.best, a.index))[: math.ceil(len(alive) / 2)]
            kept.append(", ".join(f"{a.name} ({a.best:.4g})" for a in alive))
            self.say(f"  kept {kept[-1]}")
        return kept

    def spend(self, arm: Arm, rest: int | None, share: float) -> None:
        """One arm's turn: `rest` evaluations (the last arm's), else whole generations of its CMA-ES near
        `share`; it stops early at the time budget (`stopped`) or at a generation cut short by the budget."""
        es = arm.strategy()
        allot = rest if rest is not None else max(1, round(share / es.popsize)) * es.popsize
        spent = 0
        while spent < allot and self.used < self.evaluations:
            if self.seconds is not None and time.monotonic() - self.t0 > self.seconds:
                self.stopped = f"the time budget ({self.seconds:g} s)"
                return
            es = arm.strategy()
            ys = es.ask()[: min(allot - spent, self.evaluations - self.used)]
            evs = arm.prob.evaluate_many([arm.space.to_p(y) for y in ys], self.pool, arm.best)
            for y, e in zip(ys, evs, strict=True):
                self.record(arm, y, e)
            spent += len(evs)
            self.used += len(evs)
            if len(ys) < es.popsize:
                return
            es.tell(ys, [e.cost for e in evs])

    def record(self, arm: Arm, y: Any, e: Evaluation) -> None:
        """One evaluation: the arm's best so far (and its problem's hardest scenario), the feasible list,
        the search's best (said when it improves)."""
        self.order += 1
        if e.cost < arm.best:
            arm.best, arm.best_y = e.cost, np.asarray(y, dtype=float)
            arm.prob.hard = arm.prob.hardest(e)
        if e.feasible:
            self.feasible.append((e.cost, self.order, e, arm.design))
            if self.best is None or e.cost < self.best[0].cost:
                self.best = (e, arm.design)
                self.say(f"  evaluation {self.order + 1} ({arm.name}): {e.summary()}")


# -- confirmation and the tuned file ---------------------------------------------------------
def confirm(prob: TuneProblem, ev: Evaluation, design: str) -> Confirmation | str:
    """Validate, check (public dt limit and linearization) and simulate one candidate with the
    reference and the spec's own integrator; the reason as a string when it fails."""
    from cfgen.codegen import discretize
    from cfgen.design import designs
    from cfgen.oracle import metrics
    from cfgen.oracle.simulation import simulate_sampled
    from cfgen.verify import check

    try:
        tuned = prob.loop.layout.apply(prob.spec, ev.p)
    except SpecError as exc:
        return f"not a valid spec: {exc}"
    lim = discretize.stability_limit(designs.build_controller(tuned))
    if not lim.allows(float(tuned.codegen.dt)):
        return f"dt beyond the {tuned.codegen.integrator} limit {lim.dt_max:.4g} s"
    lin = check.linearize(tuned)
    if not lin.stable:
        return f"linearized loop not stable ({lin.describe()})"
    # from the spec's [initial] state (NAME_init's), though the search scored the start by init_at: the tuned
    # spec must hold from both (the paper's best candidates of the search need |u| 783 from [initial])
    traj = simulate_sampled(tuned, prob.duration)
    m = metrics.compute(tuned, traj, prob.duration)
    if m["diverged"]:
        return f"the reference loop diverged ({m['message']})"
    u = traj.u
    if prob.bounded and (u.max() > prob.u_hi or u.min() < prob.u_lo):
        return f"the reference's u leaves [{prob.u_lo:g}, {prob.u_hi:g}]"
    return Confirmation(tuned, ev, design, m, lin.describe(), lim.dt_max)


def confirm_best(problems: dict[str, TuneProblem], out: Outcome, tries: int = 3) -> Confirmation:
    """The best of `candidates` that the reference confirms (`confirmation_ranks`); the spec's own when it is."""
    reasons: list[str] = []
    ranked = candidates(out)
    for rank in confirmation_ranks(len(ranked), tries):
        cost, order, ev, design = ranked[rank]
        res = confirm(problems[design], ev, design)
        if isinstance(res, Confirmation):
            return replace(res, own=order == 0)
        if len(reasons) < 3:
            reasons.append(f"cost {cost:.4g}: {res}")
    spec = next(iter(problems.values())).spec
    raise SpecError(str(spec.source or spec.name),
                    "the reference confirmed none of the best candidates (" + "; ".join(reasons) + ")")


def cost_text(prob: TuneProblem) -> str:
    sc = prob.scen
    one = f"rms_2nd_half + {prob.w_u:g} * peak|u| / {prob.u_ref:.6g}"
    head = f"cost = {one}" if sc is None or len(sc) == 1 else \
        f"cost = the worst over {len(sc)} scenarios ({', '.join(sc.labels)}) of {one}"
    return (f"{head}, rms_2nd_half = RMS of y - y_r over t >= {prob.duration / 2:g} s of a {prob.duration:g} s run "
            f"(sampled loop, dt = {prob.spec.codegen.dt:g} s), peak|u| over the whole run")


def constraints_text(prob: TuneProblem) -> str:
    which = "applied, after the actuator clamp that the standard compensation absorbs" if prob.absorbs \
        else "commanded, before clamping"
    u = f"{prob.u_lo:g} <= u <= {prob.u_hi:g} at every sample ({which})" if prob.bounded \
        else "no bound on u (only its weight)"
    every = " in every scenario" if prob.scen is not None and len(prob.scen) > 1 else ""
    return (f"{u}{every}; {' and '.join(prob.integrators)} stable at dt on the linear blocks; the loop linearized "
            f"at the initial state stable; no refused sample; |x| < {prob.x_bound:g}{every}")


def robust_verdict(prob: TuneProblem, ev: Evaluation) -> tunescore.Verdict | None:
    """Whether the candidate tracks within tolerance x amplitude under every scenario (None: a nominal tune)."""
    sc = prob.scen
    if sc is None or not sc.robust:
        return None
    return tunescore.verdict(sc, ev.feasible, ev.reason or "no figures", [r.peak for r in ev.runs],
                             [r.rms for r in ev.runs], max(abs(prob.u_lo), abs(prob.u_hi)))


def notes(out: Outcome, conf: Confirmation, prob: TuneProblem | None = None) -> list[str]:
    """What the command's output and the file's comments say beside the figures: the verdict, the robust
    verdict (with prob, of a robust tune), how the C API differs from the spec's own build, the keys the
    design does not read."""
    lines = [f"Verdict: {verdict(out, conf)}."]
    rv = robust_verdict(prob, conf.evaluation) if prob is not None else None
    if rv is not None:
        lines.append(f"Robust verdict: {rv.text}.")
    lines += [f"The C API changes: {c}." for c in api_changes(out.spec or conf.spec, conf.spec)]
    if unread(conf.spec):
        lines.append(f"Not read by design {conf.design} (kept: the spec requires them): "
                     f"{'; '.join(unread(conf.spec))}.")
    return lines


def render(source: str, prob: TuneProblem, out: Outcome, conf: Confirmation) -> str:
    """The tuned spec as TOML, the cost, the metrics and the `notes` as comments at the top."""
    import tomli_w

    r, ref, own = conf.evaluation.run, conf.reference, out.own
    assert r is not None
    spec = conf.spec
    lines = [
        f"# Tuned by cfgen tune from {comment_text(source)}: seed {out.seed}, {out.evaluations} evaluations, "
        f"{out.starts} starts x {len(out.designs)} designs ({', '.join(out.designs)}), stopped by {out.stopped_by}.",
        f"# {cost_text(prob)}.",
        f"# Constraints: {constraints_text(prob)}.",
        f"# Tuned: cost {conf.evaluation.cost:.6g}; {figures(conf.evaluation)} (C loop, {prob.loop.integrator}); "
        f"design {conf.design}; linearized loop's {conf.rightmost}.",
        f"# The spec's own ({out.designs[0]}): cost {own.cost:.6g}; {figures(own)}"
        f"{'' if own.feasible else f'; infeasible: {own.reason}'}.",
        f"# Reference (cfgen.oracle.reference, sampled at dt, {spec.codegen.integrator}): rms_2nd_half "
        f"{number_text(ref['rms_error_2nd_half'])}, peak_2nd_half {number_text(ref['peak_abs_error_2nd_half'])}, "
        f"peak|u| {number_text(ref['peak_abs_u'])}; {spec.codegen.integrator} dt limit {conf.dt_limit:.4g} s.",
        *(f"# {line}" for line in notes(out, conf, prob)),
    ]
    if prob.bounded and not spec.actuator.limited:
        lines.append("# The bound on u came from --u-max; the spec has no [actuator] section, so the generated C "
                     "does not clamp u (add one to clamp it).")
    return "\n".join(lines) + "\n\n" + tomli_w.dumps(tuned_dict(spec))


def scoring_window(spec: Spec) -> tuple[float, str]:
    """The default closed-loop duration of `cfgen tune` and why: `cfgen robust`'s (`check.duration_of`,
    cfgen verify's window: 2 x the larger of y_r's period and the slowest settling time, at least 20 s), so a
    slow reference is scored over whole periods, as the campaign that judges the tuned spec scores it."""
    from cfgen.verify import check

    return check.duration_of(spec)


def tune_file(spec_path: Path, out_path: Path, u_max: float | None = None, seconds: float | None = None,
              evaluations: int = 1500, seed: int = 1, starts: int = 3, duration: float | None = None,
              keep_design: bool = False, w_u: float = W_U, force: bool = False, jobs: int | None = None,
              log: Callable[[str], None] | None = None,
              robust: bool = True) -> tuple[Outcome, Confirmation, TuneProblem]:
    """`cfgen tune`: search, confirm, write the tuned spec to out_path (atomically). Robust (the default):
    scored on the corners of the spec's uncertainty, with a robust verdict (`robust_verdict`). duration None:
    `scoring_window`, cfgen robust's."""
    from cfgen.spec import schema as specmod

    if u_max is not None and not (math.isfinite(u_max) and u_max > 0):
        raise SpecError("--u-max", f"must be a positive number, got {u_max:g}")
    for key, v in (("--budget", seconds), ("--duration", duration)):
        if v is not None and not (math.isfinite(v) and v > 0):
            raise SpecError(key, f"must be > 0, got {v:g}")
    if evaluations < 2 or starts < 1:
        raise SpecError("--evaluations", "needs at least 2 evaluations and 1 start")
    if not (math.isfinite(w_u) and w_u >= 0):
        raise SpecError("--u-weight", f"must be >= 0, got {w_u:g}")
    check_out(out_path, force)
    sp = specmod.load(spec_path)
    if duration is None:
        duration, _ = scoring_window(sp)
    out, problems = search(sp, duration, u_max, evaluations, seconds, seed, starts, keep_design, w_u, jobs, log,
                           robust)
    conf = confirm_best(problems, out)
    prob = problems[conf.design]
    write_atomic(out_path, render(str(spec_path), prob, out, conf), force)
    return out, conf, prob
