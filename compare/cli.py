"""The ``tfcheck`` command line: argparse subcommands and a dispatch table.

The library raises :class:`~ocp.errors.CaseError` for bad input; only this module turns it into
one line on stderr and exit code 2. Exit codes: 0 success (or "agree", or a run of one engine,
which has no verdict), 1 internal error, 2 bad input, 3 disagreement (or regression) found,
4 time limit reached (``tfcheck run --time-limit``), 130 interrupted (Ctrl-C or SIGTERM);
``tfcheck judge``: 0 optimal, 5 local, 6 suboptimal, 7 infeasible, 3 no verdict
(:data:`compare.judging.pathjudge.EXIT_CODES`).
Summaries and the paths written go to stdout; progress, warnings and errors to stderr.
"""
import argparse
import signal
import sys

from indirect.options import HEADING_RATES
from ocp.direct.options import MAX_DEGREE, MIN_DEGREE, TRANSCRIPTIONS
from ocp.errors import CaseError

from .engines import check_engines
from compare.sweep.jobs import EXECUTORS
from compare.referee.options import DEFAULT_GRID as REFEREE_DEFAULT_GRID, MIN_GRID as REFEREE_MIN_GRID

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT, EXIT_DISAGREE, EXIT_TIMEOUT = 0, 1, 2, 3, 4
EXIT_INTERRUPTED = 130  # 128 + SIGINT, the shells' convention; SIGTERM ends the same way
CASE_HELP = "a case file (TOML, see README 'Case files'), or the name of a shipped case (`tfcheck cases`)"


def cmd_validate(args):
    from ocp.case import load_case
    from ocp.io import dumps_json
    out = []
    for ref in args.cases:
        case = load_case(ref)
        _say_case_warnings(case)
        out.append(case.to_dict())
    sys.stdout.write(dumps_json(out[0] if len(out) == 1 else out))
    return EXIT_OK


def _say_case_warnings(case):
    for w in case.warnings:
        sys.stderr.write(f"tfcheck: warning: {case.source or case.name}: {w}\n")


def cmd_cases(args):
    from ocp.case import SHIPPED_DIR, shipped_cases
    for name in shipped_cases():
        print(f"{name}\t{SHIPPED_DIR / (name + '.toml')}")
    return EXIT_OK


def _tolerances(args):
    from .tolerances import DEFAULT
    return DEFAULT.with_overrides(getattr(args, "tol", None))


def _output_dir(path):
    from ocp.io import make_output_dir
    return make_output_dir(path)


def _int_in(lo, hi=None):
    """An argparse type: an integer in [lo, hi] (hi None: no upper bound)."""
    def parse(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
        if v < lo or (hi is not None and v > hi):
            raise argparse.ArgumentTypeError(
                f"must be an integer {'>= ' + str(lo) if hi is None else f'in [{lo}, {hi}]'}, got {v}")
        return v
    return parse


def _direct_options(args):
    opts = {}
    for k in ("collocation", "degree", "intervals"):
        v = getattr(args, k, None)
        if v is not None:
            opts[k] = v
    if getattr(args, "speed_control", False):
        opts["speed_control"] = True
    return opts


def _engines(text):
    names = [e.strip() for e in text.split(",")]
    if not any(names) or not all(names):
        raise CaseError("--engines", f"must be a comma-separated list of engines (indirect, direct), got {text!r}")
    return check_engines(names)


def _formats(text):
    """``--figure-format``: a comma-separated list of png, svg, pdf (PNG first when present)."""
    from compare.figures.base import FORMATS
    fmts = [f.strip().lower() for f in text.split(",") if f.strip()]
    bad = [f for f in fmts if f not in FORMATS]
    if bad or not fmts:
        raise CaseError("--figure-format", f"{text!r}: give one or more of {', '.join(FORMATS)}, comma-separated")
    return tuple(sorted(dict.fromkeys(fmts), key=lambda f: f != "png"))


def _add_figure_options(p):
    p.add_argument("--figure-format", default="png", metavar="FMT[,FMT]",
                   help="figure formats: png, svg, pdf, comma-separated")
    p.add_argument("--dpi", type=_int_in(20, 1200), default=None,
                   help="resolution of PNG figures (default: 150)")


def _exit_for(result):
    if result.get("status") == "timeout":
        return EXIT_TIMEOUT
    return EXIT_DISAGREE if result.get("verdict") == "disagree" else EXIT_OK


def _positive_seconds(text):
    """An argparse type: a positive, finite number of seconds."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number of seconds, got {text!r}") from None
    if not 0 < v < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds, got {text!r}")
    return v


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
    from ocp.case import load_case
    from .run import run_case
    referee = args.referee or args.referee_grid is not None
    if referee:  # a missing optional dependency is bad input, found before anything runs
        from compare.referee.solve import require_referee
        require_referee()
    case = load_case(args.case)
    if referee:
        from compare.referee.solve import check_grid
        check_grid(args.referee_grid or REFEREE_DEFAULT_GRID, case)  # a grid memory cannot hold: exit 2
    _say_case_warnings(case)
    tol = _tolerances(args)
    engines = _engines(args.engines)
    if args.time_limit is not None:
        from .timed import check_time_limit
        check_time_limit(args.time_limit)
    formats = _formats(args.figure_format)
    out = _output_dir(args.out)
    result = run_case(case, engines=engines, out_dir=out, tol=tol, heading_rate=args.heading_rate,
                      direct_options=_direct_options(args), report=not args.no_report,
                      time_limit=args.time_limit, referee=referee,
                      referee_options={"grid": args.referee_grid}, figure_format=formats, dpi=args.dpi,
                      progress=TerminalProgress(sys.stderr), figure_worker=worker)
    _say_result(case.name, result, out, report=not args.no_report)
    return _exit_for(result)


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
    if result.get("status") == "timeout":
        parts.append(f"TIMEOUT after {result['time_limit']:g} s (what finished is in result.json)")
    elif v:
        parts.append(f"verdict {v.upper()}")
    else:
        parts.append("no verdict (one engine)")
    print(" ".join(parts))
    for r in result.get("reasons", []):
        print(f"  reason: {r}")
    for w in result.get("warnings", []):
        if w not in result.get("case_warnings", []):  # those were said before the run
            sys.stderr.write(f"  warning: {w}\n")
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
    formats = _formats(args.figure_format)
    if args.from_dir is not None:  # redraw stored results: nothing is solved
        from .report import redraw
        if args.cases or args.out is not None or args.tol:
            raise CaseError("--from", "redraws the stored results in place: give no CASE, --out or --tol with it")
        worst = redraw(args.from_dir, formats, args.dpi)
        print(f"report: {args.from_dir}/report.md")
        return worst
    from .batch import run_report
    cases = [load_case(c) for c in args.cases or shipped_cases()]  # bad input before anything runs
    tol = _tolerances(args)
    out = _output_dir(args.out or "reports")
    worst = run_report(cases, out, tol=tol, progress=sys.stderr, title="tfcheck validation report",
                       compare_laws=True, formats=formats, dpi=args.dpi)
    print(f"report: {out / 'report.md'}")
    return worst


BENCHES = (  # --engine name: (module, function, report file); "all" runs them in this order
    ("indirect", "compare.bench.indirect", "run", "bench-indirect.md"),
    ("direct", "compare.bench.direct", "run_bench", "bench-direct.md"),
    ("run", "compare.bench.commands", "run_bench", "bench-run.md"),
    ("sweep", "compare.bench.commands", "sweep_bench", "bench-sweep.md"),
    ("figures", "compare.bench.figures", "run", "bench-figures.md"))


def cmd_bench(args):
    import importlib
    from compare.referee.solve import referee_available, require_referee
    if args.engine == "referee":
        require_referee()  # bad input before anything runs
    referee = args.engine == "referee" or (args.engine == "all" and referee_available()[0])
    out = _output_dir(args.out)
    done = []
    for name, module, function, report in BENCHES:
        if args.engine in ("all", name):
            getattr(importlib.import_module(module), function)(out, quick=args.quick)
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
                     single_thread=False if args.threaded_workers else None)
    counts = {}
    for r in rows:
        lab = r.get("verdict") if r["status"] == "done" and r.get("verdict") else r["status"]
        counts[lab] = counts.get(lab, 0) + 1
    print(f"{len(rows)} jobs: " + ", ".join(f"{n} {k}" for k, n in sorted(counts.items())))
    print(f"summary: {Path(args.out) / 'summary.md'}")
    bad = [r for r in rows if r["status"] != "done" or r.get("verdict") == "disagree"]
    return EXIT_DISAGREE if bad else EXIT_OK


def cmd_study(args):
    from ocp.case import load_case
    from compare.study.convergence import DEFAULT_DEGREES, DEFAULT_INTERVALS, check_options, parse_list, run_study, write_study
    opts = check_options(  # bad input before anything runs
        parse_list(args.transcriptions, "--transcriptions") if args.transcriptions else list(TRANSCRIPTIONS),
        parse_list(args.degrees, "--degrees", int) if args.degrees else list(DEFAULT_DEGREES),
        parse_list(args.intervals, "--intervals", int) if args.intervals else list(DEFAULT_INTERVALS))
    case = load_case(args.case)
    out = _output_dir(args.out)
    study = run_study(case, *opts, progress=sys.stderr)
    write_study(study, out)
    for o in study["orders"]:
        d = "" if o["degree"] is None else f" d={o['degree']}"
        fmt = lambda v: "-" if v is None else f"{v:.2f}"  # noqa: E731
        sys.stderr.write(f"  {o['transcription']}{d}: J order {fmt(o['J_order'])} (theory {o['J_theory']}), "
                         f"path order {fmt(o['path_order'])} (theory {o['path_theory']})\n")
    print(f"study: {out / 'study.md'}")
    return EXIT_OK


def cmd_check(args):
    from ocp.case import case_hash, load_case
    from compare.judging.regression import check, preflight
    from .run import run_case
    cases = [load_case(c) for c in args.cases]
    engines, tol = _engines(args.engines), _tolerances(args)
    # a baseline of the wrong shape, a case it lacks, an unwritable folder: before any engine runs
    preflight([c.name for c in cases], args.baseline, update=args.update_baseline)
    results = []
    for case in cases:
        sys.stderr.write(f"running {case.name} ...\n")
        results.append(run_case(case, engines=engines, out_dir=None, tol=tol, report=False))
    bad, notes = check(results, args.baseline, update=args.update_baseline,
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
    from compare.judging.pathfile import read_path
    from compare.judging.pathjudge import check_out_folder, check_tol, judge_path, write_judgement
    case = load_case(args.case)
    given = read_path(args.path)
    tol = check_tol(args.tol)
    formats = _formats(args.figure_format)
    run = None
    if args.from_dir is not None:
        if args.referee:
            raise CaseError("--referee", "with --from the stored run's referee section is used: give one or the other")
        from compare.judging.runs import read_run_folder
        run = read_run_folder(args.from_dir, case)
    elif args.referee:
        from compare.referee.solve import require_referee
        require_referee()
    _say_case_warnings(case)
    out = _output_dir(args.out)
    check_out_folder(out)
    res = judge_path(case, given, run=run, tol=tol, referee=args.referee, progress=TerminalProgress(sys.stderr))
    write_judgement(case, res, out, formats, args.dpi, given=(given.x, given.y), figure=not args.no_figure)
    print(res.line())
    for w in res.warnings:
        sys.stderr.write(f"  warning: {w}\n")
    print(f"result: {out / 'result.json'}")
    return res.exit_code


def cmd_references(args):
    from ocp.case import load_case, shipped_cases
    from compare.judging.references import run_references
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
                            "3 disagreement or regression, 4 time limit reached, 130 interrupted.")
    p.add_argument("--version", action="version", version=f"tfcheck {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser, metavar="COMMAND")

    def add(name, help_text):
        return sub.add_parser(name, help=help_text, description=help_text, parents=[common], formatter_class=_Help)
    v = add("validate", "check case files and print the normalised problem (JSON)")
    v.add_argument("cases", nargs="+", metavar="CASE", help=CASE_HELP)
    add("cases", "list the shipped cases")
    r = add("run", "run the engines on one case, judge agreement, write result.json and a report")
    r.add_argument("case", metavar="CASE", help=CASE_HELP)
    r.add_argument("--out", required=True, metavar="DIR", help=OUT_HELP)
    r.add_argument("--engines", default="indirect,direct", help="comma-separated: indirect, direct")
    r.add_argument("--heading-rate", default="exact", choices=HEADING_RATES,
                   help="indirect engine's chi_dot: the exact law or Eq. (25) as printed")
    r.add_argument("--collocation", choices=list(TRANSCRIPTIONS),
                   help="direct engine: the transcription (default: legendre)")
    r.add_argument("--degree", type=_int_in(MIN_DEGREE, MAX_DEGREE),
                   help="direct engine: collocation degree, legendre and radau only (default: 3)")
    r.add_argument("--intervals", type=_int_in(1), help="direct engine: intervals of the first mesh (default: 50)")
    r.add_argument("--speed-control", action="store_true", help="direct engine: V in [vmin, vmax] as a second control")
    r.add_argument("--time-limit", type=_positive_seconds, metavar="SECONDS",
                   help="stop the engines after this long: result.json says status timeout and keeps what "
                        "finished, exit code 4 (default: no limit)")
    r.add_argument("--no-report", action="store_true", help="write result.json only")
    r.add_argument("--referee", action="store_true",
                   help="also run the global referee (fast marching; needs pip install \".[referee]\")")
    r.add_argument("--referee-grid", type=_int_in(REFEREE_MIN_GRID), metavar="N",
                   help=f"referee: points per axis of its fine grid (default {REFEREE_DEFAULT_GRID}; "
                        f"implies --referee)")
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
    _add_figure_options(rp)
    _add_tol(rp)
    b = add("bench", "benchmarks (medians, beside plain baselines) written to DIR")
    b.add_argument("--out", default="reports", metavar="DIR", help="output folder for bench-*.md")
    b.add_argument("--engine", default="all", choices=["all"] + [name for name, *_ in BENCHES] + ["referee"],
                   help="which benchmarks: indirect, direct (the engines), run (the whole check against the "
                        "import of the stack), sweep (100 goals, 2 workers), figures, referee; all: every one "
                        "(the referee's when agd/hfmpy are installed)")
    b.add_argument("--quick", action="store_true", help="fewer repeats and sizes")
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
    s.add_argument("--threaded-workers", action="store_true",
                   help="let each of several workers use every core (default: one BLAS/kernel thread each)")
    st = add("study", "accuracy against cost of the direct transcriptions and the indirect integrators, "
                      "against the indirect truth: study.json, study.md and figures")
    st.add_argument("case", metavar="CASE", help=CASE_HELP)
    st.add_argument("--out", required=True, metavar="DIR",
                    help="output folder (created if missing) for study.json, study.md and the PNGs")
    st.add_argument("--transcriptions", metavar="LIST",
                    help=f"comma list from {', '.join(TRANSCRIPTIONS)} (default: all)")
    st.add_argument("--degrees", metavar="LIST", help="comma list of collocation degrees for legendre and "
                                                       f"radau, in [{MIN_DEGREE}, {MAX_DEGREE}] (default: 3)")
    st.add_argument("--intervals", metavar="LIST", help="comma list of N >= 1 (default: 8,16,32,64,128)")
    c = add("check", "compare runs against a stored baseline; exit 3 on a regression")
    c.add_argument("cases", nargs="+", metavar="CASE", help=CASE_HELP)
    c.add_argument("--baseline", required=True, metavar="FILE", help="the baseline JSON file")
    c.add_argument("--update-baseline", action="store_true", help="create or rewrite the baseline")
    c.add_argument("--engines", default="indirect,direct", help="comma-separated: indirect, direct")
    _add_tol(c)
    j = add("judge", "judge anyone's path for a case: optimal, a local minimum, suboptimal or infeasible "
                     "(exit 0, 5, 6, 7; 3 when the engines find no global candidate)")
    j.add_argument("case", metavar="CASE", help=CASE_HELP)
    j.add_argument("path", metavar="PATH", help="the path: a CSV with a header naming its columns x,y or t,x,y (the "
                                                "case's units), a JSON {\"x\": [...], \"y\": [...], \"t\": [...]} "
                                                "(t optional), or the result.json of a tfcheck run")
    j.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing) for result.json "
                                                               "and judge.png")
    j.add_argument("--from", dest="from_dir", metavar="DIR",
                   help="judge against the stored run in DIR (a tfcheck run --out folder of CASE), solving nothing")
    from .tolerances import DEFAULT as TOLERANCES  # the judge's default (compare.judging.pathjudge.DEFAULT_TOL)
    j.add_argument("--tol", default=TOLERANCES.match_J_rel, metavar="REL",
                   help="relative gap in J within which the path has a minimum's value (the harness's match_J_rel, "
                        "which tells one solution from distinct minima; the judge's own error bars are added to it)")
    j.add_argument("--referee", action="store_true",
                   help="also run the global referee (needs pip install \".[referee]\")")
    j.add_argument("--no-figure", action="store_true", help="write result.json only")
    _add_figure_options(j)
    rf = add("references", "write the reference optima of the shipped cases (one JSON and one CSV per case)")
    rf.add_argument("cases", nargs="*", metavar="CASE", help=CASE_HELP + " (default: every shipped case)")
    rf.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    return p


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv=None):
    args = build_parser().parse_args(argv)
    debug = getattr(args, "debug", False)
    import threading
    main_thread = threading.current_thread() is threading.main_thread()  # handlers need it
    previous = signal.signal(signal.SIGTERM, _interrupt) if main_thread else None  # SIGTERM as Ctrl-C
    try:
        return COMMANDS[args.command](args)
    except CaseError as err:
        sys.stderr.write(f"tfcheck: error: {err}\n")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:  # workers are stopped where they are started (finally clauses)
        sys.stderr.write("\ntfcheck: interrupted\n")
        return EXIT_INTERRUPTED
    except Exception as exc:  # an internal error: one line, exit 1 (--debug shows the traceback)
        if debug:
            raise
        sys.stderr.write(f"tfcheck: internal error: {type(exc).__name__}: {exc} (rerun with --debug for details)\n")
        return EXIT_INTERNAL
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    raise SystemExit(main())
