"""The global referee (compare/referee/solve.py): fast marching on the problem's metric, against
closed forms, the indirect engine's global candidate, its own convergence order, and each of its
verdicts made to happen. Tests that run the eikonal solver use the ``hfm`` fixture (skipped
without agd/hfmpy unless TFCHECK_REQUIRE_REFEREE=1); the default tier uses coarse grids.

Measured here (Rander2, order 2, factoring over the domain; grid = fine points per axis):
two-hills 201: J 1.4e-5 from the candidate, estimate 9.7e-5, geodesic 1.1e-4 diagonals from
extremal 0; 401: 1.9e-6, 2.1e-5, 9.0e-5. two-hills-wind 201: 1.8e-5, 1.3e-4, 7.3e-5. sphere 201:
6.1e-5, estimate 5.7e-4. flat, plane-k0, zermelo-constant: exact to 2e-13 (constant metrics).
"""
import math

import numpy as np
import pytest

from compare.judging import oracles
from compare.referee import metric as rm
from compare.cli import main
from compare.judging.match import path_distance
from compare.referee import gci
from compare.referee.solve import DEFAULT_GRID, check_grid, solve_referee
from compare.referee.verdict import GLOBAL_STATES, judge_referee
from compare.run import run_case
from compare.tolerances import DEFAULT
from ocp import model
from ocp.case import load_case
from ocp.errors import CaseError
from referee_helpers import hfm  # noqa: F401 -- the fixture

SECTION_FIELDS = {"success", "status", "message", "J", "J_grids", "convergence", "error_bar", "J_path",
                  "J_path_grids", "grid", "grids", "global", "extremal", "seeded", "path", "timings"}
CONSTANT_METRIC_REL = 1e-12  # a constant metric: the semi-Lagrangian scheme is exact (measured
# <= 2.1e-13 at 201^2, rounding accumulated over the march)
PATH_MATCH = 5e-4  # geodesic vs the global candidate's path / diagonal at 201^2 (measured
# 1.1e-4 on two-hills, 7.3e-5 with wind: the ODE backtracking's first-order flow)




def band(ref):
    """The referee's error bar as the judge uses it (absolute): the GCI times J."""
    return ref["error_bar"] * abs(ref["J"])


# ----------------------------------------------------------------------- geometry, no agd needed
def test_model_velocities_lie_on_the_referee_ellipse():
    """The referee solves the engines' problem: every ground velocity of ocp.model.velocity
    (Eqs. 11-12, winds of Eq. 15) satisfies (v - W)^T (I + grad F grad F^T) (v - W) = V^2."""
    rng = np.random.default_rng(12)
    for _ in range(200):
        Fx, Fy, chi = rng.normal(0, 1.5), rng.normal(0, 1.5), rng.uniform(-math.pi, math.pi)
        V, u, v = rng.uniform(0.5, 2.0), rng.normal(0, 0.2), rng.normal(0, 0.2)
        xd, yd = (float(c) for c in model.velocity(Fx, Fy, chi, V, u, v))
        a = np.array([xd - u, yd - v])
        A = np.eye(2) + np.outer([Fx, Fy], [Fx, Fy])
        assert a @ A @ a == pytest.approx(V ** 2, rel=1e-13)


def test_headings_invert_the_model_velocity():
    """chi from a ground direction (compare.referee.metric.headings) flies that direction by ocp.model."""
    case = load_case("two-hills-wind")
    rng = np.random.default_rng(3)
    for _ in range(20):
        x0, y0 = rng.uniform(0.2, 0.8, 2)
        th = rng.uniform(-math.pi, math.pi)
        x, y = np.array([x0, x0 + 1e-3 * math.cos(th)]), np.array([y0, y0 + 1e-3 * math.sin(th)])
        chi = rm.headings(case, x, y)[0]
        jet = case.F.jet(x0, y0)
        xd, yd = (float(c) for c in model.velocity(jet[1], jet[2], chi, case.vmax, 0.1, 0.0))
        assert math.atan2(yd, xd) == pytest.approx(th, abs=1e-12)


@pytest.mark.parametrize("name", ["flat", "zermelo-constant"])
def test_path_cost_of_the_straight_line_is_the_closed_form(name):
    """Eq. (3)'s step time integrated along the straight segment = the closed form (flat:
    w |d| / V; Zermelo, constant current: |d - w T| = V T)."""
    case = load_case(name)
    x, y = np.linspace(case.start[0], case.goal[0], 7), np.linspace(case.start[1], case.goal[1], 7)
    J, tf = rm.path_cost(case, x, y)
    assert J == pytest.approx(oracles.for_case(case)["J"], rel=1e-14)


def test_aligned_grids_put_start_and_goal_on_nodes_and_halve_the_steps():
    case = load_case("two-hills")
    c, m, f = rm.aligned_grids(case, 201)
    for g in (c, m, f):
        assert (g.xs[g.start_index[0]], g.ys[g.start_index[1]]) == pytest.approx(case.start, abs=1e-15)
        assert (g.xs[g.goal_index[0]], g.ys[g.goal_index[1]]) == pytest.approx(case.goal, abs=1e-15)
        assert g.xs[0] >= 0.0 and g.xs[-1] <= 1.0 and g.ys[0] >= 0.0 and g.ys[-1] <= 1.0
    assert (c.hx / m.hx, c.hy / m.hy, m.hx / f.hx, m.hy / f.hy) == pytest.approx((2.0,) * 4, rel=1e-14)
    assert f.dims[0] in (200, 201, 202) and f.hy <= f.hx * (1 + 1e-12)  # no step above the nominal one


def test_grid_option_is_checked_before_anything_runs(monkeypatch):
    with pytest.raises(CaseError, match="--referee-grid"):
        check_grid(40)
    import compare.referee.solve as R
    monkeypatch.setattr(R, "available_memory", lambda: 1e8)
    with pytest.raises(CaseError, match="needs about .* GB of memory, more than"):
        check_grid(DEFAULT_GRID)


def test_cli_refuses_referee_without_its_packages(monkeypatch, tmp_path, capsys):
    """Without agd/hfmpy: exit 2, one line saying how to install, before anything runs (the
    output folder is not even made)."""
    import compare.referee.solve as R
    monkeypatch.setattr(R, "referee_available", lambda: (False, "missing"))
    out = tmp_path / "out"
    assert main(["run", "flat", "--out", str(out), "--referee"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--referee" in err[0] and 'pip install "tfcheck[referee]"' in err[0]
    assert not out.exists()
    with pytest.raises(CaseError, match="--referee"):
        run_case(load_case("flat"), referee_options={})


def test_cli_refuses_a_grid_memory_cannot_hold(monkeypatch, tmp_path, capsys):
    import compare.referee.solve as R
    monkeypatch.setattr(R, "referee_available", lambda: (True, ""))
    monkeypatch.setattr(R, "available_memory", lambda: 1e8)
    out = tmp_path / "out"
    assert main(["run", "flat", "--out", str(out), "--referee-grid", "2001"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--referee-grid: 2001 points per axis needs about" in err[0]
    assert not out.exists()


# ----------------------------------------------------------------------- with the eikonal solver
def test_zermelo_randers_is_agds_from_zermelo(hfm):
    from agd import Metrics
    rng = np.random.default_rng(5)
    L = rng.normal(size=(2, 2, 50))
    m = np.einsum("ik...,jk...->ij...", L, L) + 0.5 * np.eye(2)[:, :, None]
    W = rng.normal(size=(2, 50))
    W *= 0.9 / np.sqrt(np.einsum("i...,ij...,j...->...", W, m, W))  # W^T m W = 0.81 < 1
    z = Metrics.Rander.from_Zermelo(m, W)
    M, om = rm.zermelo_randers(m, W)
    assert np.max(np.abs(M - z.m)) <= 1e-12 * np.max(np.abs(z.m))
    assert np.max(np.abs(om - z.w)) <= 1e-12 * np.max(np.abs(z.w))


@pytest.mark.parametrize("name, changes", [
    ("flat", {}), ("flat", {"K": 0.0}), ("flat", {"K": 1.0, "vehicle.vmax": 2.5}),
    ("plane-k0", {}), ("zermelo-constant", {}), ("zermelo-constant", {"vehicle.vmax": 0.5})])
def test_constant_metrics_are_exact(hfm, name, changes):
    """flat (Riemannian, isotropic: J = ((1-K) + K F) |d| / V for any K and V), plane-k0 (constant
    anisotropic) and Zermelo with a constant current (Randers): the metric is constant, the
    fast-marching value is the closed form the engines are tested against."""
    case = load_case(name, changes)
    r = solve_referee(case, 41)
    exact = oracles.for_case(case)["J"]
    assert r.success and r.status == 0
    assert all(abs(v - exact) <= CONSTANT_METRIC_REL * exact for v in r.J_grids)  # every grid
    assert r.convergence["exact"] and r.convergence["asymptotic"] and r.error_bar <= CONSTANT_METRIC_REL
    assert exact <= r.J_path <= exact * (1 + 1e-3)  # the backtracked geodesic flown: a real path
    assert r.path["x"][0] == case.start[0] and r.path["y"][-1] == case.goal[1]


def test_sphere_three_grid_order_and_error_bar_against_the_great_circle(hfm):
    """M = 2/(1+x^2+y^2), K = 1: J is the great-circle distance of the stereographic images. The
    three grids' observed order is the scheme's 2 (measured 2.22 at 51/101/201), the exact value
    lies within the GCI bar of the fine value (actual error 4.7e-4, bar 5.7e-4) and the actual
    errors (1.0e-2, 2.2e-3, 4.7e-4) fall at the observed order (2.19 between the finer two)."""
    case = load_case("sphere")
    r = solve_referee(case, 201)
    exact = oracles.sphere_distance(case.start, case.goal)
    assert r.convergence["asymptotic"] and abs(r.convergence["order"] - 2) <= 0.3
    assert abs(r.J - exact) <= r.error_bar * exact
    err = [abs(v - exact) for v in r.J_grids]
    assert abs(math.log2(err[1] / err[2]) - r.convergence["order"]) <= 0.3  # the true errors, at that order
    assert r.J_path >= exact * (1 - 1e-12) and r.J_path_grids[-1] <= r.J_path_grids[0]  # flown: falls to J


@pytest.mark.parametrize("name", ["two-hills", "two-hills-wind"])
def test_two_hills_confirmed_against_the_global_candidate(hfm, name):
    """The referee's J within its error estimate of the indirect engine's global candidate, its
    geodesic within PATH_MATCH diagonals of that extremal's path: "confirmed"."""
    case = load_case(name)
    res = run_case(case, engine_options={"engines": ["indirect"]}, referee_options={"grid": 201}, report_options=None)
    ref, ex = res["referee"], res["indirect"]["extremals"]
    assert set(ref) == SECTION_FIELDS
    assert ref["global"] == "confirmed" and ref["extremal"] == 0
    assert abs(ref["J"] - ex[0]["J"]) <= band(ref)
    assert path_distance(ref["path"], ex[0]["path"]) / case.diagonal <= PATH_MATCH
    assert ref["J_path"] >= ex[0]["J"] * (1 - DEFAULT.J_rel)  # an upper bound, to the candidate's accuracy
    assert ref["grid"][0] == 201 and ref["grid"] == ref["grids"][-1] and res["verdict"] is None and not res["reasons"]
    assert ref["seeded"] is False and not res["indirect"]["options"].get("seed_headings")  # independent


def test_seeded_scan_finds_what_a_sparse_scan_steps_over(hfm):
    """With 6 scan headings (first approaches) on two-hills-threat the plain scan finds 4
    extremals; the referee's geodesic heading (+-0.02 rad) joins the scan and 6 are found, the
    global candidate among them either way (README, The global referee)."""
    from indirect.engine import solve_indirect
    case = load_case("two-hills-threat")
    seeds = solve_referee(case, 201).seed_headings()
    opts = dict(n_scan=6, approaches=1, fan=False, paper_delta=False, bisection=False, conjugate=False)
    plain = solve_indirect(case, **opts)
    seeded = solve_indirect(case, seed_headings=seeds, **opts)
    assert all(np.isclose(seeded.search.scan["chi0"], c, rtol=0, atol=1e-15).any() for c in seeds)
    assert (len(plain.extremals), len(seeded.extremals)) == (4, 6)
    assert seeded.extremals[0].J == pytest.approx(plain.extremals[0].J, rel=1e-12)


def test_cli_run_with_the_referee_on_a_closed_form(hfm, tmp_path, capsys):
    """tfcheck run flat --engines indirect --referee-grid 41: exit 0, the state in the summary, the
    figure and the referee section written."""
    import json
    out = tmp_path / "run"
    assert main(["run", "flat", "--engines", "indirect", "--referee-grid", "41", "--out", str(out)]) == 0
    assert "global confirmed" in capsys.readouterr().out
    res = json.loads((out / "result.json").read_text())
    assert set(res["referee"]) == SECTION_FIELDS and res["referee"]["grid"] == [41, 41]
    assert (out / "referee.png").is_file()


def test_three_grid_order_on_two_hills(hfm):
    """Roache's three-grid study on two-hills: the observed order is the scheme's 2 at 201 and 401
    points (measured 2.19 and 2.20), in the asymptotic range, and the bar shrinks with the grid
    (by 3.4: the 201-point grids have 241 points in y, the start-goal offset rounding up the steps);
    the GCI formulas against a synthetic sequence f = 1 + C h^2 exactly."""
    case = load_case("two-hills")
    r1, r2 = (solve_referee(case, n) for n in (201, 401))
    for r in (r1, r2):
        assert r.convergence["asymptotic"] and 1.8 <= r.convergence["order"] <= 2.5
    assert 1.5 <= math.log2(r1.error_bar / r2.error_bar) <= 2.6
    c = gci.grid_convergence([1 + 0.3 * 16e-4, 1 + 0.3 * 4e-4, 1 + 0.3 * 1e-4])  # h = 0.04, 0.02, 0.01
    assert c["order"] == pytest.approx(2.0, abs=1e-9) and c["extrapolated"] == pytest.approx(1.0, abs=1e-12)
    assert c["bar"] == pytest.approx(1.25 * 0.3 * 3e-4 / 3 / (1 + 0.3e-4), rel=1e-9)


def test_the_rounding_floor_grows_with_the_grid():
    """plane-k0's constant metric is marched exactly up to rounding, which accumulates along the
    march: its values on 221/441/881 points (measured) differ by 3e-14 and 1.3e-12 relative, above
    the 1e-12 floor of small grids, inside the 881-point grid's floor (5e-15 per point): exact,
    not an order of -5.4."""
    values = [0.9143850392489974, 0.9143850392477862, 0.9143850392477584]
    assert gci.grid_convergence(values, points=881)["exact"]
    small = gci.grid_convergence(values, points=201)
    assert not small["exact"] and not small["asymptotic"]


def test_unresolved_on_a_terrain_rough_on_purpose(hfm):
    """Forty narrow hills (width 0.012, below the coarse grid's step 0.04 at 101 points): the three
    grids' values do not converge at order 2, so even a candidate whose J and path are the
    referee's own is not confirmed: "unresolved", with the grids' numbers and the grid it would need."""
    rng = np.random.default_rng(7)
    hills = [{"height": float(h), "x": float(x), "y": float(y), "sigma2": 1.5e-4}
             for h, x, y in zip(rng.uniform(0.2, 0.5, 40), rng.uniform(0.15, 0.85, 40), rng.uniform(0.1, 0.9, 40))]
    case = load_case("two-hills", {"terrain.exact": True, "terrain.hills": hills})
    r = solve_referee(case, 101)
    assert r.success and not r.convergence["asymptotic"] and r.error_bar is None
    ref = r.to_json()
    fake = {"extremals": [{"J": r.J, "local_min": True, "path": {"t": list(range(len(r.path["x"]))), **r.path}}]}
    reasons, warnings = judge_referee(ref, fake, DEFAULT, case.diagonal)
    assert ref["global"] == "unresolved" and not reasons and len(warnings) == 1
    assert warnings[0].startswith("referee: unresolved: ") and "would need about" in warnings[0]
    assert f"{r.J_grids[0]:.10g}" in warnings[0]


def test_the_unseeded_search_does_not_read_the_referee(hfm, monkeypatch):
    """Independence by default: the referee's output (its seed headings, its heading) is never read
    for the indirect search, which is bitwise the search without the referee; with the seed option
    the headings join the scan and referee.seeded says so."""
    import compare.referee.solve as R
    case = load_case("two-hills")
    plain = run_case(case, engine_options={"engines": ["indirect"]}, report_options=None)

    def refuse(self):
        raise AssertionError("the unseeded search read the referee's output")
    monkeypatch.setattr(R.RefereeResult, "seed_headings", refuse)
    res = run_case(case, engine_options={"engines": ["indirect"]}, referee_options={"grid": 201}, report_options=None)
    assert res["referee"]["seeded"] is False
    assert [e["J"] for e in res["indirect"]["extremals"]] == [e["J"] for e in plain["indirect"]["extremals"]]
    assert res["indirect"]["options"] == plain["indirect"]["options"]
    monkeypatch.undo()
    seeded = run_case(case, engine_options={"engines": ["indirect"]}, referee_options={"grid": 201, "seed": True},
                      report_options=None)
    assert seeded["referee"]["seeded"] is True and len(seeded["indirect"]["options"]["seed_headings"]) == 5
    assert seeded["referee"]["seed_only_extremals"] == [] and seeded["referee"]["candidate_needs_seed"] is False


def test_tie_between_mirror_image_extremals(hfm):
    """One hill on the line between start and goal: the two paths around it are mirror images
    with equal J, so the referee cannot tell which is global: "tie", naming both."""
    case = load_case("two-hills", {"goal": [0.9, 0.5], "terrain.exact": True, "fan.headings": 1,
                                   "terrain.hills": [{"height": 0.6, "x": 0.5, "y": 0.5, "sigma2": 0.02}]})
    res = run_case(case, engine_options={"engines": ["indirect"]}, referee_options={"grid": 201}, report_options=None)
    ex = [e for e in res["indirect"]["extremals"] if e["local_min"]]
    assert abs(ex[0]["J"] - ex[1]["J"]) <= 1e-9 * ex[0]["J"]
    assert res["referee"]["global"] == "tie"
    assert any("tie: extremals 0, 1" in w for w in res["warnings"])


def test_refuted_when_the_search_misses_the_global_extremal(hfm):
    """The indirect section without its global extremal (what a search that misses it returns):
    the referee finds the cheaper path beyond its error, names where it goes, and refutes."""
    case = load_case("two-hills")
    res = run_case(case, engine_options={"engines": ["indirect"]}, referee_options={"grid": 201}, report_options=None)
    missed = dict(res["indirect"], extremals=res["indirect"]["extremals"][1:])
    ref = dict(res["referee"])
    reasons, _ = judge_referee(ref, missed, DEFAULT, case.diagonal)
    assert ref["global"] == "refuted" and ref["extremal"] is None
    assert len(reasons) == 1 and "extremal 0 (J = 1.270075408" in reasons[0]
    assert f"J = {res['referee']['J']:.10g}" in reasons[0] and "passes through (x, y) = (" in reasons[0]


def test_refuted_printed_law_candidate_makes_the_verdict_disagree(hfm):
    """Eq. (25) as printed finds a best path 6% above the true minimum: the referee refutes it."""
    case = load_case("two-hills")
    res = run_case(case, engine_options={"engines": ["indirect"], "indirect": {"heading_rate": "paper"}},
                   referee_options={"grid": 201}, report_options=None)
    assert res["referee"]["global"] == "refuted" and res["verdict"] == "disagree"
    assert any(r.startswith("referee: the global candidate") for r in res["reasons"])


def test_every_state_is_one_of_five():
    ref = {"success": False, "status": -3, "message": "x"}
    reasons, warnings = judge_referee(ref, {"extremals": []}, DEFAULT, 1.0)
    assert ref["global"] == "unavailable" and ref["global"] in GLOBAL_STATES and warnings and not reasons


def test_quick_bench_writes_its_files(hfm, tmp_path):
    """tfcheck bench --engine referee --quick: both files, the pointwise baseline's fields equal
    to the grid evaluation's (the same surface), medians and spreads present."""
    import json
    assert main(["bench", "--engine", "referee", "--quick", "--out", str(tmp_path)]) == 0
    b = json.loads((tmp_path / "bench-referee.json").read_text())
    assert b["bench"] == "referee" and b["grid"] == 201 and len(b["results"]) == 2
    for r in b["results"]:
        assert r["baseline"]["max_abs_difference"] <= 1e-12
        assert r["min_s"] <= r["median_s"] <= r["max_s"] and r["floor_hfm_cpu_s"] > 0
    assert "| two-hills | " in (tmp_path / "bench-referee.md").read_text()


def test_bench_refuses_the_referee_without_its_packages(monkeypatch, tmp_path, capsys):
    import compare.referee.solve as R
    monkeypatch.setattr(R, "referee_available", lambda: (False, "missing"))
    assert main(["bench", "--engine", "referee", "--out", str(tmp_path / "b")]) == 2
    assert not (tmp_path / "b").exists() and "--referee" in capsys.readouterr().err


# ----------------------------------------------------------------------- slow tier
@pytest.mark.slow
@pytest.mark.parametrize("name", ["two-hills", "two-hills-wind", "two-hills-threat"])
def test_default_grid_on_the_two_hill_cases(hfm, name):
    """At the default grid the three grids are in the asymptotic range (observed order 2.07-2.15),
    the bar below 1e-5 and the candidate within it: "confirmed"."""
    case = load_case(name)
    res = run_case(case, engine_options={"engines": ["indirect"]}, referee_options={}, report_options=None)
    ref, ex = res["referee"], res["indirect"]["extremals"]
    assert ref["global"] == "confirmed" and ref["convergence"]["asymptotic"]
    assert ref["error_bar"] < 1e-5
    assert abs(ref["J"] - ex[0]["J"]) <= band(ref)
    assert path_distance(ref["path"], ex[0]["path"]) / case.diagonal <= PATH_MATCH


@pytest.mark.slow
def test_two_hills_k0_is_unresolved_at_the_default_grid(hfm):
    """two-hills-k0 (K = 0: the minimum-time problem) converges irregularly at 220/440/879 points:
    the value moves by 7.3e-6 then 3.4e-7, an observed order of 4.4, outside 2 +- 0.5; no bar is
    claimed, the state is "unresolved" with the numbers, not "confirmed"."""
    res = run_case(load_case("two-hills-k0"), engine_options={"engines": ["indirect"]}, referee_options={}, report_options=None)
    ref = res["referee"]
    assert ref["global"] == "unresolved" and ref["error_bar"] is None
    assert ref["convergence"]["order"] > 2.5
    assert any(w.startswith("referee: unresolved: observed order") for w in res["warnings"])


@pytest.mark.slow
def test_run_with_both_engines_and_the_referee(hfm, tmp_path):
    """End to end: the direct engine started on the geodesic converges to the global candidate;
    the report has the referee's figure and its cell in the verdicts table."""
    out = tmp_path / "run"
    assert main(["run", "two-hills", "--out", str(out), "--referee-grid", "401"]) == 0
    import json
    res = json.loads((out / "result.json").read_text())
    st = res["direct"]["referee_start"]
    assert st["success"] and res["direct"]["solutions"][st["solution_index"]]["J"] == pytest.approx(
        res["indirect"]["extremals"][0]["J"], rel=DEFAULT.J_rel)
    assert (out / "referee.png").is_file() and "Global referee" in (out / "report.md").read_text()


@pytest.mark.slow
def test_refuted_run_exits_3_and_says_what_the_geodesic_start_found(hfm, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "two-hills", "--out", str(out), "--heading-rate", "paper",
                 "--referee-grid", "201"]) == 3
    err = capsys.readouterr().out  # the run's summary and reasons go to stdout
    assert "referee: the global candidate" in err
    assert "the direct engine started on the referee's geodesic converged to J = 1.0570501" in err
    assert "it finds the cheaper minimum" in err


@pytest.mark.slow
def test_jacksboro_confirmed_at_the_default_grid(hfm):
    """The real DEM at the default grid (221, 442, 885 points on its longer axis): observed order
    2.17, inside 2 +- 0.5, bar 1.1e-5, the candidate 6.9e-7 below the fine value: "confirmed" at
    that bar (at 1761 points the order leaves the range: README, The global referee)."""
    res = run_case(load_case("jacksboro"), engine_options={"engines": ["indirect"]}, referee_options={}, report_options=None)
    ref, ex = res["referee"], res["indirect"]["extremals"]
    assert ref["global"] == "confirmed" and ref["convergence"]["asymptotic"] and ref["extremal"] == 0
    assert ref["error_bar"] < 2e-5 and abs(ref["J"] - ex[0]["J"]) <= band(ref)


@pytest.mark.slow  # a whole case with the referee
def test_the_geodesic_is_a_start_the_direct_engine_takes(hfm):
    """On sphere the backtracked geodesic has points within rounding of each other: its guess
    keeps t strictly increasing, so the direct engine's start on it runs (it raised before and
    was dropped with a warning) and the run agrees with the referee confirming it."""
    res = run_case(load_case("sphere"), referee_options={}, report_options=None)
    assert res["direct"]["referee_start"]["status"] != "raised", res["direct"]["referee_start"]
    assert not any("raised" in w for w in res["warnings"])
    assert res["verdict"] == "agree" and res["verdicts"]["referee"]["verdict"] == "confirmed"


# ----------------------------------------------------------------------- the variants
def test_brachistochrone_within_the_error_bar_of_the_cycloid(hfm):
    """Constant energy (Eq. 16) makes V a field: the metric stays isotropic on the surface, and
    the three-grid value meets Bernoulli's cycloid (compare.judging.oracles.brachistochrone_plane)
    within its own error bar."""
    case = load_case("brachistochrone")
    r = solve_referee(case, grid=201)
    J = oracles.for_case(case)["J"]
    assert r.success and r.error_bar is not None, r.message
    assert abs(r.J - J) <= r.error_bar * J, (r.J, J, r.error_bar)
    assert 0 < abs(r.J - J) / J < 1e-3  # not the plane's exact constant metric: V varies


def test_referee_unavailable_for_a_heading_dependent_cost():
    """No agd needed: the penalties are refused before any grid is built."""
    r = solve_referee(load_case("flight-path-plane"), grid=101)
    assert not r.success and r.status == -5 and r.message.startswith("unavailable, heading-dependent cost")


def test_referee_unavailable_for_hard_bounds():
    """No agd needed: a case with [constraints] is refused before any grid is built (the eikonal
    value of the unbounded problem is below the bounded optimum: flight-path-bound-plane's
    straight segment, 0.825, against J = 1.007, would 'refute' the true optimum)."""
    r = solve_referee(load_case("flight-path-bound-plane"), grid=101)
    assert not r.success and r.status == -6 and r.message.startswith("unavailable, hard bounds")
