"""Transcription schemes of one interval, as data: which variables an interval owns, its defect
constraints and its cost quadrature.

Every transcription of the direct engine is written in one form. On interval k of the scaled
time tau in [0, 1] (length h = 1 / N), the state has values at the mesh nodes X_k, X_{k+1}
(shared with the neighbours) and at the interval's own points ``tau_own`` (fractions of the
interval); the controls and the dynamics F = tf f(x, u) / L_s live at the interval's control
points ``tau_ctrl``: its own points, plus the two mesh nodes when ``node_controls`` (a node's
control is then shared by the two intervals that meet there). The constraints of interval k are

    A @ F_ctrl - E @ [X_k, X_own, X_{k+1}] / h = 0      (defects, in units of a derivative)
    G @ [X_k, X_own, X_{k+1}] = 0                        (continuity, collocation only)

and the cost (Eq. 17) is J = tf h sum_k sum_p w_p L(x_p, u_p) over the control points.

* Legendre / Radau collocation of degree d (:class:`ocp.direct.collocation.Coefficients`): own points
  the d collocation points, A = I, E = C, G = [-D, 1], w = B.
* Trapezoidal: no own points, controls at the nodes, A = [1/2, 1/2], E = [-1, 1],
  w = [1/2, 1/2]: x_{k+1} - x_k = h (f_k + f_{k+1}) / 2.
* Hermite-Simpson, separated form (Betts, Practical Methods for Optimal Control, 2nd ed.,
  Sec. 4.6.6): the midpoint state and control are variables, two rows per interval,
  Simpson x_{k+1} - x_k = h (f_k + 4 f_m + f_{k+1}) / 6 and Hermite
  x_m = (x_k + x_{k+1}) / 2 + h (f_k - f_{k+1}) / 8; w = [1, 4, 1] / 6 (Simpson's rule).

Costates. With the Lagrangian f + nu^T g (CasADi's sign), stationarity in the control u_p is
h w_p L_u + sum_rows nu_row A[row, p] f_u = 0 (summed over both intervals at a shared node), so

    lambda_p = sum_rows nu_row A[row, p] / (h w_p)        (times J_s / L_s for the scaling)

makes H_u = L_u + lambda . f_u = 0 hold exactly at every control point (Eq. 21 with H of
Eq. 19). For collocation (A = I, w = B) this is the engine's lambda = nu / (h B_j) (Benson et
al., J. Guid. Control Dyn. 29, 2006; Garg et al., Automatica 46, 2010), and it is what the
collocation transcriptions report.

For the schemes with node controls that combination is a *stage* value of the discrete adjoint
and converges slowly: at the trapezoid's end nodes it is the costate at t = h/2 (O(h)); for
Hermite-Simpson, whose adjoint is the Lobatto IIIB scheme, it is O(h^2) at nodes and midpoints
(measured 4.0e-3, 1.1e-3, 2.7e-4 at N = 16, 32, 64 on two-hills with its closed-form terrain,
where J and the path are order 4). So these two report instead the discrete adjoint's *step*
values: the costate at node k from stationarity in the node state x_k (:meth:`Scheme.node_costates`:
the terms of interval k, with the model's Jacobians f_x, L_x at the node; at k = 0 this is the
boundary multiplier -nu_start exactly, and lambda(tf) = +nu_goal), and at the midpoints the
cubic Hermite interpolant of the node costates with their rates from the adjoint equation
(Eq. 20). Measured on the same case: Hermite-Simpson 2.1e-4, 1.4e-5, 9.0e-7 (order 3.9), the
trapezoid order 2 (tests/test_transcriptions.py). The node controls solve H_u = 0 with the
stage values, so with these costates H_chi shows how far the controls are from optimal there:
O(h^2) for Hermite-Simpson, O(h) at the trapezoid's end nodes (its end controls are the
controls at t = h/2); 1e-12 on zermelo-shear, where lambda is linear in t and both estimates
agree at interior nodes.
"""
import numpy as np

from .collocation import Coefficients
from .options import TRANSCRIPTIONS, check_method
from .sparse import CSC


class Scheme:
    """The per-interval data of one transcription (module docstring): ``tau_own`` (m,),
    ``node_controls``, ``tau_ctrl`` (q,), ``A`` (rows, q), ``E`` (rows, m + 2), ``G`` (continuity
    rows, m + 2) or None, ``w`` (q,), and the orders expected in J and in the path."""

    def __init__(self, name, degree, tau_own, node_controls, A, E, G, w, order_J, order_path, coef=None):
        self.name, self.degree, self.coef = name, degree, coef
        self.tau_own = np.asarray(tau_own, float)
        self.node_controls = bool(node_controls)
        self.tau_ctrl = np.concatenate(([[0.0]] if node_controls else []) + [self.tau_own]
                                       + ([[1.0]] if node_controls else []))
        self.A, self.E = np.asarray(A, float), np.asarray(E, float)
        self.G = None if G is None else np.asarray(G, float)
        self.w = np.asarray(w, float)
        self.order_J, self.order_path = order_J, order_path

    @property
    def m(self):
        """Own state (and control) points per interval."""
        return self.tau_own.size

    @property
    def q(self):
        """Control points per interval (the own points and, with node controls, both nodes)."""
        return self.tau_ctrl.size

    # ------------------------------------------------------------------ one interval
    def control_weights(self, s):
        """Weights W (len(s), q) with u(s) = W @ u_ctrl: the Lagrange polynomial through the
        interval's control points (degree q - 1; for collocation the degree d - 1 polynomial of
        :meth:`Coefficients.control_weights`, extrapolating to s = 0; linear for the trapezoid,
        quadratic for Hermite-Simpson, as Betts interpolates them)."""
        if self.coef is not None:
            return self.coef.control_weights(s)
        s = np.atleast_1d(np.asarray(s, float))
        W = np.ones((s.size, self.q))
        for j, tj in enumerate(self.tau_ctrl):
            for r, tr in enumerate(self.tau_ctrl):
                if r != j:
                    W[:, j] *= (s - tr) / (tj - tr)
        return W

    # ------------------------------------------------------------------ the whole mesh
    def control_points(self, N):
        """Time fractions (in [0, 1]) of the mesh's control points in the engine's order: the
        N + 1 nodes first when ``node_controls``, then the own points interval by interval."""
        h = 1.0 / N
        own = ((np.arange(N)[:, None] + self.tau_own[None, :]) * h).ravel()
        return np.concatenate([np.arange(N + 1) * h, own]) if self.node_controls else own

    def interval_controls(self, N):
        """Index array (N, q) into :meth:`control_points`: interval k's control points in time order."""
        own = np.arange(N * self.m).reshape(N, self.m)
        if not self.node_controls:
            return own
        k = np.arange(N)[:, None]
        return np.hstack([k, N + 1 + own, k + 1])

    def weights(self, N):
        """Quadrature weight of each control point (:meth:`control_points` order), summed over
        the intervals sharing it; J = tf h sum_p weights_p L_p."""
        wg = np.zeros(self.control_points(N).size)
        np.add.at(wg, self.interval_controls(N), np.broadcast_to(self.w, (N, self.q)))
        return wg

    def _global_A(self, N):
        """The (control points, N rows) :class:`~ocp.direct.sparse.CSC` matrix of the defect rows'
        F coefficients, columns interval-major (column k * rows + a)."""
        r = self.A.shape[0]
        ic = self.interval_controls(N)
        rows = np.concatenate([np.tile(ic[k], r) for k in range(N)])  # A row-major: row a, point p
        cols = np.concatenate([np.repeat(k * r + np.arange(r), self.q) for k in range(N)])
        vals = np.tile(self.A.ravel(), N)  # zeros of A (Hermite-Simpson's) stay entries
        return CSC(rows, cols, vals, (ic.max() + 1 if ic.size else 0, N * r))

    def _global_state(self, rows, N):
        """The (state points, N len(rows)) :class:`~ocp.direct.sparse.CSC` matrix of per-interval
        state coefficients ``rows`` (E or G, on [X_k, X_own, X_{k+1}]) over the mesh's state
        points [nodes 0..N, own points interval by interval], columns interval-major
        (k * len(rows) + a)."""
        r, m = rows.shape[0], self.m
        idx = np.hstack([np.arange(N)[:, None], N + 1 + np.arange(N * m).reshape(N, m), np.arange(1, N + 1)[:, None]])
        a, p = np.nonzero(rows)
        k = np.repeat(np.arange(N), a.size)
        return CSC(idx[k, np.tile(p, N)], k * r + np.tile(a, N), np.tile(rows[a, p], N), (N + 1 + N * m, N * r))

    def linear_structure(self, N, offsets, nu, J_s):
        """The NLP of this transcription as constant data, g = G w + E vec(q_v), f = c . q_L, with
        q_v = tf f / L_s and q_L = tf L at the control points (in :meth:`control_points` order):
        ``G`` (ng, n) the state terms of the defect rows (-E / h), the continuity rows and the
        start/goal rows; ``E`` (ng, 2 P) the defects' coefficients A of each point's q_v (both
        :class:`~ocp.direct.sparse.CSC`);
        ``c`` (P,) = h w_p / J_s; ``var_index`` (P, 2 + nu): each point's (X, Y, chi[, V]) in w;
        ``g_rows``: the row ranges "coll" [, "cont"], "bc". ``offsets``: the decision vector's
        blocks {name: (start, end)} (X (2, N+1), Xc (2, N m), U (nu, N m), Un (nu, N+1)), each
        packed column-major."""
        h, m = 1.0 / N, self.m
        n_state = N + 1 + N * m
        state_off = np.where(np.arange(n_state) <= N, offsets["X"][0] + 2 * np.arange(n_state),
                             offsets["Xc"][0] + 2 * (np.arange(n_state) - N - 1))  # x of state point s
        Ec = self._global_state(self.E, N)
        s_E, k_E, v_E = Ec.triplets()
        blocks = [("coll", s_E, k_E, -v_E * (1 / h), Ec.shape[1])]  # -E / h, as (-E) * (1 / h)
        if self.G is not None:
            Gc = self._global_state(self.G, N)
            blocks.append(("cont", *Gc.triplets(), Gc.shape[1]))
        rows, cols, vals, g_rows, r0 = [], [], [], {}, 0
        for name, s_pt, k_row, v, n_rows in blocks:  # state point, row of the block, value
            for comp in range(2):
                rows.append(r0 + 2 * k_row + comp)
                cols.append(state_off[s_pt] + comp)
                vals.append(v)
            g_rows[name] = (r0, r0 + 2 * n_rows)
            r0 += 2 * n_rows
        rows.append(r0 + np.arange(4))  # start X[:, 0] and goal X[:, N]
        cols.append(offsets["X"][0] + np.array([0, 1, 2 * N, 2 * N + 1]))
        vals.append(np.ones(4))
        g_rows["bc"] = (r0, r0 + 4)
        ng, n = r0 + 4, max(b for _, b in offsets.values())
        G = CSC(np.concatenate(rows), np.concatenate(cols), np.concatenate(vals), (ng, n))
        Ag = self._global_A(N)
        a_pt, a_row, a_val = Ag.triplets()
        E = CSC(np.concatenate([2 * a_row, 2 * a_row + 1]), np.concatenate([2 * a_pt, 2 * a_pt + 1]),
                np.concatenate([a_val, a_val]), (ng, 2 * Ag.shape[0]))
        P = Ag.shape[0]
        node = np.arange(P) < (N + 1 if self.node_controls else 0)
        own = np.arange(P) - (N + 1 if self.node_controls else 0)
        sx = np.where(node, offsets["X"][0] + 2 * np.arange(P), offsets["Xc"][0] + 2 * own)
        ux = np.where(node, offsets["Un"][0] + nu * np.arange(P) if "Un" in offsets else 0, offsets["U"][0] + nu * own)
        var_index = np.stack([sx, sx + 1] + [ux + j for j in range(nu)], axis=1)
        return G, E, h * self.weights(N) / J_s, var_index, g_rows

    def costates(self, nu, N, J_s, L_s, nu_bc=None, node_jacobians=None):
        """lambda (2, control points) from the multipliers ``nu`` (2, N rows) of the "coll"
        block of an NLP whose cost is scaled by ``J_s`` and states by ``L_s`` (module
        docstring). Collocation: control stationarity, nu / (h B_j). With node controls and
        ``node_jacobians`` = (tf, f_x (N+1, 2, 2), L_x (2, N+1)), the model's state Jacobians at
        the nodes (physical units), and ``nu_bc`` (4,), the multipliers of x(0) = start and
        x(tf) = goal: the nodes by state stationarity (:meth:`node_costates`) and the own points
        (the Hermite-Simpson midpoints) by the cubic Hermite interpolant of the node costates
        and their rates from the adjoint equation (Eq. 20); without them, control stationarity
        everywhere, sum nu A / (h w_p)."""
        if self.coef is not None:
            return nu * J_s / (L_s * (1.0 / N) * np.tile(self.coef.B[1:], N)[None, :])
        if node_jacobians is None or nu_bc is None:
            return (self._global_A(N) @ nu.T).T * J_s / (L_s * (1.0 / N) * self.weights(N)[None, :])
        tf, fx, Lx = node_jacobians
        lam_n = self.node_costates(nu * J_s / L_s, nu_bc * J_s / L_s, N, tf, fx, Lx)
        if not self.m:
            return lam_n
        rate = -(Lx + np.einsum("kji,jk->ik", fx, lam_n))  # d lambda / dt = -H_x (Eq. 20)
        s, ht = self.tau_own, tf / N
        h00, h10 = 2 * s ** 3 - 3 * s ** 2 + 1, s ** 3 - 2 * s ** 2 + s  # cubic Hermite basis
        h01, h11 = -2 * s ** 3 + 3 * s ** 2, s ** 3 - s ** 2
        own = (lam_n[:, :N, None] * h00 + ht * rate[:, :N, None] * h10
               + lam_n[:, 1:, None] * h01 + ht * rate[:, 1:, None] * h11)  # (2, N, m)
        return np.hstack([lam_n, own.reshape(2, N * self.m)])

    def node_costates(self, nu, nu_bc, N, tf, fx, Lx):
        """The costates at the N + 1 mesh nodes from stationarity of the Lagrangian in the node
        states: at node k the terms of interval k (its left end) are lambda_k, those of interval
        k - 1 minus lambda_k (their sum is the KKT condition), so

            lambda_k = sum_a nu_ak (A[a, 0] tf f_x^T - E[a, 0] / h) + tf h w_0 L_x    (node k)

        (at k = 0 this is -nu_start exactly, the boundary multiplier) and lambda_N = +nu_goal.
        ``nu`` (2, N rows) and ``nu_bc`` (4,) in physical units (J per length); ``fx``
        (N+1, 2, 2) = d f / d(x, y) and ``Lx`` (2, N+1) = dL / d(x, y) at the nodes. This is the
        discrete adjoint itself: for Hermite-Simpson (Lobatto IIIA) it is order 4 at the nodes,
        where the control-stationarity combination, a stage value of the adjoint Lobatto IIIB
        scheme, is order 2 (measured on two-hills with its closed-form terrain)."""
        h, r = 1.0 / N, self.A.shape[0]
        nu = nu.reshape(2, N, r)  # columns interval-major: k r + a
        lam = np.zeros((2, N + 1))
        start = 0  # the interval's start node is its first control point and first state point
        for a in range(r):
            lam[:, :N] += tf * self.A[a, start] * np.einsum("kji,jk->ik", fx[:N], nu[:, :, a]) \
                - self.E[a, start] / h * nu[:, :, a]
        lam[:, :N] += tf * h * self.w[start] * Lx[:, :N]
        lam[:, N] = nu_bc[2:]
        return lam

    def multipliers(self, lam, N, scale):
        """An estimate of the "coll" block's multipliers (2, N rows) from costates ``lam`` at
        the control points (the inverse of :meth:`costates`, for warm starts): collocation
        nu = h B lambda; trapezoid nu_k = h (lambda_k + lambda_{k+1}) / 2 (the midpoint
        costate); Hermite-Simpson Simpson rows h lambda_m, Hermite rows 0 (their multipliers are
        -(2/3) h^2 dlambda/dt at the midpoint: second order small); all times ``scale``
        (L_s / J_s)."""
        h = 1.0 / N
        if self.coef is not None:
            return lam * scale * h * np.tile(self.coef.B[1:], N)[None, :]
        if self.name == "trapezoidal":
            return scale * h * 0.5 * (lam[:, :N] + lam[:, 1:N + 1])
        nu = np.zeros((2, 2 * N))
        nu[:, 0::2] = scale * h * lam[:, N + 1:]  # Simpson rows: the midpoint costates
        return nu


def collocation_scheme(name, d):
    """Legendre or Radau collocation of degree d (:class:`ocp.direct.collocation.Coefficients`)."""
    co = Coefficients(name, d)
    E = np.zeros((d, d + 2))
    E[:, :d + 1] = co.C.T  # row j: sum_r C[r, j] X_r over the start and own points
    G = np.zeros((1, d + 2))
    G[0, :d + 1] = -co.D
    G[0, -1] = 1.0  # X_{k+1} - sum_r D[r] X_r
    order_J = 2 * d if name == "legendre" else 2 * d - 1
    return Scheme(name, d, co.tau_c, False, np.eye(d), E, G, co.B[1:], order_J, d + 1, coef=co)


# The factories of the registry ocp.direct.options.TRANSCRIPTIONS (its ``factory`` names them)
def trapezoidal():
    return Scheme("trapezoidal", None, [], True, [[0.5, 0.5]], [[-1.0, 1.0]], None, [0.5, 0.5], 2, 2)


def hermite_simpson():
    A = [[1 / 6, 4 / 6, 1 / 6], [1 / 8, 0.0, -1 / 8]]  # Simpson, Hermite
    E = [[-1.0, 0.0, 1.0], [-0.5, 1.0, -0.5]]
    return Scheme("hermite-simpson", None, [0.5], True, A, E, None, [1 / 6, 4 / 6, 1 / 6], 4, 4)


def legendre(d):
    return collocation_scheme("legendre", d)


def radau(d):
    return collocation_scheme("radau", d)


def make_scheme(name, degree=None):
    """The :class:`Scheme` of a transcription (``degree`` only for legendre and radau; None:
    the registry's default; checked by :func:`ocp.direct.options.check_method`).

    Orders expected on smooth problems (h = 1 / N) in J (a quadrature of the states) and in the
    path at every node: trapezoidal 2 and 2; Hermite-Simpson 4 and 4 (Simpson's rule with the
    Hermite midpoint is the 3-stage Lobatto IIIA method, order 4, and the midpoint state is the
    cubic Hermite interpolant, also O(h^4)); Legendre of degree d: J 2d (superconvergence at
    the mesh points), path d + 1 (the collocation polynomial between them: Hairer, Norsett &
    Wanner, Solving ODEs I, Thm. II.7.10); Radau: J 2d - 1, path d + 1. Measured on
    zermelo-shear (tests/test_transcriptions.py)."""
    degree = check_method(name, degree)
    make = globals()[TRANSCRIPTIONS[name].factory]
    return make() if degree is None else make(degree)


def theory_orders(name, degree=None):
    """(order of J, order of the path) expected for a transcription (see :func:`make_scheme`)."""
    s = make_scheme(name, degree)
    return s.order_J, s.order_path
