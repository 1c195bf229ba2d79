"""``tfcheck run``: run the engines on one case, judge agreement, write ``result.json`` and the report.

The result is complete JSON written atomically with ``schema_version``, provenance (tool and
dependency versions), the tolerances used and the case as normalised::

    {"schema_version": 5, "case": {...}, "provenance": {...}, "tolerances": {...},
     "success": true, "status": 0, "message": "...", "indirect": {...}, "direct": {...},
     "comparison": {...}, "verdict": "agree" | "disagree", "reasons": [...], "warnings": [...],
     "figure_data": {...}, "figures": {title: [files]}}

``success``, ``status`` and ``message`` are the run's own, as the engines' sections have theirs
(:func:`compare.engines.run_status`). ``figure_data`` is what the figures need besides the engines' sections (the
terrain map and the altitude along each extremal, :func:`compare.figures.base.figure_data`), so
that ``tfcheck report --from DIR`` redraws them without solving; ``figures`` lists the files
drawn; ``closed_form`` is the closed-form answer of a shipped closed-form case (else null).
"""
import keyword
import threading
import time
import traceback
from concurrent.futures import Future
from dataclasses import replace
from pathlib import Path

from ocp.errors import CaseError
from ocp.io import atomic_write_text, encode_members, join_members
from ocp.provenance import stamp

from .engines import ENGINE_RAISED, ENGINE_TIMED_OUT, ENGINES, RUN_COMPLETE, RUN_TIMED_OUT, run_status
from compare.judging.judge import judge
from compare.judging.match import Curves
from compare.judging.verdicts import verdict
from .options import EngineOptions, RefereeOptions, ReportOptions
from .timed import EngineRun
from .tolerances import DEFAULT

DEFAULT_ENGINES = EngineOptions()  # both engines, each with its own defaults, no time limit
DEFAULT_REPORT = ReportOptions()  # PNG at the figures' default resolution, drawn in this process

class Record(dict):
    """A JSON dict whose keys read as attributes too (``r.verdict`` is ``r["verdict"]``; a
    trailing underscore reaches a key that is a Python keyword: ``r.verdicts.global_``); nested
    dicts read the same way. It stays the plain dict that ``result.json`` holds."""

    def __getattr__(self, name):
        key = name[:-1] if name.endswith("_") and name[:-1] in self else name
        try:
            v = self[key]
        except KeyError:
            raise AttributeError(f"{type(self).__name__} has no key {key!r}") from None
        return Record(v) if isinstance(v, dict) and not isinstance(v, Record) else v

    def __dir__(self):
        return sorted(set(dir(dict)) | {k + "_" if keyword.iskeyword(k) else k for k in self})


class RunResult(Record):
    """What :func:`run_case` returns: the ``result.json`` dict itself (JSON-ready, every key as
    documented above), read as attributes too (:class:`Record`: ``r.verdict``,
    ``r.verdicts.global_.verdict``, ``r.indirect.extremals``), with a repr of a few lines for a
    REPL (the verdicts, each engine's count and best J) and :meth:`to_json`."""

    def to_json(self):
        """The result as a plain JSON-ready dict (what ``result.json`` holds)."""
        return dict(self)

    def __repr__(self):
        vs = self.get("verdicts") or {}
        lines = [f"RunResult(case={self['case'].get('name')!r}, status={self.get('status')!r}, "
                 f"verdict={self.get('verdict')!r}"
                 + "".join(f", {k}={vs[k]['verdict']!r}" for k in ("global", "minima", "referee") if vs.get(k))
                 + f", reasons={len(self.get('reasons') or [])}, warnings={len(self.get('warnings') or [])},"]
        for eng, key in (("indirect", "extremals"), ("direct", "solutions")):
            sec = self.get(eng)
            if sec is not None:
                items = sec.get(key) or []
                best = f", best J={items[0]['J']:.10g}" if items else ""
                lines.append(f"          {eng}: status={sec.get('status')}, {len(items)} {key}{best},")
        return "\n".join(lines)[:-1] + ")"


def _engine_failure(exc):
    """An engine that raised is recorded as a failed result (solver failures are results)."""
    return {"success": False, "status": ENGINE_RAISED,
            "message": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc(limit=8)}


def run_indirect(case, **options):
    """The indirect engine's JSON section (:func:`indirect.solve_indirect` with ``options``); on a
    case with hard bounds, the penalty continuation's (:func:`indirect.continuation.solve_continuation`,
    stopped by the Richardson extrapolation of :mod:`compare.judging.extrapolation`), whose
    ``kind`` is "continuation"."""
    if case.formulation.has_bounds:
        from compare.judging.extrapolation import richardson
        from indirect.continuation import solve_continuation
        return solve_continuation(case, extrapolate=richardson, **options).to_json()
    from indirect.engine import solve_indirect
    return solve_indirect(case, **options).to_json()


CONTINUATION_TOL_FRACTION = 0.1  # the continuation stops when its extrapolation's relative error bar is
#   below this fraction of the judge's J_rel: the bar then takes at most a tenth of the verdict's tolerance


def continuation_options(case, tol, indirect):
    """The indirect engine's options for ``case``: on a bounded case the continuation's ``tol``
    from the judge's J_rel (unless given); on any other, CaseError if a continuation option is
    given (they apply to a bounded case only)."""
    from indirect.continuation import OPTIONS
    given = sorted(set(indirect) & set(OPTIONS))
    if not case.formulation.has_bounds:
        if given:
            raise CaseError("engine_options.indirect", f"{', '.join(given)}: the penalty continuation's options apply "
                                                       f"only to a case with hard bounds ([constraints])")
        return indirect
    return {"tol": CONTINUATION_TOL_FRACTION * tol.J_rel, **indirect}


def run_direct(case, warm_paths=(), referee_path=None, **options):
    """The direct engine's JSON section. One :func:`ocp.direct.solve_direct` call starts from the
    engine's multi-start guesses, from every indirect extremal path given and from the referee's
    geodesic if given; ``solutions`` are the distinct minima, ``warm_starts`` says, for each
    extremal, which solution the start on it converged to (``solution_index``; None if it did not
    converge), ``referee_start`` the same for the geodesic. ``warm_paths`` is a list, or a
    ``concurrent.futures.Future`` of one: the multi-start then runs while it is awaited, and the
    warm starts (and the geodesic's) follow when it is done (``solve_direct``'s
    ``more_guesses``; the same result, bitwise)."""
    from ocp.direct import multistart_guesses, solve_direct
    extra = [] if referee_path is None else [referee_path]
    multi, warm = multistart_guesses(case), []

    def later():
        warm.extend(warm_paths.result() if isinstance(warm_paths, Future) else warm_paths)
        return warm + extra
    res = solve_direct(case, guesses=multi, more_guesses=later, **options)
    out = res.to_json()
    n_multi = len(multi)

    def start(k):
        a = res.attempts[k]
        idx = a.get("solution") if res.success else None
        return {"solution_index": idx, "status": a["status"],
                "success": bool(a["success"] and idx is not None), "J": a["J"]}
    out["warm_starts"] = [{"extremal": i, **start(n_multi + i)} for i in range(len(warm))]
    if extra:
        out["referee_start"] = start(n_multi + len(warm))
    return out


def _warm_paths(section):
    """Each extremal's path and costates (Eqs. 23-24), the direct engine's warm starts: with the
    costates it starts IPOPT's multipliers warm too, and holds shallow minima it would slide off
    cold."""
    return [{**{k: e["path"][k] for k in ("t", "x", "y", "chi")}, "costates": e.get("costates")}
            for e in section["extremals"]]


PHASES = ("indirect", "direct", "judge", "figures", "json")  # in the order run_case starts them


def _overlap():
    """Whether both engines run at once: when the direct engine has worker threads
    (:data:`ocp.direct.options.THREADS` > 1; TFCHECK_THREADS=1, as sweep workers set it, runs
    them one after the other). Read from the light options module: the engine's own modules are
    loaded inside its timing."""
    from ocp.direct import options
    return options.THREADS > 1


def run_engines(case, options, referee_path=None, emit=None, progress=None):
    """The engines of ``options`` (an :class:`~compare.options.EngineOptions`; its time limit is
    :func:`run_case`'s to keep) on ``case``: an :class:`~compare.timed.EngineRun` of their JSON
    sections and timings. ``referee_path``: the global referee's geodesic, one more start of the
    direct engine. ``emit(engine, section, seconds)`` is called as each engine finishes (how a
    time-limited child reports what finished; the indirect engine always finishes first);
    ``progress(engine, None)`` as each starts. An engine that raises is recorded as a failed
    section, not raised.

    With both engines and worker threads (:func:`_overlap`) they run at once: the direct
    engine's cold multi-start starts with the indirect search (in a thread of its own: IPOPT
    and the indirect kernel's C code run without the GIL), and its warm starts from the
    extremals follow when the indirect engine is done. Then ``timings["indirect"]`` is the
    indirect engine's wall time, ``timings["direct"]`` the direct engine's from the same start
    to its own end, and ``timings["overlap"]`` the seconds both ran at once (0 when they ran one
    after the other); the engines' wall time together is ``direct + indirect - overlap``."""
    sections, timings = {}, {}
    if options.both and _overlap():
        return _run_both(case, options, referee_path, emit, progress)
    warm = []
    if "indirect" in options.engines:
        sections["indirect"], timings["indirect"] = _timed_indirect(case, options, progress)
        warm = _warm_paths(sections["indirect"])
        if emit:
            emit("indirect", sections["indirect"], timings["indirect"])
    if "direct" in options.engines:
        if progress:
            progress("direct", None)
        sections["direct"], timings["direct"] = _timed_direct(case, warm, referee_path, options)
        if emit:
            emit("direct", sections["direct"], timings["direct"])
    if options.both:
        timings["overlap"] = 0.0
    return EngineRun(sections, timings)


def _draw_ahead(worker, case, section, out_dir, formats, dpi):
    """Have the figure worker draw the figures of the indirect engine alone
    (:data:`compare.figures.case.INDIRECT_STEMS`) from ``section`` now, while the direct engine
    finishes: the same files as from the whole result (tested). Returns the figure data it drew
    them from, which is the whole result's too (:func:`compare.figures.base.figure_data` reads the
    case and the indirect section only)."""
    from compare.figures.base import figure_data
    from compare.figures.case import INDIRECT_STEMS, case_figures
    partial = {"case": case.to_dict(), "indirect": section}
    partial["figure_data"] = figure_data(case, partial)
    stems = [stem for _, stem, _ in case_figures(partial) if stem.startswith(INDIRECT_STEMS)]
    if stems:
        out_dir.mkdir(parents=True, exist_ok=True)
        worker.draw_ahead(partial, out_dir, formats, dpi, stems)
    return partial["figure_data"]


def _timed_indirect(case, options, progress):
    """(section, seconds) of the indirect engine; a failure is its section."""
    if progress:
        progress("indirect", None)
    t0 = time.perf_counter()
    try:
        section = run_indirect(case, **options.indirect)
    except Exception as exc:  # noqa: BLE001 -- recorded, not raised
        section = {"heading_rate": options.heading_rate, "extremals": [], **_engine_failure(exc)}
    return section, time.perf_counter() - t0


def _timed_direct(case, warm, referee_path, options):
    """(section, seconds) of the direct engine; a failure is its section."""
    t0 = time.perf_counter()
    try:
        section = run_direct(case, warm, referee_path, **options.direct)
    except Exception as exc:  # noqa: BLE001
        section = {"solutions": [], "warm_starts": [], **_engine_failure(exc)}
    return section, time.perf_counter() - t0


class _Interrupted(Exception):
    """What the direct engine's thread gets instead of its warm starts when the run is
    interrupted during the indirect engine (its queued starts are dropped, its section too)."""


def _run_both(case, options, referee_path, emit, progress):
    """Both engines at once (see :func:`run_engines`): the direct engine in a thread, its warm
    starts a Future that the indirect engine's end fulfils (with no paths if it failed)."""
    warm, out = Future(), {}

    def direct():
        out["direct"] = _timed_direct(case, warm, referee_path, options)
        out["direct_end"] = time.perf_counter()
    if progress:
        progress("indirect", None)
        progress("direct", None)
    # the direct engine's start: its modules are loaded here, in this thread (two threads importing
    # at once can deadlock on an import cycle), and count in its time
    t_dir0 = time.perf_counter()
    import ocp.direct.driver  # noqa: F401
    thread = threading.Thread(target=direct, name="direct engine", daemon=True)
    t0 = time.perf_counter()
    thread.start()
    try:
        section, t_ind = _timed_indirect(case, options, None)
    except BaseException:  # Ctrl-C or SIGTERM: the direct engine stops waiting and ends, then re-raise
        warm.set_exception(_Interrupted("the run was interrupted"))
        thread.join()
        raise
    warm.set_result(_warm_paths(section))
    if emit:
        emit("indirect", section, t_ind)
    thread.join()
    sec_dir, t_dir = out["direct"]
    t_dir += t0 - t_dir0
    if emit:
        emit("direct", sec_dir, t_dir)
    overlap = max(0.0, min(t0 + t_ind, out["direct_end"]) - t0)
    return EngineRun({"indirect": section, "direct": sec_dir}, {"indirect": t_ind, "direct": t_dir, "overlap": overlap})


class _Phase:
    """``with _Phase(timings, progress, name):`` times one phase into ``timings[name]`` (the JSON's
    own writing is not stored: the file cannot hold it) and tells ``progress(name, None)`` at its
    start and ``progress(name, seconds)`` at its end."""

    def __init__(self, timings, progress, name):
        self.timings, self.progress, self.name = timings, progress, name

    def __enter__(self):
        if self.progress:
            self.progress(self.name, None)
        self.t0 = time.perf_counter()

    def __exit__(self, *exc):
        dt = time.perf_counter() - self.t0
        if self.name != "json":
            self.timings[self.name] = dt
        if self.progress:
            self.progress(self.name, dt)
        return False


_LATE_MEMBERS = ("figures", "timings")  # result.json's members set by the figures phase


def _as_case(case):
    """A :class:`~ocp.case.Case`, or a case file's path or a shipped case's name (str or
    :class:`os.PathLike`) loaded as the command line loads it."""
    import os
    from ocp.case import Case, load_case
    if isinstance(case, Case):
        return case
    if isinstance(case, (str, os.PathLike)):
        return load_case(case)
    raise TypeError(f"run_case takes a Case (ocp.load_case), a case file's path or a shipped case's name "
                    f"(tfcheck cases), got {type(case).__name__}")


def refine_targets(tol):
    """The direct engine's refinement targets for a judged run: each minimum is refined until its
    own error estimate (the change between two mesh levels) meets the judge's tolerance on tf,
    the path, the costates and |H|, so that a pair that differs beyond tolerance is a resolved
    difference, or the solution says it stopped at the mesh cap (and the pair is unresolved)."""
    targets = {"refine_tf_tol": tol.tf_rel, "refine_path_tol": tol.path, "refine_costate_tol": tol.costate_rel,
               "refine_hamiltonian_tol": tol.hamiltonian}
    # a zero tolerance is no target any mesh can meet (a difference beyond it is then unresolved)
    return {k: (v if v > 0 else None) for k, v in targets.items()}


def timeout_reason(result):
    """Why a run stopped at its time limit has no verdict: the limit and the engines it cut short."""
    late = [e for e in ENGINES if (result.get(e) or {}).get("status") == ENGINE_TIMED_OUT]
    return (f"the time limit of {result['time_limit']:g} s ran out before the "
            + " and the ".join(e + " engine" for e in late) + " finished")


def _judge_into(result, tol, case, curves):
    """The verdicts of a run of both engines into ``result``: ``verdicts`` (global, minima),
    the headline ``verdict`` and its ``reasons``, ``warnings`` (what may change the answer, most
    severe first) and ``notes``, and the judge's ``comparison`` (flags, pairs, the global
    candidate). A run stopped at its time limit is ``inconclusive``: what finished is kept, not
    compared."""
    if result["status"] == RUN_TIMED_OUT:
        why = [timeout_reason(result)]
        verdicts = {"global": verdict("inconclusive", why), "minima": verdict("inconclusive", why)}
        result.update(verdicts=verdicts, verdict="inconclusive", reasons=why, warnings=[], notes=[])
        return
    if result["indirect"].get("kind") == "continuation":
        from compare.judging.bounded import judge_bounded
        cmp = judge_bounded(result["indirect"], result["direct"], tol, case.diagonal, case.hamiltonian_scale, curves)
        result["comparison"] = {k: cmp[k] for k in ("flags", "pairs", "global_candidate", "bounded")}
    else:
        cmp = judge(result["indirect"], result["direct"], tol, case.diagonal, case.hamiltonian_scale, curves,
                    terrain_kind=case.terrain.kind)
        result["comparison"] = {k: cmp[k] for k in ("flags", "pairs", "global_candidate")}
    result.update({k: cmp[k] for k in ("verdict", "verdicts", "reasons", "warnings", "notes")})


def run_case(case, *, out_dir=None, tol=DEFAULT, engine_options=DEFAULT_ENGINES, report_options=DEFAULT_REPORT,
             referee_options=None, progress=None):
    """Run the engines on ``case`` (a :class:`~ocp.case.Case`, a case file's path or a shipped
    case's name); judge when both ran. The options are three objects of :mod:`compare.options`,
    or dicts of their fields, each checked before anything runs (CaseError naming the field):
    ``engine_options`` (:class:`~compare.options.EngineOptions`: which engines, their options,
    the time limit; default both engines with their defaults), ``report_options``
    (:class:`~compare.options.ReportOptions`: the report's figures; None: ``result.json`` alone)
    and ``referee_options`` (:class:`~compare.options.RefereeOptions`: the global referee; None,
    the default: no referee).

    Writes ``out_dir/result.json`` (and the report, unless ``report_options`` is None) if
    ``out_dir`` is given; files of an earlier run of the same case there that this run does not
    rewrite are removed, a folder holding another case's run is refused before any engine runs.
    Returns the result dict (a :class:`RunResult`), whose ``success``, ``status`` and ``message``
    follow the engines' convention: status :data:`~compare.engines.RUN_COMPLETE` (0), or
    :data:`~compare.engines.RUN_TIMED_OUT` (< 0) when the time limit ran out first: the engines
    then run in a child process that is stopped at the limit (:mod:`compare.timed`), and the
    result holds the sections that finished (the rest have status
    :data:`~compare.engines.ENGINE_TIMED_OUT`), no verdict.

    With ``referee_options`` the global referee (:mod:`compare.referee.solve`) runs first, before
    the engines and outside the time limit, and is judged against the extremals into
    ``result["referee"]``; CaseError when agd/hfmpy are missing.

    ``timings`` holds the seconds of each phase that ran (the engines, judge, figures); with
    both engines also ``overlap``, the seconds they ran at once (:func:`run_engines`: the
    direct engine's multi-start runs beside the indirect engine, so ``indirect`` and
    ``direct`` share those seconds). ``progress(phase, seconds)``, if given, is called as each
    phase of :data:`PHASES` starts (seconds None; not for the engines of a time-limited run,
    which run in a child) and ends; the two engines' phases may overlap."""
    case = _as_case(case)
    options = EngineOptions.of(engine_options)
    report = None if report_options is None else ReportOptions.of(report_options)
    ref_opts = None if referee_options is None else RefereeOptions.of(referee_options)
    before = set()  # the files of an earlier run of this case in out_dir
    if out_dir is not None:
        from .outdir import check_out_dir
        before = check_out_dir(out_dir, case.name)  # another case's run there: bad input, before any engine runs
    result = RunResult(stamp({"case": case.to_dict(), "tolerances": tol.to_dict(), **run_status(RUN_COMPLETE)}))
    referee, geodesic = None, None
    unseeded = options  # the search without the referee's seed, for its finding
    if ref_opts is not None:  # before the engines: its geodesic seeds the scan and starts the direct engine
        referee, options, referee_s = _run_referee(case, ref_opts, options)
        result["referee"] = referee.to_json()
        if ref_opts.start_direct:
            geodesic = referee.guess
    if options.both:
        options = replace(options, direct={**refine_targets(tol), **options.direct})
    if "indirect" in options.engines:
        options = replace(options, indirect=continuation_options(case, tol, options.indirect))
    job = {"case": case, "options": options, "referee_path": geodesic}  # run_engines' arguments
    curves = Curves()  # the judge's resampled paths
    ahead = {}  # the figure data of the figures drawn ahead
    drawing = report is not None and out_dir is not None

    def emit(engine, section, seconds):
        if progress:
            progress(engine, seconds)
        if engine == "indirect" and "direct" in options.engines:  # while the direct engine finishes
            if drawing and report.worker is not None:
                ahead["figure_data"] = _draw_ahead(report.worker, case, section, Path(out_dir), report.formats,
                                                   report.dpi)
            curves.fill(e["path"] for e in section.get("extremals", []) if e.get("path"))
    if options.time_limit is None:
        run = run_engines(**job, emit=emit, progress=progress)
    else:
        from .timed import run_engines_timed
        run = run_engines_timed(run_engines, job, options.time_limit)
        if not run.finished:
            result["time_limit"] = options.time_limit
            result.update(run_status(RUN_TIMED_OUT, timeout_reason({**result, **run.sections})))
        for e in (e for e in ENGINES if e in run.timings and progress):
            progress(e, run.timings[e])
    result.update(run.sections, timings=run.timings)
    if ref_opts is not None:
        result["timings"]["referee"] = referee_s
    if options.both:
        with _Phase(result["timings"], progress, "judge"):
            _judge_into(result, tol, case, curves)
    else:
        result.update(verdict=None, verdicts=None, reasons=[], warnings=[], notes=[])
    if ref_opts is not None and result["status"] == RUN_COMPLETE and "indirect" in result:
        from compare.referee.verdict import judge_into
        judge_into(result, referee, tol, case.diagonal,
                   unseeded=lambda: run_indirect(case, **unseeded.indirect))
    if case.warnings:  # doubts about the case itself (a goal near the edge), before the engines'
        result["case_warnings"] = list(case.warnings)
        result["warnings"] = list(case.warnings) + result["warnings"]
    if out_dir is not None:
        _write_run(result, case, Path(out_dir), before, report, referee, ahead.get("figure_data"), progress)
    return result


def _run_referee(case, ref_opts, options):
    """The global referee on ``case`` (CaseError when agd/hfmpy are missing): ``(its result,
    the engine options, its seconds)``, the options with its geodesic's headings among the
    indirect engine's seeds when ``ref_opts.seed`` asks and it succeeded."""
    from compare.referee.solve import require_referee, solve_referee
    require_referee()
    t0 = time.perf_counter()
    referee = solve_referee(case, ref_opts.grid)
    seconds = time.perf_counter() - t0
    if ref_opts.seed and referee.success:  # off by default: the judge stays independent
        options = replace(options, indirect={**options.indirect, "seed_headings": referee.seed_headings()})
        referee.seeded = True
    return referee, options, seconds


def _write_run(result, case, out_dir, before, report, referee, figure_data_ahead, progress):
    """``out_dir/result.json`` and, with ``report``, the report and its figures; then the files
    of the earlier run (``before``) that this one did not rewrite are removed. ``result`` gains
    its figure data (``figure_data_ahead`` if the figures drawn ahead computed it), the closed
    form and the figures' names."""
    from compare.figures.base import figure_data
    from compare.judging.oracles import for_case
    from .outdir import remove_stale
    out_dir.mkdir(parents=True, exist_ok=True)
    result["figure_data"] = figure_data_ahead or figure_data(case, result)
    result["closed_form"] = for_case(case)  # the report's closed-form check, kept for --from
    result["figures"] = {}
    members = {}  # result.json member by member: the late ones are known only after the figures

    def encode_early():
        members.update(encode_members(result, [k for k in result if k not in _LATE_MEMBERS]))
    if report is not None:
        from .report import write_report
        with _Phase(result["timings"], progress, "figures"):
            result["figures"] = write_report(result, out_dir, report.formats, report.dpi, referee=referee,
                                             worker=report.worker, meanwhile=encode_early)
    with _Phase(result["timings"], progress, "json"):
        if not members:
            encode_early()
        members.update(encode_members(result, _LATE_MEMBERS))
        atomic_write_text(out_dir / "result.json", join_members(members))
    remove_stale(out_dir, before, result)
