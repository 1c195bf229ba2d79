"""The ``tfcheck`` command line: argparse subcommands and a dispatch table.

The library raises :class:`~ocp.errors.CaseError` for bad input; only this module turns it into
one line on stderr and exit code 2. Exit codes: 0 success (or "agree"), 1 internal error,
2 bad input, 3 disagreement found.
"""
import argparse
import sys

from ocp.direct.collocation import MAX_DEGREE, MIN_DEGREE
from ocp.errors import CaseError

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT, EXIT_DISAGREE = 0, 1, 2, 3


def cmd_validate(args):
    from ocp.case import load_case
    from ocp.io import dumps_json
    out = []
    for ref in args.cases:
        case = load_case(ref)
        out.append(case.to_dict())
    sys.stdout.write(dumps_json(out[0] if len(out) == 1 else out))
    return EXIT_OK


def cmd_cases(args):
    from ocp.case import SHIPPED_DIR, shipped_cases
    for name in shipped_cases():
        print(f"{name}\t{SHIPPED_DIR / (name + '.toml')}")
    return EXIT_OK


def _tolerances(args):
    from .tolerances import DEFAULT
    return DEFAULT.with_overrides(getattr(args, "tol", None))


def _output_dir(path):
    """Create the output folder ``path`` now, before any work: a folder that cannot be made is
    bad input (exit 2), not an internal error after the engines have run."""
    from pathlib import Path
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise CaseError("--out", f"cannot create the folder {str(out)!r}: {err.strerror or err}") \
            from None
    return out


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
    from .run import check_engines
    return check_engines([e.strip() for e in text.split(",") if e.strip()])


def _exit_for(result):
    return EXIT_DISAGREE if result.get("verdict") == "disagree" else EXIT_OK


def cmd_run(args):
    from ocp.case import load_case
    from .run import run_case
    case = load_case(args.case)
    tol = _tolerances(args)
    engines = _engines(args.engines)
    out = _output_dir(args.out)
    result = run_case(case, engines=engines, out_dir=out, tol=tol, heading_rate=args.heading_rate,
                      direct_options=_direct_options(args), report=not args.no_report)
    _say_result(case.name, result, args.out)
    return _exit_for(result)


def _say_result(name, result, out):
    v = result.get("verdict")
    parts = [f"{name}:"]
    if "indirect" in result:
        parts.append(f"{len(result['indirect'].get('extremals', []))} extremal(s)")
    if "direct" in result:
        parts.append(f"{sum(1 for s in result['direct'].get('solutions', []) if s.get('success'))} direct minimum(s)")
    if v:
        parts.append(f"verdict {v.upper()}")
    sys.stderr.write(" ".join(parts) + "\n")
    for r in result.get("reasons", []):
        sys.stderr.write(f"  reason: {r}\n")
    if out:
        sys.stderr.write(f"  wrote {out}/result.json\n")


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
    from .batch import run_report
    cases = [load_case(c) for c in args.cases or shipped_cases()]  # bad input before anything runs
    tol = _tolerances(args)
    out = _output_dir(args.out)
    worst = run_report(cases, out, tol=tol, progress=sys.stderr,
                       title="tfcheck validation report", compare_laws=True)
    print(f"report: {out / 'report.md'}")
    return worst


def cmd_bench(args):
    out = _output_dir(args.out)
    done = []
    if args.engine in ("all", "indirect"):
        from indirect import bench as ib
        ib.run(out, quick=args.quick)
        done.append(out / "bench-indirect.md")
    if args.engine in ("all", "direct"):
        from ocp.direct import bench as db
        db.run_bench(out, quick=args.quick)
        done.append(out / "bench-direct.md")
    for p in done:
        print(f"wrote {p}")
    return EXIT_OK


def cmd_sweep(args):
    from .sweep import load_spec, run_sweep
    load_spec(args.spec)  # a bad spec is bad input before the output folder is made
    rows = run_sweep(args.spec, _output_dir(args.out), workers=args.workers, progress=sys.stderr,
                     executor=args.executor, scheduler=args.scheduler)
    print(f"{len(rows)} jobs; summary: {args.out}/summary.md")
    bad = [r for r in rows if r["status"] != "done" or r.get("verdict") == "disagree"]
    return EXIT_DISAGREE if bad else EXIT_OK


def cmd_check(args):
    from ocp.case import load_case
    from .check import check, read_baseline
    from .run import run_case
    if not args.update_baseline:
        read_baseline(args.baseline)  # a missing or malformed baseline is bad input: fail before running
    cases = [load_case(c) for c in args.cases]
    engines, tol = _engines(args.engines), _tolerances(args)  # bad input fails before any output
    results = []
    for case in cases:
        sys.stderr.write(f"running {case.name} ...\n")
        results.append(run_case(case, engines=engines, out_dir=None, tol=tol, report=False))
    bad = check(results, args.baseline, update=args.update_baseline)
    if args.update_baseline:
        print(f"wrote baseline {args.baseline} ({len(results)} case(s))")
        return EXIT_OK
    for b in bad:
        print(f"REGRESSION {b}")
    print(f"{len(results)} case(s) checked, {len(bad)} regression(s)")
    return EXIT_DISAGREE if bad else EXIT_OK


DEMO_CASES = ("two-hills", "two-hills-k0")
COMMANDS = {"validate": cmd_validate, "cases": cmd_cases, "run": cmd_run, "demo": cmd_demo,
            "report": cmd_report, "bench": cmd_bench, "sweep": cmd_sweep, "check": cmd_check}


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line and exit code 2, as for every bad input
        sys.stderr.write(f"tfcheck: error: {message}\n")
        raise SystemExit(EXIT_BAD_INPUT)


def _add_tol(p):
    p.add_argument("--tol", action="append", metavar="NAME=VALUE",
                   help="override an agreement tolerance (see README), repeatable")


def build_parser():
    p = _Parser(prog="tfcheck", description="Terrain-following optimal trajectories, solved two ways and compared.")
    p.add_argument("--debug", action="store_true", help="show tracebacks of internal errors")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    v = sub.add_parser("validate", help="check case files and print the normalised problem (JSON)")
    v.add_argument("cases", nargs="+", metavar="CASE", help="a case file, or the name of a shipped case")
    sub.add_parser("cases", help="list the shipped cases")
    r = sub.add_parser("run", help="run the engines on one case, judge agreement, write result.json and a report")
    r.add_argument("case", metavar="CASE")
    r.add_argument("--out", required=True, metavar="DIR")
    r.add_argument("--engines", default="indirect,direct", help="comma-separated: indirect, direct (default both)")
    r.add_argument("--heading-rate", default="exact", choices=["exact", "paper"],
                   help="indirect engine's chi_dot: exact law (default) or Eq. (25) as printed")
    r.add_argument("--collocation", choices=["legendre", "radau"])
    r.add_argument("--degree", type=_int_in(MIN_DEGREE, MAX_DEGREE),
                   help="direct engine: collocation degree")
    r.add_argument("--intervals", type=_int_in(1), help="direct engine: intervals of the first mesh")
    r.add_argument("--speed-control", action="store_true", help="direct engine: V in [vmin, vmax] as a second control")
    r.add_argument("--no-report", action="store_true", help="write result.json only")
    _add_tol(r)
    d = sub.add_parser("demo", help="run the shipped default cases end to end and write the report")
    d.add_argument("--out", metavar="DIR", help="default: a new folder in the working directory")
    _add_tol(d)
    rp = sub.add_parser("report", help="regenerate the validation report over the shipped cases")
    rp.add_argument("cases", nargs="*", metavar="CASE", help="default: every shipped case")
    rp.add_argument("--out", default="reports", metavar="DIR")
    _add_tol(rp)
    b = sub.add_parser("bench", help="benchmarks (medians, beside plain baselines) written to DIR")
    b.add_argument("--out", default="reports", metavar="DIR")
    b.add_argument("--engine", default="all", choices=["all", "indirect", "direct"])
    b.add_argument("--quick", action="store_true", help="fewer repeats and sizes")
    s = sub.add_parser("sweep", help="a batch over cases, K values and goals, in parallel")
    s.add_argument("spec", metavar="SPEC")
    s.add_argument("--out", required=True, metavar="DIR")
    s.add_argument("--workers", type=_int_in(1), default=1)
    s.add_argument("--executor", default="process", choices=["process", "dask"])
    s.add_argument("--scheduler", metavar="ADDRESS", help="dask scheduler address (with --executor dask)")
    c = sub.add_parser("check", help="compare runs against a stored baseline; exit 3 on a regression")
    c.add_argument("cases", nargs="+", metavar="CASE")
    c.add_argument("--baseline", required=True, metavar="FILE")
    c.add_argument("--update-baseline", action="store_true", help="create or rewrite the baseline")
    c.add_argument("--engines", default="indirect,direct")
    _add_tol(c)
    return p


def main(argv=None):
    args = build_parser().parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except CaseError as err:
        sys.stderr.write(f"tfcheck: error: {err}\n")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        sys.stderr.write("tfcheck: interrupted\n")
        return EXIT_INTERNAL
    except Exception as exc:  # an internal error: one line, exit 1 (--debug shows the traceback)
        if args.debug:
            raise
        sys.stderr.write(f"tfcheck: internal error: {type(exc).__name__}: {exc} (rerun with --debug for details)\n")
        return EXIT_INTERNAL


if __name__ == "__main__":
    raise SystemExit(main())
