"""Atomic writes, the CLI's exit codes and one-line errors, regression checks, the README."""
import json
import re
import subprocess
import sys

import numpy as np
import pytest

from compare.judging.regression import check
from conftest import ROOT
from ocp.case import load_case
from ocp.errors import CaseError
from ocp.provenance import FORMAT_VERSION
from ocp.io import atomic_write_json

CLI = [sys.executable, "-m", "compare.cli"]


def _cli(*args, cwd=ROOT):
    return subprocess.run(CLI + list(args), capture_output=True, text=True, cwd=cwd)


def test_atomic_write_leaves_old_file_on_failure(tmp_path):
    p = tmp_path / "result.json"
    atomic_write_json(p, {"a": 1})

    class Boom:
        pass
    with pytest.raises(TypeError):
        atomic_write_json(p, {"a": Boom()})  # fails while serialising: nothing half-written
    assert json.loads(p.read_text()) == {"a": 1}
    assert [f.name for f in tmp_path.iterdir()] == ["result.json"]  # no temporary left behind


def test_json_is_sorted_and_finite(tmp_path):
    p = tmp_path / "r.json"
    atomic_write_json(p, {"b": float("nan"), "a": [1.0, float("inf")]})
    assert p.read_text().index('"a"') < p.read_text().index('"b"')
    assert json.loads(p.read_text()) == {"a": [1.0, None], "b": None}


def _finite_item_by_item(obj):
    """A plain pass over every item on its own: the reference the writer's batched pass is checked against."""
    import math

    import numpy as np
    if isinstance(obj, dict):
        return {str(k): _finite_item_by_item(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite_item_by_item(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _finite_item_by_item(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def _bytes_item_by_item(obj, compact):
    if compact:
        return json.dumps(_finite_item_by_item(obj), sort_keys=True, separators=(",", ":"), allow_nan=False) + "\n"
    return json.dumps(_finite_item_by_item(obj), sort_keys=True, indent=1, allow_nan=False) + "\n"


def _awkward():
    """Everything the pass converts: NaN and inf in lists, arrays and scalars; NumPy scalars of
    each kind inside lists and alone; tuples; non-str keys; bools and ints among floats; ints
    beyond the float range; finite floats whose sum overflows; strings that spell NaN."""
    import numpy as np
    nan, inf = float("nan"), float("inf")
    return {"plain": [0.1, 2.5, -3e-300, 1e300], "with_nan": [1.0, nan, 2.0], "with_inf": [inf, -inf],
            "overflowing_sum": [1.7e308, 1.7e308], "mixed": [1, True, 2.5, None, "NaN"],
            "big_int": [10 ** 400, 1.0], "ints": [1, 2, 3], "empty": [], "tuple": (1.0, nan, (2, inf)),
            "np_scalars": [np.float64(0.1), np.float32(0.1), np.int64(7), np.bool_(True), np.float64(nan)],
            "np_alone": np.float64(inf), "np_int": np.int32(-4), "np_bool": np.bool_(False),
            "arr": np.array([0.5, nan, 1.5]), "arr2": np.array([[1.0, 2.0], [inf, 4.0]]), "iarr": np.arange(3),
            "barr": np.array([True, False]), 3: "int key", 1.5: "float key", None: "None key", True: "bool key",
            "nested": [[0.1, 0.2], [nan], [{"a": [1.0, inf]}]], "text": "NaN Infinity"}


@pytest.mark.parametrize("compact", [True, False])
def test_json_bytes_are_those_of_an_item_by_item_writer(compact):
    """The bulk pass over lists of plain numbers writes exactly what a pass over every item on its own writes,
    on every conversion it does (NaN/inf to null, NumPy scalars and arrays, tuples, keys)."""
    from ocp.io import dumps_json
    data = _awkward()
    assert dumps_json(data, compact) == _bytes_item_by_item(data, compact)
    out = json.loads(dumps_json(data, compact))
    assert out["with_nan"] == [1.0, None, 2.0] and out["arr2"] == [[1.0, 2.0], [None, 4.0]]
    assert out["np_scalars"] == [0.1, float(np.float32(0.1)), 7, True, None] and out["big_int"][0] == 10 ** 400


@pytest.mark.slow  # a whole case: the result the writer is for
def test_json_bytes_of_a_real_run_are_those_of_an_item_by_item_writer():
    from compare.run import run_case
    from ocp.io import dumps_json
    result = run_case(load_case("two-hills"), report_options=None)
    for compact in (True, False):
        assert dumps_json(result, compact) == _bytes_item_by_item(result, compact)


@pytest.mark.parametrize("args, needle", [
    (("run", "two-hills", "--out", "OUT", "--engines", "indirect,foo"), "--engines: unknown engine 'foo'"),
    (("run", "no-such-case", "--out", "OUT"), "cannot read"),
    (("run", "two-hills", "--out", "OUT", "--tol", "J_rell=1"), "did you mean 'J_rel'"),
    (("run", "two-hills", "--out", "OUT", "--heading-rate", "printed"), "invalid choice"),
    (("check", "two-hills", "--baseline", "MISSING.json"), "does not exist"),
    (("sweep", "MISSING.toml", "--out", "OUT"), "cannot read"),
    (("frobnicate",), "invalid choice"),
    (("run", "two-hills", "--out", "OUT", "--intervals", "0"), "argument --intervals: must be an integer >= 1, got 0"),
    (("run", "two-hills", "--out", "OUT", "--degree", "9"), "--degree: must be an integer in [1, 7] for legendre, got 9"),
    (("run", "two-hills", "--out", "OUT", "--transcription", "radau", "--degree", "0"),
     "--degree: must be an integer in [1, 7] for radau, got 0"),
    (("run", "two-hills", "--out", "OUT", "--transcription", "trapezoidal", "--degree", "3"),
     "--degree: given (3), but trapezoidal has none (only legendre and radau take one)"),
    (("run", "two-hills", "--out", "OUT", "--transcription", "simpson"), "argument --transcription: invalid choice"),
    (("sweep", "MISSING.toml", "--out", "OUT", "--workers", "zero"), "argument --workers: must be an integer"),
    # a folder under a regular file cannot be made: refused before the engines run
    (("run", "two-hills", "--engines", "indirect", "--out", "FILE/out"), "--out: cannot create the folder"),
    (("bench", "--out", "FILE/out"), "--out: cannot create the folder"),
    (("bench", "--out", "OUT", "--against", "no-such-rev"), "--against: 'no-such-rev' names no commit"),
    (("bench", "--out", "OUT", "--engine", "direct", "--against", "HEAD"),
     "--against: only the run and figures benches measure a revision"),
    (("report", "no-such-case", "--out", "OUT"), "nor is it a shipped case"),
    (("run", "two-hills", "--out", "OUT", "--engines", ""), "--engines: unknown engine ''"),
    (("run", "two-hills", "--out", "OUT", "--engines", "indirect,"), "--engines: unknown engine ''"),
    (("run", "two-hills", "--out", "OUT", "--engines", "direct,direct"), "--engines: names an engine twice"),
    (("run", "two-hills", "--out", "OUT", "--time-limit", "0"), "--time-limit: must be a positive number of seconds"),
    (("run", "two-hills", "--out", "OUT", "--time-limit", "nan"), "--time-limit: must be a positive number of seconds"),
    (("run", "two-hills", "--out", "OUT", "--dpi", "5"), "--dpi: must be an integer in [20, 1200], got 5"),
    (("run", "two-hills", "--out", "OUT", "--time-limit", "-1"), "--time-limit: must be a positive number of seconds"),
    (("run", "two-hills", "--out", "OUT", "--time-limit", "inf"), "--time-limit: must be a positive number of seconds"),
    (("sweep", "MISSING.toml", "--out", "OUT", "--executor", "dask"), "--scheduler: the dask executor needs"),
    (("sweep", "MISSING.toml", "--out", "OUT", "--scheduler", "tcp://h:1"), "--scheduler: is only used with"),
])
def test_bad_input_exit_2_one_line(tmp_path, args, needle):
    (tmp_path / "file").write_text("a regular file")
    args = [a.replace("OUT", str(tmp_path / "out")).replace("MISSING", str(tmp_path / "missing"))
            .replace("FILE", str(tmp_path / "file")) for a in args]
    r = _cli(*args)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists()  # nothing half-written


def _result(J=1.25, tf=0.8, verdict="agree", name="c"):
    return {"case": {"name": name}, "verdict": verdict,
            "indirect": {"extremals": [{"J": J, "tf": tf, "chi0": 0.3, "local_min": True, "conjugate": None},
                                       {"J": 1.5, "tf": 1.0, "chi0": -0.2, "local_min": False,
                                        "conjugate": {"time": 0.6, "x": 0, "y": 0}}]},
            "direct": {"solutions": [{"J": J, "tf": tf, "success": True}]}}


def test_regression_check_catches_a_perturbed_result(tmp_path):
    base = tmp_path / "baseline.json"
    assert check([_result()], base, update=True, hashes={"c": "ab" * 32}) == ([], [])
    stored = json.loads(base.read_text())
    assert stored["schema_version"] == FORMAT_VERSION and stored["cases"]["c"]["case_hash"] == "ab" * 32
    assert stored["provenance"]["tool"] == "tfcheck"
    from ocp import __version__
    assert stored["cases"]["c"]["tool_version"] == __version__
    assert check([_result()], base) == ([], [])
    bad, _ = check([_result(J=1.25 * (1 + 1e-6))], base)  # a 1e-6 relative change in J is a regression
    assert len(bad) == 2 and all(".J = " in b and "(relative shift 1e-06 > J_shift_rel = 1e-07)" in b for b in bad)
    assert check([_result(verdict="disagree")], base)[0] == ["c: verdict 'disagree', baseline 'agree'"]
    lost = _result()
    lost["indirect"]["extremals"].pop()
    assert any("1 solutions, baseline 2" in b for b in check([lost], base)[0])


def test_the_regression_check_compares_each_verdict(tmp_path):
    """A baseline records the global and minima verdicts beside the headline: a minima verdict
    that changes is a regression even when the headline does not."""
    base = tmp_path / "baseline.json"
    r = _result()
    r["verdicts"] = {"global": {"verdict": "agree", "reasons": []}, "minima": {"verdict": "matched", "reasons": []}}
    check([r], base, update=True)
    assert json.loads(base.read_text())["cases"]["c"]["verdicts"] == {"global": "agree", "minima": "matched"}
    r["verdicts"]["minima"] = {"verdict": "incomplete", "reasons": ["x"]}
    assert check([r], base)[0] == ["c: minima verdict 'incomplete', baseline 'matched'"]


def test_regression_tolerances_have_names_of_their_own(tmp_path):
    from compare.judging.regression import regression_tolerances
    base = tmp_path / "baseline.json"
    check([_result()], base, update=True)
    shifted = _result(J=1.25 * (1 + 1e-6))
    assert check([shifted], base, tol=regression_tolerances(["J_shift_rel=1e-5"])) == ([], [])
    with pytest.raises(CaseError, match="--regression-tol J_rel.*did you mean 'J_shift_rel'"):
        regression_tolerances(["J_rel=1e-5"])
    with pytest.raises(CaseError, match="--regression-tol J_shift_rel: must be a finite number >= 0"):
        regression_tolerances(["J_shift_rel=-1"])


def test_one_engine_against_a_two_engine_baseline_is_bad_input(tmp_path):
    from compare.judging.regression import preflight
    base = tmp_path / "baseline.json"
    check([_result()], base, update=True)
    with pytest.raises(CaseError, match="--engines: the baseline's case 'c' was recorded with indirect and direct"):
        preflight(["c"], base, engines=("indirect",))
    preflight(["c"], base, engines=("indirect", "direct"))


def test_a_case_missing_from_the_baseline_is_reported_as_such(tmp_path):
    base = tmp_path / "baseline.json"
    check([_result()], base, update=True)
    with pytest.raises(CaseError, match="has no case 'other' \\(add it with --update-baseline\\)"):
        check([_result(name="other")], base)


def test_the_baseline_says_when_the_case_changed(tmp_path):
    base = tmp_path / "baseline.json"
    check([_result()], base, update=True, hashes={"c": "ab" * 32})
    bad, notes = check([_result()], base, hashes={"c": "cd" * 32})
    assert bad == [] and notes == ["c: the case changed since the baseline was written "
                                   "(case hash cdcdcdcdcdcd, baseline abababababab)"]
    assert check([_result()], base, hashes={"c": "ab" * 32}) == ([], [])


def test_case_hash_follows_the_lattice(write_case, tmp_path):
    """The hash changes with the problem: with an edited grid file, not only the case file."""
    import numpy as np
    from conftest import BASE_CASE
    from ocp.case import case_hash, load_case
    a = case_hash(load_case(write_case(BASE_CASE)))
    assert case_hash(load_case(write_case(BASE_CASE))) == a
    assert case_hash(load_case(write_case(BASE_CASE), {"K": 0.25})) != a
    z = np.add.outer(np.linspace(0, 1, 5), np.linspace(0, 1, 5))
    np.save(tmp_path / "g.npy", z)
    grid = (BASE_CASE.split("[terrain]")[0]
            + '[terrain]\nkind = "grid"\nfile = "g.npy"\norigin = [0.0, 0.0]\nspacing = 0.25\n')
    h1 = case_hash(load_case(write_case(grid)))
    np.save(tmp_path / "g.npy", z * 1.001)
    assert case_hash(load_case(write_case(grid))) != h1


def _good_baseline():
    return {"schema_version": 1, "cases": {"flat": {"case": "flat", "verdict": "agree",
            "indirect": [{"J": 1.0, "tf": 1.0, "chi0": 0.1, "local_min": True, "conjugate_time": None}],
            "direct": [{"J": 1.0, "tf": 1.0}]}}}


@pytest.mark.parametrize("edit, needle", [
    (lambda d: d["cases"]["flat"]["indirect"][0].pop("J"), "cases.flat.indirect[0].J: missing"),
    (lambda d: d["cases"]["flat"]["direct"][0].update(J="1.0"),
     "cases.flat.direct[0].J: must be a finite number, got str"),
    (lambda d: d["cases"].update(flat=[1, 2]), "cases.flat: must be a table, got list"),
    (lambda d: d["cases"]["flat"].update(indirect={"J": 1}), "cases.flat.indirect: must be a list, got dict"),
    (lambda d: d.update(cases=[]), "cases: must be a table, got list"),
    (lambda d: d.update(tolerances={"J_rel": "x"}), "tolerances.J_shift_rel: must be a number >= 0"),  # old name
    (lambda d: d.update(schema_version=FORMAT_VERSION + 1),
     f"is not a tfcheck baseline (schema_version 1 to {FORMAT_VERSION})"),  # a newer format
])
def test_a_baseline_of_the_wrong_shape_is_bad_input(tmp_path, edit, needle):
    from compare.judging.regression import preflight, read_baseline
    p = tmp_path / "b.json"
    d = _good_baseline()
    p.write_text(json.dumps(d))
    read_baseline(p)
    edit(d)
    p.write_text(json.dumps(d))
    with pytest.raises(CaseError) as err:
        preflight(["flat"], p)
    assert needle in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(CaseError):  # an update over a malformed file is refused too
        preflight(["flat"], p, update=True)


@pytest.mark.parametrize("where, needle", [("FILE/b.json", "does not exist"),
                                           ("/proc/tfcheck-b.json", "cannot write in the folder")])
def test_an_unwritable_update_folder_is_bad_input(tmp_path, where, needle):
    from compare.judging.regression import preflight
    (tmp_path / "file").write_text("x")
    with pytest.raises(CaseError, match=needle):
        preflight(["flat"], where.replace("FILE", str(tmp_path / "file")), update=True)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["shape", "missing-case", "unwritable"])
def test_cli_baseline_problems_before_any_engine_runs(tmp_path, kind):
    p = tmp_path / "b.json"
    d = _good_baseline()
    args = ["check", "flat", "--baseline", str(p)]
    if kind == "shape":
        d["cases"]["flat"]["indirect"][0]["J"] = "1.0"
    elif kind == "missing-case":
        args[1] = "plane-k0"
    else:
        args = ["check", "flat", "--baseline", str(tmp_path / "file" / "b.json"), "--update-baseline"]
        (tmp_path / "file").write_text("x")
    p.write_text(json.dumps(d))
    r = _cli(*args)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "running" not in r.stderr and r.stderr.startswith("tfcheck: error: --baseline: ")


def test_bad_baseline_is_bad_input(tmp_path):
    p = tmp_path / "b.json"
    p.write_text("{not json")
    with pytest.raises(CaseError, match="cannot read"):
        check([_result()], p)


def test_readme_quick_start_is_two_commands():
    """The README's quick start is exactly two commands, and .ci/run runs exactly those."""
    text = (ROOT / "README.md").read_text()
    cmds = re.findall(r"^    \$ (.+)$", text, flags=re.M)
    assert len(cmds) == 2
    assert "pip install" in cmds[0] and "tfcheck" in cmds[0]
    assert "pytest" in cmds[1]
    ci = (ROOT / ".ci" / "run").read_text()
    assert "sed -n 1p" in ci and "sed -n 2p" in ci
    assert not re.search(r"issue \d", ci, flags=re.I)  # its comments say what it does, the log what it was


def test_two_test_tiers_and_ci_runs_both():
    """The default run leaves out the tests marked slow (pyproject's addopts), the marker is
    registered, and .ci/run also runs the slow tier and fails on "no tests collected" (exit 5)."""
    import tomllib
    ini = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
    assert "-m 'not slow'" in ini["addopts"]
    assert any(m.startswith("slow:") for m in ini["markers"])
    ci = (ROOT / ".ci" / "run").read_text()
    assert "pytest -q -m slow" in ci and '"$rc" -eq 5' in ci


def test_atomic_write_has_usual_permissions(tmp_path):
    import os
    p = tmp_path / "r.json"
    atomic_write_json(p, {"a": 1})
    mask = os.umask(0)
    os.umask(mask)
    assert (p.stat().st_mode & 0o777) == (0o666 & ~mask)


@pytest.mark.slow
def test_version_help_and_debug_after_the_subcommand():
    from ocp import __version__
    r = _cli("--version")
    assert r.returncode == 0 and r.stdout.strip() == f"tfcheck {__version__}"
    for cmd in ("validate", "cases", "run", "demo", "report", "bench", "sweep", "check"):
        h = _cli(cmd, "--help")
        text = " ".join(h.stdout.split())
        assert h.returncode == 0 and "--debug" in text, cmd
        if cmd in ("validate", "run", "report", "check"):
            assert "or the name of a shipped case" in text, cmd  # what CASE is
        if cmd in ("run", "demo", "report", "sweep"):
            assert "output folder (created if missing" in text, cmd  # what --out is
    assert "(default: indirect,direct)" in " ".join(_cli("run", "--help").stdout.split())
    assert "(default: 1)" in _cli("sweep", "--help").stdout
    for args in (("--debug", "validate", "flat"), ("validate", "flat", "--debug")):
        assert _cli(*args).returncode == 0


@pytest.mark.slow
def test_one_engine_run_summary_on_stdout(tmp_path):
    """One engine: exit 0 and verdict null; the summary and the paths written on stdout."""
    r = _cli("run", "flat", "--engines", "indirect", "--out", str(tmp_path / "o"))
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("flat: 1 extremal(s) no verdict (one engine)")
    assert f"result: {tmp_path / 'o' / 'result.json'}" in r.stdout
    assert f"report: {tmp_path / 'o' / 'report.md'}" in r.stdout and (tmp_path / "o" / "report.md").exists()
    res = json.loads((tmp_path / "o" / "result.json").read_text())
    assert res["verdict"] is None and res["status"] == 0 and res["success"]


def test_overlapping_phases_share_the_line_and_say_so(monkeypatch):
    """Both engines at once: the terminal shows them on one line while both run, then each one's
    time, the indirect engine's as run beside the direct one, the direct engine's with the
    seconds of it that the indirect engine shared (a fake clock: 0.5 s shared of 2.0)."""
    import io
    import time

    from compare.cli import TerminalProgress
    clock = iter([0.0, 0.0, 0.5, 2.0, 2.0, 2.1])
    monkeypatch.setattr(time, "monotonic", lambda: next(clock))

    class Terminal(io.StringIO):
        def isatty(self):
            return True
    tty = Terminal()
    show = TerminalProgress(tty)
    for call in [("indirect", None), ("direct", None), ("indirect", 0.5), ("direct", 2.0), ("judge", None),
                 ("judge", 0.1)]:
        show(*call)
    assert tty.getvalue().split("\n") == [
        "  indirect engine ...\r  indirect engine + direct engine ...\r  indirect engine: 0.50 s (beside the direct engine)",
        "  direct engine ...\r  direct engine: 2.00 s (0.50 s of it beside the indirect engine)",
        "  judging ...\r  judging: 0.10 s", ""]


def test_run_progress_names_each_phase_and_its_time_on_a_terminal_only(tmp_path):
    """run_case tells its progress callback each phase that runs, at its start (None) and end (its
    seconds, the same as result["timings"]); the CLI's TerminalProgress writes them only to a
    terminal and stays silent on a pipe."""
    import io

    from compare.cli import TerminalProgress
    from compare.run import run_case
    from ocp.case import load_case
    calls = []
    result = run_case(load_case("flat"), engine_options={"engines": ["indirect"]}, out_dir=tmp_path, report_options=None,
                      progress=lambda phase, seconds: calls.append((phase, seconds)))
    assert [c[0] for c in calls] == ["indirect", "indirect", "json", "json"]
    assert calls[0][1] is None and calls[1][1] == result["timings"]["indirect"] and calls[3][1] > 0

    class Terminal(io.StringIO):
        def isatty(self):
            return True
    tty, pipe = Terminal(), io.StringIO()
    for stream in (tty, pipe):
        show = TerminalProgress(stream)
        for phase, seconds in calls:
            show(phase, seconds)
    assert pipe.getvalue() == ""
    lines = tty.getvalue().split("\n")
    assert lines[0].startswith("  indirect engine ...\r  indirect engine: ") and lines[0].endswith(" s")
    assert lines[1].startswith("  result.json ...\r  result.json: ") and lines[2] == ""
