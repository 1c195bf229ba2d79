"""Tensor-product B-splines in NumPy: the terrain's interpolating bicubic spline and its partials.

The case's spline surfaces (:class:`ocp.terrain.Surface`) are the not-a-knot interpolating
splines of degree p = 3 of their lattice values (what ``scipy.interpolate.RectBivariateSpline``
with s = 0 builds: the same knots, coefficients equal to rounding, tested in
``tests/test_bspline.py``), written here so that a run does not import scipy.interpolate (with
scipy.special and scipy.optimize behind it, 0.1-0.15 s of start-up on this machine):

* :func:`interpolating_knots`: p + 1 fold end knots and the lattice's interior points less the
  first and last (p - 1) / 2 of each end ("not a knot": the first and last two cells of each axis
  are one polynomial piece);
* :func:`fit_grid`: coefficients C with S(xg[i], yg[j]) = Z[i, j], by the two collocation systems
  C = Bx^-1 Z By^-T, each solved by banded Gaussian elimination without pivoting (stable here:
  B-spline collocation matrices are totally positive; de Boor ch. XIII, the routine SPLINT);
* :func:`basis`: the p + 1 nonzero basis functions at points (Cox-de Boor recursion; de Boor,
  "A Practical Guide to Splines", 2001, ch. IX; Piegl & Tiller, "The NURBS Book", A2.2);
* :func:`differentiate`: the m-th derivative spline's coefficients, differences of c taken
  first (de Boor ch. X), as fitpack's ``parder`` does, so no large terms cancel;
* :class:`TensorSpline`: S and its partials at points or on a tensor grid;
* :func:`interpolate_curve` / :func:`evaluate_curve`: the one-dimensional not-a-knot cubic
  interpolant of values on increasing nodes (what ``scipy.interpolate.CubicSpline`` gives with
  its default not-a-knot ends: the same function to rounding, tested), for the harness's paths.

Points outside the knot range are clamped onto it, as fitpack's evaluators do.
"""
import numpy as np


def interpolating_knots(x, p=3):
    """Not-a-knot knots of the degree-``p`` (odd) interpolating spline on increasing nodes x."""
    x = np.asarray(x, float)
    if p % 2 != 1 or len(x) < p + 1:
        raise ValueError(f"an interpolating spline of odd degree {p} needs at least {p + 1} nodes")
    h = (p - 1) // 2
    inner = x[1 + h:len(x) - 1 - h]
    return np.concatenate([np.full(p + 1, x[0]), inner, np.full(p + 1, x[-1])])


def _span(t, p, x):
    """Index li of the knot span [t[li], t[li+1]) holding each x (clamped into the spline's range;
    the right end belongs to the last span)."""
    nb = len(t) - p - 1
    xc = np.clip(x, t[p], t[nb])
    return np.clip(np.searchsorted(t, xc, side="right") - 1, p, nb - 1), xc


def basis(t, p, x):
    """(cols, N): for each point of x the indices of its p + 1 nonzero basis functions (those of
    its knot span li: li - p ... li) and their values, both of shape (len(x), p + 1), by the
    Cox-de Boor recursion (module docstring)."""
    x = np.asarray(x, float).ravel()
    li, xc = _span(t, p, x)
    N = np.zeros((x.size, p + 1))
    N[:, 0] = 1.0
    left = np.empty((x.size, p + 1))
    right = np.empty((x.size, p + 1))
    for j in range(1, p + 1):
        left[:, j] = xc - t[li + 1 - j]
        right[:, j] = t[li + j] - xc
        saved = np.zeros(x.size)
        for r in range(j):
            temp = N[:, r] / (right[:, r + 1] + left[:, j - r])
            N[:, r] = saved + right[:, r + 1] * temp
            saved = left[:, j - r] * temp
        N[:, j] = saved
    return li[:, None] - p + np.arange(p + 1)[None, :], N


def design_matrix(t, p, x):
    """Dense collocation matrix B (len(x), len(t) - p - 1): B[i, k] = B_k(x[i])."""
    cols, N = basis(t, p, x)
    B = np.zeros((N.shape[0], len(t) - p - 1))
    B[np.arange(N.shape[0])[:, None], cols] = N
    return B


def differentiate(t, p, c, m, axis=0):
    """(c_m, t_m, p - m): the coefficients, knots t[m:len(t) - m] and degree of the m-th
    derivative along ``axis`` of the spline with knots t, degree p and coefficients c, by
    repeated differences taken first and scaled after, as fitpack's ``parder`` does (de Boor
    ch. X: S' = sum_i p (c_i+1 - c_i) / (t_i+p+1 - t_i+1) B_i,p-1), so the large terms of a
    derivative do not cancel in rounding."""
    t = np.asarray(t, float)
    c = np.moveaxis(np.asarray(c, float), axis, 0)
    for k in range(1, m + 1):
        q = p - k + 1  # the degree before this differentiation
        span = t[k + q:k + q + c.shape[0] - 1] - t[k:k + c.shape[0] - 1]
        c = q * (c[1:] - c[:-1]) / span.reshape((-1,) + (1,) * (c.ndim - 1))
    return np.moveaxis(c, 0, axis), t[m:len(t) - m], p - m


def derivative_coefficients(t, p, m):
    """(D, t_m, p - m): the matrix D with D c the m-th derivative's coefficients
    (:func:`differentiate` of the identity)."""
    return differentiate(t, p, np.eye(len(t) - p - 1), m)


def solve_banded_totally_positive(A, R):
    """A^-1 R for a square banded A that needs no pivoting (a B-spline collocation matrix: totally
    positive, so Gaussian elimination in order is stable), touching only the band: for a lattice
    of 1001 points 10-20 ms against 0.2-0.9 s for a dense solve. R: (n,) or (n, m)."""
    A = np.array(A, float)
    X = np.array(R, float)
    n = A.shape[0]
    i, j = np.nonzero(A)
    kl, ku = int(max(0, np.max(i - j))), int(max(0, np.max(j - i)))
    for k in range(n - 1):
        hi = min(n, k + kl + 1)
        if hi <= k + 1:
            continue
        f = A[k + 1:hi, k] / A[k, k]
        A[k + 1:hi, k:k + ku + 1] -= f[:, None] * A[k, k:k + ku + 1]
        X[k + 1:hi] -= np.multiply.outer(f, X[k])
    for k in range(n - 1, -1, -1):
        X[k] = (X[k] - A[k, k + 1:k + ku + 1] @ X[k + 1:k + ku + 1]) / A[k, k]
    return X


def fit_grid(xg, yg, Z, p=3):
    """(tx, ty, C): the not-a-knot interpolating tensor spline of degree p through Z[i, j] at
    (xg[i], yg[j])."""
    tx, ty = interpolating_knots(xg, p), interpolating_knots(yg, p)
    Bx, By = design_matrix(tx, p, xg), design_matrix(ty, p, yg)
    C = solve_banded_totally_positive(Bx, np.asarray(Z, float))
    C = solve_banded_totally_positive(By, C.T).T
    return tx, ty, C


class TensorSpline:
    """The tensor spline (knots ``tx``, ``ty``, coefficients ``c`` (len(tx) - p - 1,
    len(ty) - p - 1), degree p) and its partials. Each partial's coefficients are differenced once
    and kept; :meth:`at` evaluates the basis of each axis once per derivative order it needs."""

    def __init__(self, tx, ty, c, p=3):
        self.tx, self.ty, self.c, self.p = np.asarray(tx, float), np.asarray(ty, float), np.asarray(c, float), p
        self._partials = {}

    def partial(self, dx, dy):
        """(tdx, px, tdy, py, c_d): knots, degrees and coefficients of the (dx, dy) partial."""
        key = (dx, dy)
        if key not in self._partials:
            cx, tdx, px = differentiate(self.tx, self.p, self.c, dx, axis=0)
            cd, tdy, py = differentiate(self.ty, self.p, cx, dy, axis=1)
            self._partials[key] = (tdx, px, tdy, py, cd)
        return self._partials[key]

    def at(self, x, y, orders=((0, 0),)):
        """The partials ``orders`` ((dx, dy) pairs) at the points (x, y) (arrays of one shape):
        shape x.shape + (len(orders),)."""
        xa, ya = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        bases = {}

        def axis_basis(axis, d):
            if (axis, d) not in bases:
                t, p = self.partial(d, 0)[:2] if axis == 0 else self.partial(0, d)[2:4]
                bases[axis, d] = basis(t, p, xa if axis == 0 else ya)
            return bases[axis, d]
        out = np.empty((xa.size, len(orders)))
        for k, (dx, dy) in enumerate(orders):
            (ix, Nx), (iy, Ny) = axis_basis(0, dx), axis_basis(1, dy)
            cd = self.partial(dx, dy)[4]
            out[:, k] = np.einsum("na,nb,nab->n", Nx, Ny, cd[ix[:, :, None], iy[:, None, :]])
        return out.reshape(xa.shape + (len(orders),))

    def on_grid(self, xs, ys, dx=0, dy=0):
        """The (dx, dy) partial on the tensor grid of xs, ys: shape (len(xs), len(ys))."""
        tdx, px, tdy, py, cd = self.partial(dx, dy)
        return design_matrix(tdx, px, np.asarray(xs, float)) @ cd @ design_matrix(tdy, py, np.asarray(ys, float)).T


def interpolate_curve(x, Y, p=3):
    """(t, c): the not-a-knot interpolating spline of degree p through Y[i] at the increasing
    nodes x[i] (Y of shape (n,) or (n, m): m curves on the same nodes). The collocation matrix
    (p + 1 nonzeros a row at most) is solved by CasADi's sparse LU with partial pivoting
    (``csparse``, in the casadi wheel): a path has up to a few thousand nodes, where the row
    loop of :func:`solve_banded_totally_positive` costs 10-50 ms a curve against about 1 ms, and
    ``scipy.linalg.solve_banded`` (LAPACK's gbsv) would cost a run the import of
    scipy.linalg, 0.12-0.15 s with SciPy 1.18's array-API layer. Both solve to rounding: the
    judge's resampled two-hills paths agree to 1e-15 or better, except where two nodes lie
    within ~1e-12 of each other (an event located inside a step), which makes the matrix
    ill-conditioned (condition 4e9 on extremal 8, one with a conjugate point: its curve then
    differs by 6e-9, 4e-9 of the diagonal)."""
    import casadi as ca
    x = np.asarray(x, float)
    t = interpolating_knots(x, p)
    cols, N = basis(t, p, x)
    rows = np.broadcast_to(np.arange(x.size)[:, None], cols.shape)
    nz = N != 0
    A = ca.DM.triplet(rows[nz].tolist(), cols[nz].tolist(), ca.DM(N[nz]), x.size, x.size)
    Y = np.asarray(Y, float)
    c = np.asarray(ca.solve(A, ca.DM(Y.reshape(x.size, -1)), "csparse"))
    return t, c.reshape(Y.shape)


def evaluate_curve(t, c, x, p=3):
    """The spline (t, c) of :func:`interpolate_curve` at the points x: shape (len(x),) + c.shape[1:]."""
    cols, N = basis(t, p, np.asarray(x, float))
    return np.einsum("na,na...->n...", N, np.asarray(c)[cols])
