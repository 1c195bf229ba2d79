"""Paths as curves: a path's nodes interpolated densely in t, then resampled by arc length, so
that two discretisations of one curve (collocation nodes, integrator steps) compare as curves,
not as samples at different times. The judge's path distance (:mod:`compare.judging.match`) and
the direct engine's refinement estimate (:mod:`ocp.direct.driver`) both measure paths this way,
and compare costates by :func:`costate_gap`. Lengths are in the case's length unit."""
import numpy as np

from .bspline import evaluate_curve, interpolate_curve

RESAMPLE_POINTS = 401  # points per path after arc-length resampling
DENSE_POINTS = 4001  # a path is first interpolated by cubic splines in t onto this many points: an
# adaptive integrator's nodes can be 0.1 apart, where linear interpolation would err by
# h^2 curvature / 8 ~ 1e-3; the cubic's O(h^4) error is ~1e-7, below every path tolerance


def resample_by_arclength(x, y, n=RESAMPLE_POINTS):
    """(n, 2) points equally spaced in arc length along the polyline (x, y)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    seg = np.hypot(np.diff(x), np.diff(y))
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] == 0.0:
        return np.column_stack([np.full(n, x[0]), np.full(n, y[0])])
    keep = np.concatenate([[True], seg > 0])
    u = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(u, s[keep], x[keep]), np.interp(u, s[keep], y[keep])])


def densify(path, n=DENSE_POINTS):
    """(x, y) of a path dict interpolated by not-a-knot cubic splines in ``t``
    (:func:`ocp.bspline.interpolate_curve`) onto ``n`` points (when it has at least 4 nodes with
    increasing t), else its nodes as they are."""
    x, y = np.asarray(path["x"], float), np.asarray(path["y"], float)
    t = np.asarray(path.get("t", []), float)
    if t.size != x.size or t.size < 4:
        return x, y
    keep = np.concatenate([[True], np.diff(t) > 0])
    t, x, y = t[keep], x[keep], y[keep]
    if t.size < 4:
        return x, y
    tt = np.linspace(t[0], t[-1], n)
    knots, c = interpolate_curve(t, np.column_stack([x, y]))
    xy = evaluate_curve(knots, c, tt)
    return xy[:, 0], xy[:, 1]


def path_curve(path, n=RESAMPLE_POINTS):
    """A path (dict with t, x, y) as ``n`` points equally spaced in arc length, after it is
    interpolated densely in t (:func:`densify`): what :func:`path_distance` compares."""
    return resample_by_arclength(*densify(path), n)


def curve_distance(pa, pb):
    """Largest distance between corresponding points of two :func:`path_curve` results."""
    return float(np.max(np.hypot(*(pa - pb).T)))


def costate_gap(s, lam, s_ref, lam_ref):
    """max |lambda - lambda_ref| / max |lambda_ref| over both components: ``lam`` = (lambda_x,
    lambda_y) at the normalised times ``s`` (t / tf), ``lam_ref`` likewise at ``s_ref``, linearly
    interpolated onto ``s``. The judge compares a direct solution with its extremal this way, the
    direct engine one refinement level with the level before."""
    diff = scale = 0.0
    for v, v_ref in zip(lam, lam_ref):
        v, v_ref = np.asarray(v, float), np.asarray(v_ref, float)
        diff = max(diff, float(np.max(np.abs(v - np.interp(s, s_ref, v_ref)))))
        scale = max(scale, float(np.max(np.abs(v_ref))))
    return diff / max(scale, 1e-300)
