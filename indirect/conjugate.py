"""Conjugate points of an Euler solution: the rigorous free-final-time test, and the paper's
characteristic determinant Eq. (32) beside it.

Rigorous test (Jacobi field with free final time; Bryson & Ho, Applied Optimal Control, Sec. 6.3;
Bliss 1946, Theorem 12.3 is the paper's Ref. 14). All extremals from the start form the family
r(t; chi0). A neighbouring extremal through the same end point at a *different* time exists when
the map (t, chi0) -> r is singular, i.e. when

    D(t) = det[ d(x, y)/d chi0 , (x_dot, y_dot) ] = x_chi0 y_dot - y_chi0 x_dot

vanishes. D(0) = 0 trivially (all extremals start at the same point); the first zero of D in
(0, tf) is the conjugate point, and an extremal with none is a (weak) local minimum
(H_chichi > 0 holds everywhere, Eq. 31). d(x, y)/d chi0 comes from the variational equations
integrated with the extremal (``variational=True`` of the shooter), not from differences.

The paper's Eq. (32) (its text below Fig. 8): perturb chi(0) "in the positive and negative sense"
(or the costates one at a time under H = 0), subtract the nominal and take
Delta(t) = dx_1 dy_2 - dx_2 dy_1. Both perturbations move the same single parameter chi(0), so to
first order dr_1 = +eps r_chi0 and dr_2 = -eps r_chi0 are collinear; the first surviving term is
Delta = eps^3 det[r_chi0, r_chi0chi0] + O(eps^4). Its zeros are those of det[r_chi0, r_chi0chi0],
which is not D. :func:`paper_delta` computes it exactly as described so that the tests measure
its scaling and its zeros (see ``tests/test_conjugate.py``).

Times in the case's time unit, positions in its length unit, chi in radians.
"""
import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from ocp.brent import brentq

from ocp import model

# Adaptive runs with the variational equations: local error bounds on (x, y, chi, J) and on
# d(x, y, chi)/d chi0. Looser than the shooting default because the spline's third partials
# (in A) jump at every knot; D's zeros are then located to ~1e-9 in time (measured on sphere).
VARIATIONAL_RTOL = 1e-10
VARIATIONAL_ATOL = 1e-12
T_XTOL = 1e-13  # time units: bracket width at which a zero of D(t) is considered located
COSTATE_NEWTON_TOL = 1e-13  # rad: Newton step on chi(0) below which a costate perturbation is solved
COSTATE_NEWTON_MAX = 30  # Newton iterations for a costate perturbation (quadratic: ~5 suffice)
COSTATE_FD_STEP = 1e-7  # rad: step of the central difference d lambda/d chi0 in that Newton solve
# the Newton solve has failed (no heading gives the perturbed costate) if its residual stays
# above this fraction of the perturbation
COSTATE_RESIDUAL = 1e-3
END_TIME_RTOL = 1e-12  # a variational run ending this close (relative) to tf has reached tf


@dataclass
class ConjugatePoint:
    """A zero of D(t) in (0, tf): time and position (x, y)."""
    time: float
    x: float
    y: float


@dataclass
class ConjugateResult:
    """The rigorous test along one extremal.

    ``t``, ``D``: D(t) at the trajectory's nodes (shape (n,)); ``points``: the conjugate points in
    (0, tf) in time order; ``local_min``: no conjugate point. ``success`` False (with ``message``)
    if the variational run failed or ended before ``tf``."""
    success: bool
    message: str
    local_min: bool
    points: list
    t: np.ndarray = field(repr=False)
    D: np.ndarray = field(repr=False)
    nshots: int = 0

    @property
    def first(self):
        return self.points[0] if self.points else None


def determinant(shooter, traj):
    """D(t) = x_chi0 y_dot - y_chi0 x_dot at the nodes of a variational Trajectory: shape (n,)."""
    Z = np.vstack([traj.x, traj.y, traj.chi, traj.J])
    zd = shooter.rhs(Z)
    return traj.dxy_dchi0[:, 0] * zd[1] - traj.dxy_dchi0[:, 1] * zd[0]


def conjugate_test(shooter, chi0, tf, integrator="adaptive", steps=100, rtol=VARIATIONAL_RTOL,
                   atol=VARIATIONAL_ATOL):
    """Search (0, tf] for zeros of D(t) along the extremal from ``chi0`` (rad).

    Integrates the extremal with its variational equations to ``t_max = tf`` (no stop at the
    closest approach), finds sign changes of D between nodes after t = 0 (the trivial zero), and
    refines each by Brent on D(t), where each evaluation re-integrates to that time (so the
    root carries the integrator's accuracy, not an interpolant's)."""
    tr = shooter.shoot(chi0, integrator=integrator, steps=steps, stop_at_closest=False, variational=True, t_max=tf,
                      rtol=rtol, atol=atol)
    if tr.status == "failed":
        return ConjugateResult(False, f"variational run failed: {tr.message}", False, [], tr.t,
                               np.full(tr.t.shape, np.nan), 1)
    D = determinant(shooter, tr)
    nshots = [1]
    msg = "no zero of D in (0, tf)"
    ok = True
    if tr.t[-1] < tf * (1 - END_TIME_RTOL):
        ok, msg = False, f"the extremal ended at t = {tr.t[-1]:.6g} < tf ({tr.status})"

    def D_at(t):
        nshots[0] += 1
        s = shooter.shoot(chi0, integrator=integrator, steps=steps, stop_at_closest=False, variational=True, t_max=t,
                          rtol=rtol, atol=atol)
        return float(determinant(shooter, s)[-1]), s

    points = []
    for k in range(1, len(tr.t) - 1):
        a, b = D[k], D[k + 1]
        if a == 0 or (a < 0) != (b < 0):
            if b == 0 and k + 1 < len(tr.t) - 1:
                continue  # counted at the next pair
            if a == 0:
                tc = tr.t[k]
            else:
                tc = brentq(lambda t: D_at(t)[0], tr.t[k], tr.t[k + 1], xtol=T_XTOL, rtol=4 * np.finfo(float).eps)
            s = D_at(tc)[1]
            points.append(ConjugatePoint(float(tc), float(s.x[-1]), float(s.y[-1])))
    if points:
        msg = f"{len(points)} zero(s) of D in (0, tf): conjugate point at t = {points[0].time:.10g}"
    return ConjugateResult(ok, msg, ok and not points, points, tr.t, D, nshots[0])


# ---------------------------------------------------------------------------- the paper's Eq. (32)
@dataclass
class PaperDelta:
    """Eq. (32) along the nominal: ``t`` (common fixed-step nodes), ``delta`` (shape (n,)),
    the perturbations used (``dchi``: chi(0) offsets of the two runs, rad) and the sign changes
    of Delta after t = 0 (``zeros``: node-interval midpoints, time units)."""
    mode: str
    eps: float
    t: np.ndarray = field(repr=False)
    delta: np.ndarray = field(repr=False)
    dchi: tuple
    zeros: list = field(default_factory=list)


def _start_costates(shooter):
    """chi0 -> (lambda_x, lambda_y) at the start from Eqs. (23)-(24) (H = 0, H_chi = 0)."""
    case = shooter.case
    diag = model.diagnostics_function(case.formulation)
    jet = model.fields_jet(case, np.array(case.start[0]), np.array(case.start[1]))

    def lam(chi0):
        d = diag.call({"state": ca.DM([case.start[0], case.start[1], chi0]), "jet": ca.DM(jet),
                       "K": case.K, "V": case.vmax})
        return np.array([float(d["lam_x"]), float(d["lam_y"])])
    return lam


def costate_perturbation(shooter, chi0, index, eps):
    """The chi(0) that the paper's costate perturbation amounts to: lambda_index(0) += eps with
    the other costate re-solved from the transversality condition H = 0 (and H_chi = 0), i.e.
    the heading whose Eqs. (23)-(24) give the perturbed costate. Newton on chi(0); returns the
    offset chi - chi0 (rad) or NaN where d lambda_index / d chi0 = 0 makes it unsolvable."""
    lam = _start_costates(shooter)
    target = lam(chi0)[index] + eps
    chi = chi0
    for _ in range(COSTATE_NEWTON_MAX):
        h = COSTATE_FD_STEP
        slope = (lam(chi + h)[index] - lam(chi - h)[index]) / (2 * h)
        if slope == 0:
            return math.nan
        step = (lam(chi)[index] - target) / slope
        chi -= step
        if abs(step) < COSTATE_NEWTON_TOL:
            return chi - chi0 if abs(lam(chi)[index] - target) < COSTATE_RESIDUAL * abs(eps) else math.nan
    return math.nan


def paper_delta(shooter, chi0, tf, eps, mode="heading", steps=400):
    """Eq. (32), Delta(t) = dx_1 dy_2 - dx_2 dy_1, on the fixed-step Kutta-Merson grid (the
    paper's integrator; common nodes t_k = k T_ref/steps for the three runs).

    ``mode="heading"``: runs at chi0 + eps and chi0 - eps (rad), minus the nominal.
    ``mode="costate"``: lambda_x(0) + eps, then lambda_y(0) + eps, each with the other costate
    from H = 0 (:func:`costate_perturbation`), minus the nominal."""
    if mode == "heading":
        d1, d2 = eps, -eps
    elif mode == "costate":
        d1, d2 = costate_perturbation(shooter, chi0, 0, eps), costate_perturbation(shooter, chi0, 1, eps)
    else:
        raise ValueError(f"unknown Eq. (32) mode {mode!r} (one of heading, costate)")
    runs = shooter.fan(np.array([chi0, chi0 + d1, chi0 + d2]), integrator="kutta-merson", steps=steps,
                       stop_at_closest=False, t_max=tf)
    n = min(len(r.t) for r in runs)
    # drop a terminal event node, which is not on the common grid
    grid = [r.t[:n] for r in runs]
    while n > 1 and not (grid[0][n - 1] == grid[1][n - 1] == grid[2][n - 1]):
        n -= 1
    t = runs[0].t[:n]
    dx1, dy1 = runs[1].x[:n] - runs[0].x[:n], runs[1].y[:n] - runs[0].y[:n]
    dx2, dy2 = runs[2].x[:n] - runs[0].x[:n], runs[2].y[:n] - runs[0].y[:n]
    delta = dx1 * dy2 - dx2 * dy1  # Eq. (32)
    zeros = [float(0.5 * (t[k] + t[k + 1])) for k in range(1, n - 1)
             if delta[k] != 0 and (delta[k] < 0) != (delta[k + 1] < 0)]
    return PaperDelta(mode, eps, t, delta, (d1, d2), zeros)


def finite_difference_determinant(shooter, chi0, tf, h, steps=400):
    """D(t) with d(x, y)/d chi0 by central differences of step ``h`` (rad) on the fixed-step grid:
    (t, D_fd, D_variational), all of shape (n,), for checking the variational equations."""
    runs = shooter.fan(np.array([chi0 + h, chi0 - h]), integrator="kutta-merson", steps=steps,
                       stop_at_closest=False, t_max=tf)
    nom = shooter.shoot(chi0, integrator="kutta-merson", steps=steps, stop_at_closest=False,
                        variational=True, t_max=tf)
    n = min(len(runs[0].t), len(runs[1].t), len(nom.t)) - 1  # common grid, without an event node
    Z = np.vstack([nom.x[:n], nom.y[:n], nom.chi[:n], nom.J[:n]])
    zd = shooter.rhs(Z)
    dx = (runs[0].x[:n] - runs[1].x[:n]) / (2 * h)
    dy = (runs[0].y[:n] - runs[1].y[:n]) / (2 * h)
    D_fd = dx * zd[1] - dy * zd[0]
    D_var = nom.dxy_dchi0[:n, 0] * zd[1] - nom.dxy_dchi0[:n, 1] * zd[0]
    return nom.t[:n], D_fd, D_var
