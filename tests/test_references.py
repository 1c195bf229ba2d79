"""``tfcheck references``: the reference optima written per case, checked against closed forms."""
import csv
import json
import math

import numpy as np
import pytest

from ocp import load_case
from ocp.provenance import FORMAT_VERSION
from compare import cli
from compare.judging import oracles
from compare.paths.references import CSV_COLUMNS, REFERENCE_POINTS


def _read(out, name):
    rec = json.loads((out / f"{name}.json").read_text())
    with open(out / f"{name}.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    return rec, rows


def test_references_of_the_flat_case_are_its_closed_form(tmp_path, capsys):
    """J and tf within their stated error bars (plus rounding) of J = ((1-K) + K F) |d| / V; the path
    sampled at equal arc lengths along the straight segment; costates -L/V times its direction
    (H = 0, oracles.flat); one JSON and one CSV, versioned, with provenance."""
    out = tmp_path / "refs"
    assert cli.main(["references", "flat", "--out", str(out)]) == 0
    assert capsys.readouterr().out.splitlines() == [f"wrote {out / 'flat.json'}", f"wrote {out / 'flat.csv'}"]
    rec, rows = _read(out, "flat")
    case = load_case("flat")
    cf = oracles.flat(case.start, case.goal, case.vmax, case.K, case.terrain.params["base"])
    g = rec["global_optimum"]
    assert rec["schema_version"] == FORMAT_VERSION and rec["provenance"]["tool"] == "tfcheck"
    assert rec["run_provenance"]["tool"] == "tfcheck" and rec["closed_form"]["J"] == pytest.approx(cf["J"])
    assert abs(g["J"] - cf["J"]) <= g["J_error"] + 1e-14 * cf["J"]
    assert abs(g["tf"] - cf["tf"]) <= g["tf_error"] + 1e-14 * cf["tf"]
    assert "two independent methods" in g["error_source"]
    p = g["path"]
    d = math.dist(case.start, case.goal)
    assert len(p["s"]) == REFERENCE_POINTS
    np.testing.assert_allclose(p["s"], np.linspace(0, d, REFERENCE_POINTS), rtol=0, atol=1e-12)
    np.testing.assert_allclose(p["x"], case.start[0] + np.asarray(p["s"]) / d * (case.goal[0] - case.start[0]), atol=1e-12)
    np.testing.assert_allclose(p["t"], np.asarray(p["s"]) / case.vmax, atol=1e-12)
    lam = g["costates"]
    np.testing.assert_allclose(lam["lambda_x"], cf["lambda"][0], rtol=1e-9)
    np.testing.assert_allclose(lam["lambda_y"], cf["lambda"][1], rtol=1e-9)
    assert tuple(rows[0]) == CSV_COLUMNS and len(rows) == REFERENCE_POINTS * len(rec["minima"])
    assert float(rows[-1]["x"]) == pytest.approx(case.goal[0], abs=1e-12) and rows[0]["global"] == "1"
    assert rec["conjugate_points"] == []


@pytest.mark.slow
def test_the_sphere_s_references_hold_its_conjugate_points_at_the_antipode(tmp_path):
    """Every extremal with a conjugate point has it at the antipode -p/|p|^2 of the start
    (oracles.sphere_conjugate_point), the global optimum is the great circle's J."""
    out = tmp_path / "refs"
    assert cli.main(["references", "sphere", "--out", str(out)]) == 0
    rec, _ = _read(out, "sphere")
    case = load_case("sphere")
    anti = oracles.sphere_conjugate_point(case.start)
    assert rec["conjugate_points"]
    for c in rec["conjugate_points"]:
        assert math.hypot(c["x"] - anti["x"], c["y"] - anti["y"]) < 1e-9
    g = rec["global_optimum"]
    assert abs(g["J"] - oracles.sphere_distance(case.start, case.goal)) <= g["J_error"] + 1e-10


@pytest.mark.slow
def test_tfcheck_report_writes_the_references(tmp_path):
    from compare.batch import run_report
    run_report([load_case("flat")], tmp_path)
    rec, _ = _read(tmp_path / "references", "flat")
    assert rec["case"]["name"] == "flat" and rec["global_optimum"] is not None


def test_a_bounded_case_references_the_direct_bounded_minimum_not_a_penalty_extremal():
    """On a case with hard bounds the extremals are the exterior penalty's (J below the bounded
    optimum): the reference is the direct engine's best bounded solution, its error bar the
    difference to the continuation's J_con, and none where the global verdict does not agree."""
    from compare.paths.references import references
    path = {"t": [0.0, 0.5, 1.0], "x": [0.1, 0.5, 0.9], "y": [0.5, 0.4, 0.45], "chi": [0.1, 0.0, -0.1]}
    sol = {"J": 1.0615482449, "tf": 1.0166, "path": path, "costates": None, "bounds": {"arcs": []}}
    penalty = {"J": 1.0615474760, "tf": 1.0165, "chi0": 0.83, "local_min": True, "path": path}
    result = {"case": {"name": "b"}, "indirect": {"extremals": [penalty]}, "direct": {"solutions": [sol]},
              "comparison": {"global_candidate": {"extremal": 0, "J": 1.06154824462, "J_error": 2.8e-8, "direct_best": 0}},
              "verdicts": {"global": {"verdict": "agree"}}, "verdict": "agree", "reasons": []}
    case = load_case("two-hills-flight-path-bound")
    g = references(case, result)["global_optimum"]
    assert g["J"] == sol["J"] and g["extremal"] is None and abs(g["J_error"] - 2.8e-8) < 1e-12
    result["verdicts"]["global"]["verdict"] = "inconclusive"
    rec = references(case, result)
    assert rec["global_optimum"] is None and rec["minima"] == []
