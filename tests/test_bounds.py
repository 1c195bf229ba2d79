"""Hard bounds of the case file's ``[constraints]`` (ocp.variants.parse_constraints,
ocp.limits.check_bounds): |gamma| <= flight_path_max and chi in [lo, hi].

The headings that keep the flight-path bound at a point against a brute-force scan of
sin(gamma) (Eq. 14, ocp.model.sin_flight_path) over 20001 headings; bad input as one line naming
the field; the penalty form that replaces the bound; the indirect engine refusing a bound it can
only take as a penalty."""
import dataclasses
import math

import casadi as ca
import numpy as np
import pytest

from conftest import BASE_CASE
from compare.judging.oracles import for_case
from indirect.engine import check_case_options
from ocp import model
from ocp.case import load_case
from ocp.direct import DirectProblem
from ocp.errors import CaseError
from ocp.limits import feasible_headings
from ocp.variants import Formulation

SCAN = 20001  # headings of the brute-force scan over [0, 2 pi): 3.1e-4 rad apart
SCAN_TOL = 2 * math.pi / (SCAN - 1)  # an arc's end is found to within one scan step


def _sin_gamma(Fx, Fy, chi):
    return float(model.sin_flight_path(ca.DM(Fx), ca.DM(Fy), ca.DM(chi))[0])


@pytest.mark.parametrize("Fx, Fy, gmax", [(0.3, -0.1, 0.1), (0.0, 0.5, 0.2), (-0.7, 0.4, 0.3), (0.05, 0.02, 0.2),
                                          (1.5, 1.0, 0.05)])
def test_feasible_headings_are_the_scan_of_sin_gamma(Fx, Fy, gmax):
    chi = np.linspace(0.0, 2 * math.pi, SCAN)
    s = np.array([_sin_gamma(Fx, Fy, c) for c in chi])
    ok = np.abs(s) <= math.sin(gmax)
    arcs = feasible_headings(Fx, Fy, gmax)
    inside = np.zeros(chi.size, bool)
    for a, b in arcs:
        for k in (-1, 0, 1):
            inside |= (chi >= a + 2 * math.pi * k) & (chi <= b + 2 * math.pi * k)
    # every scanned heading is classed alike, but for those within a scan step of an arc's end
    near_end = np.zeros(chi.size, bool)
    for a, b in arcs:
        for e in (a, b):
            for k in (-1, 0, 1):
                near_end |= np.abs(chi - (e + 2 * math.pi * k)) <= SCAN_TOL
    assert np.array_equal(ok[~near_end], inside[~near_end])
    if ok.all():
        assert arcs == [(0.0, 2 * math.pi)]
    else:  # the ends are where |sin gamma| = sin(gmax)
        for a, b in arcs:
            for e in (a, b):
                assert abs(abs(_sin_gamma(Fx, Fy, e)) - math.sin(gmax)) < 1e-12


CONSTRAINED = BASE_CASE + "[constraints]\nflight_path_max = 0.2\nheading = [-1.0, 1.0]\n"
BAD = [
    ("a bound of zero", CONSTRAINED.replace("flight_path_max = 0.2", "flight_path_max = 0.0"),
     "constraints.flight_path_max", "must be in (0, pi/2)"),
    ("a bound past pi/2", CONSTRAINED.replace("flight_path_max = 0.2", "flight_path_max = 2.0"),
     "constraints.flight_path_max", "must be in (0, pi/2)"),
    ("an empty heading interval", CONSTRAINED.replace("[-1.0, 1.0]", "[1.0, 1.0]"), "constraints.heading",
     "is empty"),
    ("a reversed heading interval", CONSTRAINED.replace("[-1.0, 1.0]", "[1.0, -1.0]"), "constraints.heading",
     "is empty"),
    ("a heading interval of text", CONSTRAINED.replace("[-1.0, 1.0]", '["a", 1.0]'), "constraints.heading",
     "must be a pair of numbers"),
    ("an unknown key", CONSTRAINED + "bank_max = 0.5\n", "constraints.bank_max", "unknown key"),
    ("an empty table", BASE_CASE + "[constraints]\n", "constraints", "is empty"),
    ("the bound twice", CONSTRAINED + "[penalties]\nflight_path_excess = { weight = 10.0, max = 0.2 }\n",
     "constraints.flight_path_max", "not both"),
    ("no heading at the start keeps the bound",
     CONSTRAINED.replace("flight_path_max = 0.2", "flight_path_max = 0.001").replace("[-1.0, 1.0]", "[-0.1, 0.1]"),
     "constraints.heading", "at the start (0.1, 0.5)"),
]


@pytest.mark.parametrize("label, text, fld, needle", BAD, ids=[b[0] for b in BAD])
def test_bad_constraint_input(write_case, label, text, fld, needle):
    with pytest.raises(CaseError) as err:
        load_case(write_case(text))
    assert err.value.field == fld, str(err.value)
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_the_constraints_are_read_and_written_back(write_case):
    case = load_case(write_case(CONSTRAINED))
    form = case.formulation
    assert form.flight_path_max == 0.2 and form.heading_bounds == (-1.0, 1.0)
    assert form.has_bounds and not form.is_base and not form.has_penalty
    assert case.to_dict()["constraints"] == {"flight_path_max": 0.2, "heading": [-1.0, 1.0]}
    assert form.names() == ["flight_path_max", "heading_bounds"]


def test_the_penalty_form_replaces_the_flight_path_bound():
    form = Formulation(flight_path=0.1, flight_path_max=0.2, heading_bounds=(-1.0, 1.0))
    pen = form.penalty_form(100.0)
    assert (pen.excess_weight, pen.excess_max, pen.flight_path_max) == (100.0, 0.2, None)
    assert pen.heading_bounds == (-1.0, 1.0) and pen.flight_path == 0.1
    with pytest.raises(ValueError, match="no flight-path bound"):
        Formulation().penalty_form(10.0)
    with pytest.raises(ValueError, match="must be > 0"):
        form.penalty_form(0.0)


def test_the_indirect_engine_refuses_a_hard_bound(write_case):
    case = load_case(write_case(CONSTRAINED))
    with pytest.raises(ValueError, match="only as a penalty"):
        check_case_options(case, "exact")


# ---------------------------------------------------------------- the direct engine's hard bounds
J_TOL = 1e-9  # IPOPT's tolerance (1e-11 scaled) leaves J within ~1e-10 of the NLP's minimum


def _v_path(case, T):
    """The path up the plane of flight-path-bound-plane at exactly the bound: heading +alpha for
    the first half of T, -alpha for the second (cos(alpha) = sin(gamma_max) / sin(theta))."""
    s, gm = case.terrain.params["slope_x"], case.formulation.flight_path_max
    alpha = math.acos(math.sin(gm) * math.sqrt(1 + s * s) / s)
    t = np.linspace(0.0, T, 401)
    chi = np.where(t < T / 2, alpha, -alpha)
    xd, yd = np.cos(chi) / math.sqrt(1 + s * s), -np.sin(chi)  # Eqs. (11)-(12) on the plane
    cum = lambda v: np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])  # noqa: E731
    return {"t": t, "x": case.start[0] + cum(xd), "y": case.start[1] + cum(yd), "chi": chi, "label": "V"}


def test_the_bounded_plane_is_flown_at_the_bound_in_its_closed_form_time():
    """J = dF / (V sin gamma_max) (oracles.flight_path_bound_plane_k0) from the two-heading path,
    whose corner falls on a mesh node at even N; at odd N the corner falls inside an interval,
    where no control polynomial has it: J is then above, and the bound is broken between the
    points. Every discrete path is bounded below by the closed form at any N: on this plane
    x_dot = cos(chi) / sqrt(1 + s^2) <= sin(gamma_max) / s wherever sin(gamma) <= sin(gamma_max),
    so tf >= s dx / sin(gamma_max) for the quadrature of x_dot too."""
    case = load_case("flight-path-bound-plane")
    T = for_case(case)["J"]
    assert for_case(case)["unique"] is False
    guess = _v_path(case, T)
    even = DirectProblem(case, intervals=50).solve(guess=guess)
    assert even.success and abs(even.J - T) < J_TOL
    assert even.bounds["max_violation_between_points"] < 1e-9
    assert [a["side"] for a in even.bounds["arcs"]] == [1] and even.bounds["arcs"][0]["t_start"] == 0.0
    odd = DirectProblem(case, intervals=51).solve(guess=guess)
    assert odd.success and odd.J > T + 1e-4 and odd.bounds["max_violation_between_points"] > 1e-2
    straight = DirectProblem(case, intervals=20).solve()
    assert straight.success and straight.J >= T - J_TOL


def _two_hills_bounded(write_case, gmax=0.2, heading=None):
    text = (BASE_CASE.replace("K = 0.5", "K = 0.99")
            .replace("hills = [ { height = 0.6, x = 0.5, y = 0.45, sigma2 = 0.03 } ]",
                     "hills = [ { height = 0.6, x = 0.5, y = 0.45, sigma2 = 0.03 },\n"
                     "          { height = 0.4, x = 0.35, y = 0.75, sigma2 = 0.02 } ]")
            .replace("spacing = 0.05", "spacing = 0.01"))
    text += f"[constraints]\nflight_path_max = {gmax!r}\n" + (f"heading = {list(heading)!r}\n" if heading else "")
    return load_case(write_case(text, name=f"b{gmax}.toml"))


def _around_the_hill(case):
    from ocp.direct.guesses import multistart_guesses
    return next(g for g in multistart_guesses(case) if g["label"] == "bent -0.5")


def test_the_flight_path_multiplier_is_the_sensitivity_of_J_to_the_bound(write_case):
    """dJ / d(gamma_max) = -integral of mu_gamma dt (the sensitivity theorem; ocp.direct.bounds's
    dJ_dbound, the integral by the scheme's own quadrature), against a central difference of J in gamma_max
    (step 1e-4: truncation ~ 1e-8 J''', and IPOPT's J ~1e-10 over 2e-4 is 5e-7)."""
    case = _two_hills_bounded(write_case)
    pen = dataclasses.replace(case, formulation=case.formulation.penalty_form(100.0))
    start = DirectProblem(pen, intervals=50).solve(guess=_around_the_hill(case))
    prob = DirectProblem(case, intervals=50)
    sol = prob.solve(guess=start)
    assert sol.success
    dJ = sol.bounds["dJ_dbound"]
    d = 1e-4
    J = []
    for g in (0.2 + d, 0.2 - d):
        moved = dataclasses.replace(case, formulation=dataclasses.replace(case.formulation, flight_path_max=g))
        J.append(DirectProblem(moved, intervals=50).solve(guess=sol).J)
    assert abs((J[0] - J[1]) / (2 * d) - dJ) < 1e-5 * abs(dJ)
    # the arcs: a climb at +gamma_max, then a descent at -gamma_max
    assert [a["side"] for a in sol.bounds["arcs"]] == [1, -1]
    assert np.all(np.asarray(sol.bounds["multipliers"]["gamma"]) >= 0)


def test_the_heading_multiplier_is_the_sensitivity_of_J_to_the_bound():
    """chi <= 0.5 on two-hills (its path around the hill turns to 0.81 rad): the bound holds on an
    arc from t = 0, and dJ / d(chi_hi) = -integral of the multiplier density (ocp.direct.bounds)
    against a central difference of J (step 1e-4); the second-order check fixes the strongly
    active chi and finds a strict minimum on the rest."""
    base = load_case("two-hills")
    free = DirectProblem(base, intervals=50).solve(guess=_around_the_hill(base))
    assert free.success and free.path["chi"].max() > 0.7

    def bounded(hi):
        return dataclasses.replace(base, formulation=dataclasses.replace(base.formulation, heading_bounds=(-3.0, hi)))
    prob = DirectProblem(bounded(0.5), intervals=50)
    sol = prob.solve(guess=free, second_order=True)
    assert sol.success and np.max(prob.controls_at(prob.layout.unpack(sol.w))[0]) <= 0.5 + 1e-9
    arcs = sol.bounds["heading_arcs"]
    assert len(arcs) == 1 and arcs[0]["side"] == 1 and arcs[0]["t_start"] == 0.0
    dJ = sol.bounds["heading_dJ_dbound"]["hi"]
    assert sol.bounds["heading_dJ_dbound"]["lo"] == 0.0  # chi = -3 is never reached
    d = 1e-4
    J = [DirectProblem(bounded(0.5 + s * d), intervals=50).solve(guess=sol).J for s in (1, -1)]
    assert abs((J[0] - J[1]) / (2 * d) - dJ) < 1e-5 * abs(dJ)
    rh = sol.reduced_hessian
    assert rh["min_eig"] > 0 and rh["active_bounds"] == arcs[0]["points"]


def test_the_bounds_figure_draws_the_bound_the_angle_and_the_arcs():
    """bound_figure from a result's JSON: gamma(t) of the solution as given, the bound at
    +-gamma_max, the arcs shaded over their junction times; chi(t) under its bounds."""
    import matplotlib
    matplotlib.use("Agg")
    from compare.figures.bounds import bound_figure
    t = np.linspace(0.0, 1.0, 21)
    gam = np.clip(0.5 * np.sin(2 * np.pi * t), -0.2, 0.2)
    arcs = [{"side": 1, "t_start": 0.07, "t_end": 0.43, "t_start_err": 0.02, "t_end_err": 0.02, "points": 7}]
    sol = {"J": 1.5, "tf": 1.0, "success": True, "path": {"t": t.tolist(), "x": t.tolist(), "y": t.tolist(),
                                                          "chi": (0.3 * t).tolist()},
           "bounds": {"flight_path_max": 0.2, "arcs": arcs, "flight_path": {"t": t.tolist(), "gamma": gam.tolist()},
                      "heading": [-1.0, 1.0], "heading_arcs": []}}
    result = {"case": {"name": "synthetic", "constraints": {"flight_path_max": 0.2, "heading": [-1.0, 1.0]}},
              "direct": {"solutions": [sol]}}
    fig = bound_figure(result)
    ax_g, ax_c = sorted(fig.axes, key=lambda a: -a.get_position().y0)
    lines = ax_g.get_lines()
    assert np.allclose(lines[0].get_ydata(), gam)
    assert sorted(round(float(ln.get_ydata()[0]), 12) for ln in lines[1:]) == [-0.2, 0.2]
    spans = [p for p in ax_g.patches]
    assert len(spans) == 1 and np.allclose(spans[0].get_x(), 0.07) and np.allclose(spans[0].get_width(), 0.36)
    assert sorted(float(ln.get_ydata()[0]) for ln in ax_c.get_lines()[1:]) == [-1.0, 1.0]


def test_the_bounded_minimum_is_the_same_from_the_guess_and_through_the_penalty(write_case):
    """Around the hill (the multi-start's 'bent -0.5'), the bounded NLP from the guess itself and
    from the exterior penalty's minimum at BOUND_START_WEIGHT (the default start) reach one
    minimum: J to IPOPT's tolerance, below which the penalty's J lies (a path that keeps the bound
    pays no penalty, so J_pen(w) <= J_con for every w)."""
    from ocp.direct.options import BOUND_START_WEIGHT
    case = _two_hills_bounded(write_case)
    pen = dataclasses.replace(case, formulation=case.formulation.penalty_form(BOUND_START_WEIGHT))
    guess = _around_the_hill(case)
    prob = DirectProblem(case, intervals=50)
    direct = prob.solve(guess=guess)
    first = DirectProblem(pen, intervals=50).solve(guess=guess)
    through = prob.solve(guess=first)
    assert direct.success and through.success and first.success
    assert abs(direct.J - through.J) < J_TOL
    assert first.J < through.J


@pytest.mark.slow
def test_the_direct_engine_finds_the_bounded_minimum_around_the_hill(write_case):
    """solve_direct on two-hills with |gamma| <= 0.2 (K = 0.99): the cheapest minimum is the path
    around the hill with a climb and a descent on the bound, its refinement converged, a strict
    local minimum on the null space of the strongly active bounds, and above the exterior
    penalty's minima at every weight (J_pen(w) <= J_con); its J agrees with the penalty's
    extrapolation in 1/w from w = 100 and 1000 (Richardson, exact for a gap c / w) to the
    extrapolation's own size, |J_pen(1000) - J_pen(100)| / 9 * 0.1."""
    from ocp.direct import solve_direct
    case = _two_hills_bounded(write_case)
    res = solve_direct(case)
    best = res.solutions[0]
    assert best.refine_converged and best.is_local_min
    assert [a["side"] for a in best.bounds["arcs"]] == [1, -1]
    J_pen = []
    for w in (100.0, 1000.0):
        pen = dataclasses.replace(case, formulation=case.formulation.penalty_form(w))
        J_pen.append(DirectProblem(pen, intervals=200).solve(guess=best).J)
    assert J_pen[0] < J_pen[1] < best.J
    richardson = J_pen[1] + (J_pen[1] - J_pen[0]) / 9.0
    assert abs(best.J - richardson) < 0.1 * (J_pen[1] - J_pen[0])


def test_the_continuation_figure_draws_J_the_gap_and_the_violation_against_one_over_w():
    """continuation_figure from a result's JSON: J_pen(w) at 1/w as given, the gap to the estimate
    J_con - J_pen(w) and the largest violation on log-log axes, each with its slope-1 line through
    the first point (the 1/w law the continuation converges by)."""
    import matplotlib
    matplotlib.use("Agg")
    from compare.figures.bounds import continuation_figure
    w = np.array([10.0, 100.0, 1000.0])
    J_con, c = 2.0, 0.05
    members = [{"weight": float(x), "J": J_con - c / x, "max_violation": 0.3 / x, "flight_path": None} for x in w]
    fam = {"index": 0, "members": members, "extrapolation": {"estimate": J_con, "error": 1e-9}}
    result = {"case": {"name": "synthetic"}, "indirect": {"continuation": {"families": [fam], "best_family": 0}},
              "direct": {"solutions": [{"J": J_con + 1e-9, "success": True}]}}
    fig = continuation_figure(result)
    a, b, v = sorted(fig.axes, key=lambda ax: ax.get_position().x0)
    assert np.allclose(a.get_lines()[0].get_xdata(), 1 / w) and np.allclose(a.get_lines()[0].get_ydata(), J_con - c / w)
    gap = b.get_lines()[0]
    assert np.allclose(gap.get_ydata(), c / w) and b.get_xscale() == "log" and b.get_yscale() == "log"
    slope = v.get_lines()[1]
    assert np.allclose(slope.get_ydata(), 0.3 / w)  # the slope-1 line through the first point is the data itself
