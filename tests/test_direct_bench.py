"""The benchmark harness runs and writes its files (no wall-clock thresholds here: timings are
reported, not asserted)."""
import json

import pytest

from compare.bench.direct import bench_case, opti_naive_solve, run_bench
from ocp.provenance import FORMAT_VERSION


def test_naive_baseline_solves_the_same_problem():
    from ocp.direct import DirectProblem
    c = bench_case()
    J, iters, status = opti_naive_solve(c, 20)
    s = DirectProblem(c, intervals=20).solve()
    assert status == "Solve_Succeeded" and iters > 0
    assert abs(J - s.J) < 1e-8 * s.J  # same transcription, same minimum from the same start


@pytest.mark.slow  # the bench's quick run
def test_run_bench_quick_writes_sorted_json_and_markdown(tmp_path):
    out = run_bench(tmp_path, quick=True)
    text = (tmp_path / "bench-direct.json").read_text()
    data = json.loads(text)
    assert text == json.dumps(data, sort_keys=True, indent=1) + "\n"
    assert data["results"] == json.loads(json.dumps(out["results"]))
    r = data["results"]
    assert {"one_solve", "warm_resolve", "defect", "solve_direct", "scaling_N", "scaling_lattice"} <= set(r)
    sd = r["solve_direct"]
    assert sd["minima_J"] and sd["minima_J"] == sd["baseline"]["minima_J"]  # threads change nothing, bitwise
    assert r["defect"]["max_abs_difference_from_baseline"] <= 1e-13 * r["defect"]["defect_max"]  # the same RK4
    assert r["defect"]["max_abs_difference_mx"] == 0.0  # compiled or not, the same numbers
    assert set(r["one_solve"]["split"]["callback_ms"]) == {"f", "g", "grad_f", "jac_g", "hess_l"}
    assert r["one_solve"]["status"] == "Solve_Succeeded" and r["warm_resolve"]["iterations"] <= 3
    assert all("baseline_median_s" in row for row in r["scaling_lattice"])
    assert data["schema_version"] == FORMAT_VERSION and data["provenance"]["machine"]["cpus"]
    sp = r["one_solve"]["split"]  # medians over the repeats of IPOPT's time per iteration and its parts
    assert 0 < sp["functions_ms_per_iteration"] < sp["ms_per_iteration"]
    assert 0 < sp["linear_algebra_ms_per_iteration"] < sp["ms_per_iteration"]
    assert 0 < sp["limit_ms_per_iteration"] < sp["ms_per_iteration"]
    md = (tmp_path / "bench-direct.md").read_text()
    assert "| one solve N=100" in md and "a posteriori defect" in md and "| solve_direct(two-hills)" in md
    assert "baseline" in md and "limit from the operation count" in md
