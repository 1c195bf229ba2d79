"""``run_case`` with a time limit (EngineOptions.time_limit) and ``tfcheck run --time-limit``: a run past its limit stops,
writes result.json with the run's status RUN_TIMED_OUT and what finished, and exits 4."""
import json
import subprocess
import sys
import time

import pytest

import compare.run as run_mod
from compare.engines import ENGINE_TIMED_OUT, RUN_COMPLETE, RUN_TIMED_OUT
from compare.run import run_case
from conftest import ROOT
from ocp.case import load_case
from ocp.errors import CaseError


def _hang(*args, **kwargs):
    time.sleep(120)


@pytest.mark.slow
def test_a_run_past_its_limit_keeps_what_finished(tmp_path, monkeypatch):
    """The direct engine made to hang (the forked child inherits the patch): the run stops at
    the limit, keeps the indirect engine's section (the closed form on flat terrain) and says
    timeout where the direct one would be; nothing was compared, so the verdict is inconclusive."""
    monkeypatch.setattr(run_mod, "run_direct", _hang)
    t0 = time.monotonic()
    res = run_case(load_case("flat"), out_dir=tmp_path, report_options=None, engine_options={"time_limit": 3})
    assert time.monotonic() - t0 < 30
    assert res["status"] == RUN_TIMED_OUT < 0 and not res["success"]
    assert res["time_limit"] == 3 and res["verdict"] == "inconclusive"
    assert res["reasons"] == [res["message"]] == ["the time limit of 3 s ran out before the direct engine finished"]
    assert res["direct"]["status"] == ENGINE_TIMED_OUT and not res["direct"]["success"]
    J = res["indirect"]["extremals"][0]["J"]
    assert J == pytest.approx(((1 - 0.5) + 0.5 * 1.2) * ((0.8 - 0.1) ** 2 + (0.7 - 0.2) ** 2) ** 0.5, rel=1e-12)
    on_disk = json.loads((tmp_path / "result.json").read_text())
    assert on_disk["status"] == RUN_TIMED_OUT and on_disk["indirect"]["extremals"][0]["J"] == J


def test_a_run_within_its_limit_is_the_run_without_one():
    case = load_case("flat")
    a = run_case(case, engine_options={"engines": ["indirect"], "time_limit": 300})
    b = run_case(case, engine_options={"engines": ["indirect"]})
    assert a["status"] == b["status"] == RUN_COMPLETE == 0 and a["success"] and b["success"]
    assert a["indirect"]["extremals"][0]["J"] == b["indirect"]["extremals"][0]["J"]  # bitwise


@pytest.mark.parametrize("bad", [0, -1, float("inf"), "10", True])
def test_bad_time_limit(bad, tmp_path):
    with pytest.raises(CaseError, match=r"^engine_options\.time_limit: must be a positive number"):
        run_case(load_case("flat"), out_dir=tmp_path / "o", engine_options={"engines": ["indirect"], "time_limit": bad})
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_cli_time_limit_exits_4(tmp_path):
    r = subprocess.run([sys.executable, "-m", "compare.cli", "run", "two-hills", "--out", str(tmp_path / "o"),
                        "--time-limit", "0.5", "--no-report"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 4, r.stdout + r.stderr
    assert "TIMEOUT after 0.5 s" in r.stdout and "Traceback" not in r.stderr
    assert json.loads((tmp_path / "o" / "result.json").read_text())["status"] == RUN_TIMED_OUT
