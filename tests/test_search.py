"""The search: every extremal on cases with several (the sphere near the antipode: the exact
count and both J; two-hills at K = 0.99), bisection's count against Eq. (29), the miss target,
and the "no bracket" failure as a result."""
import math

import numpy as np
import pytest

from ocp.case import load_case
from ocp.paper import bisection_iterations
from indirect import search
from tests import oracles
from tests.indirect_helpers import SHOOTERS, SPHERE_NEAR_ANTIPODE_GOAL, make_shooter, modified_case

REL_TOL = 1e-9  # relative error on J against the great-circle distances


@pytest.mark.parametrize("shooter", SHOOTERS)
def test_sphere_both_great_circle_arcs(shooter):
    case = modified_case("sphere", goal=SPHERE_NEAR_ANTIPODE_GOAL)
    res = search.find_extremals(make_shooter(case, shooter), n_scan=120)
    d = oracles.sphere_distance(case.start, case.goal)
    assert res.success and len(res.extremals) == 2, res.message
    Js = [h.J for h in res.extremals]
    assert Js == sorted(Js)
    assert abs(Js[0] - d) < REL_TOL * d
    assert abs(Js[1] - (2 * math.pi - d)) < REL_TOL * (2 * math.pi - d)
    for h in res.extremals:
        assert abs(h.miss) < search.MISS_TOL


def test_two_hills_every_extremal():
    """K = 0.99 on two-hills: five extremals reach the goal from the 1-degree scan (measured;
    three of them carry conjugate points, see test_indirect_engine). Each sign change that is not
    a crossing is rejected with the size of its jump."""
    case = load_case("two-hills")
    sh = make_shooter(case, "kernel")
    res = search.find_extremals(sh)
    assert res.success and len(res.extremals) == 5
    np.testing.assert_allclose([h.J for h in res.extremals],
                               [1.05705013145, 1.27007540832, 1.59783740436, 1.94335136145, 2.44651450541],
                               rtol=1e-9)
    for h in res.extremals:
        assert abs(h.miss) < search.MISS_TOL
        a = h.trajectory.first_approach
        assert math.hypot(a.x - case.goal[0], a.y - case.goal[1]) < search.GOAL_TOL
    rejected = [b for b in res.brackets if not b.accepted]
    assert rejected and all("jumps" in b.reason for b in rejected)
    # a finer scan finds no more
    res2 = search.find_extremals(sh, n_scan=1440)
    assert [round(h.J, 9) for h in res2.extremals] == [round(h.J, 9) for h in res.extremals]


def test_bisection_count_against_eq29():
    """Flat terrain: the miss is -|d| sin(chi0 - chi*), nearly linear, as Eq. (29) assumes.
    Measured: 27 iterations where Eq. (29) predicts 27.8 (from |e_1| and |e_N|)."""
    case = load_case("flat")
    o = oracles.flat(case.start, case.goal, case.vmax, case.K, 1.2)
    sh = make_shooter(case, "kernel")
    r = search.bisect(sh, o["chi0"] - 0.05, o["chi0"] + 0.0123, scheme="adaptive")
    assert r.success and abs(r.miss) < search.MISS_TOL
    assert r.eq29_iterations == pytest.approx(bisection_iterations(r.errors[0], r.errors[-1]))
    assert abs(r.iterations - r.eq29_iterations) < 3.0
    assert abs(r.chi0 - o["chi0"]) < 1e-9


def test_brent_is_faster_than_bisection():
    case = load_case("two-hills")
    sh = make_shooter(case, "kernel")
    lo, hi = 0.7679448708775052, 0.837758040957278  # bracket of the cheapest extremal
    b = search.brent(sh, lo, hi)
    r = search.bisect(sh, lo, hi)
    assert b.success and r.success
    assert abs(b.miss) < search.MISS_TOL and abs(r.miss) < search.MISS_TOL
    assert b.nshots < 0.6 * r.nshots  # measured: 17 shots against 33 (Brent runs on to xtol 1e-15)
    assert abs(b.chi0 - r.chi0) < 1e-8


def test_no_bracket_is_a_result():
    """A time limit too short to reach any closest approach beyond the start: every miss is
    NaN, so the search reports 'no bracket found' and returns the scan it made."""
    case = modified_case("flat", tf_max=0.01)
    res = search.find_extremals(make_shooter(case, "kernel"), n_scan=36)
    assert not res.success and res.status == 1
    assert "no bracket found" in res.message
    assert res.scan["chi0"].size == 36 and np.all(np.isnan(res.scan["miss"]))
    r = search.bisect(make_shooter(case, "kernel"), 0.0, 1.0)
    assert not r.success and "no sign change" in r.message
