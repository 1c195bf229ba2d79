"""The ``tfcheck`` command line: argparse subcommands and a dispatch table.

The library raises :class:`~ocp.errors.CaseError` for bad input; only this module turns it into
one line on stderr and exit code 2. Exit codes: 0 success (or "agree", or a run of one engine,
which has no verdict), 1 internal error, 2 bad input, 3 disagreement (or regression) found,
4 time limit reached (``tfcheck run --time-limit``), 5 inconclusive (an engine failed or found
nothing: nothing could be compared), 130 interrupted (Ctrl-C or SIGTERM); ``tfcheck judge``:
0 optimal, 5 no verdict or unresolved (no global candidate; the path's own cost error above the
tolerance), 6 local, 7 suboptimal, 8 infeasible (:data:`compare.paths.judge.EXIT_CODES`).
Summaries and the paths written go to stdout; progress, warnings and errors to stderr.
"""
import argparse
import os
import signal
import sys
import warnings

from indirect.options import DEFAULT_HEADING_RATE, HEADING_RATES, RenamedOptionWarning
from ocp.direct.options import DEFAULT_DEGREE, DEFAULT_TRANSCRIPTION, DEGREES, PROBLEM_OPTIONS, TRANSCRIPTIONS, WITH_DEGREE
from ocp.errors import CaseError

from .engines import ENGINES, RUN_TIMED_OUT
from compare.judging.verdicts import EXIT_DISAGREE, EXIT_INCONCLUSIVE
from compare.sweep.jobs import EXECUTORS
from compare.figures.options import DPI, DPI_RANGE, FORMATS
from compare.referee.options import DEFAULT_GRID as REFEREE_DEFAULT_GRID, MIN_GRID as REFEREE_MIN_GRID, REPORT_CHOICES

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT, EXIT_TIMEOUT = 0, 1, 2, 4
EXIT_INTERRUPTED = 130  # 128 + SIGINT, the shells' convention; SIGTERM ends the same way
CASE_HELP = "a case file (TOML, see README 'Case files'), or the name of a shipped case (`tfcheck cases`)"


def cmd_validate(args):
    """Every case is checked: when all are valid, their normalised problems on stdout (JSON);
    else one line each on stderr (``ok: CASE`` or the error) and exit code 2."""
    from ocp.case import load_case
    from ocp.io import dumps_json
    out, lines = [], []
    changes = _set_changes(args)
    for ref in args.cases:
        try:
            case = load_case(ref, changes)
            case.overrides = dict(changes)
        except CaseError as err:
            lines.append(f"tfcheck: error: {err}\n")
            continue
        _say_case_warnings(case)
        out.append(case.to_dict())
        lines.append(f"tfcheck: ok: {ref}\n")
    if len(out) < len(args.cases):
        sys.stderr.write("".join(lines))
        return EXIT_BAD_INPUT
    sys.stdout.write(dumps_json(out[0] if len(out) == 1 else out))
    return EXIT_OK


def _set_value(text):
    """A ``--set`` value as TOML reads it (0.5, [0.9, 0.2], true, "text"), else the text itself as
    a string (``--set terrain.kind=plane``); parsed, never evaluated."""
    import tomllib
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _set_changes(args):
    """``--set KEY=VALUE`` options as :func:`ocp.case.load_case` changes (dotted keys)."""
    changes = {}
    for item in getattr(args, "set", None) or []:
        key, eq, value = item.partition("=")
        if not eq or not key.strip() or any(not part for part in key.strip().split(".")):
            raise CaseError("--set", f"{item!r} is not KEY=VALUE with a dotted KEY (e.g. K=0.5, terrain.stride=2)")
        changes[key.strip()] = _set_value(value.strip())
    return changes


def _say_case_warnings(case):
    for w in case.warnings:
        sys.stderr.write(f"tfcheck: warning: {case.source or case.name}: {w}\n")


def cmd_cases(args):
    """The shipped cases: name and description, one a line."""
    import tomllib
    from ocp.case import SHIPPED_DIR, shipped_cases
    names = shipped_cases()
    width = max(map(len, names), default=0)
    for name in names:
        text = (SHIPPED_DIR / f"{name}.toml").read_text(encoding="utf-8")
        print(f"{name:<{width}}  {tomllib.loads(text).get('description', '')}")
    return EXIT_OK


def _tolerances(args):
    from .tolerances import DEFAULT
    return DEFAULT.with_overrides(getattr(args, "tol", None))


def _output_dir(path):
    from ocp.io import make_output_dir
    return make_output_dir(path)


def _int_in(lo, hi=None):
    """An argparse type: an integer in [lo, hi] (hi None: no upper bound; lo None: any integer,
    for a number whose range another check owns)."""
    def parse(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
        if lo is None:
            return v
        if v < lo or (hi is not None and v > hi):
            raise argparse.ArgumentTypeError(
                f"must be an integer {'>= ' + str(lo) if hi is None else f'in [{lo}, {hi}]'}, got {v}")
        return v
    return parse


def _direct_options(args):
    """The direct engine's options of ``tfcheck run``, the transcription and degree checked
    (:func:`ocp.direct.options.check_method`: a degree given to a fixed stencil is bad input)."""
    from ocp.direct.options import check_method
    opts = {k: getattr(args, k) for k in ("transcription", "degree", "intervals") if getattr(args, k, None) is not None}
    check_method(opts.get("transcription", DEFAULT_TRANSCRIPTION), opts.get("degree"), error=CaseError,
                 fields=("--transcription", "--degree"))
    if getattr(args, "speed_control", False):
        opts["speed_control"] = True
    return opts


class _Renamed(argparse.Action):
    """An option's old name, still accepted: it sets the new one's value and says on stderr,
    in one line, which name replaced it."""

    def __init__(self, option_strings, dest, new_name, **kwargs):
        self.new_name = new_name
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        sys.stderr.write(f"tfcheck: warning: {option_string} is renamed {self.new_name} (the old name still works)\n")
        setattr(namespace, self.dest, values)


def _names(text):
    """A comma-separated list of names (``--engines``, ``--figure-format``), as given: the
    options they fill check them (:mod:`compare.options`)."""
    return [e.strip() for e in text.split(",")]


# the command line's flag of each field of compare.options that it fills: errors name the flag
FLAGS = {"engine_options.engines": "--engines", "engine_options.time_limit": "--time-limit",
         "report_options.formats": "--figure-format", "report_options.dpi": "--dpi",
         "referee_options.grid": "--referee-grid"}


def _engine_options(args, job=None):
    """The :class:`~compare.options.EngineOptions` of ``tfcheck run`` and ``tfcheck check``: the
    command line's over a sweep job's (``tfcheck run --from-job``: its engines and method axes)."""
    from .options import EngineOptions
    from compare.sweep.runner import run_options
    base = run_options(job.get("method")) if job else {}
    given = getattr(args, "heading_rate", None)
    values = {"engines": _names(args.engines) if args.engines is not None else (job or {}).get("engines", ENGINES),
              "indirect": {**base.get("indirect", {}), **({"heading_rate": given} if given else {})},
              "direct": {**base.get("direct", {}), **_direct_options(args)},
              "time_limit": getattr(args, "time_limit", None)}
    return EngineOptions.from_dict(values, FLAGS)


def _report_options(args, worker=None):
    """The :class:`~compare.options.ReportOptions` of ``--figure-format`` and ``--dpi``."""
    from .options import ReportOptions
    return ReportOptions.from_dict({"formats": _names(args.figure_format), "dpi": args.dpi, "worker": worker}, FLAGS)


def _add_figure_options(p):
    p.add_argument("--figure-format", default="png", metavar="FMT[,FMT]",
                   help=f"figure formats: {', '.join(FORMATS)}, comma-separated")
    p.add_argument("--dpi", type=int, default=None,
                   help=f"resolution of PNG figures, in [{DPI_RANGE[0]}, {DPI_RANGE[1]}] (default: {DPI})")


def _exit_for(result, strict=False):
    if result.get("status") == RUN_TIMED_OUT:
        return EXIT_TIMEOUT
    from compare.judging.verdicts import exit_code
    return exit_code(result, strict=strict)


PHASE_LABELS = {"indirect": "indirect engine", "direct": "direct engine", "judge": "judging",
                "figures": "report and figures", "json": "result.json"}


class TerminalProgress:
    """``tfcheck run``'s progress on a terminal: each phase and, when it ends, its time, on
    ``stream`` (stderr). Silent when the stream is not a terminal (pipes, files, CI logs), so
    that what a script captures is only the result lines. Phases may overlap (both engines run
    at once): the running ones share the last line, and a phase that ran beside another says
    so when it ends (with the seconds of it that did, when that was only part of it)."""

    def __init__(self, stream):
        self.stream = stream
        self.active = bool(getattr(stream, "isatty", lambda: False)())
        self.running, self.start, self.end, self.width = [], {}, {}, 0

    def _line(self, text, end=""):
        self.stream.write(("\r" if self.width else "") + text.ljust(self.width) + end)
        self.width = 0 if end else len(text)

    def _beside(self, phase, seconds, now):
        """`` (beside the X)`` or `` (0.52 s of it beside the X)`` for the phases that overlapped it."""
        parts = []
        for other, t0 in self.start.items():
            if other == phase:
                continue
            shared = min(now, self.end.get(other, now)) - max(self.start[phase], t0)
            if shared > 0:
                label = PHASE_LABELS.get(other, other)
                parts.append(f"beside the {label}" if shared >= seconds - 0.01 else f"{shared:.2f} s of it beside the {label}")
        return f" ({'; '.join(parts)})" if parts else ""

    def __call__(self, phase, seconds):
        if not self.active:
            return
        import time
        now = time.monotonic()
        if seconds is None:
            self.start[phase] = now
            self.running.append(phase)
        else:
            if phase in self.running:  # (a time-limited run reports its engines only at their end)
                self.running.remove(phase)
            note = self._beside(phase, seconds, now) if phase in self.start else ""
            self.end[phase] = now
            self._line(f"  {PHASE_LABELS.get(phase, phase)}: {seconds:.2f} s{note}", end="\n")
        if self.running:
            self._line("  " + " + ".join(PHASE_LABELS.get(p, p) for p in self.running) + " ...")
        self.stream.flush()


def cmd_run(args):
    """``tfcheck run``. The figure worker's child (:mod:`compare.figures.worker`) starts first, so
    that it imports matplotlib while this process loads the case and the engines; on bad input it
    is ended unused (it writes nothing unless sent a result)."""
    if args.no_report:
        return _run(args, None)
    from compare.figures.worker import FigureWorker
    with FigureWorker() as worker:
        return _run(args, worker)


def _run(args, worker):
    from .run import run_case
    wanted = args.referee or args.referee_grid is not None or args.referee_seed
    if wanted:  # a missing optional dependency is bad input, found before anything runs
        from compare.referee.solve import require_referee
        require_referee()
    case, job = _run_case_of(args)
    referee = None
    if wanted:
        from .options import RefereeOptions
        from compare.referee.solve import check_grid
        referee = RefereeOptions.from_dict({"grid": args.referee_grid, "seed": args.referee_seed}, FLAGS)
        check_grid(referee.grid, case)  # a grid memory cannot hold: exit 2
    _say_case_warnings(case)
    tol = _tolerances(args)
    engine = _engine_options(args, job)  # a bad engine, transcription, degree or time limit: exit 2, before any folder
    report = _report_options(args, worker)
    from .outdir import staged_run
    with staged_run(args.out, case.name) as stage:  # locked; written beside it, moved in whole at the end
        result = run_case(case, out_dir=stage.path, tol=tol, engine_options=engine,
                          report_options=None if args.no_report else report, referee_options=referee,
                          progress=TerminalProgress(sys.stderr))
        stage.commit()
    out = stage.out_dir
    _say_result(case.name, result, out, report=not args.no_report)
    return _exit_for(result, strict=args.strict)


def _run_case_of(args):
    """``tfcheck run``'s case, with its ``--set`` changes, and the options of a sweep job
    (``--from-job DIR/jobs/KEY``: its case and changes, engines and method axes; None without)."""
    from ocp.case import load_case
    changes = _set_changes(args)
    if (args.case is None) == (args.from_job is None):
        raise CaseError("--from-job" if args.from_job else "CASE",
                        "give a CASE or --from-job DIR/jobs/KEY (one of them)")
    job = None
    if args.from_job is not None:
        from compare.sweep.runner import job_from_folder
        job = job_from_folder(args.from_job)
        changes = {**job.pop("changes"), **changes}
    case = load_case(job.pop("case") if job else args.case, changes)
    case.overrides = dict(changes)  # recorded in result.json's case
    return case, job


def _say_result(name, result, out, report=True):
    """The run's summary on stdout: counts, verdict, reasons, the files written."""
    v = result.get("verdict")
    parts = [f"{name}:"]
    if "indirect" in result:
        parts.append(f"{len(result['indirect'].get('extremals', []))} extremal(s)")
    if "direct" in result:
        parts.append(f"{sum(1 for s in result['direct'].get('solutions', []) if s.get('success'))} direct minimum(s)")
    if "referee" in result:
        parts.append(f"global {result['referee'].get('global')}")
    if result.get("status") == RUN_TIMED_OUT:
        parts.append(f"TIMEOUT after {result['time_limit']:g} s (what finished is in result.json)")
    if v:
        vs = result.get("verdicts") or {}
        parts.append(f"verdict {v.upper()} (" + ", ".join(f"{k} {vs[k]['verdict']}" for k in ("global", "minima", "referee")
                                                       if vs.get(k)) + ")")
    else:
        parts.append("no verdict (one engine)")
    print(" ".join(parts))
    for r in result.get("reasons", []):
        print(f"  reason: {r}")
    vs = result.get("verdicts") or {}
    if (vs.get("minima") or {}).get("verdict") not in (None, "matched", v):
        for r in vs["minima"]["reasons"]:
            if r not in result.get("reasons", []):
                print(f"  minima: {r}")
    for w in result.get("warnings", []):
        if w not in result.get("case_warnings", []):  # those were said before the run
            sys.stderr.write(f"  warning: {w}\n")
    if result.get("notes"):
        what = ("junction times of the direct arcs against the penalty's"
                if (result.get("indirect") or {}).get("kind") == "continuation" else
                "extremals with conjugate points and what the direct engine does started on them")
        sys.stderr.write(f"  notes: {len(result['notes'])} ({what}: result.json 'notes'"
                         + (", report.md" if report else "") + ")\n")
    print(f"result: {out / 'result.json'}")
    if report:
        print(f"report: {out / 'report.md'}")


def cmd_demo(args):
    import datetime
    from pathlib import Path
    from ocp.case import load_case
    from .batch import run_report
    cases = [load_case(c) for c in DEMO_CASES]
    tol = _tolerances(args)
    out = _output_dir(args.out if args.out else
                      Path.cwd() / datetime.datetime.now().strftime("tfcheck-demo-%Y%m%d-%H%M%S"))
    worst = run_report(cases, out, tol=tol, progress=sys.stderr, title="tfcheck demo")
    print(f"report: {out / 'report.md'}")
    return worst


def cmd_report(args):
    from ocp.case import load_case, shipped_cases
    report = _report_options(args)
    if args.from_dir is not None:  # redraw stored results: nothing is solved
        from pathlib import Path
        from .report import redraw
        if not Path(args.from_dir).is_dir():
            raise CaseError("--from", f"{args.from_dir!r} " + ("is a file, not a folder of results"
                                                             if Path(args.from_dir).exists() else "does not exist"))
        if args.cases or args.out is not None or args.tol:
            raise CaseError("--from", "redraws the stored results in place: give no CASE, --out or --tol with it")
        worst = redraw(args.from_dir, report.formats, report.dpi)
        print(f"report: {args.from_dir}/report.md")
        return worst
    from .batch import run_report
    cases = [load_case(c) for c in args.cases or shipped_cases()]  # bad input before anything runs
    tol = _tolerances(args)
    out = _output_dir(args.out or "reports")
    worst = run_report(cases, out, tol=tol, progress=sys.stderr, title="tfcheck validation report",
                       compare_laws=True, report_options=report, referee=args.referee)
    print(f"report: {out / 'report.md'}")
    return worst


AGAINST_BENCHES = ("run", "figures")  # the benches that measure another revision beside this one (--against)
BENCHES = (  # --engine name: (module, function, report file); "all" runs them in this order
    ("indirect", "compare.bench.indirect", "run", "bench-indirect.md"),
    ("direct", "compare.bench.direct", "run_bench", "bench-direct.md"),
    ("run", "compare.bench.commands", "run_bench", "bench-run.md"),
    ("sweep", "compare.bench.commands", "sweep_bench", "bench-sweep.md"),
    ("figures", "compare.bench.figures", "run", "bench-figures.md"),
    ("study", "compare.bench.study", "run", "bench-study.md"),
    ("variants", "compare.bench.variants", "run", "bench-variants.md"))


def cmd_bench(args):
    import importlib
    from compare.referee.solve import referee_available, require_referee
    if args.engine == "referee":
        require_referee()  # bad input before anything runs
    referee = args.engine == "referee" or (args.engine == "all" and referee_available()[0])
    against = {}
    if args.against is not None:  # bad input before anything runs
        if args.engine not in ("all", *AGAINST_BENCHES):
            raise CaseError("--against", f"only the {' and '.join(AGAINST_BENCHES)} benches measure a revision "
                                         f"(--engine {args.engine} does not)")
        from compare.bench.revision import check_revision
        check_revision(args.against)
        against = {"against": args.against}
    out = _output_dir(args.out)
    done = []
    for name, module, function, report in BENCHES:
        if args.engine in ("all", name):
            getattr(importlib.import_module(module), function)(out, quick=args.quick,
                                                              **(against if name in AGAINST_BENCHES else {}))
            done.append(out / report)
    if referee:
        from compare.bench import referee as rb
        rb.run_bench(out, quick=args.quick)
        done.append(out / "bench-referee.md")
    elif args.engine == "all":
        sys.stderr.write(f"skipped the referee's benchmark: {referee_available()[1]}\n")
    for p in done:
        print(f"wrote {p}")
    return EXIT_OK


def cmd_sweep(args):
    from pathlib import Path
    from compare.sweep.runner import run_sweep
    # bad input (executor/scheduler, the spec, every job, an unreachable scheduler, the folder)
    # is found by run_sweep before anything is written
    rows = run_sweep(args.spec, args.out, workers=args.workers, progress=sys.stderr,
                     executor=args.executor, scheduler=args.scheduler, retry=not args.no_retry,
                     single_thread=False if args.threaded_workers else None, only=args.only)
    counts = {}
    for r in rows:
        lab = r.get("verdict") if r["status"] == "done" and r.get("verdict") else r["status"]
        counts[lab] = counts.get(lab, 0) + 1
    print(f"{len(rows)} jobs: " + ", ".join(f"{n} {k}" for k, n in sorted(counts.items())))
    print(f"summary: {Path(args.out) / 'summary.md'}")
    if any(r.get("verdict") == "disagree" for r in rows):
        return EXIT_DISAGREE
    return EXIT_INCONCLUSIVE if any(r["status"] != "done" or r.get("verdict") == "inconclusive" for r in rows) else EXIT_OK


def cmd_study(args):
    from ocp.case import load_case
    from compare.study.convergence import DEFAULT_DEGREES, check_options, parse_list, run_study, write_study
    opts = check_options(  # bad input before anything runs
        parse_list(args.transcriptions, "--transcriptions") if args.transcriptions else list(TRANSCRIPTIONS),
        parse_list(args.degrees, "--degrees", int) if args.degrees else list(DEFAULT_DEGREES),
        parse_list(args.intervals, "--intervals", int) if args.intervals else None)
    case = load_case(args.case)
    fmt = lambda v: "none" if v is None else f"{v:.2f}"  # noqa: E731
    if case.formulation.has_bounds:  # no indirect truth: the direct engine's own fine-mesh reference
        from compare.study.bounded import check_bounded_options, run_bounded_study
        check_bounded_options(opts[2])
        run, second = run_bounded_study, lambda o: f"successive-difference order {fmt(o['difference']['order'])}"
    else:
        run, second = run_study, lambda o: f"path order {fmt(o['path_order'])} (theory {o['path_theory']})"
    out = _output_dir(args.out)
    study = run(case, *opts, progress=sys.stderr)
    write_study(study, out)
    for o in study["orders"]:
        d = "" if o["degree"] is None else f" d={o['degree']}"
        sys.stderr.write(f"  {o['transcription']}{d}: J order {fmt(o['J_order'])} (theory {o['J_theory']}), "
                         f"{second(o)}\n")
    print(f"study: {out / 'study.md'}")
    return EXIT_OK


def cmd_check(args):
    from ocp.case import case_hash, load_case
    from compare.judging.regression import check, preflight, regression_tolerances
    from .run import run_case
    cases = [load_case(c) for c in args.cases]
    engine, tol = _engine_options(args), _tolerances(args)
    reg_tol = regression_tolerances(args.regression_tol)
    # a baseline of the wrong shape, a case it lacks or recorded with other engines, an unwritable
    # folder: before any engine runs
    preflight([c.name for c in cases], args.baseline, update=args.update_baseline, engines=engine.engines)
    results = []
    for case in cases:
        sys.stderr.write(f"running {case.name} ...\n")
        results.append(run_case(case, tol=tol, engine_options=engine, report_options=None))
    bad, notes = check(results, args.baseline, update=args.update_baseline, tol=reg_tol,
                       hashes={c.name: case_hash(c) for c in cases})
    if args.update_baseline:
        print(f"wrote baseline {args.baseline} ({len(results)} case(s))")
        return EXIT_OK
    for n in notes:
        print(f"NOTE {n}")
    for b in bad:
        print(f"REGRESSION {b}")
    print(f"{len(results)} case(s) checked, {len(bad)} regression(s)")
    return EXIT_DISAGREE if bad else EXIT_OK


def cmd_judge(args):
    """``tfcheck judge``: every input (the case, PATH, --tol, --from, --out, the formats) is
    checked before any engine runs."""
    from ocp.case import load_case
    from compare.paths.read import read_path
    from compare.paths.judge import check_out_folder, check_tol, judge_path, write_judgement
    case = load_case(args.case)
    given = read_path(args.path)
    tol = check_tol(args.tol)
    report = _report_options(args)
    run, referee = None, False
    if args.from_dir is not None:
        if args.referee == "on":
            raise CaseError("--referee", "with --from the stored run's referee section is used: give one or the other")
        from compare.paths.runs import read_run_folder
        run = read_run_folder(args.from_dir, case)
    elif args.referee == "on":
        from compare.referee.solve import require_referee
        require_referee()
        referee = True
    elif args.referee == "auto":  # the referee's value beside the engines' whenever it is installed
        from compare.referee.solve import referee_available
        referee = referee_available()[0]
    _say_case_warnings(case)
    out = _output_dir(args.out)
    check_out_folder(out)
    res = judge_path(case, given, run=run, tol=tol, referee=referee, progress=TerminalProgress(sys.stderr))
    write_judgement(case, res, out, report.formats, report.dpi, given=(given.x, given.y), figure=not args.no_figure)
    print(res.line())
    for w in res.warnings:
        sys.stderr.write(f"  warning: {w}\n")
    print(f"result: {out / 'result.json'}")
    return res.exit_code


def cmd_references(args):
    from ocp.case import load_case, shipped_cases
    from compare.paths.references import run_references
    cases = [load_case(c) for c in args.cases or shipped_cases()]  # bad input before anything runs
    out = _output_dir(args.out)
    for p in run_references(cases, out, progress=sys.stderr):
        print(f"wrote {p}")
    return EXIT_OK


DEMO_CASES = ("two-hills", "two-hills-k0")
COMMANDS = {"validate": cmd_validate, "cases": cmd_cases, "run": cmd_run, "demo": cmd_demo,
            "report": cmd_report, "bench": cmd_bench, "sweep": cmd_sweep, "check": cmd_check,
            "study": cmd_study, "judge": cmd_judge, "references": cmd_references}


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line and exit code 2, as for every bad input
        sys.stderr.write(f"tfcheck: error: {message}\n")
        raise SystemExit(EXIT_BAD_INPUT)


def _add_tol(p):
    p.add_argument("--tol", action="append", metavar="NAME=VALUE",
                   help="override an agreement tolerance (README 'Default tolerances'), repeatable")


class _Help(argparse.HelpFormatter):
    """Help that shows each option's default (flags, and options whose default is the engine's
    own, say it in their text)."""

    def _get_help_string(self, action):
        text = action.help or ""
        if (action.default not in (None, False, argparse.SUPPRESS) and "%(default)" not in text
                and "default" not in text and action.option_strings):
            text += " (default: %(default)s)"
        return text


def _add_transcription(p):
    """``--transcription`` and ``--degree`` of the direct engine, their help and defaults read
    from the registry (:data:`ocp.direct.options.TRANSCRIPTIONS`); ``--collocation`` is the old
    name of ``--transcription``."""
    p.add_argument("--transcription", choices=list(TRANSCRIPTIONS),
                   help=f"direct engine: the transcription (default: {DEFAULT_TRANSCRIPTION})")
    p.add_argument("--collocation", dest="transcription", choices=list(TRANSCRIPTIONS), action=_Renamed,
                   new_name="--transcription", help=argparse.SUPPRESS)
    p.add_argument("--degree", type=_int_in(None),  # its range is check_method's, per transcription
                   help=f"direct engine: the degree of {' and '.join(WITH_DEGREE)} (the others have none), in "
                        f"[{DEGREES[0]}, {DEGREES[1]}] (default: {DEFAULT_DEGREE})")


OUT_HELP = "output folder (created if missing) for result.json, report.md and the figures"


def build_parser():
    from ocp import __version__
    # --debug is accepted before and after the subcommand (SUPPRESS: a subcommand's absent flag
    # does not reset the top-level one)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help="show tracebacks of internal errors")
    p = _Parser(prog="tfcheck", parents=[common], formatter_class=_Help,
                description="Terrain-following optimal trajectories, solved two ways and compared. "
                            "Exit codes: 0 agree (or one engine run), 1 internal error, 2 bad input, "
                            "3 disagreement or regression, 4 time limit reached, 5 inconclusive (an engine "
                            "failed or found nothing), 130 interrupted.")
    p.add_argument("--version", action="version", version=f"tfcheck {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser, metavar="COMMAND")

    def add(name, help_text):
        return sub.add_parser(name, help=help_text, description=help_text, parents=[common], formatter_class=_Help)
    v = add("validate", "check case files and print the normalised problem (JSON)")
    v.add_argument("cases", nargs="+", metavar="CASE", help=CASE_HELP)
    v.add_argument("--set", action="append", metavar="KEY=VALUE", help="change a field of each case (as tfcheck run)")
    add("cases", "list the shipped cases: name and description")
    r = add("run", "run the engines on one case, judge agreement, write result.json and a report")
    r.add_argument("case", metavar="CASE", nargs="?", help=CASE_HELP + " (or --from-job)")
    r.add_argument("--from-job", metavar="DIR/jobs/KEY",
                   help="run one job of a sweep again: its case, changes, engines and method (instead of CASE)")
    r.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="change a field of the case file, a dotted key as in the file, the value as TOML "
                        "(e.g. K=0.5, goal=[0.9,0.2], terrain.stride=2); repeatable; recorded in result.json")
    r.add_argument("--out", required=True, metavar="DIR", help=OUT_HELP)
    r.add_argument("--engines", default=None,
                   help=f"comma-separated: {', '.join(ENGINES)} (default: {','.join(ENGINES)}) -- with --from-job, the job's")
    r.add_argument("--heading-rate", default=None, choices=HEADING_RATES,
                   help=f"indirect engine's chi_dot: the exact law or Eq. (25) as printed (default: {DEFAULT_HEADING_RATE})")
    _add_transcription(r)
    r.add_argument("--intervals", type=_int_in(1),
                   help=f"direct engine: intervals of the first mesh (default: {PROBLEM_OPTIONS['intervals']})")
    r.add_argument("--speed-control", action="store_true", help="direct engine: V in [vmin, vmax] as a second control")
    r.add_argument("--time-limit", type=float, metavar="SECONDS",
                   help="stop the engines after this long: result.json says status -11 (the time limit) and "
                        "keeps what finished, exit code 4 (default: no limit)")
    r.add_argument("--no-report", action="store_true", help="write result.json only")
    r.add_argument("--strict", action="store_true",
                   help="also exit 3 when the set of minima is incomplete or unresolved (every minimum required)")
    r.add_argument("--referee", action="store_true",
                   help="also run the global referee (fast marching; needs pip install \".[referee]\")")
    r.add_argument("--referee-grid", type=int, metavar="N",
                   help=f"referee: points per axis of its fine grid, at least {REFEREE_MIN_GRID} (default "
                        f"{REFEREE_DEFAULT_GRID}; implies --referee)")
    r.add_argument("--referee-seed", action="store_true",
                   help="referee: its geodesic's heading joins the indirect engine's scan (default: the scan runs "
                        "without it, so that the referee judges a candidate it did not help find; recorded as "
                        "referee.seeded; implies --referee)")
    _add_figure_options(r)
    _add_tol(r)
    d = add("demo", "run the shipped default cases end to end and write the report")
    d.add_argument("--out", metavar="DIR", help=OUT_HELP + " (default: a new folder tfcheck-demo-<date> here)")
    _add_tol(d)
    rp = add("report", "regenerate the validation report over the shipped cases")
    rp.add_argument("cases", nargs="*", metavar="CASE", help=CASE_HELP + " (default: every shipped case)")
    rp.add_argument("--out", default=None, metavar="DIR", help=OUT_HELP + " (default: reports)")
    rp.add_argument("--from", dest="from_dir", metavar="DIR",
                    help="redraw the figures and report of the stored result(s) in DIR, solving nothing")
    rp.add_argument("--referee", choices=REPORT_CHOICES, default="auto",
                    help="the global referee on every case: auto (default) when agd/hfmpy are installed, else the "
                         "report says so in one line; on: exit 2 without them; off")
    _add_figure_options(rp)
    _add_tol(rp)
    b = add("bench", "benchmarks (medians, beside plain baselines) written to DIR")
    b.add_argument("--out", default="reports", metavar="DIR", help="output folder for bench-*.md")
    b.add_argument("--engine", default="all", choices=["all"] + [name for name, *_ in BENCHES] + ["referee"],
                   help="which benchmarks: indirect, direct (the engines), run (the whole check against the "
                        "import of the stack), sweep (100 goals, 2 workers), figures, study (the default study "
                        "of two-hills-flank), variants (the whole check of two-hills beside each two-hills-* variant), "
                        "referee; all: every one "
                        "(the referee's when agd/hfmpy are installed)")
    b.add_argument("--quick", action="store_true", help="fewer repeats and sizes")
    b.add_argument("--against", metavar="REV",
                   help=f"also measure the git revision REV (a temporary worktree, in separate processes, the "
                        f"repeats interleaved) beside this tfcheck: the {' and '.join(AGAINST_BENCHES)} benches")
    s = add("sweep", "a batch over cases, K values and goals, in parallel")
    s.add_argument("spec", metavar="SPEC", help="a sweep spec (TOML, see README 'Sweeps')")
    s.add_argument("--out", required=True, metavar="DIR",
                   help="output folder (created if missing; reused to resume) for sweep.jsonl, "
                        "summary.md, summary.png and jobs/KEY/result.json")
    s.add_argument("--workers", type=_int_in(1), default=1, help="jobs run at once (process executor)")
    s.add_argument("--executor", default="process", choices=EXECUTORS,
                   help="where the jobs run: child processes here, or tasks on a Dask cluster")
    s.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler address (only with --executor dask)")
    s.add_argument("--no-retry", action="store_true", help="on a rerun, keep failed and timed-out jobs as they are")
    s.add_argument("--only", action="append", metavar="KEY",
                   help="run only this job (its key, the folder name under DIR/jobs/), even if it is done; repeatable")
    s.add_argument("--threaded-workers", action="store_true",
                   help="let each of several workers use every core (default: one BLAS/kernel thread each)")
    st = add("study", "accuracy against cost of the direct transcriptions and the indirect integrators, "
                      "against the indirect truth (on a case with hard bounds: against the direct engine's own "
                      "solution on a much finer mesh): study.json, study.md and figures")
    st.add_argument("case", metavar="CASE", help=CASE_HELP)
    st.add_argument("--out", required=True, metavar="DIR",
                    help="output folder (created if missing) for study.json, study.md and the PNGs")
    st.add_argument("--transcriptions", metavar="LIST",
                    help=f"comma list from {', '.join(TRANSCRIPTIONS)} (default: all)")
    st.add_argument("--degrees", metavar="LIST", help=f"comma list of degrees for {' and '.join(WITH_DEGREE)}, "
                                                       f"in [{DEGREES[0]}, {DEGREES[1]}] (default: {DEFAULT_DEGREE})")
    st.add_argument("--intervals", metavar="LIST", help="comma list of N >= 1 for every transcription (default: "
                                                          "per transcription and degree, coarse for high orders: "
                                                          "trapezoidal 16-256, hermite-simpson 8-128, legendre d=3 "
                                                          "8-32, radau d=3 4-64)")
    c = add("check", "compare runs against a stored baseline; exit 3 on a regression")
    c.add_argument("cases", nargs="+", metavar="CASE", help=CASE_HELP)
    c.add_argument("--baseline", required=True, metavar="FILE", help="the baseline JSON file")
    c.add_argument("--update-baseline", action="store_true", help="create or rewrite the baseline")
    c.add_argument("--engines", default="indirect,direct", help="comma-separated: indirect, direct")
    c.add_argument("--regression-tol", action="append", metavar="NAME=VALUE",
                   help="override a regression tolerance (the largest shift from the baseline: J_shift_rel, "
                        "tf_shift_rel, chi0_shift, conjugate_time_shift_rel), repeatable")
    _add_tol(c)
    j = add("judge", "judge anyone's path for a case: optimal (exit 0), a local minimum (6), suboptimal (7), "
                     "infeasible (8), or unresolved / no verdict (5)")
    j.add_argument("case", metavar="CASE", help=CASE_HELP)
    j.add_argument("path", metavar="PATH", help="the path: a CSV with a header naming its columns x,y or t,x,y (the "
                                                "case's units), a JSON {\"x\": [...], \"y\": [...], \"t\": [...]} "
                                                "(t optional), or the result.json of a tfcheck run")
    j.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing) for result.json "
                                                               "and judge.png")
    j.add_argument("--from", dest="from_dir", metavar="DIR",
                   help="judge against the stored run in DIR (a tfcheck run --out folder of CASE), solving nothing")
    from .tolerances import DEFAULT as TOLERANCES  # the judge's default (compare.paths.judge.DEFAULT_TOL)
    j.add_argument("--tol", default=TOLERANCES.match_J_rel, metavar="REL",
                   help="relative gap in J within which the path has a minimum's value (the harness's match_J_rel, "
                        "which tells one solution from distinct minima; the judge's own error bars are added to it)")
    j.add_argument("--referee", choices=REPORT_CHOICES, default="auto",
                   help="the global referee's value beside the engines': auto (when agd/hfmpy are installed), on "
                        "(bad input without them), off")
    j.add_argument("--no-figure", action="store_true", help="write result.json only")
    _add_figure_options(j)
    rf = add("references", "write the reference optima of the shipped cases (one JSON and one CSV per case)")
    rf.add_argument("cases", nargs="*", metavar="CASE", help=CASE_HELP + " (default: every shipped case)")
    rf.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    return p


_SIGNALLED = []  # the signals this process received: an interrupt that an extension module turned into
# another exception (CasADi's conversion of arrays raises SystemError with the KeyboardInterrupt set)


INTERRUPT_GRACE_S = 6.0  # after Ctrl-C or SIGTERM, an own process still running this long is ended:
#   the interrupt was swallowed (a broad except around a row of a study, say, caught it disguised);
#   longer than the sweep's wait for its children to stop (compare.sweep.jobs.KILL_GRACE_SECONDS, 5 s)
_OWN_PROCESS = []  # set when main() is the process's entry point (not a test calling it)


def _deadline():
    import time
    time.sleep(INTERRUPT_GRACE_S)
    sys.stderr.write("\ntfcheck: interrupted\n")
    sys.stderr.flush()
    os._exit(EXIT_INTERRUPTED)


def _interrupt(signum, frame):
    if not _SIGNALLED and _OWN_PROCESS:
        import threading
        threading.Thread(target=_deadline, name="interrupt deadline", daemon=True).start()
    _SIGNALLED.append(signum)
    raise KeyboardInterrupt


def _was_interrupted(exc):
    """Whether ``exc`` is an interrupt in disguise: a signal arrived, or a KeyboardInterrupt is its
    cause or context."""
    while exc is not None:
        if isinstance(exc, KeyboardInterrupt):
            return True
        exc = exc.__cause__ or exc.__context__
    return bool(_SIGNALLED)


def _interrupted(argv):
    sys.stderr.write("\ntfcheck: interrupted\n")
    if argv is None:  # the process is tfcheck's own: end it now
        # every finally clause has run (files closed, temporary folders removed, children
        # stopped); what is left are worker threads inside an IPOPT solve, which exit would
        # wait for (up to the solve's wall-time cap): they are abandoned
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(EXIT_INTERRUPTED)
    return EXIT_INTERRUPTED


def _one_line_warning(show):
    """``warnings.showwarning`` that says a renamed option in one line on stderr, as every warning
    of the command line is said (``show`` for any other warning)."""
    def say(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, RenamedOptionWarning):
            sys.stderr.write(f"tfcheck: warning: {message}\n")
        else:
            show(message, category, filename, lineno, file, line)
    return say


def main(argv=None):
    args = build_parser().parse_args(argv)
    if argv is None:
        _OWN_PROCESS.append(True)
    debug = getattr(args, "debug", False)
    import threading
    main_thread = threading.current_thread() is threading.main_thread()  # handlers need it
    # SIGTERM as Ctrl-C; both through _interrupt, so that an interrupt an extension module
    # disguised as another exception is still told apart (a default handler is left alone where
    # the shell ignores SIGINT, as for a background job)
    previous = {}
    if main_thread:
        previous[signal.SIGTERM] = signal.signal(signal.SIGTERM, _interrupt)
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            previous[signal.SIGINT] = signal.signal(signal.SIGINT, _interrupt)
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _one_line_warning(warnings.showwarning)
            return COMMANDS[args.command](args)
    except CaseError as err:
        sys.stderr.write(f"tfcheck: error: {err}\n")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:  # workers are stopped where they are started (finally clauses)
        return _interrupted(argv)
    except Exception as exc:  # an internal error: one line, exit 1 (--debug shows the traceback)
        if _was_interrupted(exc):
            return _interrupted(argv)
        if debug:
            raise
        sys.stderr.write(f"tfcheck: internal error: {type(exc).__name__}: {exc} (rerun with --debug for details)\n")
        return EXIT_INTERNAL
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


if __name__ == "__main__":
    raise SystemExit(main())
