"""The paper's formulas exactly as printed in the transcript (``shared/paper-terrain-following.txt``).

These are *claims under test*, never used to build the model (that is :mod:`ocp.model`). Each
function transcribes one printed equation without correction; the test suite and the README
measure where each agrees with our own derivation:

* Eq. (11) as OCR'd has sqrt(1+Fy^2) where Eqs. (8)-(10) and the Hamiltonian (19) have
  sqrt(1+Fx^2): wrong whenever Fx != Fy in magnitude (:func:`velocity_printed`).
* Eq. (21) has lambda_y in the denominator; H_chi = 0 gives lambda_x (:func:`tan_chi_printed`).
  With no terrain gradient it reads tan(chi) = -1 for every costate, which is impossible.
* Eqs. (23)-(24) agree with ours (no wind).
* Eq. (25), chi_dot with A1-A7, B1-B3 (:func:`heading_rate_printed`): measured in the tests.
* Eq. (28) S = +((1-K)+KF)/V: our S = dH/dV along an extremal is -((1-K)+KF)/V; with Eq. (26)
  (V = V_max if S < 0) the printed sign would make V_min optimal, contradicting the paper's own
  conclusion, which the negative sign supports (:func:`switching_printed`).
* Eq. (31) H_chichi = (1-K) + KF: agrees with ours without wind (:func:`h_chichi_printed`).
* Eq. (29) bisection iteration estimate (:func:`bisection_iterations`).
"""
import math

import casadi as ca


def velocity_printed(Fx, Fy, chi, V):
    """Eqs. (11)-(12) exactly as the transcript prints them (Eq. 11 with its OCR denominators)."""
    xdot = V * ca.cos(chi) / ca.sqrt(1 + Fy ** 2) + V * Fx * Fy * ca.sin(chi) / ca.sqrt(
        (1 + Fy ** 2) * (1 + Fy ** 2 + Fy ** 2))  # Eq. (11) as printed
    ydot = -ca.sqrt(1 + Fx ** 2) * V * ca.sin(chi) / ca.sqrt(1 + Fx ** 2 + Fy ** 2)  # Eq. (12)
    return xdot, ydot


def tan_chi_printed(lam_x, lam_y, Fx, Fy):
    """Eq. (21) as printed: tan chi = (lambda_x Fx Fy - lambda_y (1+Fx^2)) / (lambda_y sqrt(1+Fx^2+Fy^2))."""
    return (lam_x * Fx * Fy - lam_y * (1 + Fx ** 2)) / (lam_y * ca.sqrt(1 + Fx ** 2 + Fy ** 2))


def costates_printed(K, F, Fx, Fy, chi, V):
    """Eqs. (23)-(24) as printed (no wind)."""
    L = (1 - K) + K * F
    lam_x = -L * ca.sqrt(1 + Fx ** 2) * ca.cos(chi) / V  # Eq. (23)
    lam_y = L * (ca.sqrt(1 + Fx ** 2 + Fy ** 2) * ca.sin(chi) - Fx * Fy * ca.cos(chi)) / (
        V * ca.sqrt(1 + Fx ** 2))  # Eq. (24)
    return lam_x, lam_y


def heading_rate_printed(F, Fx, Fy, Fxx, Fxy, K, chi, V):
    """chi_dot of Eq. (25) with A1-A7 and B1-B3 exactly as printed (no winds; M = F; note that
    Fyy does not appear)."""
    A3 = ca.sqrt(1 + Fx ** 2 + Fy ** 2)
    B1 = (F - 1) * Fxx - (1 + Fx ** 2)
    B2 = (1 - F) * (1 + Fx ** 2)
    B3 = Fx * (1 + Fx ** 2) ** 2
    A1 = B1 * A3 * Fy
    A2 = Fxx * Fy * A3
    A4 = B1 * Fx * Fy ** 2 + B2 * Fxy * Fy - B3
    A5 = Fx * Fxx * Fy ** 2 - (1 + Fx ** 2) * Fxy * Fy
    A6 = ((1 + Fx ** 2) * (1 + Fx ** 2 + Fy ** 2)) ** 1.5
    A7 = F - 1
    return ((A1 * K + A2) * ca.cos(chi) + A3 * (A4 * K + A5) * ca.sin(chi)) * V / (A6 * (A7 * K + 1))  # Eq. (25)


def switching_printed(K, F, V):
    """Eq. (28) as printed: S = ((1-K) + K F) / V."""
    return ((1 - K) + K * F) / V


def h_chichi_printed(K, F):
    """Eq. (31) as printed: H_chichi = (1-K) + K F."""
    return (1 - K) + K * F


def bisection_iterations(e_first, e_last):
    """Eq. (29): N = ln(e_y1 / e_yN) / ln 2, the bisection count for a miss that is linear in chi(0)."""
    return math.log(e_first / e_last) / math.log(2.0)


def paper_rhs_function():
    """``casadi.Function('paper_rhs', [state, jet, K, V], [rhs])``: the Euler solution with the
    printed Eq. (25) for chi_dot, and Eqs. (11)-(12) with Eq. (19)'s denominators (the printed
    law is what is under test, not the OCR of Eq. 11), plus winds and the cost rate (Eq. 17),
    in the same jet layout as :func:`ocp.model.euler_rhs_function`."""
    from . import model
    state = ca.SX.sym("state", 3)
    jet = ca.SX.sym("jet", len(model.JET_NAMES))
    K, V = ca.SX.sym("K"), ca.SX.sym("V")
    F, Fx, Fy, Fxx, Fxy = (jet[i] for i in range(5))
    u, v, M = jet[model.JET_NAMES.index("u")], jet[model.JET_NAMES.index("v")], jet[model.JET_NAMES.index("M")]
    xdot, ydot = model.velocity(Fx, Fy, state[2], V, u, v)
    chid = heading_rate_printed(F, Fx, Fy, Fxx, Fxy, K, state[2], V)
    out = ca.vertcat(xdot, ydot, chid, model.integrand(K, M))
    return ca.Function("paper_rhs", [state, jet, K, V], [out], ["state", "jet", "K", "V"], ["rhs"])
