"""The referee's geometry: the case as a length metric on the (x, y) plane, sampled on grids.

Without wind (Menon, Kim & Cheng): the vehicle flies at speed V along the surface h = F(x, y)
(Eq. 4). A ground-track velocity a = (x_dot, y_dot) then has the surface velocity
(a, Fx a_x + Fy a_y) (Eqs. 13-14), whose length is V, so (Eqs. 11-12, with the Hamiltonian's
denominators, :func:`ocp.model.velocity`)

    a^T A a = V^2,    A(x, y) = I + grad F grad F^T.                                    (1)

The cost J = integral of w dt with w = (1-K) + K M (Eq. 17; M = F in the paper, or the case's
[masking]) and dt = ds / V, ds = sqrt(d^T A d) the surface arc length of a ground step d. So J
is the length of the path in the Riemannian metric

    G(x, y) = (w / V)^2 A(x, y),   J = integral of sqrt(gamma'^T G gamma') ds.             (2)

V is vmax: the optimal speed is V_max (Eqs. 26-28: S = -((1-K)+KF)/V < 0, see ocp.model), and
the ground velocities reachable at V <= vmax are nested sets, largest at vmax. At constant
specific energy (Eq. 16) V = sqrt(2 g (E - F)) is a field of (x, y) (:func:`airspeed`): Eq. (2)
holds with it, still an isotropic cost on the surface. A running cost that depends on the heading
(the case's [penalties]) is no metric of this kind: the referee is unavailable there.

With winds W = (u, v) = (Q, R) (Eq. 15) the ground velocities are {a + W : a^T A a <= V^2}:
Zermelo's navigation problem on the metric A / V^2 with drift W, locally controllable when
W^T A W < V^2. The time to make a ground step d solves |d - W T|_A = V T, i.e.

    (V^2 - W^T A W) T^2 + 2 (d^T A W) T - d^T A d = 0,                                 (3)

a Randers norm T(d) = sqrt(d^T m d) + omega . d (:func:`zermelo_randers`), and the cost
is w T(d) (Eq. 17): the Randers metric (w^2 m, w omega). Eq. (3) here is only used to integrate
a given path's cost (:func:`path_cost`); the eikonal solver gets the metric from agd.

Grids: the solver's nodes are start + (i hx, j hy) for integers i, j, with hx, hy chosen so that
the goal is a node too (the value at the goal is a node's value, no interpolation) and each of the
three grids halves both steps of the one before (:func:`aligned_grids`). The solver runs in grid
coordinates xi = (x - x_s) / hx, eta = (y - y_s) / hy with unit cells: the metric is
transformed by D = diag(hx, hy) (G' = D G D; Randers omega' = D omega), lengths unchanged.
"""
import math
from dataclasses import dataclass

import numpy as np

GRID_ROUND = 1e-9  # relative slack when deciding whether the extent's edge holds a grid node
GAUSS_NODES, GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(4)  # per path segment: exact for
# polynomials of degree 7 along the segment; the segments are grid steps, so the quadrature
# error (~ h^8 times the integrand's 8th derivative) is far below the cost's other errors


@dataclass
class Grid:
    """Nodes ``xs`` (nx,), ``ys`` (ny,) = start + steps (hx, hy) times integers; the start is
    node ``start_index`` and the goal node ``goal_index`` (both (i, j) into xs, ys)."""
    xs: np.ndarray
    ys: np.ndarray
    hx: float
    hy: float
    start_index: tuple
    goal_index: tuple

    @property
    def dims(self):
        return [int(self.xs.size), int(self.ys.size)]

    def to_grid(self, x, y):
        """Grid coordinates (xi, eta) of points (x, y): the start is (0, 0), unit cells."""
        return (np.asarray(x, float) - self.xs[self.start_index[0]]) / self.hx, \
               (np.asarray(y, float) - self.ys[self.start_index[1]]) / self.hy

    def from_grid(self, xi, eta):
        """Points (x, y) of grid coordinates (xi, eta)."""
        return self.xs[self.start_index[0]] + self.hx * np.asarray(xi, float), \
               self.ys[self.start_index[1]] + self.hy * np.asarray(eta, float)


def _axis(s, g, lo, hi, intervals_nominal, h_nominal):
    """Step and node coordinates along one axis: ``intervals_nominal`` steps from s to g (at
    least one), or the nominal step when s = g; nodes s + k h inside [lo, hi]."""
    if g != s:
        k = max(1, int(round(intervals_nominal)))
        h = abs(g - s) / k
    else:
        h = h_nominal
    k_lo = -int(math.floor((s - lo) / h + GRID_ROUND))
    k_hi = int(math.floor((hi - s) / h + GRID_ROUND))
    nodes = np.clip(s + h * np.arange(k_lo, k_hi + 1), lo, hi)  # the edge node: rounding only
    return h, nodes, -k_lo


def aligned_grids(case, points, levels=3):
    """``levels`` :class:`Grid` objects over the case's extent, coarsest first, the finest with
    about ``points`` nodes on its longer axis, start and goal on nodes of all, each grid's steps
    exactly half those of the one before (so the refinement ratio of the grid study is exactly 2)."""
    (x0, x1), (y0, y1) = case.extent
    (sx, sy), (gx, gy) = case.start, case.goal
    h_f = max(x1 - x0, y1 - y0) / (points - 1)
    coarse = 2 ** (levels - 1)  # the coarsest grid's step in fine steps
    out = []
    for level in range(levels):
        refine = 2 ** level
        h_nom = coarse * h_f / refine
        # the coarsest grid's interval counts, rounded up (no step above the nominal one: with 0.05
        # between start and goal in y and a nominal coarse step of 0.02, 3 steps, not 2), doubled on
        # each finer grid
        kx = max(1, math.ceil(abs(gx - sx) / (coarse * h_f) - GRID_ROUND)) * refine
        ky = max(1, math.ceil(abs(gy - sy) / (coarse * h_f) - GRID_ROUND)) * refine
        hx, xs, ix = _axis(sx, gx, x0, x1, kx, h_nom)
        hy, ys, iy = _axis(sy, gy, y0, y1, ky, h_nom)
        gi = ix + (round((gx - sx) / hx) if gx != sx else 0)
        gj = iy + (round((gy - sy) / hy) if gy != sy else 0)
        out.append(Grid(xs, ys, hx, hy, (ix, iy), (gi, gj)))
    return tuple(out)


def airspeed(case, F):
    """The airspeed at surface heights F (an array): vmax, or under constant specific energy
    V = sqrt(2 g (E - F)) (Eq. 16: E = h + V^2 / 2g with h = F on the surface)."""
    form = case.formulation
    if form.energy_speed:
        return np.sqrt(2.0 * form.gravity * (form.energy - np.asarray(F, float)))
    return case.vmax


def wind_on(case, X, Y):
    """(u, v) on the points X, Y (arrays of one shape); constants without evaluating."""
    out = []
    for k, fun in (("u", case.wind_u), ("v", case.wind_v)):
        c = case.wind[k]
        out.append(np.full(X.shape, float(c)) if isinstance(c, float) else
                   np.broadcast_to(fun(X, Y), X.shape).astype(float))
    return out


@dataclass
class GridMetric:
    """The case's fields on a :class:`Grid` (arrays (nx, ny)): A of Eq. (1) as a11, a12, a22,
    the cost rate w (Eq. 17), winds u, v (None without wind), F for figures, and the airspeed V
    (:func:`airspeed`: a number, or an array under Eq. 16)."""
    grid: Grid
    F: np.ndarray
    a11: np.ndarray
    a12: np.ndarray
    a22: np.ndarray
    w: np.ndarray
    u: np.ndarray | None
    v: np.ndarray | None
    V: float | np.ndarray = 1.0

    def controllability(self):
        """max over the grid of W^T A W / V^2 (< 1: Zermelo's problem is locally controllable)
        and where ((x, y) of the worst node); (0, None) without wind."""
        if self.u is None:
            return 0.0, None
        q = (self.a11 * self.u ** 2 + 2 * self.a12 * self.u * self.v + self.a22 * self.v ** 2) / self.V ** 2
        i, j = np.unravel_index(np.argmax(q), q.shape)
        return float(q[i, j]), (float(self.grid.xs[i]), float(self.grid.ys[j]))


def sample(case, grid):
    """:class:`GridMetric` of ``case`` on ``grid``: the terrain's own surface (the spline by its
    grid evaluation, or the closed form) and the masking and winds of the case."""
    jet = case.F.grid_jet(grid.xs, grid.ys, order=1)
    F, Fx, Fy = jet[..., 0], jet[..., 1], jet[..., 2]
    M = F if case.M is case.F else case.M.grid_jet(grid.xs, grid.ys, order=0)[..., 0]
    w = (1.0 - case.K) + case.K * M  # Eq. (17)
    u = v = None
    if case.has_wind:
        X, Y = np.meshgrid(grid.xs, grid.ys, indexing="ij")
        u, v = wind_on(case, X, Y)
    return GridMetric(grid, F, 1.0 + Fx * Fx, Fx * Fy, 1.0 + Fy * Fy, w, u, v, airspeed(case, F))  # Eq. (1)


def zermelo_randers(m, W):
    """The Randers time metric (M, omega) of Zermelo's problem with velocities {v : (v - W)^T m
    (v - W) <= 1} (``m`` (2, 2, ...), ``W`` (2, ...)): T(v) = sqrt(v^T M v) + omega . v with
    lam = 1 - W^T m W, M = m / lam + (m W)(m W)^T / lam^2, omega = -m W / lam (the root of
    Eq. 3 with A / V^2 = m). The closed form of agd's ``Rander.from_Zermelo(m, W)`` (equal to
    rounding, a test), without its general inverses: at 801^2 0.30 s against 1.46 s (same run)."""
    mW = np.array([m[0, 0] * W[0] + m[0, 1] * W[1], m[1, 0] * W[0] + m[1, 1] * W[1]])
    lam = 1.0 - (W[0] * mW[0] + W[1] * mW[1])
    M = np.array([[m[i, j] / lam + mW[i] * mW[j] / lam ** 2 for j in (0, 1)] for i in (0, 1)])
    return M, -mW / lam


def hfm_metric(gm):
    """The agd metric of the sampled case in grid coordinates (module docstring), always for HFM's
    ``Rander2`` model: Rander((w/V)^2 D A D, 0) without wind (the Riemannian metric of Eq. 2),
    with winds Zermelo's problem (A/V^2 transformed, drift D^-1 W, :func:`zermelo_randers`)
    scaled by w (Eq. 3). Rander2 is HFM's semi-Lagrangian scheme: exact (to 2e-13) on the
    constant anisotropic metric of plane-k0, where the Eulerian Riemann2 scheme converged at
    first order (2.1e-6 at 401^2, halving with h): its error estimate at the assumed order 2 was
    half the true error."""
    from agd import Metrics  # the optional dependency, imported only when the referee runs
    hx, hy, V = gm.grid.hx, gm.grid.hy, gm.V
    A = np.array([[gm.a11 * hx * hx, gm.a12 * hx * hy], [gm.a12 * hx * hy, gm.a22 * hy * hy]])
    if gm.u is None:
        return "Rander2", Metrics.Rander(A * (gm.w / V) ** 2, np.zeros((2,) + A.shape[2:]))
    M, omega = zermelo_randers(A / V ** 2, np.array([gm.u / hx, gm.v / hy]))
    return "Rander2", Metrics.Rander(M * gm.w ** 2, omega * gm.w)


def fields_at(case, x, y):
    """(A entries, w, u, v, V) of Eqs. (1), (17), (15), (16) at points, from the case's own
    surfaces."""
    jet = case.F.jet(x, y)
    Fx, Fy = jet[..., 1], jet[..., 2]
    M = jet[..., 0] if case.M is case.F else case.M(x, y)
    u, v = wind_on(case, np.asarray(x, float), np.asarray(y, float))
    return (1.0 + Fx * Fx, Fx * Fy, 1.0 + Fy * Fy, (1.0 - case.K) + case.K * M, u, v,
            airspeed(case, jet[..., 0]))


def step_time(a11, a12, a22, u, v, dx, dy, V):
    """Time T to make the ground step (dx, dy) at air speed V on the surface with wind (u, v):
    the positive root of Eq. (3), written without cancellation (arrays broadcast)."""
    dAd = a11 * dx * dx + 2 * a12 * dx * dy + a22 * dy * dy
    dAW = a11 * dx * u + a12 * (dx * v + dy * u) + a22 * dy * v
    WAW = a11 * u * u + 2 * a12 * u * v + a22 * v * v
    c = V * V - WAW
    return dAd / (dAW + np.sqrt(dAW * dAW + c * dAd))


def segment_costs(case, x, y):
    """(cost, time) of each segment of the polyline (x, y) flown at the airspeed (vmax, or Eq. 16)
    on the case's own surface: the integrals of w T(d) and T(d) (Eqs. 17, 3) by 4-point Gauss-Legendre on each segment."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    dx, dy = np.diff(x), np.diff(y)
    s = 0.5 * (GAUSS_NODES + 1.0)
    px = x[:-1, None] + s[None, :] * dx[:, None]
    py = y[:-1, None] + s[None, :] * dy[:, None]
    a11, a12, a22, w, u, v, V = fields_at(case, px, py)
    T = step_time(a11, a12, a22, u, v, dx[:, None], dy[:, None], V)
    wq = 0.5 * GAUSS_WEIGHTS[None, :]
    return np.sum(wq * w * T, axis=1), np.sum(wq * T, axis=1)


def path_cost(case, x, y):
    """(J, tf) of the polyline (x, y) from its first point to its last (:func:`segment_costs`
    summed). Any path's cost is at least the minimum: an upper bound on it."""
    c, t = segment_costs(case, x, y)
    return float(np.sum(c)), float(np.sum(t))


def headings(case, x, y):
    """The heading chi (rad, the paper's sign: Eq. 12) that flies the ground direction of each
    step of the polyline (x, y) at the airspeed V (:func:`airspeed`), at the step's start: the air
    velocity q = s e - W along the unit direction e with |q|_A = V (Eq. 3's constraint), then chi from
    q = (V (a cos chi + b sin chi), -V c sin chi) with (a, b, c) of Eqs. (8)-(10)
    (:func:`ocp.model.tangent_basis`). One value per point (the last repeats)."""
    import casadi as ca  # here, not at the top: the command line imports this module to start
    from ocp.model import tangent_basis
    x, y = np.asarray(x, float), np.asarray(y, float)
    dx, dy = np.diff(x), np.diff(y)
    n = np.hypot(dx, dy)
    ex, ey = dx / n, dy / n
    jet = case.F.jet(x[:-1], y[:-1])
    Fx, Fy = jet[..., 1], jet[..., 2]
    a11, a12, a22 = 1.0 + Fx * Fx, Fx * Fy, 1.0 + Fy * Fy
    u, v = wind_on(case, x[:-1], y[:-1])
    V = airspeed(case, jet[..., 0])
    eAe = a11 * ex * ex + 2 * a12 * ex * ey + a22 * ey * ey
    eAW = a11 * ex * u + a12 * (ex * v + ey * u) + a22 * ey * v
    WAW = a11 * u * u + 2 * a12 * u * v + a22 * v * v
    s = (eAW + np.sqrt(eAW * eAW + eAe * (V * V - WAW))) / eAe
    qx, qy = s * ex - u, s * ey - v
    a, b, c = (ca.DM(t).full().ravel() for t in tangent_basis(Fx, Fy))  # CasADi numbers
    sin_chi = -qy / (V * c)
    cos_chi = (qx / V - b * sin_chi) / a
    chi = np.arctan2(sin_chi, cos_chi)
    return np.append(chi, chi[-1])
