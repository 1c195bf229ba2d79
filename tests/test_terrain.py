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


# The jet spline's coefficients are refitted by sparse solves (ocp.terrain.refit). Measured, of
# the largest value of each: (S, S_x, S_y) 8e-16; their second derivatives (S's second and third
# partials) 3.4e-12 and 1.7e-12 on two-hills, 1.1e-11 and 2.4e-12 on an uneven lattice with
# close knots (rounding in the fit, amplified by differentiating twice over short intervals).
JET_SPLINE_RTOL = 1e-13
DERIVATIVE_RTOL = 1e-10
# On a knot line the Hessian is the one-sided limit from above: one ulp further it differs only
# by rounding of the second derivatives (measured 4e-16 relative).
ONE_SIDED_RTOL = 1e-9


def _nonuniform_spline():
    """A spline on an uneven lattice (the refit must not assume equal knot spacing)."""
    xg = np.sort(np.r_[0.0, 1.0, np.random.default_rng(5).uniform(0.0, 1.0, 30)])
    yg = np.linspace(0.0, 1.0, 26) ** 1.5
    return Surface("spline", xg, yg, sample_on_lattice(EXACT, xg, yg))


@pytest.mark.parametrize("make", [lambda: _spline(0.01), _nonuniform_spline])
def test_jet_spline_is_the_spline_and_its_gradient(make):
    """Surface.jet_bspline (the direct engine's terrain) gives scipy's S, S_x, S_y to rounding,
    at random points and exactly on knots; the second derivatives of its S_x, S_y outputs are
    S's third partials (scipy NdBSpline on the same knots and coefficients) away from knot
    lines, and those of its S output are S's second partials."""
    from scipy.interpolate import NdBSpline
    s = make()
    x, y = ca.MX.sym("x"), ca.MX.sym("y")
    jet = s.jet_bspline(x, y, "binary")
    pos = ca.vertcat(x, y)
    fun = ca.Function("g", [x, y], [jet, ca.hessian(jet[0], pos)[0], ca.hessian(jet[1], pos)[0],
                                    ca.hessian(jet[2], pos)[0]])
    P = _points(300, seed=6)
    kx, ky = s.tx[4:-4], s.ty[4:-4]
    on_knots = np.c_[np.resize(kx, 40), np.resize(ky, 40)]
    Q = np.r_[P, on_knots]
    got = np.array([fun(px, py)[0].full().ravel() for px, py in Q])
    ref = s.jet(Q[:, 0], Q[:, 1])
    assert np.all(np.abs(got - ref[:, :3]).max(axis=0) <= JET_SPLINE_RTOL * np.abs(ref[:, :3]).max(axis=0))
    hs = np.array([fun(px, py)[1].full() for px, py in P])
    ref_hs = ref[:300, [3, 4, 4, 5]].reshape(300, 2, 2)
    assert np.abs(hs - ref_hs).max() <= DERIVATIVE_RTOL * np.abs(ref_hs).max()
    nd = NdBSpline((s.tx, s.ty), s.c, 3)
    third = {ij: nd(P, nu=list(ij)) for ij in ((3, 0), (2, 1), (1, 2), (0, 3))}
    hx = np.array([fun(px, py)[2].full() for px, py in P])
    hy = np.array([fun(px, py)[3].full() for px, py in P])
    ref_hx = np.stack([np.stack([third[3, 0], third[2, 1]], -1), np.stack([third[2, 1], third[1, 2]], -1)], 1)
    ref_hy = np.stack([np.stack([third[2, 1], third[1, 2]], -1), np.stack([third[1, 2], third[0, 3]], -1)], 1)
    scale = max(np.abs(ref_hx).max(), np.abs(ref_hy).max())
    assert max(np.abs(hx - ref_hx).max(), np.abs(hy - ref_hy).max()) <= DERIVATIVE_RTOL * scale


def test_jet_spline_hessian_evaluates_on_knot_lines():
    """The exact Hessian through the jet spline evaluates with both coordinates on knot lines,
    where AD through casadi.bspline needs a degree-0 spline at a knot (CasADi 3.8.2 aborts the
    process there). Run in a child process, so a regression reports instead of killing the test
    session; the Hessian is finite and equals the one-sided limit from above (the spline's
    right-continuous convention), to rounding."""
    import subprocess
    import sys
    code = """if 1:
        import math, casadi as ca, numpy as np
        from tests.test_terrain import ONE_SIDED_RTOL, _spline
        s = _spline(0.01)
        x, y = ca.MX.sym("x"), ca.MX.sym("y")
        jet = s.jet_bspline(x, y, "binary")
        h = ca.Function("h", [x, y], [ca.hessian(jet[0] + jet[1] + 2 * jet[2], ca.vertcat(x, y))[0]])
        kx, ky = float(s.tx[20]), float(s.ty[33])
        at = h(kx, ky).full()
        above = h(math.nextafter(kx, 2.0), math.nextafter(ky, 2.0)).full()
        assert np.all(np.isfinite(at)), at
        assert np.abs(at - above).max() <= ONE_SIDED_RTOL * np.abs(above).max(), (at, above)
        print("ok")
    """
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=__import__("pathlib").Path(__file__).resolve().parents[1])
    assert r.returncode == 0 and r.stdout.strip() == "ok", (r.returncode, r.stderr[-2000:])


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


def _cell_jet(s, P):
    """Value, gradient, Hessian and third partials from the cell table (MX knot search, SX
    polynomial) at points P (n, 2)."""
    from ocp.terrain import CELL_WIDTH, cell_polynomial
    x, y, row = ca.SX.sym("x"), ca.SX.sym("y"), ca.SX.sym("row", CELL_WIDTH)
    pos = ca.vertcat(x, y)
    F = cell_polynomial(row, x, y)
    g = ca.gradient(F, pos)
    h = ca.hessian(F, pos)[0]
    third = [ca.gradient(h[0, 0], pos), ca.gradient(h[1, 1], pos)]  # (xxx, xxy), (xyy, yyy)
    pt = ca.Function("pt", [x, y, row], [ca.vertcat(F, g, h[0, 0], h[0, 1], h[1, 1], third[0], third[1])])
    X, Y = ca.MX.sym("X", 1, len(P)), ca.MX.sym("Y", 1, len(P))
    fun = ca.Function("jet", [X, Y], [pt.map(len(P))(X, Y, s.cells_mx(X, Y))])
    return np.asarray(fun(P[:, 0][None, :], P[:, 1][None, :])).T


# The cell table's Taylor coefficients come from the derivative splines' coefficients (ocp.terrain.
# cell_table). Measured against scipy, of the largest value of each (spacing 0.01 / the uneven
# lattice): S 6e-16 / 6e-16, S_x and S_y 7e-15 / 4e-15, second partials 1.4e-13 / 1.9e-13, third
# partials 2.9e-12 / 5.2e-12.
CELL_TABLE_RTOL = 1e-13  # S and its gradient: a few tens of ulps of the largest value
CELL_SECOND_RTOL = 1e-11  # second partials, and the third ones (differentiated over short cells)


@pytest.mark.parametrize("make", [lambda: _spline(0.01), _nonuniform_spline])
def test_cell_table_is_the_spline(make):
    """The cell table (one bicubic per knot cell, the direct engine's terrain) is scipy's spline:
    value and gradient to rounding, second partials, at random points and exactly on knots (the
    spline is C^2 there, so either cell gives them); third partials against scipy's NdBSpline on
    the same knots and coefficients away from knot lines (they jump across them)."""
    from scipy.interpolate import NdBSpline
    s = make()
    P = _points(300, seed=7)
    on_knots = np.c_[np.resize(s.tx[4:-4], 40), np.resize(s.ty[4:-4], 40)]
    Q = np.r_[P, on_knots]
    got, ref = _cell_jet(s, Q), s.jet(Q[:, 0], Q[:, 1])
    scale = np.abs(ref).max(axis=0)
    assert np.all(np.abs(got[:, :3] - ref[:, :3]).max(axis=0) <= CELL_TABLE_RTOL * scale[:3])
    assert np.all(np.abs(got[:, 3:6] - ref[:, 3:6]).max(axis=0) <= CELL_SECOND_RTOL * scale[3:6])
    nd = NdBSpline((s.tx, s.ty), s.c, 3)
    third = np.stack([nd(P, nu=list(ij)) for ij in ((3, 0), (2, 1), (1, 2), (0, 3))], axis=1)
    assert np.abs(got[:300, 6:] - third).max() <= CELL_SECOND_RTOL * np.abs(third).max()


def test_cell_lookup_has_no_derivative():
    """The knot search and the table index are data selection: the derivative of the selected rows
    with respect to the points is structurally zero, so every derivative of the terrain is the
    polynomial's (otherwise IPOPT's derivatives would differentiate the lookup)."""
    s = _spline(0.05)
    X, Y = ca.MX.sym("X", 1, 5), ca.MX.sym("Y", 1, 5)
    rows = s.cells_mx(X, Y)
    assert ca.jacobian(ca.vec(rows), ca.vertcat(X.T, Y.T)).nnz() == 0
