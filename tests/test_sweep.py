"""Sweeps: parallel jobs, a crash and a time-out recorded while the rest go on, resume."""
import json

import pytest

from compare.sweep import load_spec, read_rows, run_sweep
from ocp.errors import CaseError


def _spec(tmp_path, text):
    p = tmp_path / "spec.toml"
    p.write_text(text)
    return p


def test_spec_expands_grid(tmp_path):
    jobs, opts = load_spec(_spec(tmp_path, 'cases = ["two-hills"]\nK = [0.0, 0.99]\n'
                                            '[goal_grid]\nx = [0.6, 0.9, 2]\ny = [0.2, 0.8, 3]\n'))
    assert len(jobs) == 12 and opts["engines"] == ["indirect", "direct"]
    assert jobs[0]["goal"] == [0.6, 0.2] and jobs[0]["K"] == 0.0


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


@pytest.mark.slow  # a sweep of whole cases in worker processes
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


def test_rerun_skips_finished_jobs(tmp_path):
    from harness_fakes import runner_count
    spec = _spec(tmp_path, 'cases = ["two-hills"]\nK = [0.0, 0.5, 0.99]\n')
    out = tmp_path / "out"
    out.mkdir()
    # an interrupted earlier run: one finished row and a torn last line
    first = {"status": "done", "verdict": "agree", "key": "two-hills|K=0.0|goal=case", "case": "x", "K": 0.0, "goal": None}
    (out / "sweep.jsonl").write_text(json.dumps(first) + "\n" + '{"status": "do')
    run_sweep(spec, out, workers=1, progress=None, runner=runner_count)
    ran = (out / "ran.txt").read_text().split()
    assert sorted(ran) == ["two-hills|K=0.5|goal=case", "two-hills|K=0.99|goal=case"]
    rows = read_rows(out / "sweep.jsonl")
    assert sorted(r["K"] for r in rows) == [0.0, 0.5, 0.99]
    run_sweep(spec, out, workers=1, progress=None, runner=runner_count)  # all done: nothing reruns
    assert len((out / "ran.txt").read_text().split()) == 2


@pytest.mark.slow  # a sweep of whole cases in worker processes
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


def test_dask_executor_needs_scheduler(tmp_path):
    pytest.importorskip("dask.distributed")
    spec = _spec(tmp_path, 'cases = ["two-hills"]\n')
    with pytest.raises(CaseError, match="--scheduler"):
        run_sweep(spec, tmp_path / "o", progress=None, executor="dask", scheduler=None)


@pytest.mark.slow  # a sweep of whole cases in worker processes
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
