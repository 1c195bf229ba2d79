"""End to end on the real engines: `tfcheck run` writes complete results, judges, flags conjugate
points, and its exit code follows the verdict."""
import json
import subprocess
import sys

import pytest

from compare.judging.oracles import sphere_conjugate_point
from compare.engines import ENGINE_RAISED
from compare.run import run_case
from conftest import ROOT
from ocp.case import load_case
from ocp.provenance import FORMAT_VERSION

CLI = [sys.executable, "-m", "compare.cli"]


@pytest.fixture(scope="module")
def flat_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("flat")
    r = subprocess.run(CLI + ["run", "flat", "--out", str(out)], capture_output=True, text=True, cwd=ROOT)
    return r, out


@pytest.mark.slow  # a whole case end to end
def test_run_agrees_and_writes_complete_result(flat_run):
    r, out = flat_run
    assert r.returncode == 0, r.stderr
    res = json.loads((out / "result.json").read_text())
    assert res["schema_version"] == FORMAT_VERSION and res["verdict"] == "agree" and res["reasons"] == []
    assert set(res["provenance"]["versions"]) == {"casadi", "numpy", "scipy", "matplotlib"}
    assert res["case"]["name"] == "flat" and res["tolerances"]["J_rel"] == 1e-6
    (ex,) = res["indirect"]["extremals"]
    (sol,) = [s for s in res["direct"]["solutions"] if s["success"]]
    # both against the closed form J = (1-K+K F)|d|/V = (0.5 + 0.6) * sqrt(0.74)
    assert ex["J"] == pytest.approx(1.1 * 0.74 ** 0.5, rel=1e-12)
    assert sol["J"] == pytest.approx(1.1 * 0.74 ** 0.5, rel=1e-9)
    for f in ("report.md", "paths.png"):
        assert (out / f).stat().st_size > 0
    assert "Verdict: **agree**" in (out / "report.md").read_text()


# plane-k0's plane without its closed form (a spline), turned so that the path runs up the
# lattice column x = 0.5
PLANE_ON_A_LATTICE_COLUMN = {"terrain.exact": False, "terrain.slope_x": 0.0, "start": [0.5, 0.1],
                             "goal": [0.5, 0.9]}


@pytest.mark.slow  # a whole case end to end
def test_run_on_a_lattice_column_of_a_gridded_plane():
    """A gridded (spline) plane flown along the lattice column x = 0.5: every collocation point
    of the straight-line start sits on a knot line, where CasADi 3.8.2 aborts a run that reaches
    its degree-0 B-spline at a knot by AD of the terrain gradient in IPOPT's Hessian (the engine
    evaluates the cell table, ocp.terrain.Surface.cell_table). Run in a child
    process, so that a regression reports instead of killing the test session. Both engines agree on the closed form of a
    plane at K = 0: J = tf = sqrt(dy^2 + (F_y dy)^2) / V."""
    code = f"""if 1:
        import json
        from compare.run import run_case
        from ocp.case import load_case
        case = load_case("plane-k0", {PLANE_ON_A_LATTICE_COLUMN!r})
        assert case.F.kind == "spline" and 0.5 in set(case.F.tx)
        r = run_case(case, report_options=None)
        print(json.dumps({{"verdict": r["verdict"], "indirect": [e["J"] for e in r["indirect"]["extremals"]],
                          "direct": [s["J"] for s in r["direct"]["solutions"] if s["success"]]}}))
    """
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, (r.returncode, r.stderr[-2000:])
    res = json.loads(r.stdout.strip().splitlines()[-1])
    exact = (0.8 ** 2 + (0.2 * 0.8) ** 2) ** 0.5
    assert res["indirect"] == [pytest.approx(exact, rel=1e-9)]
    assert res["direct"][0] == pytest.approx(exact, rel=1e-9) and res["verdict"] == "agree"


@pytest.mark.slow  # a whole case end to end
def test_a_zero_tolerance_is_unresolvable_so_the_run_is_inconclusive(tmp_path):
    """A zero path tolerance cannot hold: the engines' paths are different discretisations (the
    direct one a collocation polynomial, the indirect one an integrator's nodes), so their
    distance is never exactly zero, and no mesh's own error estimate is zero either: the
    difference is unresolved, the global verdict inconclusive, exit code 5 (not a disagreement)."""
    r = subprocess.run(CLI + ["run", "flat", "--out", str(tmp_path), "--tol", "path=0", "--no-report"],
                       capture_output=True, text=True, cwd=ROOT)
    res = json.loads((tmp_path / "result.json").read_text())
    assert res["comparison"]["pairs"][0]["differences"]["path"] > 0.0
    assert r.returncode == 5, r.stderr
    assert res["verdict"] == "inconclusive" and res["verdicts"]["global"]["verdict"] == "inconclusive"
    assert "is unresolved: path = " in res["reasons"][0] and "own estimate of its error" in res["reasons"][0]
    assert not (tmp_path / "report.md").exists()


@pytest.mark.slow  # a whole case end to end
def test_the_printed_heading_rate_law_disagrees_with_exit_3(tmp_path):
    """Run with Eq. (25) as printed, the indirect engine's extremals are not those of the problem
    (README Findings: its best path costs J = 1.1208 against the exact law's 1.0570): the direct
    engine's best solution is not its global candidate, the verdict "disagree", exit code 3."""
    r = subprocess.run(CLI + ["run", "two-hills", "--out", str(tmp_path), "--heading-rate", "paper", "--no-report"],
                       capture_output=True, text=True, cwd=ROOT)
    res = json.loads((tmp_path / "result.json").read_text())
    assert r.returncode == 3, r.stderr
    assert res["verdict"] == "disagree" and res["verdicts"]["global"]["verdict"] == "disagree"
    assert res["comparison"]["global_candidate"]["direct_best_J"] == pytest.approx(1.057050, rel=1e-6)
    assert "is not the global candidate" in res["reasons"][0]


def test_internal_error_is_exit_1_one_line(monkeypatch, capsys):
    import compare.cli as cli
    import compare.run as run

    def boom(*a, **k):
        raise RuntimeError("simulated bug")
    monkeypatch.setattr(run, "run_case", boom)
    assert cli.main(["run", "flat", "--out", "/nonexistent/never"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "internal error: RuntimeError: simulated bug" in err[0]


@pytest.mark.slow  # a whole case end to end
def test_engine_failure_is_a_result_not_a_crash(monkeypatch):
    import indirect.engine as ie

    def broken(*a, **k):
        raise RuntimeError("integrator exploded")
    monkeypatch.setattr(ie, "solve_indirect", broken)
    res = run_case(load_case("flat"), out_dir=None)
    assert res["indirect"]["status"] == ENGINE_RAISED and "integrator exploded" in res["indirect"]["message"]
    assert res["verdict"] == "inconclusive" and res["verdicts"]["global"]["verdict"] == "inconclusive"
    assert res["reasons"] == ["the indirect engine raised RuntimeError: integrator exploded"]


@pytest.mark.slow  # a whole case end to end
def test_sphere_conjugate_points_flagged_and_direct_leaves_them():
    """On the stereographic sphere every extremal from p that passes the antipode -p/|p|^2 has its
    conjugate point there; started on such an extremal the direct engine leaves it for the short
    great-circle arc."""
    case = load_case("sphere")
    res = run_case(case, out_dir=None)
    assert res["verdict"] == "agree", res["reasons"]
    anti = sphere_conjugate_point(case.start)
    flags = res["comparison"]["flags"]["conjugate_point"]
    assert flags, "no conjugate point flagged"
    for c in flags:
        assert c["x"] == pytest.approx(anti["x"], abs=1e-6) and c["y"] == pytest.approx(anti["y"], abs=1e-6)
        assert c["direct_leaves_for_cheaper"] is True
    gc = res["comparison"]["global_candidate"]
    assert gc["extremal"] == 0 and gc["direct_best_is_it"]
