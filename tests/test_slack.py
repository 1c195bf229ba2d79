"""The direct engine's slack for the exterior penalty w max(0, |gamma| - gamma_max)^2
(ocp.direct.pointwise, "The exterior penalty"): a closed form on a plane, the indirect engine's J
on two-hills-flight-path-excess, s = max(0, |gamma| - gamma_max) at the solution, and the
second-order check with the slack's rows against a dense SVD null space."""
import json
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from compare.tolerances import DEFAULT
from ocp import load_case
from ocp.direct import DirectProblem, solve_direct, straight_line_guess
from ocp.direct import second_order as so
from ocp.direct.guesses import bent_guess
from ocp.direct.options import ACTIVE_BOUND_TOL

REFERENCES = Path(__file__).resolve().parent.parent / "reports" / "references"
W, GAMMA_MAX = 2.0, 0.2  # the plane's exterior penalty: the straight segment climbs at 0.344 rad > 0.2
PLANE = {"penalties.flight_path": 0.0, "penalties.flight_path_excess": {"weight": W, "max": GAMMA_MAX}}
# J on the plane: the solution is the straight segment at one heading, which the collocation
# polynomials hold exactly, so J is IPOPT's answer to its tol (1e-11 on the scaled KKT error) and
# the quadrature's rounding: 1e-9 relative, the closed-form tests' bound for the direct engine
# (tests/test_closed_forms.py; measured here 2e-14)
J_REL = 1e-9
IPOPT_S_MAX = 100.0  # IPOPT's s_max (default): its optimality error scales the complementarity
#   by at most this factor, so at its tol each row's value times its multiplier is <= tol s_max


def excess_closed_form(case, w, gmax):
    """J of the straight segment at K = 0 on the plane F = b + sx x + sy y with the exterior penalty,
    computed here: the running cost is constant along the segment, L = 1 + w (gamma* - gmax)^2
    with sin(gamma*) = dF / |d| (|d| its length in space), so J = L |d| / V. The segment is the
    optimum where the 1-homogeneous cost of a direction is convex, c + c'' > 0 for
    c(alpha) = 1 + w max(0, |gamma(alpha)| - gmax)^2, sin(gamma) = sin(theta) cos(alpha) at angle
    alpha from the fall line (Jensen's inequality, as for w gamma^2 in
    compare.judging.oracles.flight_path_plane_k0); c is C^1, so its second difference is bounded."""
    sx, sy = case.terrain.params["slope_x"], case.terrain.params["slope_y"]
    th = math.atan(math.hypot(sx, sy))
    a = np.linspace(-math.pi, math.pi, 20001)
    h = a[1] - a[0]
    c = 1 + w * np.maximum(0.0, np.abs(np.arcsin(math.sin(th) * np.cos(a))) - gmax) ** 2
    assert (c[1:-1] + (c[2:] - 2 * c[1:-1] + c[:-2]) / h ** 2).min() > 0
    dx, dy = case.goal[0] - case.start[0], case.goal[1] - case.start[1]
    d = math.sqrt(dx ** 2 + dy ** 2 + (sx * dx + sy * dy) ** 2)
    gam = math.asin((sx * dx + sy * dy) / d)
    assert gam > gmax  # the whole segment beyond the band: every point's slack row is active
    return (1 + w * (gam - gmax) ** 2) * d / case.vmax


def slack_error_bound(P, sol):
    """Per control point, how far s may be from max(0, |gamma| - gamma_max) at IPOPT's tol: the
    row that holds (value g) has multiplier 2 w tf c_p s (stationarity in s, c_p = h w_p / J_s
    the quadrature weight) and g times it is <= tol s_max, with s = e + g, e >= 0: so
    g <= sqrt(tol s_max / (2 w tf c_p)) (the bound at the band edge, e = 0; beyond it is tighter)."""
    c = P.tr.weights(P.N) / P.N / P.J_s
    return np.sqrt(P.options["ipopt_tol"] * IPOPT_S_MAX / (2 * P.case.formulation.excess_weight * sol.tf * c))


def test_plane_with_the_slack_is_the_closed_form():
    case = load_case("flight-path-plane", changes=PLANE)
    r = solve_direct(case, intervals=6, guesses=[straight_line_guess(case)], second_order=False, excess_penalty="slack")
    s = r.solutions[0]
    assert r.status == 0 and s.success and s.status == "Solve_Succeeded" and s.refine_converged
    J = excess_closed_form(case, W, GAMMA_MAX)
    assert abs(s.J - J) <= J_REL * J, (s.J, J)
    P = DirectProblem(case, intervals=6, excess_penalty="slack")
    assert P.slack and "S" in P.layout.shapes
    sol = P.solve(straight_line_guess(case))
    blk = P.layout.unpack(sol.w)
    assert np.all(np.abs(blk["S"] - P.excess(blk)) <= slack_error_bound(P, sol))


@pytest.fixture(scope="module")
def excess_global():
    """The direct engine's global minimum of two-hills-flight-path-excess (from the guess bent by
    -0.15, which reaches it: reports/two-hills-flight-path-excess), refined; its problem at the
    finest mesh and that solution."""
    case = load_case("two-hills-flight-path-excess")
    r = solve_direct(case, guesses=[bent_guess(case, -0.15)], second_order=False, excess_penalty="slack")
    assert r.status == 0
    s = r.solutions[0]
    P = DirectProblem(case, intervals=s.intervals, excess_penalty="slack")
    sol = P.solve(s)  # the finest level again, from its own solution
    assert sol.success and sol.status == "Solve_Succeeded"
    return case, s, P, sol


def test_excess_meets_the_indirect_engine(excess_global):
    """J within the harness's agreement tolerance (J_rel, compare.tolerances) of the indirect
    engine's global extremal, recorded in reports/references (its J, from the mode-by-mode
    integration with band events, not from this NLP); measured 9e-11."""
    _, s, _, _ = excess_global
    ref = json.loads((REFERENCES / "two-hills-flight-path-excess.json").read_text())["global_optimum"]
    assert s.success and s.refine_converged
    assert abs(s.J - ref["J"]) <= DEFAULT.J_rel * ref["J"], (s.J, ref["J"])


def test_slack_is_the_excess_at_the_solution(excess_global):
    """s = max(0, |gamma| - gamma_max) at every control point to the bound IPOPT's tol allows
    (slack_error_bound, 6e-5 at its smallest); the points beyond the band (s > 0) and inside it
    both occur. Measured at N = 400: 1.7e-6 at most (a point at the band's edge, where the row's
    multiplier vanishes with s), 2% of its bound; on the plane 3e-11."""
    _, _, P, sol = excess_global
    blk = P.layout.unpack(sol.w)
    e = P.excess(blk)
    assert (e > 1e-3).any() and (e == 0).any()
    assert np.all(np.abs(blk["S"] - e) <= slack_error_bound(P, sol))


def test_second_order_with_the_slack_is_the_dense_svd_one():
    """The reduced Hessian with the slack's active rows as equalities (ocp.direct.second_order)
    against the eigenvalues of Q^T H Q, Q an orthonormal null space (SciPy's SVD) of the whole
    active Jacobian: the equality rows and the slack rows within ACTIVE_BOUND_TOL of 0. The two
    differ by rounding of another factorization (sparse LU and block elimination against an SVD
    of a 700-column matrix); 1e-9 relative is far below any change of sign (measured 1.4e-14)."""
    case = load_case("two-hills-flight-path-excess")
    P = DirectProblem(case, intervals=50, excess_penalty="slack")
    sol = P.solve(bent_guess(case, -0.15))
    assert sol.success
    ours = so.reduced_hessian(P, sol)
    Hfun, Afun = P.second_order_functions
    p = np.array([case.K, 1.0])
    Hu = so.dense_array(Hfun(sol.w, p, 1.0, sol.lam_g))
    H = Hu + np.triu(Hu, 1).T
    A = so.dense_array(Afun(sol.w, p)[1])
    a, b = P.g_rows["slack"]
    rows = a + np.flatnonzero(P.slack_rows(P.layout.unpack(sol.w)).ravel(order="F") <= ACTIVE_BOUND_TOL)
    Q = scipy.linalg.null_space(np.vstack([A[:a], A[rows]]))
    ev = np.linalg.eigvalsh(Q.T @ H @ Q)
    assert ours["null_space"] == "structured" and ours["active_slack_rows"] == rows.size > 0
    assert ours["dim"] == Q.shape[1] == P.layout.n - a - rows.size
    assert ours["n_negative"] == int(np.sum(ev < 0)) == 0
    for key, v in (("min_eig", ev[0]), ("max_eig", ev[-1])):
        assert abs(ours[key] - v) <= 1e-9 * abs(v), key


def test_slack_only_where_asked_and_with_the_exterior_penalty():
    """The slack's block and rows exist only with excess_penalty="slack" on a case with
    flight_path_excess: by default (the max) and on every other case the NLP is the one without
    it (their result.json bitwise, checked when this was written)."""
    for name, form, slack in (("two-hills", "slack", False), ("two-hills-flight-path", "slack", False),
                              ("two-hills-flight-path-excess", "max", False),
                              ("two-hills-flight-path-excess", "slack", True)):
        P = DirectProblem(load_case(name), intervals=4, excess_penalty=form)
        assert P.slack is slack and ("S" in P.layout.shapes) is slack and ("slack" in P.g_rows) is slack
    assert DirectProblem(load_case("two-hills-flight-path-excess"), intervals=4).slack is False
    with pytest.raises(ValueError, match="excess_penalty"):
        DirectProblem(load_case("two-hills-flight-path-excess"), intervals=4, excess_penalty="smooth")
