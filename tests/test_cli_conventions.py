"""The command line's conventions: validate checks every file, one line each; tfcheck cases names
and describes; --set changes a case field as the file would; a sweep job runs again on its own
(--only, --from-job); progress bars only on a terminal; every message names the real cause."""
import io
import json
import tomllib

import pytest

from compare.cli import main
from compare.sweep.runner import read_rows, run_sweep, show_progress
from conftest import BASE_CASE
from ocp.case import SHIPPED_DIR, case_hash, load_case, shipped_cases


def test_validate_checks_every_file_and_says_one_line_each(write_case, capsys):
    good = write_case(BASE_CASE, "good.toml")
    bad_k = write_case(BASE_CASE.replace("K = 0.5", "K = 7"), "bad.toml")
    empty = write_case("", "empty.toml")
    assert main(["validate", str(bad_k), str(good), str(empty), "two-hils"]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 4
    assert "bad.toml: K: must satisfy 0 <= K <= 1" in lines[0]
    assert lines[1] == f"tfcheck: ok: {good}"
    assert "empty.toml: case: the file is empty" in lines[2]
    assert "did you mean the shipped case 'two-hills'" in lines[3]


def test_a_folder_given_as_a_case_says_so(tmp_path, capsys):
    assert main(["validate", str(tmp_path)]) == 2
    assert "is a directory, not a case file" in capsys.readouterr().err


def test_cases_prints_each_name_with_its_description(capsys):
    assert main(["cases"]) == 0
    lines = capsys.readouterr().out.splitlines()
    names = shipped_cases()
    assert len(lines) == len(names)
    for name, line in zip(names, lines):
        desc = tomllib.loads((SHIPPED_DIR / f"{name}.toml").read_text())["description"]
        assert line.split()[0] == name and line.endswith(desc) and desc


def test_report_from_a_missing_folder_says_it_does_not_exist(tmp_path, capsys):
    assert main(["report", "--from", str(tmp_path / "nope")]) == 2
    assert capsys.readouterr().err.strip() == f"tfcheck: error: --from: '{tmp_path / 'nope'}' does not exist"


@pytest.mark.parametrize("sets, field, value", [
    (["K=0.25"], "K", 0.25),
    (["goal=[0.8, 0.3]"], "goal", [0.8, 0.3]),
    (["terrain.spacing=0.1", "clearance=0.05"], "clearance", 0.05),
    (["name=other"], "name", "other"),  # not TOML: the text itself
])
def test_set_changes_the_case_as_the_file_would(write_case, capsys, sets, field, value):
    """Each --set gives the same normalised problem as the edited file (compared field by field),
    and the changes are recorded."""
    p = write_case(BASE_CASE)
    args = ["validate", str(p)]
    for s in sets:
        args += ["--set", s]
    assert main(args) == 0
    got = json.loads(capsys.readouterr().out)
    changes = {}
    for s in sets:
        k, _, v = s.partition("=")
        changes[k] = tomllib.loads(f"v = {v}")["v"] if not v.isalpha() else v
    want = load_case(p, changes).to_dict()
    assert got["overrides"] == changes
    got.pop("overrides")
    assert got == want
    if value is not None:
        assert got[field] == value


@pytest.mark.parametrize("item, needle", [
    ("K=7", "K: must satisfy 0 <= K <= 1"),  # validated as the file would be
    ("K", "--set: 'K' is not KEY=VALUE"),
    ("terrain..x=1", "is not KEY=VALUE with a dotted KEY"),
    ("vehicle.vmax=__import__('os')", "vehicle.vmax: must be a number, got str"),  # text, never evaluated
    ("K.x=1", "K: is not a table"),
])
def test_a_bad_set_is_one_line_exit_2(write_case, capsys, item, needle):
    assert main(["validate", str(write_case(BASE_CASE)), "--set", item]) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1


def test_set_is_recorded_in_result_json_and_not_in_the_case_hash(write_case, tmp_path, capsys):
    p = write_case(BASE_CASE)
    assert main(["run", str(p), "--set", "K=0.25", "--engines", "indirect", "--no-report",
                 "--out", str(tmp_path / "out")]) == 0
    r = json.loads((tmp_path / "out" / "result.json").read_text())
    assert r["case"]["K"] == 0.25 and r["case"]["overrides"] == {"K": 0.25}
    c = load_case(p, {"K": 0.25})
    c2 = load_case(p, {"K": 0.25})
    c2.overrides = {"K": 0.25}
    assert case_hash(c) == case_hash(c2)


def test_progress_is_a_bar_on_a_terminal_and_one_line_per_job_in_a_log():
    class Tty(io.StringIO):
        def isatty(self):
            return True
    row = {"key": "abc", "label": "flat K=0.5", "status": "done", "verdict": "agree"}
    log, tty = io.StringIO(), Tty()
    for done in (0, 1, 2):
        show_progress(done, 2, log, row if done else None)
        show_progress(done, 2, tty, row if done else None)
    assert log.getvalue() == "1/2 flat K=0.5 (abc): agree\n2/2 flat K=0.5 (abc): agree\n"
    assert "\r" in tty.getvalue() and tty.getvalue().endswith("2/2\n")


def test_sweep_only_reruns_one_job_and_from_job_runs_it_alone(tmp_path):
    from harness_fakes import runner_ok
    spec = tmp_path / "spec.toml"
    spec.write_text('cases = ["flat"]\nK = [0.0, 0.5]\n')
    out = tmp_path / "out"
    rows = run_sweep(spec, out, progress=None, runner=runner_ok)
    assert len(read_rows(out / "sweep.jsonl")) == 2
    key = next(r["key"] for r in rows if r["K"] == 0.5)
    run_sweep(spec, out, progress=None, runner=runner_ok, only=[key])  # done already: run again
    assert [r["key"] for r in read_rows(out / "sweep.jsonl")][2:] == [key]
    with pytest.raises(Exception, match="--only: no job of the spec has the key 'zzz'"):
        run_sweep(spec, out, progress=None, runner=runner_ok, only=["zzz"])
    from compare.sweep.runner import job_from_folder
    (out / "jobs" / key).mkdir(parents=True, exist_ok=True)
    job = job_from_folder(out / "jobs" / key)
    assert job["changes"] == {"K": 0.5} and job["case"].endswith("flat.toml")


@pytest.mark.slow
def test_run_from_job_gives_the_jobs_own_result(tmp_path, capsys):
    """A real one-job sweep, then tfcheck run --from-job: the same case (hash) and extremals."""
    spec = tmp_path / "spec.toml"
    spec.write_text('cases = ["flat"]\nK = [0.5]\n[options]\nengines = ["indirect"]\n')
    rows = run_sweep(spec, tmp_path / "sw", progress=None)
    job_dir = tmp_path / "sw" / "jobs" / rows[0]["key"]
    assert main(["run", "--from-job", str(job_dir), "--no-report", "--out", str(tmp_path / "again")]) == 0
    a = json.loads((job_dir / "result.json").read_text())
    b = json.loads((tmp_path / "again" / "result.json").read_text())
    assert b["case"]["overrides"] == {"K": 0.5} and "direct" not in b
    assert [e["J"] for e in a["indirect"]["extremals"]] == [e["J"] for e in b["indirect"]["extremals"]]
    assert main(["run", "flat", "--from-job", str(job_dir), "--out", str(tmp_path / "x")]) == 2


@pytest.mark.slow  # a real study interrupted in a child process
def test_an_interrupted_study_exits_130_and_writes_nothing(tmp_path):
    """SIGINT into tfcheck study mid-solve: exit 130 and one line, at once, however the
    interrupt reaches Python (CasADi can turn it into a SystemError inside a conversion, which
    the study's per-row error handling would otherwise record as a failed row)."""
    import signal
    import subprocess
    import sys
    import time
    # fine meshes (the study takes about 19 s), interrupted once its first row has begun: the
    # progress line on stderr says so, whatever the machine's speed
    p = subprocess.Popen([sys.executable, "-m", "compare.cli", "study", "two-hills-flank", "--out", str(tmp_path / "s"),
                          "--transcriptions", "legendre", "--intervals", "100,200,400,800"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.default_int_handler))
    seen = []
    for line in p.stderr:  # blocks until the study prints its next line
        seen.append(line)
        if "legendre d=3 N=" in line:
            break
    p.send_signal(signal.SIGINT)
    t0 = time.monotonic()
    out, err = p.communicate(timeout=30)
    err = "".join(seen) + err
    # handled, not swallowed: a swallowed interrupt would run the study on (about 15 s more) or to
    # the grace of compare.cli.INTERRUPT_GRACE_S (6 s); measured 0.03 s
    assert p.returncode == 130 and time.monotonic() - t0 < 4.0, err
    assert err.strip().splitlines()[-1] == "tfcheck: interrupted"
    assert not (tmp_path / "s").exists() or not any((tmp_path / "s").iterdir())
