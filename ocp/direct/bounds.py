"""What a direct solution of a problem with hard bounds says about them: the bounds' multipliers,
the arcs where each bound is active and their junction times, and the bound checked between the
control points.

The bounds (``[constraints]``, :func:`ocp.variants.parse_constraints`) are |gamma| <= gamma_max,
one row sin(gamma) at every control point (:mod:`ocp.direct.pointwise`), and chi in [lo, hi], bounds
on the chi variables. With the Lagrangian f + nu^T g + zeta^T w of the NLP (CasADi's sign: a
multiplier is > 0 at an active upper bound, < 0 at a lower one) and the augmented Hamiltonian
H + mu c(x, chi) of a path constraint c <= 0 (Bryson & Ho, Sec. 3.11; Betts, Practical Methods,
Sec. 4.4), a point's multiplier is the quadrature of mu there, nu_p = tf h w_p mu(t_p) / J_s as
for the speed bound (:meth:`ocp.direct.transcription.DirectProblem.initial_multipliers`), so
mu(t_p) = nu_p J_s / (tf h w_p). For the row sin(gamma) that is the multiplier per unit sin(gamma);
per unit gamma it is mu cos(gamma) (d sin(gamma) / d gamma). The multipliers reported are
|mu| >= 0 (per unit gamma, per unit chi), with the side of the bound in the arcs: by the
sensitivity theorem, dJ / d(gamma_max) = -integral of mu_gamma over the time on the bound
(tested against a finite difference of J in gamma_max).

Arcs: maximal runs of time-ordered control points on a bound (within ARC_SLACK of it: IPOPT's
interior point leaves the points near a junction further off than the second-order check's
ACTIVE_BOUND_TOL, :mod:`ocp.direct.options`, which would split one arc into many); a junction lies between an arc's first
(last) point and the inactive point before (after) it, so its time is the midpoint with half the
gap as its error bar (an arc that begins at t = 0 or ends at tf has that end exactly)."""
import numpy as np


ARC_SLACK = 1e-5  # rad: a control point is on a bound (an arc's) when its distance from it, gamma_max - |gamma|
#   or chi's from lo or hi, is below this. Measured on two-hills-flight-path-bound (Hermite-Simpson, N = 200 and 1600): on an arc
#   IPOPT's interior point leaves 1e-9 to 5e-7 rad (largest near a junction, where the multiplier falls
#   to 0 and the complementarity mu slack ~ its barrier parameter holds the slack up: the second-order
#   check's ACTIVE_BOUND_TOL of 1e-7 split the reference's two arcs into 27 there); off an arc the slack grows
#   at ~1.2 rad per unit time, so a point this close lies within ~1e-5 of the junction in t, below
#   every row's point spacing (>= 3.9e-4: Radau d = 3 at N = 400, whose points across an interval's
#   start are 0.155 h apart)
BETWEEN_POINTS = 8  # points per interval where the bound is checked between the control points
#   (at s = (j + 1/2) / 8 of each interval, with the control polynomial of chi and the positions
#   interpolated by the same polynomial through the states at the control points)


def multiplier_density(prob, nu, tf):
    """mu(t_p) = nu_p J_s / (tf h w_p) at every control point (module docstring) from the NLP
    multipliers ``nu`` (one per control point, :meth:`Scheme.control_points` order)."""
    return np.asarray(nu, float) * prob.J_s / prob.point_quadrature(tf)


def arcs(t, side, t_end):
    """The arcs of the time-ordered points ``t`` whose ``side`` is +1 or -1 (0: not active):
    [{"side", "t_start", "t_end", "t_start_err", "t_end_err", "points"}], each junction at the
    midpoint between the arc's end point and its inactive neighbour (error bar half their gap), an
    arc reaching t = 0 or ``t_end`` ending there exactly."""
    out, n, i = [], len(t), 0
    while i < n:
        if side[i] == 0:
            i += 1
            continue
        j = i
        while j + 1 < n and side[j + 1] == side[i]:
            j += 1
        a = (0.0, 0.0) if i == 0 else (0.5 * (t[i - 1] + t[i]), 0.5 * (t[i] - t[i - 1]))
        b = (t_end, 0.0) if j == n - 1 else (0.5 * (t[j] + t[j + 1]), 0.5 * (t[j + 1] - t[j]))
        out.append({"side": int(side[i]), "t_start": float(a[0]), "t_end": float(b[0]),
                    "t_start_err": float(a[1]), "t_end_err": float(b[1]), "points": int(j - i + 1)})
        i = j + 1
    return out


def _sin_gamma_between(prob, blk):
    """sin(gamma) at BETWEEN_POINTS points inside every interval (module constant)."""
    s = (np.arange(BETWEEN_POINTS) + 0.5) / BETWEEN_POINTS
    W = prob.tr.control_weights(s)  # (BETWEEN_POINTS, q)
    ic = prob.tr.interval_controls(prob.N)  # (N, q)
    Xp, chi = prob.positions_at_controls(blk), prob.controls_at(blk)[0]
    x, y, c = ((W @ v[ic].T).T.ravel() for v in (Xp[0], Xp[1], chi))
    return np.asarray(prob.point_function("sin_gamma").map(x.size)(x, y, c)).ravel()


def bounds_report(prob, blk, lam_g, lam_x, tf):
    """The bounds at a solution of ``prob`` (its unpacked blocks, IPOPT's multipliers, its tf):
    ``{"flight_path_max", "arcs", "multipliers": {"t", "gamma"}, "flight_path": {"t", "gamma"}
    (gamma itself at the control points, rad), "max_violation_between_points",
    "dJ_dbound", "heading", "heading_arcs", "heading_multipliers": {"t", "chi"},
    "heading_dJ_dbound": {"lo", "hi"}}`` with the keys of the bounds the problem has (module
    docstring; ``dJ_dbound`` the sensitivity of J to the bound, by the scheme's own quadrature of
    the multiplier); None without bounds."""
    form = prob.case.formulation
    if not form.has_bounds:
        return None
    order = np.argsort(prob.tau_ctrl, kind="stable")
    t = prob.tau_ctrl[order] * tf
    quad = prob.point_quadrature(tf)
    out = {}
    if prob.bound:
        gmax = form.flight_path_max
        sg = prob.sin_gamma(blk)
        a, b = prob.g_rows["bound"]
        mu = multiplier_density(prob, lam_g[a:b], tf) * np.sqrt(np.clip(1.0 - sg ** 2, 0.0, None))
        gam = np.arcsin(sg)
        side = np.where(gmax - np.abs(gam) < ARC_SLACK, np.sign(gam), 0).astype(int)
        between = np.arcsin(np.clip(np.abs(_sin_gamma_between(prob, blk)), 0.0, 1.0)) - gmax
        out.update(flight_path_max=gmax, arcs=arcs(t, side[order], tf),
                   multipliers={"t": t.tolist(), "gamma": np.abs(mu[order]).tolist()},
                   flight_path={"t": t.tolist(), "gamma": gam[order].tolist()},
                   max_violation_between_points=float(max(0.0, np.max(between))),
                   dJ_dbound=-float(np.sum(quad * np.abs(mu))))
    if prob.heading_bounds is not None:
        lo, hi = prob.heading_bounds
        chi = prob.controls_at(blk)[0]
        side = np.where(hi - chi < ARC_SLACK, 1, np.where(chi - lo < ARC_SLACK, -1, 0))
        zeta = multiplier_density(prob, prob.controls_at(prob.layout.unpack(np.asarray(lam_x, float)))[0], tf)
        out.update(heading_dJ_dbound={"lo": float(np.sum(quad * np.abs(zeta) * (side < 0))),
                                      "hi": -float(np.sum(quad * np.abs(zeta) * (side > 0)))})
        out.update(heading=[lo, hi], heading_arcs=arcs(t, side[order], tf),
                   heading_multipliers={"t": t.tolist(), "chi": np.abs(zeta[order]).tolist()})
    return out
