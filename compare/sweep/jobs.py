"""One sweep job in its own child process, with a time limit: the mechanism both sweep executors use.

The parent starts ``python -m compare.sweep.jobs`` (:func:`start`) with the job on stdin; the child
runs it and writes its row to ``WORK/row.json`` (atomically), its result to ``WORK/result.json``
(``run_case`` writes it atomically) and everything it prints to ``WORK/log.txt``. The parent
polls (:meth:`Job.poll`): a child that exits without a row is "crashed" (with its exit code),
one that outlives the time limit is killed and "timeout". Because a child writes only through
atomic renames, killing it at any instant leaves no half-written file.

A child is a plain subprocess (not :mod:`multiprocessing`), so a Dask worker, which is a daemonic
process, can start one too (:func:`run_isolated`), and its environment is set before it imports
anything: with several jobs at once each child runs its BLAS and the indirect kernel on one
thread (:data:`SINGLE_THREAD_ENV`; measured on this 2-core machine, 4 two-hills jobs on 2
workers: median 34 s single-threaded against 49 s threaded, alternated three times).
"""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

EXECUTORS = ("process", "dask")  # how a sweep runs its jobs: local worker processes, or a Dask cluster

# Thread counts of the child's BLAS (OpenBLAS, MKL, OpenMP, macOS Accelerate) and of the indirect
# engine's compiled kernel (indirect.kernel reads TFCHECK_THREADS at import)
SINGLE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
                     "VECLIB_MAXIMUM_THREADS": "1", "TFCHECK_THREADS": "1"}
KILL_GRACE_SECONDS = 5.0  # after SIGTERM, a child that has not exited is killed
POLL_SECONDS = 0.05  # how often a parent checks its children
_PACKAGE_ROOT = str(Path(__file__).resolve().parents[2])


def runner_name(runner):
    """``module:qualname`` of a module-level runner function (what a child imports)."""
    return f"{runner.__module__}:{runner.__qualname__}"


def _runner(name):
    import importlib
    mod, _, qual = name.partition(":")
    obj = importlib.import_module(mod)
    for part in qual.split("."):
        obj = getattr(obj, part)
    return obj


# The method axes a sweep spec may set under [options] (run_case's options), in summary order
METHOD_AXES = ("transcription", "degree", "intervals", "heading_rate", "integrator")


def job_row(job, **fields):
    """A row of ``sweep.jsonl`` for ``job`` (its identifying fields) with ``fields`` added."""
    return {"key": job["key"], "label": job["label"], "case": job["case"], "K": job["K"],
            "goal": job["goal"], "swept": job["swept"], "method": job.get("method") or {}, **fields}


class Job:
    """A running child process for one job."""

    def __init__(self, job, proc, work, time_limit):
        self.job, self.proc, self.work, self.time_limit = job, proc, Path(work), time_limit
        self.t0 = time.monotonic()

    def poll(self):
        """The job's row once it has ended (killing it at its time limit), else None."""
        code = self.proc.poll()
        if code is None:
            if time.monotonic() - self.t0 <= self.time_limit:
                return None
            self.stop()
            return job_row(self.job, status="timeout", seconds=round(time.monotonic() - self.t0, 3),
                           message=f"exceeded the time limit of {self.time_limit:g} s")
        row_file = self.work / "row.json"
        if row_file.exists():
            return json.loads(row_file.read_text())
        return job_row(self.job, status="crashed", seconds=round(time.monotonic() - self.t0, 3),
                       message=f"worker exited with code {code}" + _log_tail(self.work))

    def stop(self):
        """SIGTERM, then SIGKILL after :data:`KILL_GRACE_SECONDS`; waits for the child to end."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(KILL_GRACE_SECONDS)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def _log_tail(work):
    try:
        lines = [ln for ln in (Path(work) / "log.txt").read_text(errors="replace").splitlines() if ln.strip()]
    except OSError:
        return ""
    return f" (last output: {lines[-1][:200]})" if lines else ""


def start(job, engines, work, time_limit, runner, single_thread):
    """Start ``job`` in a child process writing into the folder ``work``; returns a :class:`Job`."""
    work = Path(work).resolve()  # the child runs in it: a relative path would mean another folder
    work.mkdir(parents=True, exist_ok=True)
    (work / "row.json").unlink(missing_ok=True)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([_PACKAGE_ROOT, *filter(None, [env.get("PYTHONPATH")])])
    if single_thread:
        env.update(SINGLE_THREAD_ENV)
    payload = json.dumps({"job": job, "engines": list(engines), "work": str(work),
                          "runner": runner if isinstance(runner, str) else runner_name(runner),
                          "path": [p for p in sys.path if p]})
    with open(work / "log.txt", "wb") as log:
        proc = subprocess.Popen([sys.executable, "-m", "compare.sweep.jobs"], stdin=subprocess.PIPE, stdout=log,
                                stderr=subprocess.STDOUT, env=env, cwd=str(work),
                                start_new_session=True)  # Ctrl-C reaches the parent, which stops it
    try:
        proc.stdin.write(payload.encode())
        proc.stdin.close()
    except BrokenPipeError:  # the child died at once: poll() records it as crashed, with its output
        pass
    return Job(job, proc, work, time_limit)


def run_isolated(job, engines, time_limit, runner, single_thread, stop_event=None):
    """Run one job in a child process on this machine and wait for it (a Dask task). Returns
    ``(row, result_json_text or None)``. ``stop_event`` (a ``distributed.Event`` name) stops the
    child when the sweep is interrupted."""
    import tempfile
    with tempfile.TemporaryDirectory(prefix="tfcheck-job-") as tmp:
        j = start(job, engines, tmp, time_limit, runner, single_thread)
        ev = None
        if stop_event:
            from distributed import Event
            ev = Event(stop_event)
        try:
            while True:
                row = j.poll()
                if row is not None:
                    break
                if ev is not None and ev.is_set():
                    j.stop()
                    row = job_row(job, status="interrupted", message="the sweep was interrupted")
                    break
                time.sleep(10 * POLL_SECONDS if ev is not None else POLL_SECONDS)
        finally:
            j.stop()
        res = Path(tmp) / "result.json"
        return row, (res.read_text() if res.exists() else None)


def _main():
    """The child: read the job from stdin, run it, write ``row.json`` atomically."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    payload = json.loads(sys.stdin.read())
    for p in reversed(payload["path"]):
        if p not in sys.path:
            sys.path.insert(0, p)
    from ocp.io import atomic_write_json
    job, work = payload["job"], Path(payload["work"])
    t0 = time.perf_counter()
    try:
        row = _runner(payload["runner"])(job, payload["engines"], str(work))
    except Exception as exc:  # noqa: BLE001 -- an internal error in one job is recorded; the sweep goes on
        row = job_row(job, status="error", message=f"internal error: {type(exc).__name__}: {exc}")
    row.setdefault("seconds", round(time.perf_counter() - t0, 3))
    atomic_write_json(work / "row.json", row)


if __name__ == "__main__":
    _main()
