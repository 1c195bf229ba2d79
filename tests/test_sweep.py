"""Sweeps: parallel jobs, a crash and a time-out recorded while the rest go on, resume."""
import json

import pytest

from compare.sweep.runner import load_spec, read_rows, run_sweep
from ocp.errors import CaseError

from conftest import ROOT


def _spec(tmp_path, text):
    p = tmp_path / "spec.toml"
    p.write_text(text)
    return p


def test_spec_expands_grid(tmp_path):
    jobs, opts = load_spec(_spec(tmp_path, 'cases = ["two-hills"]\nK = [0.0, 0.99]\n'
                                            '[goal_grid]\nx = [0.6, 0.9, 2]\ny = [0.2, 0.8, 3]\n'))
    assert len(jobs) == 12 and opts["engines"] == ["indirect", "direct"]
    assert jobs[0]["goal"] == [0.6, 0.2] and jobs[0]["K"] == 0.0


def test_set_sweeps_any_case_key_over_its_values(tmp_path):
    """[set]: dotted case keys, each a value or a list; the jobs are the product with K and goals,
    each job's case carries the values, and --from-job gets them back from its row."""
    jobs, _ = load_spec(_spec(tmp_path, 'cases = ["two-hills"]\nK = [0.0, 0.99]\n[set]\n'
                                        '"penalties.flight_path" = [0.1, 0.2, 0.4]\n"vehicle.vmin" = 0.3\n'))
    assert len(jobs) == 6 and len({j["key"] for j in jobs}) == 6
    assert jobs[1]["changes"] == {"penalties.flight_path": 0.2, "vehicle.vmin": 0.3, "K": 0.0}
    assert jobs[1]["label"] == "two-hills penalties.flight_path=0.2 vehicle.vmin=0.3 K=0"
    assert jobs[1]["swept"]["set"] == {"penalties.flight_path": 0.2, "vehicle.vmin": 0.3}


@pytest.mark.parametrize("text, fld", [
    ('cases = ["two-hills"]\n[set]\n"penalties.flight_path" = [0.1, -1.0]\n',
     "sweep job two-hills penalties.flight_path=-1: penalties.flight_path"),
    ('cases = ["two-hills"]\n[set]\nK = [0.1]\n', "sweep.set.K"),
    ('cases = ["two-hills"]\nset = 1\n', "sweep.set"),
    ('cases = ["two-hills"]\n[set]\n"vehicle.energy" = []\n', "sweep.set.vehicle.energy"),
])
def test_bad_set_axis(tmp_path, text, fld):
    with pytest.raises(CaseError) as err:
        load_spec(_spec(tmp_path, text))
    assert str(err.value).startswith(fld) or err.value.field == fld, str(err.value)


@pytest.mark.parametrize("text, fld", [
    ('cases = []\n', "sweep.cases"),
    ('cases = ["two-hills"]\nKs = [1]\n', "sweep.Ks"),
    ('cases = ["two-hills"]\ngoals = [[1]]\n', "sweep.goals"),
    ('cases = ["two-hills"]\n[options]\ntime_limit = -1\n', "sweep.options.time_limit"),
])
def test_bad_spec(tmp_path, text, fld):
    with pytest.raises(CaseError) as err:
        load_spec(_spec(tmp_path, text))
    assert err.value.field == fld


@pytest.mark.slow
def test_crash_and_timeout_are_recorded_and_the_rest_go_on(tmp_path):
    from harness_fakes import runner_mixed
    spec = _spec(tmp_path, 'cases = ["two-hills"]\nK = [0.0, 0.5, 0.7, 0.99]\n[options]\ntime_limit = 3\n')
    rows = run_sweep(spec, tmp_path / "out", workers=2, progress=None, runner=runner_mixed)
    by_k = {r["K"]: r for r in rows}
    assert by_k[0.0]["status"] == "done" and by_k[0.99]["status"] == "done"
    assert by_k[0.5]["status"] == "crashed" and "code 7" in by_k[0.5]["message"]
    assert by_k[0.7]["status"] == "timeout"
    assert (tmp_path / "out" / "summary.md").exists() and (tmp_path / "out" / "summary.png").exists()
    lines = (tmp_path / "out" / "sweep.jsonl").read_text().splitlines()
    assert len(lines) == 4 and all(json.loads(ln)["key"] for ln in lines)


def _labels(path):
    return sorted(path.read_text().splitlines()) if path.exists() else []


def test_rerun_skips_finished_retries_failed_and_follows_edits(tmp_path, capsys):
    """Jobs are keyed by the hash of the normalised case: a rerun skips finished jobs, retries
    failed ones (not with retry=False), runs an edited case afresh, and the summary shows only
    the spec's current jobs."""
    from harness_fakes import runner_fail_on
    case = tmp_path / "c.toml"
    case.write_text((ROOT / "ocp" / "cases" / "flat.toml").read_text())
    spec = _spec(tmp_path, 'cases = ["c.toml"]\nK = [0.0, 0.5, 0.99]\n')
    out = tmp_path / "out"
    (tmp_path / "FAIL").write_text("c K=0.5\n")
    rows = run_sweep(spec, out, workers=1, progress=None, runner=runner_fail_on)
    assert sorted(r["status"] for r in rows) == ["done", "done", "error"]
    assert _labels(tmp_path / "ran.txt") == ["c K=0", "c K=0.99"]
    (tmp_path / "FAIL").unlink()
    (tmp_path / "ran.txt").unlink()
    import io
    msg = io.StringIO()
    rows = run_sweep(spec, out, workers=1, progress=msg, runner=runner_fail_on, retry=False)
    assert "skipped 2 finished, retrying 0, kept 1 failed" in msg.getvalue()
    assert not (tmp_path / "ran.txt").exists()
    msg = io.StringIO()
    rows = run_sweep(spec, out, workers=1, progress=msg, runner=runner_fail_on)
    assert msg.getvalue().startswith("skipped 2 finished, retrying 1\n")
    assert _labels(tmp_path / "ran.txt") == ["c K=0.5"] and all(r["status"] == "done" for r in rows)
    # an edit of the case file changes every key: all three run again; the old rows stay in the
    # file but the summary shows the current jobs only
    case.write_text(case.read_text().replace("vmax = 1.0", "vmax = 2.0"))
    (tmp_path / "ran.txt").unlink()
    rows = run_sweep(spec, out, workers=1, progress=None, runner=runner_fail_on)
    assert _labels(tmp_path / "ran.txt") == ["c K=0", "c K=0.5", "c K=0.99"] and len(rows) == 3
    assert len(read_rows(out / "sweep.jsonl")) == 7
    summary = (out / "summary.md").read_text()
    assert "3 jobs: 3 agree" in summary and summary.count("| c |") == 3


def test_torn_last_line_is_dropped(tmp_path):
    from harness_fakes import runner_ok
    spec = _spec(tmp_path, 'cases = ["flat"]\nK = [0.0, 0.5]\n')
    out = tmp_path / "out"
    run_sweep(spec, out, progress=None, runner=runner_ok)
    with open(out / "sweep.jsonl", "a") as fh:
        fh.write('{"status": "do')
    rows = run_sweep(spec, out, progress=None, runner=runner_ok)
    assert len(rows) == 2 and (out / "sweep.jsonl").read_text().endswith("}\n")


def test_labels_print_goals_as_given_and_K_is_the_cases(tmp_path):
    jobs, _ = load_spec(_spec(tmp_path, 'cases = ["two-hills"]\n[goal_grid]\nx = [0.6, 0.9, 4]\ny = [0.2, 0.8, 3]\n'))
    labels = [j["label"] for j in jobs]
    assert "two-hills goal=[0.7, 0.5]" in labels and "two-hills goal=[0.9, 0.8]" in labels
    assert not any("000000" in lab for lab in labels)
    assert {j["K"] for j in jobs} == {0.99}  # the case's K, not swept
    assert jobs[1]["goal"] == [0.6, 0.5]


@pytest.mark.parametrize("text, field", [
    ('cases = ["no-such-case"]\n', "sweep job no-such-case: case: cannot read"),
    ('cases = ["two-hills"]\nK = [0.5, 1.5]\n', "sweep job two-hills K=1.5: K: must satisfy 0 <= K <= 1"),
    ('cases = ["two-hills"]\ngoals = [[0.9, 0.45], [3.0, 0.5]]\n', "sweep job two-hills goal=[3, 0.5]: goal:"),
    ('cases = ["two-hills"]\ngoals = [[0.1, 0.5]]\n', "sweep job two-hills goal=[0.1, 0.5]: goal:"),
])
def test_every_job_is_validated_before_any_runs(tmp_path, text, field):
    """A bad job is a CaseError naming the job and field, and nothing is written."""
    from harness_fakes import runner_count
    with pytest.raises(CaseError) as err:
        run_sweep(_spec(tmp_path, text), tmp_path / "out", progress=None, runner=runner_count)
    assert str(err.value).startswith(field) and "\n" not in str(err.value)
    assert not (tmp_path / "out").exists() and not (tmp_path / "ran.txt").exists()


def test_jobs_keep_their_result_json(tmp_path, monkeypatch):
    """A real job, with the output folder given relative to the working directory."""
    _spec(tmp_path, 'cases = ["flat"]\n[options]\nengines = ["indirect"]\n')
    monkeypatch.chdir(tmp_path)
    rows = run_sweep("spec.toml", "out", progress=None)
    assert rows[0]["status"] == "done", rows
    res = json.loads((tmp_path / "out" / "jobs" / rows[0]["key"] / "result.json").read_text())
    assert res["case"]["name"] == "flat"
    assert res["indirect"]["extremals"][0]["J"] == rows[0]["summary"]["indirect"][0]["J"]


@pytest.mark.parametrize("workers, expected", [(1, (None, None)), (2, ("1", 1))])
def test_several_workers_run_single_threaded(tmp_path, workers, expected):
    from harness_fakes import runner_threads
    import indirect.kernel as kernel
    spec = _spec(tmp_path, 'cases = ["flat"]\nK = [0.0, 0.5]\n')
    rows = run_sweep(spec, tmp_path / "out", workers=workers, progress=None, runner=runner_threads)
    for r in rows:
        got = (r["threads"]["OPENBLAS_NUM_THREADS"], r["threads"]["kernel"])
        assert got == (expected[0] or __import__("os").environ.get("OPENBLAS_NUM_THREADS"),
                       expected[1] or kernel.THREADS)


@pytest.mark.slow
def test_dask_executor_on_a_local_cluster(tmp_path):
    """The same sweep through a Dask scheduler (a local cluster started here) gives the same rows."""
    distributed = pytest.importorskip("dask.distributed")
    from harness_fakes import runner_ok
    spec = _spec(tmp_path, 'cases = ["two-hills"]\nK = [0.0, 0.5]\ngoals = [[0.9, 0.45], [0.8, 0.2]]\n')
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        rows = run_sweep(spec, tmp_path / "dask", progress=None, executor="dask",
                         scheduler=cluster.scheduler_address, runner=runner_ok)
    local = run_sweep(spec, tmp_path / "local", workers=2, progress=None, runner=runner_ok)
    strip = lambda rs: sorted((r["key"], r["status"], r["verdict"]) for r in rs)  # noqa: E731
    assert len(rows) == 4 and strip(rows) == strip(local)


@pytest.mark.slow
def test_dask_time_limit_is_enforced(tmp_path):
    """A job that hangs on a Dask worker is stopped at the time limit (counted from its start on
    the worker) and recorded as a timeout; the crash is recorded too, the rest go on."""
    distributed = pytest.importorskip("dask.distributed")
    import time
    from harness_fakes import runner_mixed
    spec = _spec(tmp_path, 'cases = ["two-hills"]\nK = [0.0, 0.5, 0.7]\n[options]\ntime_limit = 3\n')
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=True,
                                  dashboard_address=None) as cluster:
        t0 = time.monotonic()
        rows = run_sweep(spec, tmp_path / "dask", progress=None, executor="dask",
                         scheduler=cluster.scheduler_address, runner=runner_mixed)
        elapsed = time.monotonic() - t0
    by_k = {r["K"]: r for r in rows}
    assert by_k[0.7]["status"] == "timeout" and "time limit of 3 s" in by_k[0.7]["message"]
    assert by_k[0.5]["status"] == "crashed" and by_k[0.0]["status"] == "done"
    assert elapsed < 60  # the hanging job sleeps 60 s: it was stopped, not waited for


@pytest.mark.parametrize("executor, scheduler, field", [
    ("dask", None, "--scheduler: the dask executor needs"),
    ("process", "tcp://127.0.0.1:8786", "--scheduler: is only used with --executor dask"),
])
def test_executor_and_scheduler_must_agree(tmp_path, executor, scheduler, field):
    pytest.importorskip("dask.distributed")
    spec = _spec(tmp_path, 'cases = ["two-hills"]\n')
    with pytest.raises(CaseError) as err:
        run_sweep(spec, tmp_path / "o", progress=None, executor=executor, scheduler=scheduler)
    assert str(err.value).startswith(field) and not (tmp_path / "o").exists()


@pytest.mark.slow
def test_unreachable_scheduler_is_bad_input(tmp_path, monkeypatch):
    pytest.importorskip("dask.distributed")
    import socket
    import compare.sweep.runner as sweep
    monkeypatch.setattr(sweep, "DASK_CONNECT_TIMEOUT", 2.0)
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    spec = _spec(tmp_path, 'cases = ["two-hills"]\n')
    with pytest.raises(CaseError) as err:
        run_sweep(spec, tmp_path / "o", progress=None, executor="dask", scheduler=f"tcp://127.0.0.1:{port}")
    assert str(err.value).startswith(
        f"--scheduler: cannot reach a Dask scheduler at 'tcp://127.0.0.1:{port}' within 2 s")
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_real_sweep_over_K_and_goals(tmp_path):
    """The real engines in worker processes: flat terrain over two K values and two goals; the
    indirect J matches the closed form ((1-K) + K F) |d| / V for each job."""
    import math
    spec = _spec(tmp_path, 'cases = ["flat"]\nK = [0.0, 1.0]\ngoals = [[0.8, 0.7], [0.5, 0.9]]\n'
                           '[options]\nengines = ["indirect"]\ntime_limit = 300\n')
    rows = run_sweep(spec, tmp_path / "out", workers=2, progress=None)
    assert len(rows) == 4 and all(r["status"] == "done" for r in rows), rows
    for r in rows:
        d = math.hypot(r["goal"][0] - 0.1, r["goal"][1] - 0.2)
        L = (1 - r["K"]) + r["K"] * 1.2
        assert r["summary"]["indirect"][0]["J"] == pytest.approx(L * d, rel=1e-12)
    text = (tmp_path / "out" / "summary.md").read_text()
    assert text.count("| flat |") == 4


def _children(pid):
    try:
        return [int(p) for p in open(f"/proc/{pid}/task/{pid}/children").read().split()]
    except OSError:
        return []


def _alive(pid):
    try:
        return open(f"/proc/{pid}/stat").read().split()[2] != "Z"
    except OSError:
        return False


@pytest.mark.slow
@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_interrupt_stops_workers_and_keeps_finished_rows(tmp_path, sig):
    """A real signal to a real `tfcheck sweep`: once one job has finished and the next is
    running, the signal ends the sweep with exit 130 on its own line, the running worker is
    gone, and the finished row is kept."""
    import os
    import signal
    import subprocess
    import sys
    import time
    if not os.path.exists("/proc/self/task"):
        pytest.skip("needs /proc to list the child processes")
    # the second job must still be running a second after the first has finished, on any machine:
    # the raw 3-arc-second Jacksboro lattice, whose direct solves refine to the mesh cap (tens of
    # seconds), not a case that a faster engine might finish within the wait
    (tmp_path / "jacksboro-raw.toml").write_text(
        'K = 0.5\nstart = [10.0, 12.0]\ngoal = [20.0, 16.0]\n[vehicle]\nvmax = 0.05\n'
        '[terrain]\nkind = "sample"\nname = "jacksboro"\nlength_unit = 1000.0\n'
        'altitude_unit = 1000.0\nextent = [[9.0, 21.0], [8.0, 20.0]]\n')
    spec = _spec(tmp_path, 'cases = ["flat", "jacksboro-raw.toml"]\n[options]\nengines = ["direct"]\n')
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "compare.cli", "sweep", str(spec), "--out", str(out)],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        kids = []
        while time.monotonic() < deadline:
            rows = read_rows(out / "sweep.jsonl")
            kids = _children(proc.pid)
            if rows and kids:
                break
            time.sleep(0.2)
        assert rows and kids, "the first job did not finish in time"
        time.sleep(1.0)
        proc.send_signal(getattr(signal, sig))
        stdout, stderr = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == 130, stderr
    assert stderr.splitlines()[-1] == "tfcheck: interrupted"
    assert not any(_alive(k) for k in kids)
    rows = read_rows(out / "sweep.jsonl")
    assert len(rows) == 1 and rows[0]["status"] == "done" and rows[0]["label"] == "flat"


def _descendants(pid):
    """Every live process below ``pid`` (from /proc's parent links)."""
    import os
    parent = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                stat = open(f"/proc/{d}/stat").read()
                parent[int(d)] = int(stat.rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                pass
    out, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, pp in parent.items() if pp in frontier and p not in out}
        out |= frontier
    return {p for p in out if _alive(p)}


def _cmdline(pid):
    try:
        return open(f"/proc/{pid}/cmdline", "rb").read()
    except OSError:
        return b""


DASK_DRIVER = """
import signal, sys
sys.path.insert(0, {tests!r})
from distributed import LocalCluster
from compare.sweep.runner import run_sweep
from harness_fakes import runner_slow
signal.signal(signal.SIGINT, signal.default_int_handler)
if __name__ == "__main__":
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=True, dashboard_address=None) as c:
        try:
            run_sweep("spec.toml", "out", progress=None, executor="dask", scheduler=c.scheduler_address,
                      runner=runner_slow)
        except KeyboardInterrupt:
            print("interrupted", flush=True)
"""


@pytest.mark.slow
def test_interrupting_a_dask_sweep_stops_the_jobs_on_the_workers(tmp_path):
    """Ctrl-C during a Dask sweep: the tasks' job processes on the worker are stopped (they would
    sleep 30 s), through the sweep's stop event, before the cluster goes."""
    import os
    import signal
    import subprocess
    import sys
    import time
    pytest.importorskip("dask.distributed")
    if not os.path.exists("/proc/self/stat"):
        pytest.skip("needs /proc")
    _spec(tmp_path, 'cases = ["two-hills"]\nK = [0.0, 0.5]\n')
    (tmp_path / "drive.py").write_text(DASK_DRIVER.format(tests=str(ROOT / "tests")))
    proc = subprocess.Popen([sys.executable, "drive.py"], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline, jobs = time.monotonic() + 90, set()
        while time.monotonic() < deadline and len(jobs) < 2:
            jobs = {p for p in _descendants(proc.pid) if b"compare.sweep.jobs" in _cmdline(p)}
            time.sleep(0.3)
        assert len(jobs) == 2, "the two jobs did not start"
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        while time.monotonic() - t0 < 20 and any(_alive(p) for p in jobs):
            time.sleep(0.2)
        assert not any(_alive(p) for p in jobs)
        assert time.monotonic() - t0 < 20  # stopped, not run to the end of their 30 s
        stdout, _ = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert "interrupted" in stdout
    assert read_rows(tmp_path / "out" / "sweep.jsonl") == []


def test_method_axes_are_a_product_with_the_degree_dropped_where_there_is_none(tmp_path):
    """2 transcriptions x 2 degrees x 2 integrators = 8, minus the trapezoid's repeated degree: 6 jobs,
    each with its axes in ``method``, its label and (through the hash) its key."""
    from compare.sweep.runner import run_options
    jobs, _ = load_spec(_spec(tmp_path, 'cases = ["flat"]\n[options]\ntranscription = ["trapezoidal", "radau"]\n'
                                        'degree = [2, 3]\nintervals = 12\nintegrator = ["adaptive", "kutta-merson"]\n'))
    assert len(jobs) == 6 and len({j["key"] for j in jobs}) == 6
    trap = [j for j in jobs if j["method"]["transcription"] == "trapezoidal"]
    assert len(trap) == 2 and all("degree" not in j["method"] for j in trap)
    assert "flat transcription=radau degree=2 intervals=12 integrator=adaptive" in {j["label"] for j in jobs}
    r = run_options(jobs[0]["method"])
    assert r["direct"]["intervals"] == 12 and r["indirect"]["integrator"] in ("adaptive", "kutta-merson")
    plain, _ = load_spec(_spec(tmp_path, 'cases = ["flat"]\n'))
    one, _ = load_spec(_spec(tmp_path, 'cases = ["flat"]\n[options]\nintervals = 12\n'))
    assert plain[0]["method"] == {} and one[0]["key"] != plain[0]["key"]  # an axis changes the key


@pytest.mark.parametrize("text, fld", [
    ('transcription = "simpson"', "sweep.options.transcription"),
    ('collocation = "radau"', "sweep.options.collocation"),  # the old name: says which replaced it
    ('degree = [3, 8]', "sweep.options.degree"),
    ('intervals = [0]', "sweep.options.intervals"),
    ('heading_rate = "printed"', "sweep.options.heading_rate"),
    ('integrator = []', "sweep.options.integrator"),
])
def test_bad_method_axes(tmp_path, text, fld):
    with pytest.raises(CaseError) as err:
        load_spec(_spec(tmp_path, f'cases = ["flat"]\n[options]\n{text}\n'))
    assert err.value.field == fld


def test_the_old_name_of_an_indirect_axis_is_its_new_one(tmp_path, capsys):
    """``scheme`` is the axis ``integrator`` (the same jobs and keys), with one warning line on the
    command line's stderr saying which name replaced it; both at once are refused."""
    from compare import cli
    from indirect.options import RenamedOptionWarning
    with pytest.warns(RenamedOptionWarning, match="sweep.options: option 'scheme' is renamed 'integrator'"):
        old, _ = load_spec(_spec(tmp_path, 'cases = ["flat"]\n[options]\nscheme = ["adaptive", "kutta-merson"]\n'))
    new, _ = load_spec(_spec(tmp_path, 'cases = ["flat"]\n[options]\nintegrator = ["adaptive", "kutta-merson"]\n'))
    assert [j["method"] for j in old] == [{"integrator": "adaptive"}, {"integrator": "kutta-merson"}]
    assert [j["key"] for j in old] == [j["key"] for j in new]
    with pytest.raises(CaseError, match="'scheme' and 'integrator' are one option"):
        load_spec(_spec(tmp_path, 'cases = ["flat"]\n[options]\nscheme = "adaptive"\nintegrator = "adaptive"\n'))
    bad = _spec(tmp_path, 'cases = ["no-such-case"]\n[options]\nscheme = "adaptive"\n')  # stops at the case
    assert cli.main(["sweep", str(bad), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[0] == "tfcheck: warning: sweep.options: option 'scheme' is renamed 'integrator' (the old name still works)"
    assert len(err) == 2 and err[1].startswith("tfcheck: error: ") and not (tmp_path / "out").exists()


def test_summary_has_method_columns_and_a_csv_row_per_job(tmp_path):
    import csv
    from compare.sweep.summary import write_summary
    from harness_fakes import runner_ok
    jobs, _ = load_spec(_spec(tmp_path, 'cases = ["flat"]\nK = [0.0, 0.5]\n'
                                        '[options]\ntranscription = ["legendre", "trapezoidal"]\n'))
    rows = [runner_ok(j, ["indirect"], tmp_path) for j in jobs]
    write_summary(rows, tmp_path)
    md = (tmp_path / "summary.md").read_text()
    assert "| transcription |" in md and md.count("| trapezoidal |") == 2
    table = list(csv.DictReader((tmp_path / "summary.csv").open()))
    assert len(table) == 4 and sorted(r["transcription"] for r in table) == ["legendre"] * 2 + ["trapezoidal"] * 2
    by = {(float(r["K"]), r["transcription"]): r for r in table}
    assert float(by[(0.5, "legendre")]["best_J_indirect"]) == 1.5  # runner_ok: J = 1 + K
    assert by[(0.0, "trapezoidal")]["degree"] == "" and by[(0.0, "trapezoidal")]["status"] == "done"


def test_a_case_file_beside_the_spec_is_named_absolutely_for_the_jobs(tmp_path, monkeypatch):
    """A spec naming a case file relative to itself: every job carries the file's absolute path,
    since each job's child runs in a folder of its own (they failed "cannot read" there)."""
    import shutil
    from ocp.case import SHIPPED_DIR
    shutil.copy(SHIPPED_DIR / "flat.toml", tmp_path / "mine.toml")
    (tmp_path / "spec.toml").write_text('cases = ["mine.toml"]\nK = [0.2, 0.4]\n')
    monkeypatch.chdir(tmp_path.parent)
    jobs, _ = load_spec(tmp_path / "spec.toml")
    assert [j["case"] for j in jobs] == [str((tmp_path / "mine.toml").resolve())] * 2
