"""The terrain spline: it reproduces an analytic Gaussian terrain with the orders a bicubic
interpolant must have, and scipy's evaluation and casadi.bspline (the direct engine's) of the
same knots and coefficients agree to rounding, second derivatives included."""
import casadi as ca
import numpy as np
import pytest

from ocp.case import domes_expr
from ocp.terrain import Surface, lattice, sample_on_lattice

HILLS = [{"height": 0.6, "x": 0.5, "y": 0.45, "sigma2": 0.03},
         {"height": 0.4, "x": 0.35, "y": 0.75, "sigma2": 0.02}]
EXACT = (lambda f: (lambda x, y: 1.0 + f(x, y)))(domes_expr(HILLS))
EXTENT = ((0.0, 1.0), (0.0, 1.0))
# Interpolation errors at spacing h = 0.01 on this terrain, measured at 2000 random points
# (sup-norm of the derivatives: |F| 1.6, |grad F| 3, |Hess F| 40): bounds with ~2x margin.
SPLINE_TOL_H001 = {"F": 1.2e-6, "grad": 2e-4, "hess": 0.15}


def _spline(h):
    xg, yg = lattice(EXTENT, h)
    return Surface("spline", xg, yg, sample_on_lattice(EXACT, xg, yg))


def _exact():
    xg, yg = lattice(EXTENT, 0.1)
    return Surface("exact", xg, yg, sample_on_lattice(EXACT, xg, yg), expr=EXACT)


def _points(n=2000, seed=0):
    return np.random.default_rng(seed).uniform(0.0, 1.0, (n, 2))


def test_spline_reproduces_gaussians():
    P = _points()
    err = np.abs(_spline(0.01).jet(P[:, 0], P[:, 1]) - _exact().jet(P[:, 0], P[:, 1])).max(axis=0)
    assert err[0] < SPLINE_TOL_H001["F"]
    assert max(err[1:3]) < SPLINE_TOL_H001["grad"]
    assert max(err[3:6]) < SPLINE_TOL_H001["hess"]


def test_spline_convergence_orders():
    """Halving h divides the value error by ~16 (O(h^4)), the gradient's by ~8, the Hessian's by ~4,
    on points away from the not-a-knot boundary rows."""
    P = np.random.default_rng(1).uniform(0.2, 0.8, (2000, 2))
    ex = _exact().jet(P[:, 0], P[:, 1])
    e1 = np.abs(_spline(0.02).jet(P[:, 0], P[:, 1]) - ex).max(axis=0)
    e2 = np.abs(_spline(0.01).jet(P[:, 0], P[:, 1]) - ex).max(axis=0)
    order = np.log2(e1 / e2)
    assert order[0] == pytest.approx(4.0, abs=0.5)
    assert min(order[1:3]) == pytest.approx(3.0, abs=0.5)
    assert min(order[3:6]) == pytest.approx(2.0, abs=0.5)


def test_casadi_bspline_matches_scipy_to_rounding():
    s = _spline(0.01)
    x, y = ca.MX.sym("x"), ca.MX.sym("y")
    F = s.casadi(x, y)
    g = ca.gradient(F, ca.vertcat(x, y))
    h = ca.hessian(F, ca.vertcat(x, y))[0]
    fun = ca.Function("jet", [x, y], [F, g[0], g[1], h[0, 0], h[0, 1], h[1, 1]])
    P = _points(200, seed=3)
    ref = s.jet(P[:, 0], P[:, 1])
    got = np.array([[float(v) for v in fun(px, py)] for px, py in P])
    scale = np.abs(ref).max(axis=0)
    # rounding: a few ulps of each quantity's magnitude
    assert np.all(np.abs(got - ref).max(axis=0) <= 1e-13 * np.maximum(scale, 1.0))


def test_exact_surface_jet_against_finite_differences():
    s = _exact()
    P = np.random.default_rng(4).uniform(0.1, 0.9, (50, 2))
    d = 1e-5
    j = s.jet(P[:, 0], P[:, 1])
    fx = (s(P[:, 0] + d, P[:, 1]) - s(P[:, 0] - d, P[:, 1])) / (2 * d)
    fyy = (s(P[:, 0], P[:, 1] + d) - 2 * s(P[:, 0], P[:, 1]) + s(P[:, 0], P[:, 1] - d)) / d ** 2
    np.testing.assert_allclose(j[:, 1], fx, atol=1e-8)
    np.testing.assert_allclose(j[:, 5], fyy, atol=1e-4)


def test_lattice_keeps_end_points():
    xg, yg = lattice(((0.0, 1.0), (-2.0, 1.0)), 0.3)
    assert xg[0] == 0.0 and xg[-1] == 1.0 and yg[0] == -2.0 and yg[-1] == 1.0
    assert xg.size == 4 and yg.size == 11
