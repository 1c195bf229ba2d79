"""``tfcheck judge`` and ``compare.judge_path``: anyone's path judged against the case's optima.

The references are one run of both engines on two-hills (a module fixture, stored in a folder as
``tfcheck run`` stores it); each test's expected values are independent of the judge: the
extremals' own J, closed-form integrals, the case's start and goal.
"""
import json
import math

import numpy as np
import pytest

from ocp import load_case
from ocp.provenance import FORMAT_VERSION
from compare import cli
from compare.paths import judge as pathjudge
from compare.paths.cost import ENDPOINT_TOL, given_times_cost, retimed_cost
from compare.paths.judge import EXIT_CODES, judge_path


@pytest.fixture(scope="module")
def two_hills(tmp_path_factory):
    """(case, the run's folder, its result.json) of both engines on two-hills."""
    from compare.run import run_case
    folder = tmp_path_factory.mktemp("two-hills-run")
    case = load_case("two-hills")
    run_case(case, out_dir=folder, report_options=None)
    return case, folder, json.loads((folder / "result.json").read_text())


def _sample(path, n=50, with_t=False):
    """n of an extremal's nodes, evenly by index, first and last included: points on the path."""
    idx = np.linspace(0, len(path["x"]) - 1, n).round().astype(int)
    out = {k: np.asarray(path[k])[idx] for k in ("x", "y")}
    if with_t:
        out["t"] = np.asarray(path["t"])[idx]
    return out


def _global_index(result):
    return next(i for i, e in enumerate(result["indirect"]["extremals"]) if e["local_min"])


def test_the_global_extremal_sampled_at_50_points_without_t_is_optimal(two_hills):
    """The gap is below the re-timing's own stated error (the judge's error bar is honest), and
    the verdict is optimal."""
    case, folder, result = two_hills
    k = _global_index(result)
    ex = result["indirect"]["extremals"][k]
    res = judge_path(case, _sample(ex["path"]), run=folder)
    assert res.verdict == "optimal", res.line()
    assert res.J_given_times is None
    assert abs(res.J - ex["J"]) < res.J_error, (res.J - ex["J"], res.J_error)
    assert res.global_optimum["extremal"] == k and res.nearest_extremal["extremal"] == k
    assert res.exit_code == 0 and res.line().startswith("two-hills: OPTIMAL")


def test_a_local_minimum_s_path_is_local_and_named(two_hills):
    case, folder, result = two_hills
    exs = result["indirect"]["extremals"]
    g = _global_index(result)
    k = next(i for i, e in enumerate(exs) if e["local_min"] and i != g)
    res = judge_path(case, _sample(exs[k]["path"], with_t=True), run=folder)
    assert res.verdict == "local", res.line()
    assert res.local_minimum["extremal"] == k
    assert res.local_minimum["gap"]["relative"] == pytest.approx((exs[k]["J"] - exs[g]["J"]) / exs[g]["J"], rel=1e-12)
    assert f"local minimum extremal {k}" in res.line()
    # flown at vmax with the extremal's own times: the given times' J is the re-timed one
    assert res.J_given_times["speed"]["within"]
    assert res.J_given_times["J"] == pytest.approx(exs[k]["J"], rel=1e-6)
    assert res.exit_code == EXIT_CODES["local"] == 6


def test_a_straight_line_over_the_hill_is_suboptimal(two_hills):
    """Its cost is far above the global optimum's, and it is no minimum's."""
    case, folder, result = two_hills
    g = result["indirect"]["extremals"][_global_index(result)]
    line = {"x": np.linspace(case.start[0], case.goal[0], 30), "y": np.linspace(case.start[1], case.goal[1], 30)}
    res = judge_path(case, line, run=folder)
    assert res.verdict == "suboptimal", res.line()
    assert res.gap["relative"] == pytest.approx((res.J - g["J"]) / g["J"], rel=1e-12) and res.gap["relative"] > 0.5
    assert res.local_minimum is None and res.falls_into["method"].startswith("nearest stored minimum")
    assert res.exit_code == 7


def test_the_straight_line_costs_the_closed_form_integral_on_a_plane_and_a_sphere():
    """Closed forms of J along the segment r(s) = p + s e, 0 <= s <= L, flown at V:

    * inclined plane F = b + sx x + sy y at K: the slope along e is m = sx ex + sy ey, so the
      surface speed V is the ground speed V / sqrt(1 + m^2) (Eqs. 11-12) and dt = sqrt(1 + m^2)
      ds / V; w = (1-K) + K F is linear in s, so J = sqrt(1 + m^2) L / V ((1-K) + K F(midpoint));
    * the sphere case (flat F, K = 1, M = 2 / (1 + x^2 + y^2)): dt = ds / V and
      1 + |p + s e|^2 = (s + b)^2 + c^2 with b = p.e, c^2 = 1 + |p|^2 - b^2, so
      J = (2 / (V c)) [atan((L + b) / c) - atan(b / c)].

    And the same segment flown in the given times t = s / (0.8 V) costs J / 0.8 at mean speed 0.8 V."""
    case = load_case("plane-k0", {"K": 0.5})
    p, q = np.array(case.start), np.array(case.goal)
    L = float(np.hypot(*(q - p)))
    e = (q - p) / L
    m = 0.3 * e[0] + 0.2 * e[1]
    mid = 0.5 * (p + q)
    J_plane = math.sqrt(1 + m * m) * L / case.vmax * ((1 - case.K) + case.K * (1 + 0.3 * mid[0] + 0.2 * mid[1]))
    x, y = np.linspace(p[0], q[0], 7), np.linspace(p[1], q[1], 7)
    assert retimed_cost(case, x, y).J == pytest.approx(J_plane, rel=1e-13)

    case = load_case("sphere", {"vehicle.vmin": 0.5})
    p, q = np.array(case.start), np.array(case.goal)
    L = float(np.hypot(*(q - p)))
    e = (q - p) / L
    b = float(p @ e)
    c = math.sqrt(1 + p @ p - b * b)
    J_sphere = 2 / (case.vmax * c) * (math.atan((L + b) / c) - math.atan(b / c))
    x, y = np.linspace(p[0], q[0], 50), np.linspace(p[1], q[1], 50)
    r = retimed_cost(case, x, y)
    assert r.J == pytest.approx(J_sphere, rel=1e-13)
    timed = given_times_cost(case, r, x, y, np.hypot(x - p[0], y - p[1]) / (0.8 * case.vmax))
    assert timed["J"] == pytest.approx(J_sphere / 0.8, rel=1e-13)
    assert timed["speed"]["max"] == pytest.approx(0.8 * case.vmax, rel=1e-12) and timed["speed"]["within"]
    slow = given_times_cost(case, r, x, y, np.hypot(x - p[0], y - p[1]) / (0.4 * case.vmax))
    assert not slow["speed"]["within"] and "below vmin = 0.5" in slow["reasons"][0]


def test_a_path_that_misses_the_goal_is_infeasible(two_hills):
    case, folder, result = two_hills
    ex = result["indirect"]["extremals"][_global_index(result)]
    p = _sample(ex["path"])
    short = {k: v[:-2] for k, v in p.items()}
    miss = math.hypot(short["x"][-1] - case.goal[0], short["y"][-1] - case.goal[1]) / case.diagonal
    res = judge_path(case, short, run=folder)
    assert res.verdict == "infeasible" and res.exit_code == 8
    assert f"{miss:.3g} diagonals from the goal" in res.reasons[0]
    assert res.feasibility["goal_miss"] == pytest.approx(miss, rel=1e-12) and miss > ENDPOINT_TOL
    assert res.falls_into is None  # the engine is not started on it


def test_a_path_that_leaves_the_extent_is_infeasible(two_hills):
    case, folder, _ = two_hills
    s = np.linspace(0, 1, 30)
    out = {"x": case.start[0] + s * (case.goal[0] - case.start[0]),
           "y": case.start[1] + s * (case.goal[1] - case.start[1]) + 0.7 * np.sin(np.pi * s)}  # peaks at y = 1.175
    res = judge_path(case, out, run=folder)
    assert res.verdict == "infeasible"
    i = int(np.argmax(out["y"] > 1.0))  # the first given point beyond y = 1
    assert (f"leaves the terrain's extent at (x, y) = ({out['x'][i]:.6g}, {out['y'][i]:.6g}) (a given point): "
            f"y = {out['y'][i]:.6g} outside [0, 1]") in res.reasons[0]
    assert res.J is None


BAD_FILES = {
    "no-header.csv": ("0.1,0.5\n0.9,0.45\n", "no header"),
    "nan.csv": ("x,y\n0.1,0.5\n0.5,nan\n0.9,0.45\n", "PATH line 3, column y: not finite"),
    "one-point.csv": ("x,y\n0.1,0.5\n", "one point"),
    "decreasing-t.csv": ("t,x,y\n0,0.1,0.5\n0.6,0.5,0.4\n0.5,0.9,0.45\n", "PATH line 4, column t: decreasing"),
    "lengths.json": ('{"x": [0.1, 0.9], "y": [0.5]}', "arrays of different lengths"),
    "unknown.csv": ("x,y,z\n0.1,0.5,0\n0.9,0.45,0\n", "unknown column 'z'"),
}


@pytest.mark.parametrize("name", sorted(BAD_FILES))
def test_a_bad_path_file_is_exit_2_with_one_line(name, tmp_path, capsys, monkeypatch):
    """Found before any engine runs (the engines would raise here) and nothing is written."""
    def no_engines(*a, **k):
        raise AssertionError("an engine ran")
    monkeypatch.setattr("compare.run.run_case", no_engines)
    text, what = BAD_FILES[name]
    (tmp_path / name).write_text(text)
    out = tmp_path / "out"
    assert cli.main(["judge", "two-hills", str(tmp_path / name), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and what in err and err.startswith("tfcheck: error: "), err
    assert not out.exists()


def test_judge_from_a_run_folder_solves_nothing(two_hills, tmp_path, capsys, monkeypatch):
    """``--from``: the stored run's results, no engine (both would raise); result.json with the
    judge's fields (README, 'tfcheck judge') and the figure; the summary line on stdout; exit code 5 for a local minimum."""
    case, folder, result = two_hills
    def no_engines(*a, **k):
        raise AssertionError("an engine ran")
    monkeypatch.setattr("compare.run.run_case", no_engines)
    monkeypatch.setattr("ocp.direct.driver.solve_direct", no_engines)
    exs = result["indirect"]["extremals"]
    g = _global_index(result)
    k = next(i for i, e in enumerate(exs) if e["local_min"] and i != g)
    p = _sample(exs[k]["path"], with_t=True)
    csv = tmp_path / "planner.csv"
    csv.write_text("t,x,y\n" + "".join(f"{float(t)!r},{float(x)!r},{float(y)!r}\n" for t, x, y in zip(p["t"], p["x"], p["y"])))
    out = tmp_path / "judged"
    code = cli.main(["judge", "two-hills", str(csv), "--out", str(out), "--from", str(folder)])
    stdout = capsys.readouterr().out
    assert code == 6, stdout
    assert stdout.splitlines()[0].startswith("two-hills: LOCAL:")
    got = json.loads((out / "result.json").read_text())
    for key in ("verdict", "J", "J_given_times", "gap", "nearest_extremal", "falls_into", "reasons"):
        assert key in got
    assert got["schema_version"] == FORMAT_VERSION and got["command"] == "judge"
    assert got["J"] == pytest.approx(exs[k]["J"], rel=1e-6) and got["local_minimum"]["extremal"] == k
    assert got["falls_into"]["extremal"] == k and got["run"]["source"] == str(folder)
    assert got["figures"] == ["judge.png"] and (out / "judge.png").stat().st_size > 10000
    # the run's folder itself is not an output folder: its result.json would be overwritten
    assert cli.main(["judge", "two-hills", str(csv), "--out", str(folder), "--from", str(folder)]) == 2
    assert "not a judgement" in capsys.readouterr().err
    # a run of another case is refused
    assert cli.main(["judge", "flat", str(csv), "--out", str(tmp_path / "o2"), "--from", str(folder)]) == 2
    assert "is the run of case 'two-hills', not 'flat'" in capsys.readouterr().err


def test_the_result_json_of_a_run_is_a_path(two_hills):
    """PATH may be another run's result.json: its best direct solution is judged, and it is this
    run's global optimum."""
    case, folder, result = two_hills
    res = judge_path(case, folder / "result.json", run=folder)
    assert res.verdict == "optimal" and "direct solution 0" in res.source


def test_the_pytest_helper_s_documented_example_runs(two_hills, monkeypatch):
    """The example of compare.paths.testing's docstring, run as written (the engines' results
    taken from the fixture's run: the helper's own cache)."""
    from compare.paths import testing
    from compare.paths.runs import read_run_folder
    from ocp.case import case_hash
    case, folder, _ = two_hills
    monkeypatch.setitem(testing.RUNS, case_hash(case), read_run_folder(folder, case))
    code = testing.__doc__.split("::\n", 1)[1].split("\n\n:func:", 1)[0]
    scope = {}
    exec(compile("\n".join(line[4:] for line in code.splitlines()), "testing-example", "exec"), scope)
    scope["test_my_planner_is_within_one_percent_of_the_optimum"]()
    scope["test_the_straight_line_is_not_optimal"]()
    with pytest.raises(AssertionError, match=r"^two-hills: SUBOPTIMAL: J = .* relative above the global optimum"):
        testing.assert_near_optimal(case, {"x": [0.1, 0.9], "y": [0.5, 0.45]})


def test_tol_is_checked():
    from ocp.errors import CaseError
    for bad in ("-1", "nan", "abc"):
        with pytest.raises(CaseError, match="--tol"):
            pathjudge.check_tol(bad)


@pytest.mark.slow
def test_judge_solving_falls_into_the_minimum_the_direct_engine_finds():
    """A fresh judgement (both engines run, then the direct engine from the path): the straight
    line on two-hills falls into a minimum that is one of the extremals, at its J."""
    case = load_case("two-hills")
    res = judge_path(case, {"x": [0.1, 0.5, 0.9], "y": [0.5, 0.475, 0.45]})
    fi = res.falls_into
    assert fi["method"] == "solved" and fi["success"] and fi["extremal"] is not None
    assert res.verdict == "suboptimal"
    from compare.run import run_case
    exs = run_case(case, report_options=None)["indirect"]["extremals"]
    assert fi["J"] == pytest.approx(exs[fi["extremal"]]["J"], rel=1e-6)


@pytest.mark.slow
def test_a_csv_in_the_case_s_units_on_the_jacksboro_dem(tmp_path, capsys):
    """x, y in km and t in s (the case's units: V = 0.05 km/s): the global extremal's 50 nodes
    judged optimal, its given times' speed vmax = 0.05 km/s and their J the extremal's."""
    from compare.run import run_case
    case = load_case("jacksboro")
    folder = tmp_path / "run"
    result = run_case(case, out_dir=folder, report_options=None)
    exs = result["indirect"]["extremals"]
    g = _global_index(result)
    p = _sample(exs[g]["path"], with_t=True)
    csv = tmp_path / "jacksboro.csv"
    csv.write_text("x,y,t\n" + "".join(f"{x:.6f},{y:.6f},{t:.4f}\n" for t, x, y in zip(p["t"], p["x"], p["y"])))
    out = tmp_path / "judged"
    assert cli.main(["judge", "jacksboro", str(csv), "--out", str(out), "--from", str(folder)]) == 0
    got = json.loads((out / "result.json").read_text())
    assert got["verdict"] == "optimal", got["line"]
    assert got["J_given_times"]["speed"]["max"] == pytest.approx(0.05, rel=1e-3)
    assert got["J_given_times"]["J"] == pytest.approx(exs[g]["J"], rel=1e-4)
    assert got["J"] == pytest.approx(exs[g]["J"], rel=1e-5)


@pytest.mark.slow
def test_the_straight_line_on_the_sphere_is_suboptimal_at_its_closed_form_cost():
    """Against the sphere's own optimum, the great circle J* = 2 atan(|p - q| / |1 + conj(p) q|)
    (compare.judging.oracles.sphere_distance); the segment's cost is the closed form derived in
    test_the_straight_line_costs_the_closed_form_integral_on_a_plane_and_a_sphere."""
    from compare.judging.oracles import sphere_distance
    case = load_case("sphere")
    p, q = np.array(case.start), np.array(case.goal)
    L = float(np.hypot(*(q - p)))
    b = float(p @ (q - p)) / L
    c = math.sqrt(1 + p @ p - b * b)
    J_line = 2 / c * (math.atan((L + b) / c) - math.atan(b / c))
    res = judge_path(case, {"x": [p[0], q[0]], "y": [p[1], q[1]]})
    assert res.verdict == "suboptimal", res.line()
    assert res.J == pytest.approx(J_line, rel=1e-13)
    J_star = sphere_distance(p, q)
    assert res.global_optimum["J"] == pytest.approx(J_star, rel=1e-10)
    assert res.gap["relative"] == pytest.approx(J_line / J_star - 1, rel=1e-8)


def test_the_referee_s_value_is_reported_with_its_error_bar(two_hills):
    """A run with a referee section: the path's gap to the referee's J, and its error bar
    error_estimate |J|, as the run states them (a section as ``tfcheck run --referee`` writes it)."""
    import dataclasses
    from compare.paths.runs import read_run_folder
    case, folder, result = two_hills
    run = read_run_folder(folder, case)
    J_ref = result["indirect"]["extremals"][_global_index(result)]["J"] * (1 - 3e-6)
    run = dataclasses.replace(run, referee={"available": True, "J": J_ref, "error_estimate": 4e-6, "J_path": None,
                                            "global": "confirmed"})
    line = {"x": [0.1, 0.9], "y": [0.5, 0.45]}
    res = judge_path(case, line, run=run)
    assert res.referee["J"] == J_ref and res.referee["J_error"] == pytest.approx(4e-6 * J_ref, rel=1e-15)
    assert res.referee["gap"]["absolute"] == pytest.approx(res.J - J_ref, rel=1e-15)
    assert res.referee["gap"]["relative"] == pytest.approx((res.J - J_ref) / J_ref, rel=1e-15)


def test_no_global_candidate_is_no_verdict_exit_3(two_hills):
    """When every extremal has a conjugate point the engines name no global candidate: the judge
    says so (a run whose comparison has none, as judge() writes it) and gives no verdict."""
    import dataclasses
    from compare.paths.runs import read_run_folder
    case, folder, _ = two_hills
    run = read_run_folder(folder, case)
    run = dataclasses.replace(run, comparison={**run.comparison, "global_candidate": {"extremal": None, "J": None}})
    res = judge_path(case, {"x": [0.1, 0.9], "y": [0.5, 0.45]}, run=run)
    assert res.verdict is None and res.exit_code == 5
    assert res.line().startswith("two-hills: NO VERDICT: the engines found no global candidate")


def test_judge_referee_on_without_its_packages_is_bad_input(tmp_path, capsys):
    """--referee on asks for the referee's value: without agd/hfmpy that is bad input (exit 2,
    one line, nothing written); auto, the default, judges without it."""
    from compare.referee.solve import referee_available
    if referee_available()[0]:
        pytest.skip("the referee's packages are installed here")
    import compare.cli as cli
    p = tmp_path / "p.csv"
    p.write_text("x,y\n0.1,0.2\n0.8,0.7\n")
    assert cli.main(["judge", "flat", str(p), "--out", str(tmp_path / "o"), "--referee", "on"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "referee" in err[0] and not (tmp_path / "o").exists()


def test_a_path_too_sparse_for_its_curvature_is_unresolved_not_optimal(two_hills):
    """Three points of the global extremal: its spline through them costs J to within a large
    error bar of its own, so the gap to the optimum cannot be told from zero at the default
    tolerance: "unresolved" (exit 5), not "optimal" (the 50-point sample above is optimal)."""
    case, folder, result = two_hills
    k = _global_index(result)
    ex = result["indirect"]["extremals"][k]
    res = judge_path(case, _sample(ex["path"], n=3), run=folder)
    assert res.verdict == "unresolved" and res.exit_code == 5, res.line()
    assert res.J_error > pathjudge.DEFAULT_TOL * abs(ex["J"])
    assert "give the path more points" in " ".join(res.reasons)
