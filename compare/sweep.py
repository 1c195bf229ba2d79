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

Each job (case x K x goal) runs in its own process; its row is appended to ``DIR/sweep.jsonl``
as soon as it finishes (``status``: ``"done"``, ``"error"`` with the message, ``"timeout"``, or
``"crashed"`` with the exit code), and the rest go on. A rerun skips jobs already in the file.
At the end ``DIR/summary.md`` and ``DIR/summary.png`` (verdicts over the swept parameters) are
written atomically.
"""
import itertools
import json
import multiprocessing as mp
import os
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

from ocp.errors import CaseError

SPEC_KEYS = {"cases", "K", "goals", "goal_grid", "options"}
OPTION_KEYS = {"engines", "time_limit"}
DEFAULT_TIME_LIMIT = 600.0  # seconds per job
POLL_SECONDS = 0.05  # how often the parent checks its workers


def load_spec(path):
    """Parse and check a sweep spec; returns the list of jobs and the options. Raises CaseError."""
    import difflib
    from ocp.case import resolve_case_path
    path = Path(path)
    try:
        spec = tomllib.loads(path.read_text())
    except OSError as exc:
        raise CaseError("sweep", f"cannot read {str(path)!r}: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise CaseError("sweep", f"malformed TOML: {exc}") from None
    for k in spec:
        if k not in SPEC_KEYS:
            near = difflib.get_close_matches(k, sorted(SPEC_KEYS), n=1)
            raise CaseError(f"sweep.{k}", "unknown key" + (f" (did you mean {near[0]!r}?)" if near else ""))
    cases = spec.get("cases")
    if not isinstance(cases, list) or not cases or not all(isinstance(c, str) for c in cases):
        raise CaseError("sweep.cases", "must be a non-empty list of case names or paths")
    refs = []
    for c in cases:
        p = resolve_case_path(c)
        if not p.is_file() and (path.parent / c).is_file():
            p = path.parent / c
        refs.append(str(p))
    Ks = spec.get("K", [None])
    if not isinstance(Ks, list) or not Ks or not all(
            k is None or (isinstance(k, (int, float)) and not isinstance(k, bool)) for k in Ks):
        raise CaseError("sweep.K", "must be a non-empty list of numbers")
    goals = [None]
    if "goals" in spec and "goal_grid" in spec:
        raise CaseError("sweep.goals", "give either goals or goal_grid, not both")
    if "goals" in spec:
        g = spec["goals"]
        if not isinstance(g, list) or not g or not all(
                isinstance(p, list) and len(p) == 2 and all(isinstance(v, (int, float)) for v in p) for p in g):
            raise CaseError("sweep.goals", "must be a list of [x, y] pairs")
        goals = [tuple(map(float, p)) for p in g]
    if "goal_grid" in spec:
        gg = spec["goal_grid"]
        axes = []
        for ax in ("x", "y"):
            v = gg.get(ax) if isinstance(gg, dict) else None
            if not (isinstance(v, list) and len(v) == 3 and isinstance(v[2], int) and v[2] >= 1):
                raise CaseError(f"sweep.goal_grid.{ax}", "must be [start, stop, count]")
            axes.append(np.linspace(float(v[0]), float(v[1]), v[2]))
        goals = [(float(a), float(b)) for a in axes[0] for b in axes[1]]
    opts = spec.get("options", {})
    for k in opts:
        if k not in OPTION_KEYS:
            raise CaseError(f"sweep.options.{k}", "unknown key")
    engines = opts.get("engines", ["indirect", "direct"])
    if not isinstance(engines, list) or not set(engines) <= {"indirect", "direct"} or not engines:
        raise CaseError("sweep.options.engines", "must be a list from ['indirect', 'direct']")
    tl = opts.get("time_limit", DEFAULT_TIME_LIMIT)
    if isinstance(tl, bool) or not isinstance(tl, (int, float)) or tl <= 0:
        raise CaseError("sweep.options.time_limit", "must be a positive number of seconds")
    jobs = []
    for ref, K, goal in itertools.product(refs, Ks, goals):
        key = f"{Path(ref).stem}|K={K if K is not None else 'case'}|goal={list(goal) if goal else 'case'}"
        jobs.append({"key": key, "case": ref, "K": K, "goal": list(goal) if goal else None})
    return jobs, {"engines": engines, "time_limit": float(tl)}


def _job_case(job):
    """The job's case with its overrides applied (validated like any case)."""
    from ocp.case import load_case
    changes = {}
    if job["K"] is not None:
        changes["K"] = float(job["K"])
    if job["goal"] is not None:
        changes["goal"] = list(job["goal"])
    return load_case(job["case"], changes, source=job["key"])


def run_job(job, engines, out_dir):
    """Run one job in this process; returns its JSONL row (never raises for a bad case)."""
    from .run import run_case
    from .summary import summarize
    t0 = time.perf_counter()
    try:
        case = _job_case(job)
        result = run_case(case, engines=engines, out_dir=None)
        row = {"status": "done", "verdict": result.get("verdict"), "summary": summarize(result)}
    except CaseError as err:
        row = {"status": "error", "message": str(err)}
    row.update(key=job["key"], case=job["case"], K=job["K"], goal=job["goal"],
               seconds=round(time.perf_counter() - t0, 3))
    return row


def _worker(job, engines, out_dir, conn, runner=None):
    try:
        row = (runner or run_job)(job, engines, out_dir)
    except Exception as exc:  # an internal error in one job is recorded; the sweep goes on
        row = {"status": "error", "message": f"internal error: {type(exc).__name__}: {exc}",
               "key": job["key"], "case": job["case"], "K": job["K"], "goal": job["goal"]}
    conn.send(row)
    conn.close()


def read_rows(jsonl):
    """Rows of a sweep file; a truncated last line (a crash mid-write) is ignored."""
    rows = []
    if not Path(jsonl).exists():
        return rows
    for line in Path(jsonl).read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            continue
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


def _progress(done, total, stream):
    if stream is None:
        return
    width = 30
    filled = int(width * done / max(total, 1))
    stream.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total}")
    stream.flush()
    if done == total:
        stream.write("\n")


def run_sweep(spec_path, out_dir, workers=1, progress=sys.stderr, executor="process", scheduler=None,
              runner=None):
    """Run (or resume) a sweep. Returns the list of all rows. ``runner(job, engines, out_dir) -> row``
    replaces :func:`run_job` (a module-level function, so that worker processes can import it)."""
    jobs, opts = load_spec(spec_path)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    jsonl = out_dir / "sweep.jsonl"
    _drop_torn_tail(jsonl)
    finished = {r["key"] for r in read_rows(jsonl)}
    todo = [j for j in jobs if j["key"] not in finished]
    total, done = len(jobs), len(jobs) - len(todo)
    _progress(done, total, progress)
    if executor == "dask":
        done = _run_dask(todo, opts, out_dir, jsonl, scheduler, done, total, progress, runner or run_job)
    elif executor == "process":
        _run_processes(todo, opts, out_dir, jsonl, max(1, int(workers)), done, total, progress, runner)
    else:
        raise CaseError("--executor", f"unknown executor {executor!r} (one of process, dask)")
    rows = read_rows(jsonl)
    write_summary(rows, out_dir)
    return rows


def _run_processes(todo, opts, out_dir, jsonl, workers, done, total, progress, runner=None):
    ctx = mp.get_context("spawn")  # no inherited CasADi/BLAS state; same on every platform
    queue = list(todo)
    running = []  # (proc, conn, job, t_start)
    while queue or running:
        while queue and len(running) < workers:
            job = queue.pop(0)
            parent, child = ctx.Pipe(duplex=False)
            proc = ctx.Process(target=_worker, args=(job, opts["engines"], str(out_dir), child, runner),
                               daemon=True)
            proc.start()
            child.close()
            running.append((proc, parent, job, time.monotonic()))
        time.sleep(POLL_SECONDS)
        still = []
        for proc, conn, job, t0 in running:
            row = None
            if conn.poll():
                try:
                    row = conn.recv()
                except EOFError:
                    row = None
            if row is None and not proc.is_alive():
                proc.join()
                row = {"status": "crashed", "message": f"worker exited with code {proc.exitcode}",
                       "key": job["key"], "case": job["case"], "K": job["K"], "goal": job["goal"]}
            if row is None and time.monotonic() - t0 > opts["time_limit"]:
                proc.kill()
                proc.join()
                row = {"status": "timeout", "message": f"exceeded the time limit of {opts['time_limit']:g} s",
                       "key": job["key"], "case": job["case"], "K": job["K"], "goal": job["goal"]}
            if row is None:
                still.append((proc, conn, job, t0))
                continue
            proc.join(timeout=5)
            _append(jsonl, row)
            done += 1
            _progress(done, total, progress)
        running = still
    return done


def _run_dask(todo, opts, out_dir, jsonl, scheduler, done, total, progress, runner):
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise CaseError("--executor", "dask is not installed (pip install 'tfcheck[dask]')") from None
    if not scheduler:
        raise CaseError("--scheduler", "the dask executor needs --scheduler ADDRESS")
    with Client(scheduler, timeout="30s") as client:
        futures = {client.submit(runner, job, opts["engines"], str(out_dir), pure=False, key=f"tfcheck-{i}-{job['key']}"): job
                   for i, job in enumerate(todo)}
        for fut in as_completed(futures):
            job = futures[fut]
            try:
                row = fut.result(timeout=opts["time_limit"])
            except Exception as exc:
                row = {"status": "error", "message": f"{type(exc).__name__}: {exc}", "key": job["key"],
                       "case": job["case"], "K": job["K"], "goal": job["goal"]}
            _append(jsonl, row)
            done += 1
            _progress(done, total, progress)
    return done


def write_summary(rows, out_dir):
    """``summary.md`` (a table of every job) and ``summary.png`` (verdicts over goals, per K)."""
    from ocp.io import atomic_write_bytes, atomic_write_text
    lines = ["# Sweep summary", "", f"{len(rows)} jobs: " + ", ".join(
        f"{sum(1 for r in rows if _label(r) == lab)} {lab}" for lab in sorted({_label(r) for r in rows})), "",
        "| case | K | goal | status | verdict | best J (indirect) | best J (direct) | s |",
        "|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: r["key"]):
        s = r.get("summary") or {}
        bi = min((e["J"] for e in s.get("indirect", [])), default=None)
        bd = min((e["J"] for e in s.get("direct", [])), default=None)
        fmt = lambda v: "" if v is None else f"{v:.8g}"  # noqa: E731
        lines.append(f"| {Path(r['case']).stem} | {r['K'] if r['K'] is not None else ''} | "
                     f"{r['goal'] if r['goal'] else ''} | {r['status']} | {r.get('verdict') or ''} | "
                     f"{fmt(bi)} | {fmt(bd)} | {r.get('seconds', '')} |")
        if r["status"] != "done":
            lines.append(f"|  |  |  | {r.get('message', '')} |  |  |  |  |")
    atomic_write_text(Path(out_dir) / "summary.md", "\n".join(lines) + "\n")
    import io
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    Ks = sorted({r["K"] for r in rows if r["K"] is not None}) or [None]
    fig, axes = plt.subplots(1, len(Ks), figsize=(4.2 * len(Ks), 4), squeeze=False)
    colours = {"agree": "tab:green", "disagree": "tab:red", "timeout": "tab:orange",
               "error": "tab:gray", "crashed": "black", "done": "tab:blue"}
    for ax, K in zip(axes[0], Ks):
        sel = [r for r in rows if r["K"] == K]
        for lab, col in colours.items():
            pts = [r["goal"] for r in sel if _label(r) == lab and r["goal"]]
            if pts:
                P = np.array(pts)
                ax.scatter(P[:, 0], P[:, 1], c=col, label=lab, s=40, edgecolors="k", linewidths=0.4)
        ax.set_title(f"K = {K}" if K is not None else "K from case")
        ax.set_xlabel("goal x")
        ax.set_ylabel("goal y")
        ax.set_aspect("equal", adjustable="datalim")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="best")
    fig.suptitle("Sweep verdicts by goal")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(Path(out_dir) / "summary.png", buf.getvalue())


def _label(row):
    if row["status"] != "done":
        return row["status"]
    return row.get("verdict") or "done"
