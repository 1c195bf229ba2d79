"""The output folder of one run: whose files it holds, one writer at a time, and a run's files
moved in whole or not at all.

A run's files are ``result.json``, ``report.md`` and the figures its ``result.json`` lists under
``figures`` ({title: [file names]}; a schema-1 result lists one name per title). Rerunning a case
into its own folder removes the files of the earlier run that the new one does not write (a
figure that no longer applies, a format no longer asked for); a folder holding the run of another
case is refused before any engine runs, naming the case and its files. Other files are never
touched.

One writer per folder: :func:`lock` holds ``DIR/.tfcheck.lock`` (an ``flock`` on it, with the
holder's pid written inside) for as long as a run or a sweep writes there; a second writer is
bad input naming the holder. The kernel drops the lock of a process that died, so a stale lock
file is simply taken over.

Nothing half-written: :func:`staged_run` gives a run a temporary folder beside ``--out`` to
write its figures, report and result.json into, and moves them in at the end (result.json last,
with SIGINT and SIGTERM held off for those few renames); an interrupted run leaves ``--out`` as
it was, and its temporary folder is removed.
"""
import contextlib
import json
import os
import shutil
import signal
import threading
from pathlib import Path

from ocp.errors import CaseError

LOCK_NAME = ".tfcheck.lock"
STAGE_PREFIX = ".tfcheck-stage-"  # the temporary folder beside --out: .tfcheck-stage-<name>-<pid>


def _read(out_dir):
    p = Path(out_dir) / "result.json"
    if not p.is_file():
        return None
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return {}
    return data if isinstance(data, dict) else {}


def run_files(result):
    """The file names a stored result says its run wrote: ``result.json``, and ``report.md`` with
    the figures when it drew them (not with ``--no-report``)."""
    names = {"result.json"}
    for v in (result.get("figures") or {}).values():
        names.update(["report.md"] + ([v] if isinstance(v, str) else list(v)))
    return {n for n in names if isinstance(n, str) and "/" not in n and n not in ("", ".", "..")}


def check_out_dir(out_dir, case_name):
    """Raise CaseError (field ``--out``) if ``out_dir`` holds the run of a case other than
    ``case_name`` (or a ``result.json`` that is not a tfcheck result). Returns the files of an
    earlier run of ``case_name`` there (:func:`previous_files`; read once: a result.json of
    two-hills takes 30 ms to parse)."""
    old = _read(out_dir)
    if old is None:
        return set()
    other = (old.get("case") or {}).get("name") if old else None
    if other == case_name:
        return run_files(old)
    present = sorted(n for n in run_files(old) if (Path(out_dir) / n).exists()) if old else ["result.json"]
    what = f"the run of case {other!r}" if other else "a result.json that is not a tfcheck result"
    raise CaseError("--out", f"{str(out_dir)!r} holds {what} ({', '.join(present)}): give another folder, "
                             "or remove those files first")


def previous_files(out_dir, case_name):
    """The files of an earlier run of ``case_name`` in ``out_dir`` (empty if there is none)."""
    old = _read(out_dir)
    if not old or (old.get("case") or {}).get("name") != case_name:
        return set()
    return run_files(old)


def remove_stale(out_dir, before, result):
    """Remove the files in ``before`` (an earlier run's) that ``result``'s run did not write.
    Returns the names removed."""
    gone = sorted(before - run_files(result))
    for n in gone:
        try:
            (Path(out_dir) / n).unlink()
        except FileNotFoundError:
            pass
    return gone


def _holder(path):
    try:
        text = Path(path).read_text().split()
        return int(text[0]) if text else None
    except (OSError, ValueError):
        return None


@contextlib.contextmanager
def lock(out_dir, field="--out"):
    """Hold the lock of the folder ``out_dir`` (which must exist) for the ``with`` block;
    CaseError naming ``field`` and the holder's pid when another process holds it."""
    import fcntl
    path = Path(out_dir) / LOCK_NAME
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as err:
            raise CaseError(field, f"cannot create the lock file {str(path)!r}: {err.strerror or err}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            pid = _holder(path)
            who = f"process {pid}" if pid else "another process"
            raise CaseError(field, f"{str(out_dir)!r} is being written by {who} (it holds {path.name}): wait for it "
                                   "to end or give another folder") from None
        try:  # the file may have been removed by its last holder between our open and flock: try again
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield path
    finally:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()
        os.close(fd)


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _remove_dead_stages(out_dir):
    """Temporary folders beside ``out_dir`` left by runs that were killed (SIGKILL) mid-run."""
    out_dir = Path(out_dir)
    for d in out_dir.parent.glob(f"{STAGE_PREFIX}{out_dir.name}-*"):
        pid = d.name.rsplit("-", 1)[-1]
        if pid.isdigit() and not _alive(int(pid)):
            shutil.rmtree(d, ignore_errors=True)


class StagedRun:
    """What :func:`staged_run` yields: ``path``, the temporary folder to write the run into."""

    def __init__(self, out_dir, path, before):
        self.out_dir, self.path, self.before = Path(out_dir), Path(path), before

    def commit(self):
        """Move the run's files (those its result.json lists) into ``out_dir``, result.json
        last, then remove the earlier run's files it does not list. Returns the names moved."""
        result = _read(self.path)
        if result is None:
            raise FileNotFoundError(f"{self.path / 'result.json'}: the run wrote no result")
        names = sorted(n for n in run_files(result) if n != "result.json" and (self.path / n).exists())
        main = threading.current_thread() is threading.main_thread()
        held = (signal.SIGINT, signal.SIGTERM)
        if main:  # a few renames: an interrupt is delivered after them, not between them
            signal.pthread_sigmask(signal.SIG_BLOCK, held)
        try:
            for n in names + ["result.json"]:
                os.replace(self.path / n, self.out_dir / n)
            remove_stale(self.out_dir, self.before, result)
        finally:
            if main:
                signal.pthread_sigmask(signal.SIG_UNBLOCK, held)
        return names + ["result.json"]


@contextlib.contextmanager
def staged_run(out_dir, case_name, field="--out"):
    """The folder of ``tfcheck run``: creates ``out_dir``, locks it (:func:`lock`), refuses one
    holding another case's run (:func:`check_out_dir`), and yields a :class:`StagedRun` whose
    ``path`` (beside ``out_dir``) the run writes into; call its ``commit()`` when the run is
    complete. However the block ends, the temporary folder is removed and the lock released."""
    from ocp.io import make_output_dir
    out_dir = make_output_dir(out_dir, field)
    with lock(out_dir, field):
        before = check_out_dir(out_dir, case_name)
        _remove_dead_stages(out_dir)
        stage = out_dir.parent / f"{STAGE_PREFIX}{out_dir.name}-{os.getpid()}"
        shutil.rmtree(stage, ignore_errors=True)
        try:
            stage.mkdir()
        except OSError:  # a parent folder we may not write in: inside --out, as hidden as beside it
            stage = out_dir / f"{STAGE_PREFIX}{os.getpid()}"
            shutil.rmtree(stage, ignore_errors=True)
            stage.mkdir()
        try:
            yield StagedRun(out_dir, stage, before)
        finally:
            shutil.rmtree(stage, ignore_errors=True)
