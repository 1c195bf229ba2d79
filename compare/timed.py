"""A time limit on the engines (:class:`compare.options.EngineOptions` ``time_limit``): they run
in a child process stopped at the deadline.

Why a child process: neither engine can be stopped cleanly from outside mid-solve (IPOPT's
``max_wall_time`` bounds one solve, not a multi-start of many, and the indirect search runs in
compiled code), and a thread cannot be killed. The child is *forked*, so it inherits the loaded
case (surfaces, compiled kernel) without pickling it; it writes no file -- each engine's JSON
section comes back through a pipe as the engine finishes -- so killing it at any instant cannot
leave a half-written or corrupt file. The parent keeps what arrived before the deadline and
marks the rest with status :data:`~compare.engines.ENGINE_TIMED_OUT`. Fork is POSIX-only: elsewhere a time limit is refused.
"""
import multiprocessing as mp
import time
from dataclasses import dataclass

from ocp.errors import CaseError

from .engines import ENGINE_CRASHED, ENGINE_TIMED_OUT

@dataclass
class EngineRun:
    """What a run of the engines gives (:func:`compare.run.run_engines`, :func:`run_engines_timed`):
    ``sections`` {engine: its JSON section}, ``timings`` {engine or "overlap": seconds} and
    ``finished`` (False: stopped at the time limit, the unfinished engines' sections saying so)."""
    sections: dict
    timings: dict
    finished: bool = True


POLL_SECONDS = 0.05  # how often the parent checks the child
KILL_GRACE_SECONDS = 2.0  # after SIGTERM at the deadline, the child is killed


def check_time_limit(time_limit, field="--time-limit"):
    """A positive, finite number of seconds (CaseError naming ``field`` otherwise)."""
    if isinstance(time_limit, bool) or not isinstance(time_limit, (int, float)) or not 0 < time_limit < float("inf"):
        raise CaseError(field, f"must be a positive number of seconds, got {time_limit!r}")
    if "fork" not in mp.get_all_start_methods():
        raise CaseError(field, "needs a POSIX system (the engines run in a forked child process)")
    return float(time_limit)


def _child(conn, run_engines, job):
    import signal
    # the parent owns interrupts: it stops this child (SIGTERM, then SIGKILL), which ends quietly
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def emit(name, section, seconds):
        conn.send({"engine": name, "section": section, "seconds": seconds})
    try:
        run = run_engines(**job, emit=emit)
        conn.send({"timings": run.timings})  # the engines' overlap besides their own seconds
    finally:
        conn.send(None)
        conn.close()


def _timeout_section(engine, time_limit):
    base = {"success": False, "status": ENGINE_TIMED_OUT,
            "message": f"stopped at the time limit of {time_limit:g} s before this engine finished"}
    return {"extremals": [], **base} if engine == "indirect" else {"solutions": [], "warm_starts": [], **base}


def run_engines_timed(run_engines, job, time_limit):
    """``run_engines(**job, emit=...)`` (:func:`compare.run.run_engines`; ``job`` its named
    arguments, ``options`` among them) within ``time_limit`` seconds: an :class:`EngineRun`; on a
    timeout the unfinished engines' sections say so. The child sends a dict a message: one engine's
    ``{"engine", "section", "seconds"}``, then ``{"timings"}``, then None."""
    time_limit = check_time_limit(time_limit, "time_limit")
    engines = job["options"].engines
    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(child, run_engines, job), daemon=True)
    t0 = time.monotonic()
    proc.start()
    child.close()
    sections, timings, expired = {}, {}, False
    try:
        while True:
            if time.monotonic() - t0 >= time_limit:
                expired = True
                break
            if parent.poll(POLL_SECONDS):
                try:
                    msg = parent.recv()
                except EOFError:  # the child died (a crash in an engine): record what arrived
                    break
                if msg is None:
                    break
                if "timings" in msg:
                    timings.update(msg["timings"])
                    continue
                sections[msg["engine"]], timings[msg["engine"]] = msg["section"], msg["seconds"]
            elif not proc.is_alive() and not parent.poll():
                break
    finally:
        if proc.is_alive():
            proc.terminate()
            proc.join(KILL_GRACE_SECONDS)
            if proc.is_alive():
                proc.kill()
        proc.join()
        parent.close()
    for e in engines:
        if e not in sections:
            sections[e] = _timeout_section(e, time_limit) if expired else _crash_section(e, proc.exitcode)
    return EngineRun(sections, timings, finished=not expired)


def _crash_section(engine, code):
    base = {"success": False, "status": ENGINE_CRASHED,
            "message": f"the engine's process ended with exit code {code} before it finished"}
    return {"extremals": [], **base} if engine == "indirect" else {"solutions": [], "warm_starts": [], **base}
