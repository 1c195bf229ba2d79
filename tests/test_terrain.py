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


# On a knot line the engine's Hessian is the one-sided limit from above: one ulp above the knot it
# differs only by rounding (measured 1.2e-15 relative on two-hills, every point on knot lines of
# both axes).
ONE_SIDED_RTOL = 1e-9


def _nonuniform_spline():
    """A spline on an uneven lattice (the cell table must not assume equal knot spacing)."""
    xg = np.sort(np.r_[0.0, 1.0, np.random.default_rng(5).uniform(0.0, 1.0, 30)])
    yg = np.linspace(0.0, 1.0, 26) ** 1.5
    return Surface("spline", xg, yg, sample_on_lattice(EXACT, xg, yg))


def test_direct_engine_hessian_evaluates_on_knot_lines():
    """IPOPT's exact Hessian of the direct engine evaluates with every collocation point on knot
    lines of both axes, where AD through casadi.bspline needs a degree-0 spline at a knot
    (CasADi 3.8.2 aborts the process there; the engine's terrain is the cell table, with no
    B-spline at all). Run in a child process, so a regression reports instead of killing the
    test session; the Hessian is finite and equals its value one ulp above the knots (the knot
    search picks the cell above a knot, the B-spline's right-continuous convention: the third
    partials that the Hessian of dynamics on the gradient holds jump across knot lines)."""
    import subprocess
    import sys
    code = """if 1:
        import math, numpy as np
        from ocp.case import load_case
        from ocp.direct import DirectProblem
        from tests.test_terrain import ONE_SIDED_RTOL
        case = load_case("two-hills")
        P = DirectProblem(case, intervals=10)
        w, _ = P.initial_point()
        blk = P.layout.unpack(w)
        kx, ky = case.F.tx[4:-4], case.F.ty[4:-4]
        on = blk["Xc"].copy()
        on[0] = (kx[np.arange(on.shape[1]) % kx.size] - P.origin[0]) / P.L_s
        on[1] = (ky[(7 * np.arange(on.shape[1])) % ky.size] - P.origin[1]) / P.L_s
        lam = np.random.default_rng(0).normal(size=P.ng)
        hess = P.derivatives["hess_lag"]
        def at(xc):
            b = dict(blk, Xc=xc)
            return hess(P.layout.pack(b), [case.K, 1.0], 1.0, lam).full()
        h_on, h_off = at(on), at(np.nextafter(on, 2.0))
        assert np.all(np.isfinite(h_on))
        assert np.abs(h_on - h_off).max() <= ONE_SIDED_RTOL * np.abs(h_off).max(), np.abs(h_on - h_off).max()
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


def _brute_force_cell(b, p):
    """The knot cell of p by exhaustive search over the breakpoints b: the largest i in
    [0, len(b) - 2] with b[i] <= p (0 below b[0], the last cell at and beyond b[-1]): the
    B-spline's right-continuous convention that casadi.low implements."""
    below = np.nonzero(b[:-1] <= p)[0]
    return int(below[-1]) if below.size else 0


@pytest.mark.parametrize("make", [lambda: _spline(0.01), _nonuniform_spline])
def test_cell_lookup_is_the_brute_force_search(make):
    """Surface.cells_mx (binary knot search, table read by an interpolant over the cell index)
    selects the row of the cell a brute-force search finds, bitwise, at every breakpoint, one ulp
    either side of it (cell edges), the extent's ends (the not-a-knot end cells are two lattice
    steps wide), just outside the extent and at random points."""
    s = make()
    bx, by, rows = s.cell_table()

    def probes(b, rng):
        edges = np.concatenate([b, np.nextafter(b, -np.inf), np.nextafter(b, np.inf)])
        return np.concatenate([edges, [b[0] - 1e-3, b[-1] + 1e-3], rng.uniform(b[0], b[-1], 50)])
    rng = np.random.default_rng(3)
    px, py = probes(bx, rng), probes(by, rng)
    n = max(px.size, py.size)
    px, py = np.resize(px, n), np.resize(py, n)[::-1].copy()  # every x probe against varied y
    X, Y = ca.MX.sym("X", 1, n), ca.MX.sym("Y", 1, n)
    got = np.asarray(ca.Function("look", [X, Y], [s.cells_mx(X, Y)])(px[None, :], py[None, :]))
    cells = [_brute_force_cell(bx, x) * (len(by) - 1) + _brute_force_cell(by, y) for x, y in zip(px, py)]
    assert np.array_equal(got, rows[cells].T)


def test_cell_reader_returns_each_row_bitwise():
    """The interpolant that reads the table (ocp.terrain.cell_reader) returns row i itself at the
    integer index i, for every row, the last one (where the interpolant's grid ends) included."""
    from ocp.terrain import cell_reader
    rows = _spline(0.05).cell_table()[2]
    got = np.asarray(cell_reader(rows).map(rows.shape[0])(np.arange(rows.shape[0], dtype=float)[None, :]))
    assert np.array_equal(got, rows.T)
