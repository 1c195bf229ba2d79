"""``tfcheck sweep``: a batch over cases, K values and goals, in parallel processes.

A sweep spec is a TOML file::

    cases = ["two-hills"]              # shipped case names or paths (relative to the spec)
    K = [0.0, 0.5, 0.99]               # optional: override K
    goals = [[0.9, 0.45], [0.8, 0.2]]  # optional: a list of goals ...
    [goal_grid]                        # ... or a grid: x = [start, stop, count], y = [...]
    x = [0.6, 0.9, 4]
    y = [0.2, 0.8, 4]
    [options]
    engines = ["indirect", "direct"]   # default both
    time_limit = 300                   # seconds per job (default 600)
    transcription = ["trapezoidal", "legendre"] # method axes: a value or a list each
    degree = [2, 3]                    # (legendre's and radau's degree; dropped for trapezoidal and
    intervals = 50                     #  hermite-simpson, which have none), the direct engine's
    heading_rate = "exact"             # first mesh, the indirect engine's law and its
    integrator = ["adaptive", "kutta-merson"]       # refinement integrator

Every job (case x K x goal x every method axis) is loaded and validated before any runs (a bad
one is a CaseError naming the job and the field), and is keyed by the hash of its normalised case
(:func:`ocp.case.case_hash`, lattice values included) and of the options that change its result
(the engines and the method axes it sets). Each job runs in its own child process (:mod:`compare.sweep.jobs`); its row is appended
to ``DIR/sweep.jsonl`` as soon as it ends (``status``: ``"done"``, ``"error"`` with the message,
``"timeout"`` or ``"crashed"`` with the exit code) and its ``result.json`` is kept in
``DIR/jobs/KEY/``. A rerun skips the jobs whose latest row for the same key is ``"done"``,
retries the failed and timed-out ones (unless ``retry=False``), and runs edited jobs afresh
(their key changed). ``DIR/summary.md`` (the method axes as columns), ``DIR/summary.csv`` (one row per job, for pandas
or a spreadsheet) and ``DIR/summary.png`` show the spec's current jobs.
"""
import hashlib
import itertools
import json
import os
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

from indirect.options import renamed
from ocp.errors import CaseError
from ocp.options import check_choice, check_options

from compare.outdir import lock
from . import jobs as jobmod

SPEC_KEYS = {"cases", "K", "goals", "goal_grid", "set", "options"}
METHOD_AXES = jobmod.METHOD_AXES  # transcription, degree, intervals, heading_rate, integrator
OPTION_KEYS = {"engines", "time_limit", *METHOD_AXES}
DEFAULT_TIME_LIMIT = 600.0  # seconds per job
EXECUTORS = jobmod.EXECUTORS
DASK_CONNECT_TIMEOUT = 10.0  # seconds to reach a Dask scheduler before it is called unreachable
GOAL_DIGITS = 12  # goal-grid points rounded to this many significant digits (0.6, not 0.6000000000000001)
KEY_HEX = 16  # hex digits of a job's key kept (64 bits): the folder name under DIR/jobs/


def _num(v):
    """A number as a person wrote it: 0.6, 1, 2.5e-07."""
    return f"{v:.{GOAL_DIGITS}g}"


def _read_spec(path):
    try:
        spec = tomllib.loads(Path(path).read_bytes().decode("utf-8-sig"))
    except OSError as exc:
        raise CaseError("sweep", f"cannot read {str(path)!r}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise CaseError("sweep", "is not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise CaseError("sweep", f"malformed TOML: {exc}") from None
    check_options(spec, SPEC_KEYS, what="key", error=CaseError, field_prefix="sweep.")
    return spec


def _is_num(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _spec_axes(spec, path):
    """(case refs, K values or [None], goals or [None]) of a parsed spec."""
    from ocp.case import resolve_case_path
    cases = spec.get("cases")
    if not isinstance(cases, list) or not cases or not all(isinstance(c, str) for c in cases):
        raise CaseError("sweep.cases", "must be a non-empty list of case names or paths")
    refs = []
    for c in cases:
        p = resolve_case_path(c)
        if not p.is_file() and (path.parent / c).is_file():
            p = path.parent / c
        refs.append(str(p.resolve() if p.is_file() else p))  # absolute: each job runs in a folder of its own
    Ks = spec.get("K", [None])
    if not isinstance(Ks, list) or not Ks or not all(k is None or _is_num(k) for k in Ks):
        raise CaseError("sweep.K", "must be a non-empty list of numbers")
    goals = [None]
    if "goals" in spec and "goal_grid" in spec:
        raise CaseError("sweep.goals", "give either goals or goal_grid, not both")
    if "goals" in spec:
        g = spec["goals"]
        if not isinstance(g, list) or not g or not all(
                isinstance(p, list) and len(p) == 2 and all(_is_num(v) for v in p) for p in g):
            raise CaseError("sweep.goals", "must be a list of [x, y] pairs")
        goals = [[float(v) for v in p] for p in g]
    if "goal_grid" in spec:
        gg = spec["goal_grid"]
        axes = []
        for ax in ("x", "y"):
            v = gg.get(ax) if isinstance(gg, dict) else None
            if not (isinstance(v, list) and len(v) == 3 and _is_num(v[0]) and _is_num(v[1])
                    and isinstance(v[2], int) and not isinstance(v[2], bool) and v[2] >= 1):
                raise CaseError(f"sweep.goal_grid.{ax}", "must be [start, stop, count]")
            axes.append([float(_num(a)) for a in np.linspace(float(v[0]), float(v[1]), v[2])])
        goals = [[a, b] for a in axes[0] for b in axes[1]]
    return refs, Ks, goals


def _set_axes(spec):
    """The spec's ``[set]`` table as {dotted case key: non-empty list of values}: any field of
    the case swept (a penalty's weight, the energy E, ...), each a value or a list; the values
    are validated with the job's case (:func:`ocp.case.load_case`)."""
    table = spec.get("set", {})
    if not isinstance(table, dict):
        raise CaseError("sweep.set", 'must be a table of dotted case keys, e.g. "penalties.flight_path" = [0.1, 0.2]')
    out = {}
    for key, value in table.items():
        if key in ("K", "goal"):
            raise CaseError(f"sweep.set.{key}", f"is swept by the spec's own {'K' if key == 'K' else 'goals'}")
        values = value if isinstance(value, list) else [value]  # a list-valued key: a list of lists
        if not values:
            raise CaseError(f"sweep.set.{key}", "must be a value or a non-empty list")
        out[key] = values
    return out


def _options(spec):
    opts = spec.get("options", {})
    if not isinstance(opts, dict):
        raise CaseError("sweep.options", "must be a table")
    if "collocation" in opts:  # the method's old name
        raise CaseError("sweep.options.collocation", "is renamed 'transcription'")
    try:
        opts = renamed(opts, "sweep.options")  # an indirect engine's option by its old name
    except ValueError as exc:
        raise CaseError("sweep.options", str(exc)) from None
    check_options(opts, OPTION_KEYS, what="key", error=CaseError, field_prefix="sweep.options.")
    engines = opts.get("engines", ["indirect", "direct"])
    if (not isinstance(engines, list) or not engines or not all(isinstance(e, str) for e in engines)
            or not set(engines) <= {"indirect", "direct"}):
        raise CaseError("sweep.options.engines", "must be a non-empty list from ['indirect', 'direct']")
    tl = opts.get("time_limit", DEFAULT_TIME_LIMIT)
    if not _is_num(tl) or not (0 < tl < float("inf")):
        raise CaseError("sweep.options.time_limit", "must be a positive number of seconds")
    return {"engines": sorted(set(engines), key=["indirect", "direct"].index), "time_limit": float(tl),
            "methods": {a: _method_axis(a, opts[a], opts) for a in METHOD_AXES if a in opts}}


def _method_axis(axis, value, opts):
    """A method axis of ``[options]`` as a non-empty list of checked values (CaseError naming it);
    a degree is checked for the transcriptions of ``opts`` that take one (all of those if none is set)."""
    from indirect.options import HEADING_RATES, INTEGRATORS
    from ocp.direct.options import WITH_DEGREE, check_method
    values = value if isinstance(value, list) else [value]
    where = f"sweep.options.{axis}"
    if not values:
        raise CaseError(where, "must be a value or a non-empty list")
    names = {"heading_rate": HEADING_RATES, "integrator": INTEGRATORS}
    for v in values:
        if axis in names and v not in names[axis]:
            raise CaseError(where, f"unknown value {v!r} (one of {', '.join(names[axis])})")
        if axis == "transcription":
            check_method(v, error=CaseError, fields=(where, where))
        if axis == "degree":  # the degree of those that take one (the others drop it: _method)
            named = opts.get("transcription", [])
            for t in [t for t in (named if isinstance(named, list) else [named]) if t in WITH_DEGREE] or WITH_DEGREE:
                check_method(t, v, error=CaseError, fields=(where, where))
        if axis == "intervals" and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
            raise CaseError(where, f"must be integers >= 1, got {v!r}")
    return values


def _method(method):
    """A job's method axes, the degree dropped where the transcription has none."""
    from ocp.direct.options import FIXED_STENCILS
    if method.get("transcription") in FIXED_STENCILS:
        method.pop("degree", None)
    return method


def run_options(method):
    """The engines' options of a job's method axes: ``{"indirect": {...}, "direct": {...}}``, the
    fields of :class:`compare.options.EngineOptions` they fill."""
    method = renamed(method or {}, "sweep job")  # a stored job's row may name an axis by its old name
    return {"indirect": {k: method[k] for k in ("heading_rate", "integrator") if k in method},
            "direct": {k: method[k] for k in ("transcription", "degree", "intervals") if k in method}}


def job_key(case, engines, method=None):
    """The key of a job: the hash of its normalised case and of the options that change its result
    (the engines, and the method axes when the spec sets any)."""
    from ocp.case import case_hash
    what = {"case": case_hash(case), "engines": list(engines), **({"method": method} if method else {})}
    text = json.dumps(what, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:KEY_HEX]


def load_spec(path):
    """Parse a sweep spec and load and validate every job's case. Returns ``(jobs, options)``;
    raises CaseError (for a bad job: ``sweep job LABEL: FIELD: ...``). A job is a dict with
    ``key``, ``label`` (the case's stem, and the swept [set] keys, K and goal as given), ``case`` (its path),
    ``changes`` (for :func:`ocp.case.load_case`), the effective ``K`` and ``goal`` and ``swept``."""
    from ocp.case import load_case
    path = Path(path)
    spec = _read_spec(path)
    refs, Ks, goals = _spec_axes(spec, path)
    sets = _set_axes(spec)
    opts = _options(spec)
    jobs, seen = [], set()
    axes = opts["methods"]
    for ref, K, goal, *values in itertools.product(refs, Ks, goals, *sets.values(), *axes.values()):
        method = _method(dict(zip(axes, values[len(sets):])))
        set_changes = dict(zip(sets, values[:len(sets)]))
        changes, label = dict(set_changes), Path(ref).stem
        label += "".join(f" {k}={_num(v) if _is_num(v) else v}" for k, v in set_changes.items())
        if K is not None:
            changes["K"] = float(K)
            label += f" K={_num(K)}"
        if goal is not None:
            changes["goal"] = list(goal)
            label += f" goal=[{_num(goal[0])}, {_num(goal[1])}]"
        label += "".join(f" {a}={v}" for a, v in method.items())
        case = load_case(ref, changes, source=f"sweep job {label}")
        key = job_key(case, opts["engines"], method)
        if key in seen:  # the same problem twice (e.g. K swept to the case's own value): run once
            continue
        seen.add(key)
        jobs.append({"key": key, "label": label, "case": ref, "changes": changes, "K": case.K,
                     "goal": list(case.goal),
                     "swept": {"K": K is not None, "goal": goal is not None, "set": set_changes},
                     "method": method})
    return jobs, opts


def run_job(job, engines, out_dir):
    """Run one job in this process (a child's runner): writes ``out_dir/result.json`` and returns
    the job's row."""
    from ocp.case import load_case
    from compare.options import EngineOptions
    from compare.run import run_case
    from compare.judging.summary import summarize
    t0 = time.perf_counter()
    case = load_case(job["case"], job["changes"], source=f"sweep job {job['label']}")
    options = EngineOptions.from_dict({"engines": engines, **run_options(job.get("method"))})
    result = run_case(case, out_dir=out_dir, engine_options=options, report_options=None)
    vs = result.get("verdicts") or {}
    return jobmod.job_row(job, status="done", verdict=result.get("verdict"),
                          verdicts={k: v["verdict"] for k, v in vs.items() if v}, reason=first_reason(result),
                          summary=summarize(result), seconds=round(time.perf_counter() - t0, 3))


def first_reason(result):
    """The line a sweep's summary shows for a run: its headline's first reason, else the set of
    minima's, else its most severe warning, else None."""
    minima = ((result.get("verdicts") or {}).get("minima") or {}).get("reasons") or []
    for lines in (result.get("reasons") or [], minima, result.get("warnings") or []):
        if lines:
            return lines[0]
    return None


def read_rows(jsonl):
    """Rows of a sweep file; a truncated last line (a crash mid-write) is ignored."""
    rows = []
    if not Path(jsonl).exists():
        return rows
    for line in Path(jsonl).read_text().splitlines():
        try:
            r = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(r, dict) and "key" in r:
            rows.append(r)
    return rows


def _drop_torn_tail(jsonl):
    """A crash while appending can leave a partial last line: keep only the whole rows."""
    p = Path(jsonl)
    if not p.exists():
        return
    text = p.read_text()
    if text and not text.endswith("\n"):
        from ocp.io import atomic_write_text
        atomic_write_text(p, text[: text.rfind("\n") + 1])


def _append(jsonl, row):
    from ocp.io import dumps_json
    line = json.dumps(json.loads(dumps_json(row)), sort_keys=True) + "\n"
    with open(jsonl, "a") as fh:  # one write of one line, flushed: rows are whole or absent
        fh.write(line)
        fh.flush()
        os.fsync(fh.fileno())


def show_progress(done, total, stream, row=None):
    """A progress bar on a terminal; elsewhere (a log file, a pipe) one line per job that ends."""
    if stream is None:
        return
    if not getattr(stream, "isatty", lambda: False)():
        if row is not None:
            what = row.get("verdict") if row.get("status") == "done" and row.get("verdict") else row.get("status")
            stream.write(f"{done}/{total} {row.get('label')} ({row.get('key')}): {what}\n")
            stream.flush()
        return
    width = 30
    filled = int(width * done / max(total, 1))
    stream.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total}")
    stream.flush()
    if done == total:
        stream.write("\n")


def check_executor(executor, scheduler):
    """``--executor``/``--scheduler`` consistency (CaseError): dask needs a scheduler, and a
    scheduler is only for dask."""
    check_choice(executor, EXECUTORS, "executor", CaseError, "--executor")
    if executor == "dask":
        if not scheduler:
            raise CaseError("--scheduler", "the dask executor needs --scheduler ADDRESS")
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise CaseError("--executor", "dask is not installed (pip install 'tfcheck[dask]')") from None
    elif scheduler:
        raise CaseError("--scheduler", "is only used with --executor dask")


def _connect(scheduler):
    from distributed import Client
    try:
        return Client(scheduler, timeout=DASK_CONNECT_TIMEOUT)
    except (OSError, TimeoutError, ValueError) as exc:
        raise CaseError("--scheduler", f"cannot reach a Dask scheduler at {scheduler!r} within "
                                       f"{DASK_CONNECT_TIMEOUT:g} s ({type(exc).__name__})") from None


def job_from_folder(folder):
    """The job whose folder is ``folder`` (``DIR/jobs/KEY``), read from ``DIR/sweep.jsonl``: a dict
    with ``case`` (its path), ``changes`` (the swept K, goal and [set] keys), ``engines`` (those its
    result.json holds) and ``method``. CaseError (field ``--from-job``) naming what is missing."""
    folder = Path(folder)
    sweep_dir, key = folder.parent.parent, folder.name
    if folder.parent.name != "jobs" or not folder.is_dir():
        raise CaseError("--from-job", f"{str(folder)!r} is not a sweep job's folder DIR/jobs/KEY")
    rows = [r for r in read_rows(sweep_dir / "sweep.jsonl") if r["key"] == key]
    if not rows:
        raise CaseError("--from-job", f"{str(sweep_dir / 'sweep.jsonl')!r} has no row of the job {key!r}")
    row = rows[-1]
    swept = row.get("swept") or {}
    changes = {**(swept.get("set") or {}), **({"K": row["K"]} if swept.get("K") else {}),
               **({"goal": row["goal"]} if swept.get("goal") else {})}
    engines = ["indirect", "direct"]
    try:
        stored = json.loads((folder / "result.json").read_text())
        engines = [e for e in engines if e in stored] or engines
    except (OSError, ValueError):
        pass
    return {"case": row["case"], "changes": changes, "engines": engines, "method": row.get("method") or {}}


def _select(jobs, only):
    """The jobs whose keys are in ``only`` (CaseError naming an unknown key, with the nearest)."""
    import difflib
    keys = {j["key"] for j in jobs}
    for k in only:
        if k not in keys:
            near = difflib.get_close_matches(k, sorted(keys), n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else f" (the spec has {len(keys)} jobs: DIR/jobs/ names them)"
            raise CaseError("--only", f"no job of the spec has the key {k!r}{hint}")
    return [j for j in jobs if j["key"] in set(only)]


def run_sweep(spec_path, out_dir, workers=1, progress=sys.stderr, executor="process", scheduler=None,
              runner=None, retry=True, single_thread=None, only=None):
    """Run (or resume) a sweep. Returns the rows of the spec's current jobs (the latest row of
    each). ``runner(job, engines, out_dir) -> row`` replaces :func:`run_job` (a module-level
    function, which each child imports). ``single_thread`` (None: when more than one job runs at
    once) gives each child one BLAS and kernel thread. Bad input raises CaseError before anything
    is written; an interrupt (KeyboardInterrupt) stops every child first and keeps the rows
    written. ``only`` (job keys) runs just those jobs, again even if they are done."""
    from ocp.io import make_output_dir
    check_executor(executor, scheduler)
    jobs, opts = load_spec(spec_path)
    chosen = _select(jobs, only) if only else None
    client = _connect(scheduler) if executor == "dask" else None
    try:
        out_dir = make_output_dir(out_dir)
        with lock(out_dir):  # one writer per folder: a second sweep (or run) there is bad input naming the first
            return _run_sweep(jobs, opts, out_dir, workers, progress, client, runner, retry, single_thread, chosen)
    finally:
        if client is not None:
            client.close()


def _run_sweep(jobs, opts, out_dir, workers, progress, client, runner, retry, single_thread, chosen):
    """The body of :func:`run_sweep`, in the locked folder."""
    jsonl = out_dir / "sweep.jsonl"
    _drop_torn_tail(jsonl)
    last = {r["key"]: r for r in read_rows(jsonl)}
    finished = [j for j in jobs if last.get(j["key"], {}).get("status") == "done"]
    failed = [j for j in jobs if j["key"] in last and last[j["key"]].get("status") != "done"]
    fresh = [j for j in jobs if j["key"] not in last]
    todo = fresh + (failed if retry else []) if chosen is None else chosen
    if progress is not None and (finished or failed) and chosen is None:
        kept = "" if retry or not failed else f", kept {len(failed)} failed (--no-retry)"
        progress.write(f"skipped {len(finished)} finished, retrying {len(failed) if retry else 0}{kept}\n")
    total, done = len(jobs), len(jobs) - len(todo)
    show_progress(done, total, progress)
    runner = runner or run_job
    if client is not None:
        nthreads = sum(client.nthreads().values())
        single = nthreads > 1 if single_thread is None else single_thread
        _run_dask(client, todo, opts, out_dir, jsonl, done, total, progress, runner, single)
    else:
        workers = max(1, int(workers))
        single = workers > 1 if single_thread is None else single_thread
        _run_processes(todo, opts, out_dir, jsonl, workers, done, total, progress, runner, single)
    last = {r["key"]: r for r in read_rows(jsonl)}
    rows = [last[j["key"]] for j in jobs if j["key"] in last]
    from .summary import write_summary
    write_summary(rows, out_dir)
    return rows


def _run_processes(todo, opts, out_dir, jsonl, workers, done, total, progress, runner, single):
    queue = list(todo)
    running = []
    try:
        while queue or running:
            while queue and len(running) < workers:
                job = queue.pop(0)
                work = out_dir / "jobs" / job["key"]
                (work / "result.json").unlink(missing_ok=True)
                running.append(jobmod.start(job, opts["engines"], work, opts["time_limit"], runner, single))
            time.sleep(jobmod.POLL_SECONDS)
            still = []
            for j in running:
                row = j.poll()
                if row is None:
                    still.append(j)
                    continue
                _append(jsonl, row)
                done += 1
                show_progress(done, total, progress, row)
            running = still
    finally:  # an interrupt (or any error) stops every child before it propagates
        for j in running:
            j.stop()
    return done


def _run_dask(client, todo, opts, out_dir, jsonl, done, total, progress, runner, single):
    """Each job is a Dask task that runs it in a child process on its worker (:func:`jobs.run_isolated`),
    so the time limit counts from the job's start on a worker and a job over it is killed there."""
    from distributed import Event, as_completed
    from ocp.io import atomic_write_text
    stop = f"tfcheck-stop-{os.getpid()}-{time.time_ns()}"
    name = runner if isinstance(runner, str) else jobmod.runner_name(runner)
    futures = {client.submit(jobmod.run_isolated, job, opts["engines"], opts["time_limit"], name, single, stop,
                             pure=False, key=f"tfcheck-{job['key']}-{time.time_ns()}"): job for job in todo}
    try:
        for fut in as_completed(futures):
            job = futures[fut]
            try:
                row, text = fut.result()
            except Exception as exc:  # noqa: BLE001 -- a lost worker is recorded, the rest go on
                row, text = jobmod.job_row(job, status="error", message=f"{type(exc).__name__}: {exc}"), None
            if text is not None:
                atomic_write_text(out_dir / "jobs" / job["key"] / "result.json", text)
            _append(jsonl, row)
            done += 1
            show_progress(done, total, progress, row)
    except BaseException:
        Event(stop, client=client).set()  # running tasks stop their children
        client.cancel(list(futures))
        raise
    return done
