"""One writer per folder, nothing half-written: the lock on ``--out`` (compare.outdir.lock) and a
run's temporary folder moved in whole (compare.outdir.staged_run)."""
import os
import signal
import subprocess
import sys
import time

import pytest

from compare.cli import main
from compare.outdir import LOCK_NAME, STAGE_PREFIX, lock, staged_run
from conftest import ROOT
from ocp.errors import CaseError

WAIT_SECONDS = 60.0  # a bound for a child on a loaded machine (a failure, not a timing claim)

HOLDER = r"""
import sys, time
from compare.outdir import lock
with lock(sys.argv[1]):
    print("locked", flush=True)
    time.sleep(600)
"""


@pytest.fixture
def holder(tmp_path):
    """A live process holding the lock of tmp_path / "out"."""
    d = tmp_path / "out"
    d.mkdir()
    proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(d)], stdout=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.stdout.readline().strip() == "locked"
    yield d, proc.pid
    proc.kill()
    proc.wait()


def test_a_second_run_into_a_locked_folder_exits_2_naming_the_holder(holder, capsys):
    d, pid = holder
    assert (d / LOCK_NAME).read_text().strip() == str(pid)
    assert main(["run", "flat", "--out", str(d), "--no-report"]) == 2
    err = capsys.readouterr().err
    assert f"--out: '{d}' is being written by process {pid}" in err and err.count("\n") == 1
    assert sorted(p.name for p in d.iterdir()) == [LOCK_NAME]  # nothing written


def test_a_sweep_into_a_locked_folder_is_refused_before_any_job(holder, tmp_path):
    from compare.sweep.runner import run_sweep
    d, pid = holder
    spec = tmp_path / "s.toml"
    spec.write_text('cases = ["flat"]\nK = [0.0, 0.5]\n')
    with pytest.raises(CaseError, match=f"is being written by process {pid}"):
        run_sweep(spec, d, progress=None)
    assert sorted(p.name for p in d.iterdir()) == [LOCK_NAME]


def test_the_lock_of_a_dead_process_is_taken_over(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (tmp_path / LOCK_NAME).write_text(f"{dead.pid}\n")  # left by a process killed while holding it
    with lock(tmp_path) as path:
        assert path.read_text().strip() == str(os.getpid())
        with pytest.raises(CaseError, match=f"being written by process {os.getpid()}"):
            with lock(tmp_path):  # held (by this process, through another descriptor)
                pass
    assert not path.exists()  # released


def test_an_interrupted_run_leaves_the_folder_as_it_was(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(KeyboardInterrupt):
        with staged_run(out, "flat") as stage:
            assert stage.path.parent == tmp_path and stage.path.name.startswith(STAGE_PREFIX)
            (stage.path / "altitude.png").write_bytes(b"drawn ahead")
            raise KeyboardInterrupt
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no temporary folder left
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


@pytest.mark.slow
def test_ctrl_c_during_tfcheck_run_leaves_the_earlier_result_untouched(tmp_path):
    """An earlier run's result.json, then a full run interrupted once it has drawn the indirect
    engine's figures ahead (while the direct engine works): the folder holds exactly the earlier
    files, byte for byte, and nothing is left beside it."""
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "compare.cli", "run", "two-hills", "--out", str(out)]
    subprocess.run(cmd + ["--engines", "indirect", "--no-report"], check=True, env=env, capture_output=True)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert set(before) == {"result.json"}
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    t0 = time.monotonic()
    while not list(tmp_path.rglob("altitude*.png")) and proc.poll() is None and time.monotonic() - t0 < WAIT_SECONDS:
        time.sleep(0.02)
    assert proc.poll() is None, "the run ended before its figures drawn ahead were seen"
    proc.send_signal(signal.SIGINT)
    code = proc.wait(WAIT_SECONDS)
    assert code == 130, proc.stderr.read()
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
