"""A given path on a case: the curve through its points, whether it can be flown, and its cost.

**The curve.** The points are joined by the not-a-knot cubic spline through them in their
chord length (:func:`ocp.bspline.interpolate_curve`, the interpolant the judge's path distance
uses); with fewer than 4 points, by straight segments. Points repeated one after the other are
one point of the curve.

**The cost two ways** (Eq. 17: J = integral of w dt with w = (1-K) + K M):

* re-timed at the optimal speed law: V = vmax along the whole path (Eqs. 26-28: S < 0, so the
  optimal speed is V_max; for a fixed ground track every stretch is flown fastest at vmax, the
  ground velocities reachable at V <= vmax being nested sets), so a planner that knows no time is
  judged on its geometry alone. The time to make the ground step r'(u) du at air speed V on the
  surface with wind W is Eq. (3) of :mod:`compare.referee.metric`
  (:func:`~compare.referee.metric.step_time`: (V^2 - W^T A W) T^2 + 2 (d^T A W) T - d^T A d = 0
  with A = I + grad F grad F^T, Eqs. 1, 11-12, 15), so J = integral of w(r(u)) T(r'(u)) du;
* with the times given (:func:`given_times_cost`): the same curve flown in the given time between
  each two points, and the mean speeds this implies, checked against [vmin, vmax].

Each integral is 4-point Gauss-Legendre on about :data:`QUAD_INTERVALS` pieces of the parameter
(ending on every given point); its error is estimated by the same rule on half as many pieces
(the value reported is the finer one's). The curve between the points is the interpolant's
choice, so the re-timed J also carries the interpolation's error, estimated as the difference to
the same J of the spline through every other point (first and last kept): for a smooth path
sampled finely this overestimates the full spline's error (the spline's error falls as h^4, so
the coarser one's is ~16 times larger; measured on two-hills' minima sampled at 50 points: 6e-10
against an estimate of 3e-8, 9e-7 against 5e-5).
"""
import math
from dataclasses import dataclass

import numpy as np

from ocp.bspline import differentiate, evaluate_curve, interpolate_curve
from compare.referee import metric as rm

ENDPOINT_TOL = 1e-5  # / the extent's diagonal: how far the path's first and last points may lie
# from the case's start and goal. Coordinates printed to 6 significant digits are within 5e-6 of
# their size (on jacksboro, 20 km coordinates in a 17 km diagonal: 6e-6 diagonals); a path that
# stops this short of the goal costs about this fraction of J less (w and the speed change little
# over such a step), a tenth of the judge's default tolerance (compare.judging.verdict.DEFAULT_TOL)
EXTENT_SLACK = 1e-12  # / the extent's side: points this far outside the extent are rounding, not outside
SPEED_TOL = 1e-2  # relative: the mean speed implied by given times may leave [vmin, vmax] by this
# much. The mean over an interval is its curve's length at vmax over the given time, and that
# length is the interpolant's between two points: for two-hills' minima flown at vmax and sampled
# at 50 of their nodes with their times the means stay within 3e-5 of vmax, at 20 nodes within
# 1.2e-3 (extremal 5, sparsely sampled along 2.1 time units); times printed to 6 significant digits
# move them by ~1e-5. A planner flying more than 1 % above vmax is not flying this vehicle
QUAD_INTERVALS = 4000  # Gauss-Legendre pieces of the parameter: on a path as long as the unit
# square's diagonal they are 3.5e-4 long, a few to a piece of the terrain's 0.01 lattice, so the
# quadrature (error ~ h^8 inside a lattice cell, ~h^4 at its knot lines, where the spline
# terrain's third derivative jumps) is far below the interpolation's error (measured: 1e-12 on
# two-hills)
GAUSS_NODES, GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(4)
SPLINE_POINTS = 4  # the fewest points joined by a cubic spline (not-a-knot needs 4)


class Curve:
    """The curve r(u) through points (x[k], y[k]) at increasing parameters u[k] (module
    docstring): ``at(u)`` gives (x, y), ``velocity(u)`` (dx/du, dy/du)."""

    def __init__(self, u, x, y):
        self.u = np.asarray(u, float)
        self.xy = np.column_stack([np.asarray(x, float), np.asarray(y, float)])
        self.spline = self.u.size >= SPLINE_POINTS
        if self.spline:
            self.knots, self.coef = interpolate_curve(self.u, self.xy)
            self.dcoef, self.dknots, _ = differentiate(self.knots, 3, self.coef, 1)

    def at(self, uu):
        uu = np.asarray(uu, float)
        if self.spline:
            xy = evaluate_curve(self.knots, self.coef, uu)
        else:
            xy = np.column_stack([np.interp(uu, self.u, self.xy[:, 0]), np.interp(uu, self.u, self.xy[:, 1])])
        return xy[:, 0], xy[:, 1]

    def velocity(self, uu):
        uu = np.asarray(uu, float)
        if self.spline:
            d = evaluate_curve(self.dknots, self.dcoef, uu, p=2)
            return d[:, 0], d[:, 1]
        k = np.clip(np.searchsorted(self.u, uu, side="right") - 1, 0, self.u.size - 2)
        du = np.diff(self.u)[k]
        return np.diff(self.xy[:, 0])[k] / du, np.diff(self.xy[:, 1])[k] / du


def distinct_points(x, y):
    """(x, y) without the points that repeat the one before, and the index of each given point's
    distinct point."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    keep = np.concatenate([[True], (np.diff(x) != 0) | (np.diff(y) != 0)])
    return x[keep], y[keep], np.cumsum(keep) - 1


def geometric_curve(x, y):
    """The :class:`Curve` through the distinct points in their chord length."""
    x, y, _ = distinct_points(x, y)
    u = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    return Curve(u, x, y)


def _pieces(u, n):
    """The ends of about n pieces of [u[0], u[-1]], equal within each interval [u[k], u[k+1]]
    and ending on every u[k]; and the index of each u[k] among the ends."""
    total = u[-1] - u[0]
    counts = np.maximum(1, np.ceil(n * np.diff(u) / total).astype(int))
    ends = np.concatenate([np.linspace(a, b, m + 1)[:-1] for a, b, m in zip(u[:-1], u[1:], counts)] + [u[-1:]])
    return ends, np.concatenate([[0], np.cumsum(counts)])


def _retimed(case, curve, n):
    """(cumulative J, cumulative t, the piece ends, the index of each curve node among them) of
    ``curve`` flown at vmax, on about n Gauss-Legendre pieces."""
    ends, at_nodes = _pieces(curve.u, n)
    h = np.diff(ends)
    uq = (ends[:-1, None] + h[:, None] * (0.5 * (GAUSS_NODES + 1.0))[None, :]).ravel()
    wq = (0.5 * h[:, None] * GAUSS_WEIGHTS[None, :]).ravel()
    x, y = curve.at(uq)
    dx, dy = curve.velocity(uq)
    a11, a12, a22, w, u, v, _ = rm.fields_at(case, x, y)
    T = rm.step_time(a11, a12, a22, u, v, dx, dy, case.vmax) * wq  # Eq. (3), per quadrature node

    def cumulative(q):
        return np.concatenate([[0.0], np.cumsum(q.reshape(h.size, -1).sum(axis=1))])
    return cumulative(w * T), cumulative(T), ends, at_nodes


@dataclass(frozen=True)
class Retimed:
    """The path flown at vmax: ``J`` and ``tf``, their quadrature and interpolation error
    estimates (absolute; ``J_error`` their sum), the flight ``t``, ``x``, ``y`` at the ends of
    the quadrature pieces (the path the judge compares with the extremals), and the cumulative
    ``J_at`` and ``t_at`` at each given point."""
    J: float
    tf: float
    quadrature_error: float
    interpolation_error: float
    J_error: float
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    J_at: np.ndarray
    t_at: np.ndarray

    def to_json(self):
        return {"J": self.J, "tf": self.tf, "J_error": self.J_error, "quadrature_error": self.quadrature_error,
                "interpolation_error": self.interpolation_error, "speed": "vmax"}


def every_other(x, y):
    """Every other point, the first and the last kept."""
    idx = list(range(0, len(x), 2))
    if idx[-1] != len(x) - 1:
        idx.append(len(x) - 1)
    return np.asarray(x)[idx], np.asarray(y)[idx]


def retimed_cost(case, x, y):
    """:class:`Retimed` of the points (x, y) on ``case`` (module docstring)."""
    curve = geometric_curve(x, y)
    Jc, tc, ends, at_nodes = _retimed(case, curve, 2 * QUAD_INTERVALS)
    J1 = _retimed(case, curve, QUAD_INTERVALS)[0][-1]
    xs, ys, index = distinct_points(x, y)
    interp = 0.0
    if xs.size > 2:
        interp = abs(_retimed(case, geometric_curve(*every_other(xs, ys)), QUAD_INTERVALS)[0][-1] - Jc[-1])
    quad = abs(Jc[-1] - J1)
    px, py = curve.at(ends)
    k = at_nodes[index]
    return Retimed(float(Jc[-1]), float(tc[-1]), float(quad), float(interp), float(quad + interp), tc, px, py,
                   Jc[k], tc[k])


def given_times_cost(case, retimed, x, y, t):
    """The flight with the given times t at the given points (x, y): ``{"J", "tf", "J_error",
    "speed": {"min", "max", "vmin", "vmax", "tolerance", "within", "what"}, "reasons"}``. Between
    two given points the vehicle flies the curve (the re-timed path's) in the given time at a
    constant fraction of its vmax time there, so its mean speed over the interval is
    vmax dt_vmax / dt (dt_vmax from Eq. 3) and its cost dt / dt_vmax times the interval's J at
    vmax; an interval with no length is a hover, at speed 0, costing w dt (Eq. 17). The times are
    known only at the points, so the speeds checked against [vmin, vmax] (beyond
    :data:`SPEED_TOL`; the reasons say where) are these means: a mean above vmax (below vmin)
    puts the speed above (below) it somewhere in the interval."""
    x, y, t = (np.asarray(v, float) for v in (x, y, t))
    dt = np.diff(t)
    dt_v, dJ_v = np.diff(retimed.t_at), np.diff(retimed.J_at)
    hover = dt_v == 0
    w0 = (1.0 - case.K) + case.K * case.M(x[:-1], y[:-1])  # Eq. (17) where the vehicle hovers
    ratio = dt_v / dt  # the mean speed / vmax over each interval
    J = float(np.sum(np.where(hover, w0 * dt, dJ_v / np.where(hover, 1.0, ratio))))
    V = case.vmax * ratio
    reasons = []
    hi, lo = int(np.argmax(V)), int(np.argmin(V))

    def where(k):
        return (f"between t = {t[k]:.6g} and {t[k + 1]:.6g}, from (x, y) = ({x[k]:.6g}, {y[k]:.6g}) "
                f"to ({x[k + 1]:.6g}, {y[k + 1]:.6g})")
    if V[hi] > case.vmax * (1 + SPEED_TOL):
        reasons.append(f"the given times imply a mean speed of {V[hi]:.6g} {where(hi)}, above vmax = {case.vmax:.6g}")
    if V[lo] < case.vmin * (1 - SPEED_TOL):
        reasons.append(f"the given times imply a mean speed of {V[lo]:.6g} {where(lo)}, below vmin = {case.vmin:.6g}")
    scale = J / retimed.J if retimed.J else 1.0
    return {"J": J, "tf": float(t[-1] - t[0]), "J_error": retimed.J_error * scale,
            "speed": {"min": float(V[lo]), "max": float(V[hi]), "vmin": case.vmin, "vmax": case.vmax,
                      "tolerance": SPEED_TOL, "within": not reasons, "what": "the mean over each interval"},
            "reasons": reasons}


NO_BOUNDS = ("none stated: tfcheck's cases have no state, altitude or heading-rate bounds; the path is "
             "checked against the terrain's extent and, with times, the vehicle's speeds")


def feasibility(case, x, y):
    """Whether the points (x, y) make a path of ``case``: ``{"start_miss", "goal_miss"} (distances
    / the extent's diagonal), "on_extent", "bounds", "tolerances", "reasons"}``. The whole curve
    through them (at :data:`QUAD_INTERVALS` points) must lie on the extent."""
    diag = case.diagonal
    reasons = []
    out = {}
    for key, point, k in (("start", case.start, 0), ("goal", case.goal, -1)):
        miss = math.hypot(x[k] - point[0], y[k] - point[1]) / diag
        out[f"{key}_miss"] = miss
        if not miss <= ENDPOINT_TOL:
            verb = "starts" if key == "start" else "ends"
            reasons.append(f"the path {verb} at (x, y) = ({x[k]:.6g}, {y[k]:.6g}), {miss:.3g} diagonals from the "
                           f"{key} ({point[0]:.6g}, {point[1]:.6g}); the tolerance is {ENDPOINT_TOL:g}")
    curve = geometric_curve(x, y)
    px, py = curve.at(np.linspace(curve.u[0], curve.u[-1], QUAD_INTERVALS + 1))
    px, py = np.concatenate([np.asarray(x, float), px]), np.concatenate([np.asarray(y, float), py])
    (x0, x1), (y0, y1) = case.extent
    sx, sy = EXTENT_SLACK * (x1 - x0), EXTENT_SLACK * (y1 - y0)
    out_x = (px < x0 - sx) | (px > x1 + sx)
    out_y = (py < y0 - sy) | (py > y1 + sy)
    outside = out_x | out_y
    out["on_extent"] = not bool(outside.any())
    if outside.any():
        i = int(np.argmax(outside))
        side = (f"x = {px[i]:.6g} outside [{x0:g}, {x1:g}]" if out_x[i] else f"y = {py[i]:.6g} outside [{y0:g}, {y1:g}]")
        given = " (a given point)" if i < len(x) else " (on the curve through the points)"
        reasons.append(f"the path leaves the terrain's extent at (x, y) = ({px[i]:.6g}, {py[i]:.6g}){given}: {side}")
    out.update(bounds=NO_BOUNDS, tolerances={"endpoint": ENDPOINT_TOL, "extent_slack": EXTENT_SLACK},
               reasons=reasons)
    return out
