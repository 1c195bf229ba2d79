"""Stored results of the previous format version read as the current one.

``tests/data/result-v4-flat.json`` and ``result-v4-flat-timeout.json`` are ``tfcheck run flat``
and ``tfcheck run flat --time-limit 0.05`` as format version 4 wrote them (the run's status the
text "complete" or "timeout", the indirect engine's integrators named scheme), their long arrays
thinned to 41 points. The verdict rows expected
here are those the report of version 4 printed for them."""
import json
import shutil

import pytest

from compare import cli
from compare.engines import RUN_COMPLETE, RUN_TIMED_OUT
from conftest import ROOT
from ocp.provenance import FORMAT_VERSION

DATA = ROOT / "tests" / "data"
ROWS = {  # report.md's verdict row of each, as version 4's tfcheck wrote it
    "flat": "| flat | 0.5 | **agree** | agree | matched | 1 (0) | 1 | 0.9462557794 | 0.9462557794 | 8.0e-14 | 1.6e-12 | - |",
    "flat-timeout": "| flat | 0.5 | **inconclusive** | inconclusive | inconclusive | 0 (0) | 0 | - | - | - | - | the time limit "
                    "of 0.05 s ran out before the indirect engine and the direct engine finished |",
}


@pytest.fixture
def no_engines(monkeypatch):
    """Any engine call fails the test: reading a stored result solves nothing."""
    import indirect.engine as ie
    import ocp.direct as od
    import ocp.direct.driver as dd

    def boom(*a, **k):
        raise AssertionError("an engine ran")
    for mod, name in ((ie, "solve_indirect"), (od, "solve_direct"), (dd, "solve_direct")):
        monkeypatch.setattr(mod, name, boom)


def _stored(tmp_path, name):
    d = tmp_path / name
    d.mkdir()
    shutil.copy(DATA / f"result-v4-{name}.json", d / "result.json")
    return d


@pytest.mark.parametrize("name, code, status, success", [("flat", 0, RUN_COMPLETE, True),
                                                          ("flat-timeout", 5, RUN_TIMED_OUT, False)])
def test_report_from_reads_version_4_and_reports_the_same_verdict(tmp_path, no_engines, name, code, status, success):
    old = json.loads((DATA / f"result-v4-{name}.json").read_text())
    assert old["schema_version"] == 4 and isinstance(old["status"], str)
    d = _stored(tmp_path, name)
    assert cli.main(["report", "--from", str(d)]) == code
    assert ROWS[name] in (d / "report.md").read_text().splitlines()
    new = json.loads((d / "result.json").read_text())
    assert new["schema_version"] == FORMAT_VERSION
    assert (new["success"], new["status"]) == (success, status)
    assert new["verdict"] == old["verdict"] and new["verdicts"] == old["verdicts"]
    if not success:
        assert new["message"] == old["reasons"][0]
    assert [e["J"] for e in new["indirect"]["extremals"]] == [e["J"] for e in old["indirect"]["extremals"]]
    # the indirect engine's integrators by their names of version 5, the values as read
    ind, was = new["indirect"], old["indirect"]
    assert "scheme" not in json.dumps(ind)
    if success:
        assert ind["integrator"] == was["scheme"] == "adaptive"
        assert (ind["options"]["integrator"], ind["options"]["scan_integrator"]) == ("adaptive", "kutta-merson")
        assert [b["integrator"] for b in ind["brackets"]] == [b["scheme"] for b in was["brackets"]] == ["kutta-merson"]
        assert ind["extremals"][0]["checks"]["bisection"]["integrator"] == "kutta-merson"


def test_judge_from_reads_version_4(tmp_path, no_engines, capsys):
    """``tfcheck judge --from`` takes the complete run of version 4 and refuses the timed-out one,
    saying so."""
    path = tmp_path / "line.csv"
    path.write_text("x,y\n0.1,0.2\n0.45,0.45\n0.8,0.7\n")  # flat's start and goal: the straight line
    code = cli.main(["judge", "flat", str(path), "--out", str(tmp_path / "j"), "--from", str(_stored(tmp_path, "flat")),
                     "--no-figure"])
    assert code == 0, capsys.readouterr()
    assert json.loads((tmp_path / "j" / "result.json").read_text())["verdict"] == "optimal"
    capsys.readouterr()
    code = cli.main(["judge", "flat", str(path), "--out", str(tmp_path / "k"),
                     "--from", str(_stored(tmp_path, "flat-timeout"))])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "is a run that timed out" in err[0]
    assert not (tmp_path / "k").exists()
