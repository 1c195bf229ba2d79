"""The search: every extremal on cases with several (the sphere near the antipode: the exact
count and both J; two-hills at K = 0.99), bisection's count against Eq. (29), the miss target,
and the "no bracket" failure as a result."""
import math

import numpy as np
import pytest

from ocp.case import load_case
from ocp.paper import bisection_iterations
from indirect import roots, search
from compare.judging import oracles
from tests.indirect_helpers import SHOOTERS, SPHERE_NEAR_ANTIPODE_GOAL, make_shooter, modified_case

REL_TOL = 1e-9  # relative error on J against the great-circle distances


@pytest.mark.parametrize("shooter", SHOOTERS)
def test_sphere_both_great_circle_arcs(shooter):
    """First closest approaches only: exactly the two arcs of the great circle."""
    case = modified_case("sphere", goal=SPHERE_NEAR_ANTIPODE_GOAL)
    res = search.find_extremals(make_shooter(case, shooter), n_scan=120, approaches=1)
    d = oracles.sphere_distance(case.start, case.goal)
    assert res.success and len(res.extremals) == 2, res.message
    Js = [h.J for h in res.extremals]
    assert Js == sorted(Js)
    assert abs(Js[0] - d) < REL_TOL * d
    assert abs(Js[1] - (2 * math.pi - d)) < REL_TOL * (2 * math.pi - d)
    for h in res.extremals:
        assert abs(h.miss) < search.MISS_TOL


def test_sphere_later_approaches_are_whole_turns():
    """With three closest approaches per heading, the great circle (inside the extent) brings
    both arcs back to the goal after one and two more full turns: J = d + 2 pi n and
    2 pi - d + 2 pi n, n = 0, 1, 2, each path ending at the goal."""
    case = modified_case("sphere", goal=SPHERE_NEAR_ANTIPODE_GOAL)
    res = search.find_extremals(make_shooter(case, "kernel"), n_scan=120, approaches=3)
    d = oracles.sphere_distance(case.start, case.goal)
    expect = sorted([d + 2 * math.pi * n for n in range(3)] + [2 * math.pi - d + 2 * math.pi * n for n in range(3)])
    assert len(res.extremals) == 6
    np.testing.assert_allclose([h.J for h in res.extremals], expect, rtol=REL_TOL)
    assert [h.approach for h in res.extremals] == [0, 0, 1, 1, 2, 2]
    for h in res.extremals:
        tr = h.trajectory
        assert math.hypot(tr.x[-1] - case.goal[0], tr.y[-1] - case.goal[1]) < search.GOAL_TOL


# two-hills, K = 0.99 (measured with the kernel): J of every extremal and the closest approach
# (0: the first) at which it reaches the goal
TWO_HILLS = [(1.05705013145, 0), (1.27007540832, 0), (1.35011369986, 1), (1.59783740436, 0),
             (1.94335136145, 0), (2.06018543503, 1), (2.06375425721, 1), (2.43174121005, 1),
             (2.44651450541, 0)]


def test_two_hills_every_extremal():
    """Nine extremals reach the goal; four of them only at their second closest approach (they
    pass by the goal, turn away round a hill and come back), so a first-approach search finds
    five. The same nine from a 1-degree and a quarter-degree scan, and from a 4-degree scan
    thanks to the local refinement around jumps. Sign changes that are not crossings are
    rejected, with the size of their jump or the heading where the approach vanishes."""
    case = load_case("two-hills")
    sh = make_shooter(case, "kernel")
    res = search.find_extremals(sh)
    assert res.success
    np.testing.assert_allclose([h.J for h in res.extremals], [J for J, _ in TWO_HILLS], rtol=1e-9)
    assert [h.approach for h in res.extremals] == [k for _, k in TWO_HILLS]
    for h in res.extremals:
        assert abs(h.miss) < search.MISS_TOL
        tr = h.trajectory
        assert math.hypot(tr.x[-1] - case.goal[0], tr.y[-1] - case.goal[1]) < search.GOAL_TOL
    rejected = [b for b in res.brackets if not b.accepted]
    assert rejected and all(b.reason.startswith("not a crossing") for b in rejected)
    for n in (90, 1440):
        other = search.find_extremals(sh, n_scan=n)
        np.testing.assert_allclose([h.J for h in other.extremals], [J for J, _ in TWO_HILLS], rtol=1e-9)
    first_only = search.find_extremals(sh, approaches=1)
    np.testing.assert_allclose([h.J for h in first_only.extremals], [J for J, k in TWO_HILLS if k == 0],
                               rtol=1e-9)


def test_bisection_count_against_eq29():
    """Flat terrain: the miss is -|d| sin(chi0 - chi*), nearly linear, as Eq. (29) assumes.
    Measured: 27 iterations where Eq. (29) predicts 27.8 (from |e_1| and |e_N|)."""
    case = load_case("flat")
    o = oracles.for_case(case)
    sh = make_shooter(case, "kernel")
    r = roots.bisect(sh, o["chi0"] - 0.05, o["chi0"] + 0.0123, integrator="adaptive")
    assert r.success and abs(r.miss) < search.MISS_TOL
    assert r.eq29_iterations == pytest.approx(bisection_iterations(r.errors[0], r.errors[-1]))
    assert abs(r.iterations - r.eq29_iterations) < 3.0
    assert abs(r.chi0 - o["chi0"]) < 1e-9


def test_brent_is_faster_than_bisection():
    case = load_case("two-hills")
    sh = make_shooter(case, "kernel")
    lo, hi = 0.7679448708775052, 0.837758040957278  # bracket of the cheapest extremal
    b = roots.brent(sh, lo, hi)
    r = roots.bisect(sh, lo, hi)
    assert b.success and r.success
    assert abs(b.miss) < search.MISS_TOL and abs(r.miss) < search.MISS_TOL
    assert b.nshots < 0.6 * r.nshots  # measured: 17 shots against 33 (Brent runs on to xtol 1e-15)
    assert abs(b.chi0 - r.chi0) < 1e-8


def test_no_bracket_is_a_result():
    """A time limit too short to reach any closest approach beyond the start: every miss is
    NaN, so the search reports 'no bracket found' and returns the scan it made."""
    case = load_case("flat")  # (a case file's tf_max that short is refused: the engines' t_max is not)
    res = search.find_extremals(make_shooter(case, "kernel"), n_scan=36, t_max=0.01)
    assert not res.success and res.status == -1
    assert "no bracket found" in res.message
    assert res.scan["chi0"].size == 36 and np.all(np.isnan(res.scan["miss"]))
    r = roots.bisect(make_shooter(case, "kernel"), 0.0, 1.0, t_max=0.01)
    assert not r.success and "no sign change" in r.message
    assert "edge" not in res.message  # flat's goal is far inside its extent


@pytest.mark.parametrize("inside, found", [(1e-7, False), (1e-3, True)])
def test_goal_near_the_terrain_edge(inside, found):
    """A goal 1e-7 inside the edge of two-hills' square: paths passing it on the outer side stop
    at the edge before their closest approach, the sign changes found are jumps, not crossings,
    and the message says how far the goal is from the edge. 1e-3 inside, the extremals are found."""
    from indirect.kernel import EulerKernel
    res = search.find_extremals(EulerKernel(load_case("two-hills", {"goal": [1.0 - inside, 0.5]})))
    assert res.success is found
    if not found:
        assert res.status == -2 and f"the goal is {inside:.3g} from the terrain's edge" in res.message


def test_batched_refinement_ends_crossings_by_regula_falsi():
    """On flat terrain the miss is d sin(chi0 - chi_goal): the batched Illinois steps reach
    |miss| < FALSI_MISS in a few iterations, at the closed-form heading."""
    from indirect.kernel import EulerKernel
    from indirect.roots import FALSI_ITERATIONS, FALSI_MISS, bisect_batch
    from indirect.search import Bracket
    c = load_case("flat")
    k = EulerKernel(c)
    chi_goal = -math.atan2(c.goal[1] - c.start[1], c.goal[0] - c.start[0])
    d = math.hypot(c.goal[0] - c.start[0], c.goal[1] - c.start[1])
    lo, hi = chi_goal - 0.013, chi_goal + 0.004
    br = Bracket(lo, hi, d * math.sin(lo - chi_goal), d * math.sin(hi - chi_goal))
    (r,) = bisect_batch(k, [br], "kutta-merson", 100, None)
    assert abs(r.miss) < FALSI_MISS and r.nshots <= FALSI_ITERATIONS
    assert r.chi0 == pytest.approx(chi_goal, abs=1e-12)


@pytest.mark.parametrize("below, above", [(0.013, 0.004), (0.01, 0.4)])
def test_batched_refinement_slope_is_the_chord_of_the_misses(below, above):
    """The slope handed to the secant polish is the final bracket's chord of the misses
    themselves: on flat terrain (miss = d sin(chi0 - chi_goal)) it is d cos(0) = d to the
    bracket's O(width^2). Illinois' halved end values would give d / 2 on these brackets."""
    from indirect.kernel import EulerKernel
    from indirect.roots import bisect_batch
    from indirect.search import Bracket
    c = load_case("flat")
    chi_goal = -math.atan2(c.goal[1] - c.start[1], c.goal[0] - c.start[0])
    d = math.hypot(c.goal[0] - c.start[0], c.goal[1] - c.start[1])
    lo, hi = chi_goal - below, chi_goal + above
    (r,) = bisect_batch(EulerKernel(c), [Bracket(lo, hi, d * math.sin(-below), d * math.sin(above))],
                        "kutta-merson", 100, None)
    assert r.slope == pytest.approx(d, rel=1e-6)


def test_secant_batch_polishes_every_root_as_brent_does():
    """The batched secant polish, started from the Kutta-Merson roots of every two-hills
    crossing with their chord slopes, reaches |miss| < MISS_TOL on the adaptive integrator at the
    headings Brent finds in a bracket about each (both end with |miss| < MISS_TOL, so they may
    differ by 2 MISS_TOL / |d miss/d chi0|, bounded here with twice that); each heading's result is the
    one it gets alone, and a start without a usable slope fails alone, as a result."""
    from indirect.kernel import EulerKernel
    k = EulerKernel(load_case("two-hills"))
    res = search.find_extremals(k, integrator="kutta-merson")
    hits = res.extremals
    assert len(hits) == 9
    starts = [h.chi0 for h in hits] + [hits[0].chi0]
    slopes = [(b.miss_hi - b.miss_lo) / (b.hi - b.lo) for b in (h.bracket for h in hits)] + [math.nan]
    ks = [h.approach for h in hits] + [0]
    out = roots.secant_batch(k, starts, slopes, ks, integrator="adaptive")
    assert not out[-1].success and out[-1].message == "no usable start"
    for h, r, s in zip(hits, out, slopes):
        assert r.success and abs(r.miss) < search.MISS_TOL and r.nshots <= 1 + roots.SECANT_MAX_ITER
        b = roots.brent(k, h.chi0 - 1e-2, h.chi0 + 1e-2, integrator="adaptive", approach=h.approach)
        assert b.success and r.chi0 == pytest.approx(b.chi0, abs=4 * search.MISS_TOL / abs(s))
        (alone,) = roots.secant_batch(k, [h.chi0], [s], [h.approach], integrator="adaptive")
        assert (alone.chi0, alone.miss, alone.nshots) == (r.chi0, r.miss, r.nshots)


def test_batched_refinement_mixes_approaches():
    """bisect_batch refines brackets of different approaches in one series of batched calls:
    each result equals that of the bracket refined alone."""
    from indirect.kernel import EulerKernel
    k = EulerKernel(load_case("two-hills"))
    res = search.find_extremals(k, approaches=3)
    brackets = [search.Bracket(b.lo, b.hi, b.miss_lo, b.miss_hi, b.approach) for b in res.brackets]
    assert len({b.approach for b in brackets}) == 3
    together = roots.bisect_batch(k, brackets, "kutta-merson", 100, None)
    for b, r in zip(brackets, together):
        (alone,) = roots.bisect_batch(k, [b], "kutta-merson", 100, None)
        assert (r.chi0, r.nshots) == (alone.chi0, alone.nshots)
        assert r.miss == alone.miss or (np.isnan(r.miss) and np.isnan(alone.miss))


def test_extremal_set_does_not_depend_on_scan_density():
    """two-hills-threat has a pair of crossings of the second approach one scan interval from a
    jump of the first: every scan density finds the same 15 extremals (the jump's neighbours are
    subdivided too)."""
    from indirect.kernel import EulerKernel
    k = EulerKernel(load_case("two-hills-threat"))
    sets = []
    for n in (120, 360, 720):
        r = search.find_extremals(k, n_scan=n)
        sets.append(np.round(sorted(h.J for h in r.extremals), 9))
    assert len(sets[0]) == 15
    for s in sets[1:]:
        np.testing.assert_array_equal(s, sets[0])


def test_rough_terrain_rescans_where_the_integrators_disagree():
    """jacksboro (a DEM): the fixed-step scan's roots sit ~2.5e-3 rad from the adaptive ones and
    three roots lie within 0.01 rad, so the adaptive refinement of one scan bracket lands on an
    extremal already found. The adaptive integrator's own local rescan recovers the missing one
    (J = 179.2315 at chi0 = -0.018278): the same five extremals from every scan density. Fig. 2's
    bisection runs in the integrator whose sign change each bracket is (on the scan's brackets it
    finds the fixed-step root, up to 2.5e-3 rad from the adaptive one here)."""
    from indirect.kernel import EulerKernel
    k = EulerKernel(load_case("jacksboro"))
    sets = []
    for n in (100, 360):
        r = search.find_extremals(k, n_scan=n)
        sets.append(np.round([h.J for h in r.extremals], 7))
        # the default density needs the rescan (a 100-heading scan happens to bracket all five)
        assert any("rescan" in b.reason and b.accepted for b in r.brackets) == (n == 360)
        for h in r.extremals:
            b = h.bracket
            bis = roots.bisect(k, b.lo, b.hi, integrator=b.integrator, steps=b.steps, approach=h.approach)
            assert bis.success and b.lo <= bis.chi0 <= b.hi
            if b.integrator == "adaptive":  # a rescan's bracket: the refinement integrator's own root
                assert abs(bis.chi0 - h.chi0) < 1e-8
    assert len(sets[0]) == 5
    np.testing.assert_array_equal(sets[0], sets[1])
    assert sets[0][3] == pytest.approx(179.2315, abs=1e-4)


def _scan(miss):
    """refine_scan over the default 360 headings of a miss given in closed form."""
    from indirect.search import refine_scan, scan_headings
    chis = scan_headings(search.DEFAULT_SCAN)
    return refine_scan(chis, miss(chis)[None, :], lambda c: miss(np.asarray(c))[None, :], jump=0.05)


def _crossings(grid, M):
    s = np.sign(M[0])
    return [(grid[i], grid[i + 1]) for i in range(grid.size - 1) if s[i] * s[i + 1] < 0]


def test_the_scan_separates_two_crossings_closer_than_its_spacing():
    """A miss (chi - c)^2 - eps^2 has two crossings 2 eps = 4.3e-4 rad apart, between two scan
    headings 1 degree (1.7e-2 rad) apart and below the first passes' resolution (1/24 of it,
    7.3e-4 rad): the turning-point passes separate them into two sign changes, each holding
    one of the true roots c -+ eps."""
    c, eps = 0.3 + 0.371 * 2 * np.pi / search.DEFAULT_SCAN, 2.13e-4
    grid, M, shots, unresolved = _scan(lambda x: (x - c) ** 2 - eps ** 2)
    (a, b), (d, e) = _crossings(grid, M)
    assert a < c - eps < b <= d < c + eps < e and unresolved == []
    assert shots < 450  # the first passes (413 here) and a few halvings about one point


def test_the_scan_excludes_a_near_miss_and_reports_a_tangency_it_cannot_decide():
    """(chi - c)^2 + 1e-6 never crosses: the turning point's value stays 1e-6 while the
    neighbouring differences shrink with the spacing, so the passes stop with it excluded. An
    exact tangency (chi - c)^2 can be neither separated nor excluded: reported as such."""
    c = 0.3 + 0.37 * 2 * np.pi / search.DEFAULT_SCAN
    grid, M, shots, unresolved = _scan(lambda x: (x - c) ** 2 + 1e-6)
    assert _crossings(grid, M) == [] and unresolved == []
    grid, M, shots, unresolved = _scan(lambda x: (x - c) ** 2)
    (t,) = unresolved
    assert abs(t - c) < 1e-6
