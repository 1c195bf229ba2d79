"""The public API: solve_indirect on the sphere near its antipode (two extremals, one with the
conjugate point), on two-hills (every extremal, local minima, the fan), with the printed law
Eq. (25) measured against the exact law, the JSON schema, failures as results, and the figures."""
import json
import math

import numpy as np
import pytest

from ocp.case import load_case
from ocp.io import dumps_json
from indirect.engine import solve_indirect
from compare.figures.case import plot_indirect
from compare.judging import oracles
from tests.indirect_helpers import (SHOOTERS, SHOOTERS_SLOW_REFERENCE, SPHERE_NEAR_ANTIPODE_GOAL, make_shooter,
                                   modified_case)

RESIDUAL_TOL = 1e-12  # |H| and |H_chi| along an extremal (zero by construction, Eqs. 21-22)
EL_TOL = 1e-9  # Euler-Lagrange residual (Eq. 20) of the exact law along its extremals
LOCATION_TOL = 1e-6  # conjugate point against the antipode
COSTATE_ATOL = 1e-14  # costates (|lambda| ~ 1) against their closed form: rounding only
EXTREMAL_KEYS = {"chi0", "J", "tf", "miss", "local_min", "conjugate", "path", "checks"}


@pytest.fixture(scope="module", params=SHOOTERS_SLOW_REFERENCE)
def sphere_result(request):
    case = modified_case("sphere", goal=SPHERE_NEAR_ANTIPODE_GOAL)
    res = solve_indirect(case, shooter="auto" if request.param == "kernel" else "reference", n_scan=120,
                         approaches=1)
    if request.param == "kernel" and res.shooter != "kernel":
        pytest.skip("kernel unavailable")
    return case, res


def test_sphere_extremals_and_conjugate_point(sphere_result):
    case, res = sphere_result
    assert res.success and res.status == 0
    d = oracles.sphere_distance(case.start, case.goal)
    short, long_ = res.extremals
    assert short.J == pytest.approx(d, rel=1e-9) and long_.J == pytest.approx(2 * math.pi - d, rel=1e-9)
    assert short.local_min is True and short.conjugate is None
    assert long_.local_min is False
    o = oracles.sphere_conjugate_point(case.start)
    assert math.hypot(long_.conjugate.x - o["x"], long_.conjugate.y - o["y"]) < LOCATION_TOL
    for e in res.extremals:
        c = e.checks
        assert abs(e.miss) < 1e-10
        assert c["H_max_abs"] < RESIDUAL_TOL and c["H_chi_max_abs"] < RESIDUAL_TOL
        assert c["euler_lagrange_max_abs"] < EL_TOL
        assert c["legendre_clebsch"] and c["vmax_optimal"] and c["S_sign"] == "negative"
        # no wind: S = -((1-K) + K M)/V, the printed Eq. (28) with the opposite sign
        assert c["S_plus_eq28_max_abs"] < RESIDUAL_TOL
        # Eq. (31): H_chichi = (1-K) + K M; M = 2/(1+r^2) > 0 along the path
        r2 = np.asarray(e.path["x"]) ** 2 + np.asarray(e.path["y"]) ** 2
        assert c["H_chichi_min"] == pytest.approx((2 / (1 + r2)).min(), rel=1e-9)
        assert c["bisection"]["success"] and c["bisection"]["iterations"] > 0


def test_json_schema(sphere_result):
    _, res = sphere_result
    out = json.loads(dumps_json(res.to_json()))
    assert out["heading_rate"] == "exact"
    assert [e["J"] for e in out["extremals"]] == sorted(e["J"] for e in out["extremals"])
    for e in out["extremals"]:
        assert EXTREMAL_KEYS <= set(e)
        assert set(e["path"]) == {"t", "x", "y", "chi"}
        assert len(e["path"]["t"]) == len(e["path"]["x"]) == len(e["costates"]["lambda_x"])
        assert e["conjugate"] is None or set(e["conjugate"]) == {"time", "x", "y"}
        assert {"H_max_abs", "H_chi_max_abs", "H_chichi_min", "S_min", "S_max", "S_eq28_printed_min",
                "bisection", "D"} <= set(e["checks"])
    assert out["extremals"][1]["conjugate"] is not None and out["extremals"][0]["conjugate"] is None


@pytest.fixture(scope="module")
def two_hills():
    case = load_case("two-hills")
    exact = solve_indirect(case)
    paper = solve_indirect(case, heading_rate="paper")
    return case, exact, paper


def test_two_hills_extremals_local_minima_and_fan(two_hills):
    """Measured: of the nine extremals, four are local minima (no zero of D in (0, tf)); two of
    those reach the goal only at their second closest approach."""
    case, res, _ = two_hills
    assert res.success and len(res.extremals) == 9
    assert [e.local_min for e in res.extremals] == [True, True, True, False, False, True, False, False, False]
    assert len(res.fan) == case.fan_headings and all(f["status"] == "left-terrain" for f in res.fan)
    for e in res.extremals:
        assert e.checks["euler_lagrange_max_abs"] < EL_TOL
        assert e.checks["bisection"]["success"]
        assert e.local_min == (e.conjugate is None)


def test_fan_paths_carry_cost_and_conditions(two_hills):
    """Every fan path (an Euler solution, not an extremal to the goal) carries J, tf and the
    residuals of its necessary conditions: H and H_chi vanish to rounding by construction of the
    costates (Eqs. 23-24), and the Euler-Lagrange equations (Eq. 20) hold along every solution of
    the exact law, extremal to the goal or not; with the printed Eq. (25) they do not."""
    case, ex, pa = two_hills
    for f in ex.fan:
        assert f["J"] > 0 and f["tf"] == f["t"][-1] and f["status"] == "left-terrain"
        assert f["H_max_abs"] < RESIDUAL_TOL and f["H_chi_max_abs"] < RESIDUAL_TOL
        assert f["euler_lagrange_max_abs"] < EL_TOL
        assert f["S_max"] < 0 < f["H_chichi_min"]  # V = vmax (Eq. 26) and Legendre-Clebsch (Eq. 31)
    assert max(f["euler_lagrange_max_abs"] for f in pa.fan) > 1.0


@pytest.mark.parametrize("shooter", SHOOTERS)
def test_trajectory_conditions_along_any_euler_solution(shooter):
    """Trajectory.conditions(): the costates along a non-extremal path are those of Eqs. (23)-(24)
    at each node (flat terrain, no wind: lambda = -L (cos chi, -sin chi) / V with
    L = (1-K) + K F), with H = H_chi = 0 and the Euler-Lagrange residual to rounding; the two
    shooters agree. A Trajectory made by hand has no shooter and says so."""
    from indirect.trajectory import Trajectory
    case = load_case("flat")
    tr = make_shooter(case, shooter).shoot(0.4, stop_at_closest=False)
    c = tr.conditions()
    assert c is tr.conditions()  # computed once
    L = (1 - case.K) + case.K * case.F(tr.x, tr.y)
    np.testing.assert_allclose(c["costates"]["lambda_x"], -L * np.cos(tr.chi) / case.vmax, rtol=0, atol=COSTATE_ATOL)
    np.testing.assert_allclose(c["costates"]["lambda_y"], L * np.sin(tr.chi) / case.vmax, rtol=0, atol=COSTATE_ATOL)
    assert len(c["H"]) == len(c["H_chi"]) == tr.t.size
    assert max(np.abs(c["H"]).max(), np.abs(c["H_chi"]).max(), c["euler_lagrange_max_abs"]) < RESIDUAL_TOL
    with pytest.raises(ValueError, match="not made by a shooter"):
        Trajectory(0.0, tr.t, tr.x, tr.y, tr.chi, tr.J, "closest").conditions()


@pytest.mark.parametrize("name, says", [("two-hills", None), ("zermelo-constant", "winds"),
                                        ("sphere", "separate masking M")])
def test_paper_law_says_what_it_leaves_out(name, says):
    """Eq. (25) as printed has no wind terms and is written on F alone: a run of it on a case
    with winds or a separate masking M says so in its message; the exact law's never does."""
    case = load_case(name)
    pa = solve_indirect(case, heading_rate="paper", fan=False, bisection=False, conjugate=False, n_scan=90)
    ex = solve_indirect(case, fan=False, bisection=False, conjugate=False, n_scan=90)
    assert "Eq. (25)" not in ex.message
    if says is None:
        assert "Eq. (25)" not in pa.message
    else:
        assert f"the printed Eq. (25) has no terms for this case's {says}" in pa.message


def test_paper_law_against_exact_on_two_hills(two_hills):
    """Measured: the printed Eq. (25) finds its cheapest extremal at J = 1.120837 against the exact
    law's 1.057050 (+6.03 %), at chi0 0.630 rad against 0.808, and it violates the Euler-Lagrange
    equations (Eq. 20) by up to 27.9 along it (the exact law: ~1e-11)."""
    _, ex, pa = two_hills
    assert pa.success and pa.heading_rate == "paper"
    Je, Jp = ex.extremals[0].J, pa.extremals[0].J
    assert Je == pytest.approx(1.05705013145, rel=1e-9)
    assert Jp == pytest.approx(1.12083714734, rel=1e-8)
    assert (Jp - Je) / Je == pytest.approx(0.0603, abs=5e-4)
    assert pa.extremals[0].chi0 == pytest.approx(0.6303617, abs=1e-6)
    assert pa.extremals[0].checks["euler_lagrange_max_abs"] == pytest.approx(27.906, rel=1e-3)


def test_failure_is_a_result():
    res = solve_indirect(load_case("flat"), n_scan=36, t_max=0.01)  # below any flight time: no approach
    assert not res.success and res.status == -1 and "no bracket found" in res.message
    out = json.loads(dumps_json(res.to_json()))
    assert out["extremals"] == [] and out["success"] is False
    assert len(out["scan"]["chi0"]) == 36 and all(m is None for m in out["scan"]["miss"])  # NaN -> null


def test_unknown_options_list_the_valid_ones():
    case = load_case("flat")
    with pytest.raises(ValueError, match="adaptive"):
        solve_indirect(case, integrator="rk4")
    with pytest.raises(ValueError, match="exact, paper"):
        solve_indirect(case, heading_rate="printed")
    with pytest.raises(ValueError, match="reference"):
        solve_indirect(case, shooter="fortran")


def test_figures(two_hills, tmp_path):
    case, res, _ = two_hills
    p, d = plot_indirect(case, res, tmp_path / "two-hills.png")
    for f in (p, d):
        data = f.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


def test_unknown_option_names_are_value_errors_listing_the_table():
    # solve_indirect checks its names against one table, as solve_direct does
    with pytest.raises(ValueError, match=r"unknown option 'integratr' \(did you mean 'integrator'\?\); valid options: .*n_scan"):
        solve_indirect(load_case("flat"), integratr="adaptive")


def test_an_old_option_name_is_its_new_one_with_a_one_line_warning():
    """``scheme`` and ``scan_scheme`` are the options ``integrator`` and ``scan_integrator``: the
    same extremals, and a warning that names the name that replaced the old one; both names at
    once are refused."""
    from indirect.engine import checked_options
    from indirect.options import RenamedOptionWarning
    with pytest.warns(RenamedOptionWarning) as got:
        o = checked_options({"scheme": "kutta-merson", "scan_scheme": "adaptive"})
    assert (o["integrator"], o["scan_integrator"]) == ("kutta-merson", "adaptive")
    assert "scheme" not in o and "scan_scheme" not in o
    assert sorted(str(w.message) for w in got) == [
        "solve_indirect: option 'scan_scheme' is renamed 'scan_integrator' (the old name still works)",
        "solve_indirect: option 'scheme' is renamed 'integrator' (the old name still works)"]
    case, kw = load_case("flat"), {"fan": False, "bisection": False, "conjugate": False, "n_scan": 36}
    with pytest.warns(RenamedOptionWarning):
        old = solve_indirect(case, scheme="kutta-merson", **kw)
    new = solve_indirect(case, integrator="kutta-merson", **kw)
    assert old.integrator == "kutta-merson" and old.to_json()["options"] == new.to_json()["options"]
    assert [e.J for e in old.extremals] == [e.J for e in new.extremals]  # bitwise
    with pytest.raises(ValueError, match="'scheme' and 'integrator' are one option"):
        checked_options({"scheme": "adaptive", "integrator": "adaptive"})


def test_the_result_records_the_tolerances_in_effect_a_callers_miss_tol_included():
    from indirect.engine import IndirectTolerances
    res = solve_indirect(load_case("flat"), fan=False, bisection=False, conjugate=False, n_scan=36,
                         miss_tol=1e-9)
    assert res.tolerances == IndirectTolerances(miss_tol=1e-9) and IndirectTolerances().miss_tol == 1e-10
    assert res.success and all(abs(e.miss) < 1e-9 for e in res.extremals)
    assert json.loads(dumps_json(res.to_json()))["tolerances"]["miss_tol"] == 1e-9
