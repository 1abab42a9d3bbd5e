"""The command line: `cfgen build`, `cfgen verify`, `cfgen simulate`, `cfgen check`, `cfgen tune`,
`cfgen prove`, `cfgen fmu`.

User errors print one line on stderr and exit with status 2, with nothing written;
SIGINT exits with 130 (the handler is installed by cfgen/__main__.py, the entry point);
any other exception is a bug in cfgen: one line saying so, exit status 1 (CFGEN_DEBUG=1
prints the traceback too).
"""

from __future__ import annotations

import argparse
import errno
import os
import sys
import traceback
from pathlib import Path
from typing import Any

from cfgen import __version__, family, generate
from cfgen.app.argtypes import ranged
from cfgen.core import output, text
from cfgen.core.errors import Interrupted, Missing, SpecError, one_line
from cfgen.spec import budget
from cfgen.spec import schema as specmod
from cfgen.targets import registry

DEBUG_ENV = "CFGEN_DEBUG"
TUNE_EVALUATIONS = 1500  # cfgen tune's default evaluations, lowered to fit --max-work (not below MIN_FITTED)
MIN_FITTED = 100
LINE_MAX = 1500  # characters of an error line at most (the user's text in it is bounded: cfgen.core.errors)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, status 2, like every other user error
        raise SpecError("" if self.prog == "cfgen" else self.prog, message)  # "cfgen: error: " says cfgen once


class _TopParser(_Parser):
    """`cfgen` itself: without a command it prints the usage and the commands (exit status 2)."""

    def parse_known_args(self, args=None, namespace=None):
        ns, rest = super().parse_known_args(args, namespace)
        if ns.command is None:
            self.print_help(sys.stderr)
            self.exit(2, "cfgen: error: no command given (cfgen COMMAND --help describes one)\n")
        return ns, rest


def _parser() -> argparse.ArgumentParser:
    """The command line: one sub-parser per command (`_add_NAME`), and cfgen robust's from its module."""
    ap = _TopParser(prog="cfgen", description="Embeddable C for the adaptive command-filtered "
                    "backstepping controller of H. Li (2025).")
    ap.add_argument("--version", action="version", version=f"cfgen {__version__}")
    sub = ap.add_subparsers(dest="command", title="commands", metavar="COMMAND", parser_class=_Parser)
    sets: dict[str, Any] = dict(action="append", default=[], metavar="KEY=VALUE ...",
                help="override spec values, e.g. --set k=[5,30] --set \"beta=100 rbf.nodes=20\" (keys: "
                     "section.key as in the TOML file, or a key only one section has; values: TOML values; "
                     "k[2]=30 sets one entry)")
    work: dict[str, Any] = dict(type=float, default=budget.MAX_WORK, metavar="UNITS",
                help=f"refuse a run whose estimated work exceeds UNITS (default {budget.MAX_WORK:g}; docs/limits.md)")
    _add_build(sub)
    _add_verify(sub, work)
    _add_simulate(sub, sets, work)
    _add_check(sub, sets, work)
    _add_tune(sub, work)
    _add_prove(sub)
    from cfgen.app import robust as robust

    robust.add_parser(sub)
    _add_fmu(sub)
    return ap


def _add_build(sub) -> None:
    """cfgen build."""
    b = sub.add_parser("build", help="generate the C of a controller")
    src = b.add_mutually_exclusive_group(required=True)
    src.add_argument("--order", type=int, metavar="N",
                     help="the built-in order-N plant (N = 2 is the paper's example; N = 1..8 track, "
                          "docs/family.md)")
    src.add_argument("--spec", type=Path, metavar="FILE", help="a TOML spec file")
    b.add_argument("--name", help="C prefix and folder name (default: the spec's name)")
    b.add_argument("--out", type=Path, metavar="DIR", help="output folder (default: generated/NAME)")
    b.add_argument("--real", choices=specmod.REALS, help="C real type (default: the spec's)")
    b.add_argument("--dt", type=float, metavar="T", help="sample time in seconds (default: the spec's)")
    b.add_argument("--integrator", choices=specmod.INTEGRATORS, help="default: the spec's")
    b.add_argument("--allow-unstable-dt", action="store_true",
                   help="warn instead of refusing a dt beyond the integrator's stability limit")
    b.add_argument("--force", action="store_true",
                   help="if DIR holds anything cfgen did not write (or changed since), move it aside whole "
                        "to DIR.cfgen-kept-N instead of refusing (docs/output.md)")
    b.add_argument("--target", choices=registry.names(),
                   help="also cross-compile for this target and report flash, RAM, stack and the step's "
                        "instructions on its emulator")
    b.add_argument("--clock-hz", type=ranged(float, 1e3, 1e10, "a clock in Hz"), default=None, metavar="HZ",
                   help="the clock the CPU load is stated for (default: the target's, 168 MHz for cortex-m4)")
    b.add_argument("--fmu", nargs="?", const=True, type=Path, metavar="FMUDIR",
                   help="also write the FMI 2.0 co-simulation FMUs of the controller and of the closed loop "
                        "into FMUDIR (default fmu/NAME; docs/fmu.md)")


def _add_verify(sub, work: dict[str, Any]) -> None:
    """cfgen verify."""
    v = sub.add_parser("verify", help="compile a generated folder and compare it with the Python reference")
    v.add_argument("folder", type=Path)
    v.add_argument("--points", type=int, default=1000, help="random evaluation points (default 1000)")
    v.add_argument("--duration", type=float, metavar="T",
                   help="closed-loop run, seconds (default: 2 x the larger of y_r's period and the settling time "
                        "of the loop's slowest mode, at least 20 s; the report says which)")
    v.add_argument("--spec", type=Path, metavar="FILE",
                   help="also check that the folder was made from this TOML spec (its hash, NAME_SPEC_HASH)")
    v.add_argument("--max-work", **work)


def _add_simulate(sub, sets: dict[str, Any], work: dict[str, Any]) -> None:
    """cfgen simulate."""
    m = sub.add_parser("simulate", help="run the closed loop of a spec; write figures and metrics",
                       description="Run the closed loop of SPEC (continuous-time reference; with --c also "
                       "the generated C, sampled at the spec's dt) and write fig1..fig5 PNGs and metrics.json. "
                       "Every --set is applied to the spec, in order; with --compare the spec itself and "
                       "each --set applied to it separately are run and overlaid in one figure set. Exit status 1 when "
                       "a run diverged (stopped early, or the C controller refused a sample), 2 on a user error.")
    m.add_argument("spec", type=Path, metavar="SPEC", help="a TOML spec file")
    m.add_argument("--duration", type=float, default=20.0, help="seconds (default 20)")
    m.add_argument("--dt", type=float, metavar="T", help="sample time of the C loop (default: the spec's)")
    m.add_argument("--out", type=Path, metavar="DIR", help="output folder (default: out/NAME), written "
                   "whole like a build's (docs/output.md)")
    m.add_argument("--force", action="store_true",
                   help="if DIR holds anything cfgen did not write (or changed since), move it aside whole "
                        "to DIR.cfgen-kept-N instead of refusing (docs/output.md)")
    m.add_argument("--no-plots", action="store_true", help="metrics only, no figures")
    m.add_argument("--c", action="store_true", dest="with_c",
                   help="also generate, compile and run the C controller in the sampled-data loop")
    m.add_argument("--set", dest="sets", **sets)
    m.add_argument("--max-work", **work)
    m.add_argument("--compare", action="store_true",
                   help="overlay the spec and each --set variant (one run each) instead of applying all")


def _add_check(sub, sets: dict[str, Any], work: dict[str, Any]) -> None:
    """cfgen check."""
    k = sub.add_parser("check", help="structure, sample-time limit, linearized stability, short simulation",
                       description="One report on SPEC: structure checks, the integrator's dt limit on the "
                       "linear blocks, the eigenvalues of the loop linearized at the initial state with "
                       "the adaptive estimates frozen, and a short simulation. Exit status 0 when the "
                       "verdict is OK, 1 when it is UNSTABLE or a WARNING, 2 on a user error.")
    k.add_argument("spec", type=Path, metavar="SPEC", help="a TOML spec file")
    k.add_argument("--duration", type=float, metavar="T",
                   help="simulation, seconds (default: 2 x the larger of y_r's period and the settling time of "
                        "the loop's slowest mode, at least 5 s; the report says which)")
    k.add_argument("--set", dest="sets", **sets)
    k.add_argument("--max-work", **work)
    k.add_argument("--max-error-fraction", type=float, default=0.2, metavar="F",
                   help="warn when the peak tracking error on the second half of the simulation exceeds "
                        "F x the amplitude of y_r, half its peak-to-peak (default 0.2)")
    k.add_argument("--max-saturated-fraction", type=float, default=0.1, metavar="S",
                   help="warn when u is clamped to the actuator limits on more than S of the samples (default 0.1)")
    k.add_argument("--max-u", type=float, metavar="U", help="warn when peak |u| exceeds U (default: the least "
                   "of 1e4, [guard] u_abs_max and 10 x the actuator limits)")
    k.add_argument("--max-x", type=float, default=1e4, metavar="X", help="warn when some peak |x_i| exceeds X "
                   "(default 1e4)")


def _add_tune(sub, work: dict[str, Any]) -> None:
    """cfgen tune."""
    t = sub.add_parser("tune", help="search the parameters of a spec; write the tuned spec",
                       description="Search the controller parameters of SPEC for the least cost (RMS tracking "
                       "error on the second half plus a weighted peak |u|) subject to |u| within the actuator "
                       "limits or --u-max, the integrator's dt limit, linearized stability and bounded signals, "
                       "with a closed loop compiled in C; confirm the result with the Python reference and write "
                       "it as a complete spec (docs/tuning.md).")
    t.add_argument("spec", type=Path, metavar="SPEC", help="a TOML spec file")
    t.add_argument("--out", type=Path, required=True, metavar="TUNED.toml", help="the tuned spec to write")
    t.add_argument("--u-max", type=float, metavar="U", help="bound |u| <= U (with the spec's actuator limits, if any)")
    t.add_argument("--budget", type=float, default=None, metavar="SECONDS",
                   help="stop after this much time at the latest (default: no time limit; a run it stops is not "
                        "reproducible)")
    t.add_argument("--evaluations", type=int, default=None, metavar="N",
                   help=f"closed-loop evaluations (default {TUNE_EVALUATIONS}, or as many as --max-work allows): the "
                        "budget that makes a run reproducible")
    t.add_argument("--seed", type=int, default=1, help="seed of the search (default 1)")
    t.add_argument("--starts", type=int, default=3, help="starts of the search (default 3)")
    t.add_argument("--duration", type=float, default=None, metavar="T",
                   help="closed-loop run, seconds (default: cfgen verify's window, as cfgen robust: 2 x the larger of "
                        "y_r's period and the slowest settling time, at least 20 s; it says which)")
    t.add_argument("--u-weight", type=float, default=1e-3, metavar="W", help="weight of peak|u| (default 0.001)")
    t.add_argument("--keep-design", action="store_true", help="keep the spec's design options; tune numbers only")
    t.add_argument("--nominal", action="store_true", help="score the nominal plant only (default: every corner of "
                   "the spec's [uncertainty], the worst case, with a robust verdict: exit status 3 when the tuned "
                   "loop does not track within its tolerance under every scenario)")
    t.add_argument("--jobs", type=int, metavar="J", help="parallel C loops (default: 2 or the CPU count)")
    t.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    t.add_argument("--max-work", **work)


def _add_prove(sub) -> None:
    """cfgen prove."""
    pr = sub.add_parser("prove", help="prove with Frama-C/Eva that NAME.c has no run-time errors",
                        description="Frama-C's Eva on DIR/NAME.c for any input and state the design allows "
                        "(docs/verification.md); each alarm is listed. Exit status 0: none, 1: alarms, 2: a user "
                        "error (no frama-c: apt-get install frama-c-base).")
    pr.add_argument("folder", type=Path, metavar="DIR", help="a generated folder")


def _add_fmu(sub) -> None:
    """cfgen fmu."""
    fm = sub.add_parser("fmu", help="FMI 2.0 co-simulation FMUs of a generated folder (docs/fmu.md)",
                        description="Write NAME.fmu (the controller: inputs x and the reference, outputs u and "
                        "its status) and NAME_loop.fmu (the closed loop with the spec's plant) of a folder "
                        "cfgen generated, as one folder FMUDIR (default fmu/NAME).")
    fm.add_argument("folder", type=Path, help="a folder cfgen build wrote")
    fm.add_argument("--out", type=Path, metavar="FMUDIR", help="output folder (default fmu/NAME)")
    fm.add_argument("--force", action="store_true",
                    help="if FMUDIR holds anything cfgen did not write, move it aside whole instead of refusing")


def cmd_build(args) -> int:
    sp = _build_spec(args)
    out = args.out if args.out is not None else Path("generated") / sp.name
    from cfgen.spec.folder import sibling_names

    text.check_macro_name(sp.name, "name", sibling_names(out))  # Paper beside paper: the same PAPER_ macros
    notes = output.prepare(out, args.force)  # refuse the folder before any work
    fmu_out = _fmu_out(args.fmu, sp.name, out)
    if fmu_out is not None:
        notes += output.prepare(fmu_out, args.force)
    try:
        gen = generate.generate(sp, target=args.target, clock_hz=args.clock_hz)
        from cfgen.verify import check  # the linearized loop at the initial state

        unstable = check.build_warning(sp, gen.controller)  # the controller built once
        written = output.write_folder(gen.rendered.files, out, args.force)
    except KeyboardInterrupt:
        raise Interrupted(f"{out} was left as it was") from None
    for note in notes + written.notes:
        print(f"cfgen: note: {note}", file=sys.stderr)
    caveat = family.caveat(args.order) if args.order is not None else None
    for w in gen.warnings + tuple(v for v in (unstable, caveat) if v):
        print(f"cfgen: warning: {w}", file=sys.stderr)
    print(f"cfgen: built controller '{sp.name}' (order {sp.n}, {sp.codegen.real}, dt = {sp.codegen.dt} s, "
          f"{sp.codegen.integrator}) in {out}")
    for f in written.files:
        print(f"  wrote {f}")
    if fmu_out is not None:
        _print_fmus(out, fmu_out, args.force)
    ops = gen.operations
    print(f"  state: {gen.state_size} reals; operations: output {ops['output']}, derivative {ops['derivative']}, "
          f"step {ops['step']}, plant {ops['plant']}")
    return _print_target_figures(gen, args.target) if gen.sizes is not None else 0


def _build_spec(args) -> specmod.Spec:
    """The spec `cfgen build` builds: --order N's or --spec's, with --name, --real, --dt, --integrator and
    --allow-unstable-dt applied."""
    sp = family.spec(args.order) if args.order is not None else specmod.load(args.spec)
    if args.name:
        sp = sp.renamed(args.name)
    if args.real or args.dt is not None or args.integrator or args.allow_unstable_dt:
        sp = sp.with_codegen(real=args.real, dt=args.dt, integrator=args.integrator,
                             allow_unstable_dt=args.allow_unstable_dt or None)
    return sp


def _print_target_figures(gen: generate.Generated, target: str) -> int:
    """The --target report of a build: its sizes and step cost (and the warning of a double step on a
    single-precision FPU); 1 when a float build uses double precision, else 0."""
    from cfgen.targets import sizes

    assert gen.sizes is not None
    print(sizes.format_size_report(gen.sizes))
    if gen.cost is not None:
        from cfgen.targets import stepcost

        title = registry.get(target).title
        print(stepcost.format_cost_report(gen.cost, title))
        warning = stepcost.double_warning(gen.cost, title)
        if warning:
            print(f"cfgen: warning: {warning}", file=sys.stderr)
    leaks = sizes.double_precision_symbols(gen.sizes.undefined)
    if gen.spec.codegen.real == "float" and leaks:
        print(f"cfgen: error: the float build uses double precision: {', '.join(leaks)}", file=sys.stderr)
        return 1
    return 0


def _fmu_out(given: Path | bool | None, name: str, out: Path) -> Path | None:
    """The FMU folder of `cfgen build --fmu [FMUDIR]` (None without --fmu, fmu/NAME for a bare --fmu);
    never the controller's folder."""
    if given is None:
        return None
    from cfgen.verify import fmu

    target = fmu.default_out(name) if isinstance(given, bool) else given
    if os.path.abspath(target) == os.path.abspath(out):
        raise SpecError("--fmu", f"{target} is the controller's folder too; give the FMUs a folder of their own")
    return target


def _print_fmus(folder: Path, out: Path | None, force: bool) -> None:
    from cfgen.verify import fmu

    written = fmu.write(folder, out, force)
    for note in written.notes:
        print(f"cfgen: note: {note}", file=sys.stderr)
    print(f"cfgen: wrote the FMI 2.0 co-simulation FMUs of '{folder}' in {written.folder}")
    for f in written.files:
        print(f"  wrote {f}")


def cmd_fmu(args) -> int:
    _print_fmus(args.folder, args.out, args.force)
    return 0


def cmd_verify(args) -> int:
    from cfgen.verify import check, verify  # imports the reference and the C binding only when needed

    if args.points < 1 or (args.duration is not None and not args.duration > 0):
        raise SpecError("verify", "--points must be >= 1 and --duration > 0")
    from cfgen.spec.folder import check_fresh

    check_fresh(args.folder, specmod.load(args.spec) if args.spec is not None else None)  # stale or edited: exit 2
    from cfgen.spec.folder import load_spec

    sp = load_spec(args.folder)
    run = check.closed_loop_window(sp, args.duration).duration
    with budget.within(budget.verify_work(sp, args.points, run), args.max_work):
        report = verify.verify(args.folder, points=args.points, duration=args.duration)
    print(report.table())
    return 0 if report.ok else 1


def cmd_simulate(args) -> int:
    from cfgen.app import simulate

    base = specmod.load(args.spec)
    if args.dt is not None:
        base = base.with_codegen(dt=args.dt)
    specs = [sp for _, sp in simulate.variants(base, list(args.sets), args.compare)]
    with budget.within(budget.simulate_work(specs, args.duration, args.with_c), args.max_work):
        res = simulate.simulate(base, args.duration, args.out, args.sets, compare=args.compare, with_c=args.with_c,
                                plots=not args.no_plots, force=args.force)
    for note in res.notes:
        print(f"cfgen: note: {note}", file=sys.stderr)
    print(res.table())
    for f in res.files:
        print(f"  wrote {f}")
    if res.diverged:
        print("cfgen: a run diverged (see DIVERGED above)", file=sys.stderr)
        return 1
    return 0


def cmd_check(args) -> int:
    from cfgen.verify import check

    if args.duration is not None and not args.duration > 0:
        raise SpecError("--duration", f"must be > 0, got {args.duration:g}")
    from cfgen.spec import overrides

    for flag, v in (("--max-error-fraction", args.max_error_fraction), ("--max-u", args.max_u),
                    ("--max-x", args.max_x), ("--max-saturated-fraction", args.max_saturated_fraction)):
        if v is not None and not v > 0:
            raise SpecError(flag, f"must be > 0, got {v:g}")
    limits = check.Thresholds(args.max_error_fraction, args.max_u, args.max_x, args.max_saturated_fraction)
    sp = overrides.apply(specmod.load(args.spec), args.sets)
    run = args.duration if args.duration is not None else \
        check.window(sp, check.CHECK_WINDOW, check.linearize(sp)).duration
    with budget.within(budget.check_work(sp, run), args.max_work):
        report = check.check(sp, args.duration, limits)
    print(report.text())
    return 0 if report.ok else 1


def cmd_tune(args) -> int:
    from cfgen.tune import search as tune

    sp = specmod.load(args.spec)
    why = None
    if args.duration is None:  # cfgen robust's and cfgen verify's window
        args.duration, why = tune.scoring_window(sp)
    runs = len(tune.tunescore.chosen(sp, not args.nominal))  # compiled loops per evaluation, at most
    if args.evaluations is None:  # the default, lowered to what the work budget allows (at least MIN_FITTED)
        fits = budget.tune_evaluations_within(sp, args.duration, runs, args.max_work, TUNE_EVALUATIONS)
        args.evaluations = fits if fits >= MIN_FITTED else TUNE_EVALUATIONS
        if args.evaluations < TUNE_EVALUATIONS:
            print(f"cfgen tune: {args.evaluations:,} evaluations (of the default {TUNE_EVALUATIONS:,}): what fits "
                  f"--max-work {args.max_work:g} with {runs} closed loops each; --evaluations or --max-work choose")
    work = budget.tune_work(sp, args.duration, args.evaluations * runs)
    with budget.within(work, args.max_work):  # a refused run prints nothing but its one line
        if why is not None:
            print(f"cfgen tune: each closed loop over {why}")
        out, conf, prob = tune.tune_file(args.spec, args.out, args.u_max, args.budget, args.evaluations, args.seed,
                                         args.starts, args.duration, args.keep_design, args.u_weight, args.force,
                                         args.jobs, robust=not args.nominal)
    ref = conf.reference
    print(f"cfgen: tuned {tune.comment_text(str(args.spec))} -> {tune.comment_text(str(args.out))} "
          f"({out.evaluations} evaluations, {out.loops} closed loops, stopped by {out.stopped_by})")
    print(f"  {tune.cost_text(prob)}")
    print(f"  the spec's own ({out.designs[0]}): {out.own.summary()}")
    print(f"  tuned ({conf.design}): {conf.evaluation.summary()}; {conf.rightmost}")
    print(f"  reference:      rms {ref['rms_error_2nd_half']:.4g}, peak {ref['peak_abs_error_2nd_half']:.4g}, "
          f"peak|u| {ref['peak_abs_u']:.4g} ({conf.spec.codegen.integrator}, sampled at dt)")
    for line in tune.notes(out, conf, prob):
        print(f"  {line}")
    print(f"  wrote {tune.comment_text(str(args.out))}")
    rv = tune.robust_verdict(prob, conf.evaluation)
    return tune.NOT_TRACKED if rv is not None and not rv.tracks else 0


def cmd_prove(args) -> int:
    from cfgen.verify import prove

    proof = prove.prove(args.folder)
    print(proof.text())
    return 0 if proof.ok else 1


def cmd_robust(args) -> int:
    from cfgen.app import robust as command

    return command.run(args)


def main(argv: list[str] | None = None) -> int:
    try:
        args = _parser().parse_args(argv)
        return {"build": cmd_build, "verify": cmd_verify, "simulate": cmd_simulate,
                "check": cmd_check, "tune": cmd_tune, "prove": cmd_prove,
                "fmu": cmd_fmu, "robust": cmd_robust}[args.command](args)
    except SpecError as exc:
        print(f"cfgen: error: {_one_line(str(exc))}", file=sys.stderr)
        return 2
    except Missing as exc:  # e.g. toolchain.ToolMissing: no C compiler
        print(f"cfgen: error: {_one_line(str(exc))} (this machine lacks it; not a bug in cfgen)", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        print(f"cfgen: interrupted{'; ' + _one_line(str(exc)) if str(exc) else ''}", file=sys.stderr)
        return 130
    except BrokenPipeError:  # stdout closed early, e.g. `cfgen build ... | head`
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as exc:
        return _os_error(exc)
    except Exception as exc:
        return _internal(exc)


# errno -> what the machine lacks: not a bug in cfgen, whatever file it was writing
_LACKS = {errno.ENOSPC: "free disk space", errno.EDQUOT: "disk quota", errno.EROFS: "a writable file system",
          errno.ENOMEM: "free memory", errno.EMFILE: "free file descriptors", errno.ENFILE: "free file descriptors"}


def _os_error(exc: OSError) -> int:
    """An OSError as one line: the machine lacks something (exit 2), a file or program the user named or
    cfgen runs is missing or refused (exit 2), or else a bug in cfgen (exit 1)."""
    lacks = _LACKS.get(exc.errno) if exc.errno is not None else None
    program = _raised_running_a_program(exc)
    if exc.filename is None and lacks is None:  # not about a file: e.g. jinja2.TemplateNotFound
        return _internal(exc)
    name = "" if exc.filename is None else _one_line(os.fsdecode(exc.filename), 300)
    what = exc.strerror or type(exc).__name__
    if program:
        line = f"cannot run {name} ({what}): this machine lacks the program (install it, or set PATH or CC)"
    elif lacks:
        line = f"{name + ': ' if name else ''}{what}: this machine lacks {lacks} (not a bug in cfgen)"
    else:
        line = f"{name}: {what}"
    print(f"cfgen: error: {line}", file=sys.stderr)
    return 2


def _raised_running_a_program(exc: BaseException) -> bool:
    """True when `exc` was raised where subprocess starts a program (its filename is that program)."""
    tb = exc.__traceback__
    while tb is not None and tb.tb_next is not None:
        tb = tb.tb_next
    return tb is not None and tb.tb_frame.f_code.co_name == "_execute_child"


def _one_line(text: str, limit: int = LINE_MAX) -> str:
    """Any text as one bounded line: control characters escaped, at most `limit` characters."""
    return one_line(text, limit)


def _internal(exc: Exception) -> int:
    """A bug in cfgen: one line on stderr (the traceback too with CFGEN_DEBUG=1), exit status 1."""
    if os.environ.get(DEBUG_ENV):
        traceback.print_exception(exc, file=sys.stderr)
    print(f"cfgen: internal error (a bug in cfgen): {type(exc).__name__}: {_one_line(str(exc), 300)}"
          f"{'' if os.environ.get(DEBUG_ENV) else f' (rerun with {DEBUG_ENV}=1 for the traceback)'}",
          file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
