"""Surfaces over the (x, y) plane: the composite terrain F = h_c + f + P (Eq. 4) and the masking M.

A :class:`Surface` is either

* ``"spline"``: one bicubic B-spline (knots ``tx``, ``ty``, coefficients ``c`` of shape
  (len(tx)-4, len(ty)-4)) interpolating the lattice values (the not-a-knot interpolating spline
  that ``scipy.interpolate.RectBivariateSpline`` builds with s = 0, fitted and evaluated by
  :mod:`ocp.bspline`: the same knots, coefficients equal to rounding, tested). Every consumer
  evaluates *this* spline: :mod:`ocp.bspline` (NumPy: :meth:`Surface.jet`), ``casadi.bspline``
  (:meth:`Surface.casadi_function`), its table of cell
  polynomials (:meth:`Surface.cell_table`: the direct engine) and the indirect engine's
  compiled evaluator, so the engines see the same terrain to rounding; or
* ``"exact"``: a closed form ``expr(x, y)`` that works on CasADi symbols and numbers.

Both keep the lattice (``xg``, ``yg``, ``Z`` with ``Z[i, j] = S(xg[i], yg[j])``) for checks and
contour plots. Units: x, y in the case's length unit, values in its altitude unit.
"""
import math

import casadi as ca
import numpy as np

from . import bspline
from .options import check_choice
from .threads import single_threaded_blas

JET = ("F", "Fx", "Fy", "Fxx", "Fxy", "Fyy")  # the order of :meth:`Surface.jet`'s last axis
SPLINE_DEGREE = 3  # bicubic: continuous first and second partial derivatives, as the paper requires
SPLINE_LOOKUPS = ("binary", "linear")  # knot searches of casadi.bspline (see Surface.casadi_expr)
CELL_WIDTH = 20  # one row of the cell table (:func:`cell_table`): 16 polynomial coefficients,
#   the cell's centre (x, y) and its inverse widths (1/hx, 1/hy)
CELL_SEARCH = {"lookup_mode": "binary"}  # casadi.low's knot search in Surface.cells_mx on uneven
#   lattices (the same index as its default linear scan, tested against a brute-force search)
UNIFORM_SLACK = 0.25  # an axis counts as evenly spaced (the arithmetic cell guess of _axis_cell)
#   when each interior breakpoint is within this fraction of a lattice step of its even position:
#   any slack below 1/2 keeps the guess within one cell of the true one, which the correction
#   step then makes exact; real lattices (linspace, DEM rows) deviate by a few ulps


class Surface:
    """A smooth scalar field S(x, y) with first and second partial derivatives."""

    def __init__(self, kind, xg, yg, Z, expr=None, label="F"):
        self.kind = kind
        self.label = label
        self.xg = np.asarray(xg, float)
        self.yg = np.asarray(yg, float)
        self.Z = np.asarray(Z, float)
        self.expr = expr
        self._mx_cache = None
        self._cells, self._cell_readers = None, {}
        if kind == "spline":
            self.tx, self.ty, self.c = bspline.fit_grid(self.xg, self.yg, self.Z, SPLINE_DEGREE)
            self._spline = bspline.TensorSpline(self.tx, self.ty, self.c, SPLINE_DEGREE)
        elif kind == "exact":
            if expr is None:
                raise ValueError("an exact surface needs its closed form")
        else:
            raise ValueError(f"unknown surface kind {kind!r}")

    @property
    def extent(self):
        return ((float(self.xg[0]), float(self.xg[-1])), (float(self.yg[0]), float(self.yg[-1])))

    # ---------------------------------------------------------------- CasADi
    def casadi(self, x, y):
        """S(x, y) as a CasADi expression. Spline surfaces need MX arguments (``casadi.bspline``)."""
        if self.kind == "exact":
            return self.expr(x, y)
        return self.casadi_function()(x, y)

    def casadi_function(self):
        """``casadi.Function('S', [x, y], [S])`` (MX for a spline, with AD to any order)."""
        if self._mx_cache is None:
            xs, ys = ca.MX.sym("x"), ca.MX.sym("y")
            if self.kind == "spline":
                e = self.bspline(xs, ys)
            else:
                e = self.expr(xs, ys)
            self._mx_cache = ca.Function(self.label, [xs, ys], [e])
        return self._mx_cache

    def bspline(self, x, y, lookup="linear"):
        """The spline as a ``casadi.bspline`` expression of MX ``x``, ``y``: the spline's knots and
        coefficients (flattened in Fortran order of (nx, ny), as casadi.bspline wants them), with
        the knot search ``lookup`` ("linear", casadi's default, or "binary": the same values)."""
        coeffs = ca.DM(self.c.ravel(order="F"))
        return ca.bspline(ca.vertcat(x, y), coeffs, [list(self.tx), list(self.ty)],
                          [SPLINE_DEGREE, SPLINE_DEGREE], 1, {"lookup_mode": [lookup, lookup]})

    def casadi_expr(self, x, y, lookup="binary"):
        """The surface as a CasADi expression: the closed form for ``exact`` surfaces, else the same
        ``casadi.bspline`` as :meth:`casadi_function` (the same knots and coefficients, degree 3)
        with the knot search ``lookup``: "binary" (default) gives the same values (the tests
        check) at about half the cost of "linear", casadi's default, on a 100 x 100 lattice, and
        its cost does not grow with the lattice."""
        check_choice(lookup, SPLINE_LOOKUPS, "spline_lookup")
        if self.kind == "exact":
            return self.casadi(x, y)
        return self.bspline(x, y, lookup)

    def cell_table(self):
        """The spline as one polynomial per knot cell: :func:`cell_table` of its knots and
        coefficients (computed on first use with one BLAS thread, then kept)."""
        if self._cells is None:
            # one BLAS thread (ocp.threads): the table's small dense products took 500 ms with
            # OpenBLAS's threads spinning on this busy 2-core machine, 8 ms on one, and their
            # rounding depended on the thread count (two-hills: 2324 entries a few 1e-16 apart),
            # so the table (and every iterate on it) depended on the machine and on whether
            # another thread was inside a single-threaded block when it was first built
            with single_threaded_blas():
                self._cells = cell_table(self.tx, self.ty, self.c)
        return self._cells

    def cells_mx(self, X, Y):
        """The cell-table rows (CELL_WIDTH, n) of the knot cells holding the points (X, Y) (MX rows
        of shape (1, n)): data selected by a knot search and the cell's index, so its
        derivative with respect to X, Y is structurally zero. With
        :func:`cell_polynomial` on these rows the spline is SX algebra (see :func:`cell_table`).

        The knot search (:func:`_axis_cell`) is arithmetic on evenly spaced lattices (a floor
        of the scaled coordinate, then one exact comparison with each of the guessed cell's
        edges) and ``casadi.low``'s binary search on uneven ones (CELL_SEARCH; its default on
        fewer than about 100 breakpoints is a linear scan). Measured at 300 points (both axes):
        linear scan 31 us, binary 20 us, arithmetic with the correction 5 us, the same index
        (a brute-force search is the test, at every breakpoint and one ulp either side). The
        row is read by a linear interpolant over the cell index (:func:`cell_reader`: an
        integer index gives weights exactly 1 and 0, so the row itself, bitwise), which holds
        the table inside the function: MX constants are copied into the work vector at every
        evaluation, so a lookup by 20 column gathers would spend most of its time copying the
        1.5 MB table of a 101 x 101 lattice (measured at 300 points: 90 us a lookup that way,
        36 us this way)."""
        n = X.size2()
        if n not in self._cell_readers:  # built once per surface and number of points (the index
            #   function took 2 ms to build under load, more than a whole lookup), then called
            bx, by, rows = self.cell_table()
            if None not in self._cell_readers:  # the interpolant built once (it copies the table)
                self._cell_readers[None] = cell_reader(rows, self.label)
            Xs, Ys = ca.MX.sym("X", 1, n), ca.MX.sym("Y", 1, n)
            index = ca.Function(f"cell_index_{self.label}_{n}", [Xs, Ys],
                                [_axis_cell(bx, Xs) * (len(by) - 1) + _axis_cell(by, Ys)])
            self._cell_readers[n] = (index, self._cell_readers[None].map(n))
        index, reader = self._cell_readers[n]
        return reader(index(X, Y))

    # ---------------------------------------------------------------- numbers
    def jet(self, x, y):
        """Values and partial derivatives at points: array of shape (..., 6) in :data:`JET` order."""
        xa, ya = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        if self.kind == "spline":
            return self._spline.at(xa, ya, ((0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2)))
        return closed_form_jet(self.expr, xa, ya, order=2)

    def __call__(self, x, y):
        """S(x, y) at points (NumPy)."""
        return self.jet(x, y)[..., 0]

    def grid_jet(self, xs, ys, order=1):
        """(S, S_x, S_y) (``order=1``, shape (len(xs), len(ys), 3)) or S alone (``order=0``,
        shape (len(xs), len(ys), 1)) on the tensor grid of the increasing coordinates ``xs``,
        ``ys``: the spline by :meth:`ocp.bspline.TensorSpline.on_grid` (one basis evaluation per
        row and column, then two matrix products), a closed form by AD."""
        xs, ys = np.asarray(xs, float), np.asarray(ys, float)
        if self.kind == "spline":
            parts = ((0, 0), (1, 0), (0, 1))[:1 + 2 * order]
            return np.stack([self._spline.on_grid(xs, ys, i, j) for i, j in parts], axis=-1)
        X, Y = np.meshgrid(xs, ys, indexing="ij")
        if order == 0:
            return np.broadcast_to(sample_on_lattice(self.expr, xs, ys), X.shape)[..., None]
        return closed_form_jet(self.expr, X, Y, order=1)


def _derivative_pieces(t, p=SPLINE_DEGREE):
    """For m = 0..p: (D_m, B_m) with D_m the coefficient map of the m-th derivative spline
    (repeated differences: S^(m) = sum_i (D_m c)_i B_{i,p-m} on t[m:len(t)-m]) and B_m its basis
    at the cell centres (nc, number of basis functions), with the breakpoints b."""
    t = np.asarray(t, float)
    b = np.unique(t)
    mid = 0.5 * (b[:-1] + b[1:])
    out = []
    for m in range(p + 1):
        D, tm, pm = bspline.derivative_coefficients(t, p, m)
        out.append((D, bspline.design_matrix(tm, pm, mid)))
    return b, out


def cell_table(tx, ty, c, p=SPLINE_DEGREE):
    """The tensor spline (``tx``, ``ty``, ``c``, degree p = 3) as one bicubic polynomial per knot
    cell: ``(bx, by, rows)`` with the breakpoints of each axis and ``rows`` of shape
    (ncx * ncy, CELL_WIDTH), row ix * ncy + iy for cell (ix, iy):
    ``[P_00, P_01, ..., P_33, x_c, y_c, 1/hx, 1/hy]`` where on that cell
    S(x, y) = sum_mn P_mn u^m v^n, u = (x - x_c)/hx, v = (y - y_c)/hy (centre and widths of the
    cell): P_mn is the Taylor coefficient at the centre, d^(m+n) S / dx^m dy^n hx^m hy^n / (m! n!),
    from the derivative splines' coefficients (differences of c taken first, as fitpack does, so
    the large terms of a derivative do not cancel in rounding). The same function as the spline
    (tested against scipy to rounding, third partials included) but as data:
    :func:`cell_polynomial` evaluates a row as plain algebra, so a consumer differentiates
    polynomials instead of B-splines (no B-spline anywhere, so no
    degree-0 spline evaluated at a knot, where CasADi 3.8.2 aborts: see the README)."""
    if p != 3:
        raise ValueError("the cell table is bicubic")
    bx, ax = _derivative_pieces(tx, p)
    by, ay = _derivative_pieces(ty, p)
    hx, hy = np.diff(bx), np.diff(by)
    c = np.asarray(c, float)
    ncx, ncy = len(hx), len(hy)
    P = np.empty((ncx, ncy, 4, 4))
    for m, (Dx, Bx) in enumerate(ax):
        cm = Dx @ c  # differences along x first ...
        for n, (Dy, By) in enumerate(ay):
            d = Bx @ (cm @ Dy.T) @ By.T  # ... then along y, then the basis: the (m, n) partial at the centres
            P[:, :, m, n] = d * (hx[:, None] ** m / math.factorial(m)) * (hy[None, :] ** n / math.factorial(n))
    geo = [np.broadcast_to(v, (ncx, ncy)) for v in (0.5 * (bx[:-1] + bx[1:])[:, None],
                                                     0.5 * (by[:-1] + by[1:])[None, :],
                                                     (1.0 / hx)[:, None], (1.0 / hy)[None, :])]
    rows = np.concatenate([P.reshape(ncx, ncy, 16), np.stack(geo, axis=-1)], axis=-1)
    return bx, by, np.ascontiguousarray(rows.reshape(ncx * ncy, CELL_WIDTH))


def _axis_cell(b, X):
    """The knot cell of the MX coordinates X (1, n) on the breakpoints b: the largest i in
    [0, len(b) - 2] with b[i] <= X (0 below b[0]; the last cell at and beyond b[-1]): the
    B-spline's right-continuous convention, as ``casadi.low`` (which it is on uneven axes).

    On an evenly spaced lattice of step h the breakpoints of the not-a-knot spline are x_0,
    x_2, ..., x_{n-3}, x_{n-1} (the end cells are 2 h wide), so i = floor((X - x_0) / h) - 1,
    clamped, is the cell up to rounding of the scaled coordinate, which can put it one cell off
    next to an edge; one comparison with each edge of the guessed cell (the breakpoints
    themselves) corrects that, so the index is exactly low's (tested against a brute-force
    search). A NaN coordinate gets cell 0 here (low's last cell): its polynomial is NaN either way."""
    b = np.asarray(b, float)
    nb = len(b)
    h = (b[-1] - b[0]) / (nb + 1)  # (nb - 1) cells, the two end cells 2 h wide
    even = b[0] + h * np.arange(2, nb)
    if nb < 3 or np.max(np.abs(b[1:-1] - even)) > UNIFORM_SLACK * h:
        return ca.low(ca.DM(b), X, CELL_SEARCH)
    B = ca.MX(ca.DM(b))
    guess = ca.fmin(ca.fmax(ca.floor((X - b[0]) * (1.0 / h)) - 1, 0), nb - 2)
    cell = guess + (X >= B[guess + 1]) * (guess < nb - 2) - (X < B[guess]) * (guess > 0)
    return ca.stop_diff(cell, 1)  # data selection: no derivative, as low's (floor's is structurally nonzero)


def cell_reader(rows, label="S"):
    """``casadi.Function`` cell index -> its row (CELL_WIDTH,) of the table ``rows`` (ncells,
    CELL_WIDTH): a linear interpolant on the grid 0, 1, ..., ncells - 1 with the arithmetic
    ("exact") lookup, so an integer index i in [0, ncells) has weights exactly 1 on row i and 0
    on its neighbour, and returns row i bitwise (tested). The table lives in the function (not
    in an MX constant, which would be copied at each evaluation)."""
    rows = np.asarray(rows, float)
    return ca.interpolant(f"cells_{label}", "linear", [np.arange(rows.shape[0], dtype=float)],
                          rows.ravel(), {"lookup_mode": ["exact"]})


def cell_polynomial(row, x, y):
    """S(x, y) from a cell-table row (CELL_WIDTH entries, see :func:`cell_table`) by Horner's
    rule in u and v: CasADi SX/MX or NumPy."""
    u = (x - row[16]) * row[18]
    v = (y - row[17]) * row[19]
    value = 0
    for m in (3, 2, 1, 0):
        value = value * u + (((row[4 * m + 3] * v + row[4 * m + 2]) * v + row[4 * m + 1]) * v + row[4 * m])
    return value


def lattice(extent, spacing):
    """Lattice coordinates over ``extent`` with step close to ``spacing``: the end points are kept
    exactly, the number of intervals per axis is round(length / spacing)."""
    (x0, x1), (y0, y1) = extent
    nx = max(int(round((x1 - x0) / spacing)), 1) + 1
    ny = max(int(round((y1 - y0) / spacing)), 1) + 1
    return np.linspace(x0, x1, nx), np.linspace(y0, y1, ny)


def sample_on_lattice(expr, xg, yg):
    """Values of a closed form ``expr(x, y)`` on the lattice, Z[i, j] = expr(xg[i], yg[j])."""
    X, Y = np.meshgrid(xg, yg, indexing="ij")
    return np.asarray(expr(X, Y), float)


_JET_FUNCTIONS = {}


def _jet_function(expr, order):
    key = (id(expr), order)
    hit = _JET_FUNCTIONS.get(key)
    if hit is not None and hit[0] is expr:
        return hit[1]
    xs, ys = ca.SX.sym("x"), ca.SX.sym("y")
    e = ca.SX(expr(xs, ys))
    g = ca.gradient(e, ca.vertcat(xs, ys))
    outs = [e, g[0], g[1]]
    if order == 2:
        h = ca.hessian(e, ca.vertcat(xs, ys))[0]
        outs += [h[0, 0], h[0, 1], h[1, 1]]
    fun = ca.Function("jet", [xs, ys], outs)
    _JET_FUNCTIONS[key] = (expr, fun)
    return fun


def closed_form_jet(expr, x, y, order=2):
    """Value and partials of a closed form by CasADi AD at points: shape (..., 3) for ``order=1``
    (S, Sx, Sy), (..., 6) in :data:`JET` order for ``order=2``."""
    xa, ya = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
    n = 3 if order == 1 else 6
    if xa.size == 0:
        return np.zeros(xa.shape + (n,))
    res = _jet_function(expr, order).map(xa.size)(xa.ravel()[None, :], ya.ravel()[None, :])
    return np.stack([np.asarray(r).reshape(xa.shape) for r in res], axis=-1)
