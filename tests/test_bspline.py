"""ocp.bspline, the terrain's own B-spline code, against scipy.interpolate (the independent
reference): the same not-a-knot knots as RectBivariateSpline(s=0), coefficients and every partial
to second order equal to rounding, on uneven and even lattices from 4 x 4 up; the fit
interpolates; the derivative coefficients give the derivative (against scipy's NdBSpline, third
order included); points outside the knot range are clamped as fitpack clamps them."""
import numpy as np
import pytest
from scipy.interpolate import NdBSpline, RectBivariateSpline

from ocp import bspline as bs

EPS = np.finfo(float).eps
# Rounding allowance, in ulps of the largest coefficient per unit of h^-order (the basis values
# are O(1), a k-th partial carries h^-k); measured up to ~120 ulps on these lattices.
ROUND_ULPS = 512
PARTIALS = [(0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2)]


def _at(tx, ty, C, x, y, dx=0, dy=0):
    return bs.TensorSpline(tx, ty, C).at(x, y, ((dx, dy),))[..., 0]


def _on_grid(tx, ty, C, xs, ys, dx=0, dy=0):
    return bs.TensorSpline(tx, ty, C).on_grid(xs, ys, dx, dy)


def _lattice(nx, ny, seed):
    rng = np.random.default_rng(seed)
    xg = np.concatenate([[0.0], np.sort(rng.uniform(0.05, 1.25, nx - 2)), [1.3]])
    yg = np.linspace(-1.0, 2.0, ny)
    Z = np.sin(3 * xg)[:, None] * np.cos(2 * yg)[None, :] + 0.1 * rng.normal(size=(nx, ny))
    return xg, yg, Z


@pytest.mark.parametrize("nx,ny", [(4, 4), (5, 7), (26, 51), (101, 101)])
def test_fit_and_partials_match_scipy(nx, ny):
    xg, yg, Z = _lattice(nx, ny, nx * ny)
    ref = RectBivariateSpline(xg, yg, Z, kx=3, ky=3, s=0)
    tx, ty, C = bs.fit_grid(xg, yg, Z)
    assert np.array_equal(tx, ref.tck[0]) and np.array_equal(ty, ref.tck[1])
    scale = ROUND_ULPS * EPS * np.abs(C).max()
    h = min(np.diff(xg).min(), np.diff(yg).min())
    np.testing.assert_allclose(C, ref.tck[2].reshape(C.shape), rtol=0, atol=scale)
    np.testing.assert_allclose(_on_grid(tx, ty, C, xg, yg), Z, rtol=0, atol=scale)  # interpolates
    rng = np.random.default_rng(7)
    x, y = rng.uniform(0.0, 1.3, 500), rng.uniform(-1.0, 2.0, 500)
    x[:4], y[:4] = [0.0, 1.3, xg[2], xg[1]], [-1.0, 2.0, yg[1], yg[2]]  # the ends and knots
    xs = np.linspace(0.0, 1.3, 37)
    for dx, dy in PARTIALS:
        tol = scale / h ** (dx + dy)
        np.testing.assert_allclose(_at(tx, ty, C, x, y, dx, dy), ref.ev(x, y, dx=dx, dy=dy), rtol=0, atol=tol)
        np.testing.assert_allclose(_on_grid(tx, ty, C, xs, yg, dx, dy), ref(xs, yg, dx=dx, dy=dy), rtol=0, atol=tol)


def test_third_partials_match_ndbspline():
    xg, yg, Z = _lattice(12, 9, 3)
    tx, ty, C = bs.fit_grid(xg, yg, Z)
    nd = NdBSpline((tx, ty), C, 3)
    rng = np.random.default_rng(2)
    x, y = rng.uniform(0.0, 1.3, 300), rng.uniform(-1.0, 2.0, 300)
    h = min(np.diff(xg).min(), np.diff(yg).min())
    for nu in [(3, 0), (2, 1), (1, 2), (0, 3)]:
        got = _at(tx, ty, C, x, y, *nu)
        np.testing.assert_allclose(got, nd(np.column_stack([x, y]), nu=nu), rtol=0,
                                   atol=ROUND_ULPS * EPS * np.abs(C).max() / h ** 3)
        assert np.abs(got).max() > 1.0  # not trivially zero


def test_outside_points_are_clamped_as_fitpack():
    xg, yg, Z = _lattice(8, 8, 5)
    ref = RectBivariateSpline(xg, yg, Z, s=0)
    tx, ty, C = bs.fit_grid(xg, yg, Z)
    x, y = np.array([-0.5, 1.9, 0.3]), np.array([0.2, -3.0, 2.5])
    np.testing.assert_allclose(_at(tx, ty, C, x, y), ref.ev(x, y), rtol=0, atol=1e-13)
    np.testing.assert_allclose(_at(tx, ty, C, x, y),
                               _at(tx, ty, C, np.clip(x, 0.0, 1.3), np.clip(y, -1.0, 2.0)), rtol=0, atol=0)


def test_basis_is_a_partition_of_unity_and_banded_solve_is_exact():
    t = bs.interpolating_knots(np.linspace(0.0, 1.0, 11))
    cols, N = bs.basis(t, 3, np.linspace(0.0, 1.0, 1001))
    np.testing.assert_allclose(N.sum(axis=1), 1.0, rtol=0, atol=4 * EPS)
    assert np.all(N >= 0)
    B = bs.design_matrix(t, 3, np.linspace(0.0, 1.0, 11))
    R = np.random.default_rng(0).normal(size=(11, 3))
    np.testing.assert_allclose(B @ bs.solve_banded_totally_positive(B, R), R, rtol=0, atol=1e-13)


def test_too_few_nodes_is_an_error():
    with pytest.raises(ValueError, match="at least 4 nodes"):
        bs.interpolating_knots([0.0, 1.0, 2.0])


@pytest.mark.parametrize("n", [4, 5, 17, 1600])
def test_curve_is_cubicspline_not_a_knot(n):
    from scipy.interpolate import CubicSpline
    rng = np.random.default_rng(n)
    x = np.cumsum(rng.uniform(0.01, 1.0, n))
    Y = np.column_stack([np.sin(x), np.cos(3 * x) + 0.1 * rng.normal(size=n)])
    t, c = bs.interpolate_curve(x, Y)
    xx = np.linspace(x[0], x[-1], 997)
    np.testing.assert_allclose(bs.evaluate_curve(t, c, xx), CubicSpline(x, Y)(xx), rtol=0, atol=1e-12)
    np.testing.assert_allclose(bs.evaluate_curve(t, c, x), Y, rtol=0, atol=1e-13)
