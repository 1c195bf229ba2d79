"""The NLP of a direct transcription in the form "linear plus pointwise", and its derivatives.

Every transcription of the engine (:mod:`ocp.direct.transcription`) has constraints and cost

    g(w) = G w + E vec(q_v),        f(w) = c . q_L,

where ``G`` (ng, n), ``E`` (ng, 2 P) and ``c`` (P,) are constant (the scheme's defect, continuity
and boundary rows and its quadrature weights) and q = (q_v, q_L) is the model at each of the P
points that carry dynamics: q_v = tf (x_dot, y_dot) / L_s (Eqs. 11-12 with the winds of Eq. 15)
and q_L = tf L (Eq. 17), functions of that point's own scaled variables z = (X, Y, chi[, V/vmax])
and of tf_s alone. So the Jacobian of g is G plus one 2 x (nz + 1) block per point, and the
Hessian of the Lagrangian is a sum of one (nz + 1) x (nz + 1) block per point: :class:`PointModel`
writes q at one point as SX algebra (the terrain as the cell polynomials of
:meth:`ocp.terrain.Surface.cell_table`, the closed form for ``exact`` surfaces) and differentiates
it there, once per case; :class:`PointwiseNLP` maps those SX functions over the points and places
their values in IPOPT's sparse Jacobian and Hessian by fixed index maps. CasADi's own AD of the
whole NLP is never formed: built in milliseconds, evaluated at the cost of the per-point
algebra (measured on two-hills, N = 100: IPOPT's Hessian evaluation 3.5 -> 0.75 ms, the Jacobian
1.6 -> 0.5 ms, the whole solve's function time 141 -> 55 ms, same iterates to 1e-14).

The exterior penalty (``[penalties] flight_path_excess``, w max(0, |gamma| - gamma_max)^2 in L,
:func:`ocp.model.running_cost`) is C^1 only: written into the NLP, IPOPT's Hessian would jump where
|gamma| = gamma_max. With ``excess_penalty="slack"`` (:data:`ocp.direct.options.EXCESS_PENALTY_FORMS`;
the max is the default, as measured there), each point carries a slack s as the last component of its z (the
block ``S`` of the decision vector, :class:`ocp.direct.transcription.DirectProblem`), q_L is
tf (L_0 + w s^2) with L_0 the running cost without that term, and q has two more rows,

    q_c = (s - (gamma - gamma_max), s - (-gamma - gamma_max)) >= 0,

gamma = asin(sin gamma) of :func:`ocp.model.sin_flight_path` (Eq. 14); they follow the linear
rows of g (g = (G w + E vec(q_v), vec(q_c))), their Jacobian one 2 x (nz + 1) block per point, and
their multipliers weight q_c in the point Hessian as E^T lam_g weights q_v. Every function is
smooth (|gamma| < pi/2). For fixed states and heading, min w s^2 over s >= max(gamma, -gamma) -
gamma_max is w max(0, |gamma| - gamma_max)^2, at s = max(0, |gamma| - gamma_max): the NLP's
minima are the penalty's. No bound s >= 0 is needed (inside the band the unconstrained minimum
s = 0 is feasible), and none is set: with it, s = 0 would sit at an active bound with a zero
multiplier at every point inside the band (no strict complementarity). Stationarity in s gives
the active row's multiplier -2 w tf c_p s (c_p the point's quadrature weight, the other row's 0),
and in chi the same equation as with the max written out, so the costates from the defect
multipliers and H, H_chi (with the physical L, max included) mean what they did; the
second-order check takes the active rows as equalities (:mod:`ocp.direct.second_order`). The
base problem and every other variant have no slack: their functions are the ones they were.

The hard bound |gamma| <= gamma_max (``[constraints] flight_path_max``) is one more row of q at
every point, q_b = sin(gamma) (:func:`ocp.model.sin_flight_path`, Eq. 14), after the linear rows
of g with bounds -sin(gamma_max) <= q_b <= sin(gamma_max) (sin is increasing on (-pi/2, pi/2), so
this is the bound on gamma itself; the sine keeps the row free of asin, and its derivatives of
cos and sin alone). A problem has the slack's rows or the bound's row, never both (a case takes
the flight-path bound as a constraint or as the exterior penalty, :func:`ocp.variants.parse_constraints`).
The heading bounds are bounds on the chi variables (:class:`ocp.direct.transcription.DirectProblem`).

The terrain's cell rows are selected by an MX knot search whose derivative is structurally zero
(:meth:`ocp.terrain.Surface.cells_mx`): nothing in the NLP is a B-spline, so CasADi 3.8.2's
abort on a degree-0 B-spline at a knot (reports/casadi-defect.md) cannot arise.
"""
import dataclasses

import casadi as ca
import numpy as np

from .. import model
from . import compiled
from .options import COMPILED
from .sparse import CSC
from ..terrain import CELL_WIDTH, cell_polynomial


def _surface(surface, x, y, row):
    """The surface at (x, y): its closed form, or the polynomial of the cell row ``row``."""
    return surface.expr(x, y) if surface.kind == "exact" else cell_polynomial(row, x, y)


class PointModel:
    """The model at one point as SX functions, for one case, speed control and scaling.

    Physical (post-processing): ``dynamics(x, y, chi, V, K, *rows) -> (xy_dot (2), L)``, the
    same velocity alone ``velocity(x, y, chi, V, *rows) -> xy_dot`` and
    ``diagnostics(x, y, chi, V, K, lambda_x, lambda_y, *rows) -> (H, H_chi, S, H_chichi)``
    (Eqs. 19, 21, 27, 30). Scaled (the NLP): ``q(z, tf_s, K, Vfix, *rows, scaling)`` (nq,): nq = 3,
    5 with the exterior penalty's slack (:attr:`slack`; then z ends with s and q with its two
    rows: module docstring), 4 with the flight-path bound (:attr:`bound`; q ends with sin gamma), ``dq``
    with the same inputs giving q and its Jacobian (nq, nz + 1) in v = (z, tf_s), and
    ``hq(z, tf_s, K, Vfix, *rows, mu, scaling)``, the upper triangle of the Hessian of mu . q in v
    (the entries :attr:`triu`, row-major); ``scaling`` is :attr:`scaling` (origin x, origin y,
    L_s, tf_scale, vmax: x = origin + L_s X, tf = tf_scale tf_s, V = vmax Vfix).
    ``rows`` are the cell rows of the spline surfaces (F, then M if separate; none for closed
    forms), from :meth:`rows`."""

    def __init__(self, case, speed_control, origin, L_s, tf_scale, slack=False):
        self.case, self.speed_control = case, bool(speed_control)
        surfaces = [case.F] + ([case.M] if case.M is not case.F else [])
        self.surfaces = [s for s in surfaces if s.kind != "exact"]
        rows = [ca.SX.sym(f"cells_{s.label}", CELL_WIDTH) for s in self.surfaces]
        row_of = {id(s): r for s, r in zip(self.surfaces, rows)}
        x, y, chi, V, K = (ca.SX.sym(n) for n in ("x", "y", "chi", "V", "K"))
        F = _surface(case.F, x, y, row_of.get(id(case.F)))
        Fx, Fy = ca.vertsplit(ca.gradient(F, ca.vertcat(x, y)))
        M = F if case.M is case.F else _surface(case.M, x, y, row_of.get(id(case.M)))
        u, v = case.wind_u(x, y), case.wind_v(x, y)
        form = case.formulation
        Va = model.speed(form, F, V)  # V, or Eq. (16) (then the input V is unused)
        xdot, ydot = model.velocity(Fx, Fy, chi, Va, u, v)  # Eqs. (11)-(12) + winds (Eq. 15)
        L, _, L_cc = model.running_cost(K, M, Fx, Fy, chi, form)  # Eq. (17) + the penalties
        self.dynamics = ca.Function("dynamics", [x, y, chi, V, K] + rows, [ca.vertcat(xdot, ydot), L])
        # the same velocity alone (the same SX nodes, so the same values bitwise), for the RK4 of
        # the a posteriori defect, which never needs L: 117 instructions against 127
        self.velocity = ca.Function("velocity", [x, y, chi, V] + rows, [ca.vertcat(xdot, ydot)])
        lx, ly = ca.SX.sym("lambda_x"), ca.SX.sym("lambda_y")
        H = model.hamiltonian(lx, ly, K, M, Fx, Fy, chi, Va, u, v, form)  # Eq. (19)
        self.diagnostics = ca.Function(
            "diagnostics", [x, y, chi, V, K, lx, ly] + rows,
            [H, ca.jacobian(H, chi),  # Eq. (21): 0 on an extremal
             model.switching_function(lx, ly, Fx, Fy, chi),  # Eq. (27)
             model.h_chichi(lx, ly, Fx, Fy, chi, Va, L_cc)])  # Eqs. (30)-(31): Legendre-Clebsch
        # the exterior penalty as a slack (module docstring, "The exterior penalty"): a fifth
        # component s of z and the two rows s - (+-gamma - gamma_max) >= 0; L without the max
        self.slack = bool(slack) and form.has_kink and form.excess_mode is None
        if self.slack:
            L_smooth = model.running_cost(K, M, Fx, Fy, chi, dataclasses.replace(form, excess_mode=0))[0]
            self.gamma = ca.asin(model.sin_flight_path(Fx, Fy, chi)[0])  # Eq. (14)
            self.excess = ca.Function("excess", [x, y, chi] + rows,
                                      [ca.fmax(0, ca.fabs(self.gamma) - form.excess_max)])
        self.bound = form.flight_path_max is not None  # the row sin(gamma) of the hard bound
        if self.bound:
            self.sin_gamma = ca.Function("sin_gamma", [x, y, chi] + rows,
                                         [model.sin_flight_path(Fx, Fy, chi)[0]])  # Eq. (14)
        self.nz = (4 if self.speed_control else 3) + int(self.slack)
        self.nrows = len(rows)
        self.nq = 5 if self.slack else (4 if self.bound else 3)  # q_v (2), q_L, the slack's two rows or the bound's
        self.cache = {}  # functions derived from these (the defect's RK4 per N and substeps), kept
        self.triu = np.triu_indices(self.nz + 1)
        sc = ca.SX.sym("scaling", 5)  # origin x, origin y, L_s, tf_scale, vmax: inputs, not constants,
        #   so the functions' code is the same for every case of a kind (ocp.direct.compiled)
        if self.slack:  # (L without the exterior term, gamma) at one physical point
            self.smooth_cost = ca.Function("smooth_cost", [x, y, chi, K] + rows, [L_smooth, self.gamma])
        self.q, self.dq, self.hq = self._scaled(K, rows, (sc[0], sc[1]), sc[2], sc[3], sc[4], sc)
        self.scaling = ca.DM([origin[0], origin[1], L_s, tf_scale, case.vmax])

    def _scaled(self, K, rows, origin, L_s, tf_scale, vmax, sc):
        """The scaled point functions q, dq, hq (class docstring) of the scaling symbols, which
        ``sc`` holds as their last input."""
        z, tfv, Vfix = ca.SX.sym("z", self.nz), ca.SX.sym("tf_s"), ca.SX.sym("Vfix")
        xyz = (origin[0] + L_s * z[0], origin[1] + L_s * z[1], z[2])
        vel, Lz = self.dynamics(*xyz, (z[3] if self.speed_control else Vfix) * vmax, K, *rows)
        tf = tfv * tf_scale
        if self.slack:  # q_L = tf (L_smooth + w s^2), rows s - (gamma - max), s - (-gamma - max)
            form, sl = self.case.formulation, z[self.nz - 1]
            Ls, gam = self.smooth_cost(*xyz, K, *rows)
            q = ca.vertcat(tf * vel / L_s, tf * (Ls + form.excess_weight * sl ** 2),
                           sl - (gam - form.excess_max), sl - (-gam - form.excess_max))
        elif self.bound:  # q_b = sin(gamma), bounded by +-sin(gamma_max) (module docstring)
            q = ca.vertcat(tf * vel / L_s, tf * Lz, self.sin_gamma(*xyz, *rows))
        else:
            q = ca.vertcat(tf * vel / L_s, tf * Lz)
        ins = [z, tfv, K, Vfix] + rows
        v_all = ca.vertcat(z, tfv)
        mu = ca.SX.sym("mu", self.nq)
        Hq = ca.hessian(ca.dot(mu, q), v_all)[0]
        # q and its Jacobian from one SX function: IPOPT's gradient and Jacobian callbacks return
        # f and g beside their derivatives, and the Jacobian's graph already holds q (360
        # instructions against 133 + 353 for two functions; the same values bitwise)
        return (ca.Function("q", ins + [sc], [q]),
                ca.Function("dq", ins + [sc], [q, ca.densify(ca.jacobian(q, v_all))]),
                ca.Function("hq", ins + [mu, sc], [ca.densify(ca.vertcat(*[Hq[i, j] for i, j in zip(*self.triu)]))]))

    def derivative_functions(self):
        """(dq, hq) for IPOPT's derivative callbacks: compiled
        (:func:`ocp.direct.compiled.point_functions`) where a compiler and the case allow, else
        the SX functions (the same numbers)."""
        if "derivatives" not in self.cache:
            got = compiled.point_functions(self) if COMPILED else None
            self.cache["derivatives"] = (self.dq, self.hq) if got is None else got
        return self.cache["derivatives"]

    def rows(self, X, Y):
        """The cell rows (CELL_WIDTH, n) of the points at physical X, Y (MX rows (1, n))."""
        return [s.cells_mx(X, Y) for s in self.surfaces]

    def mapped(self, fun, n):
        """``fun`` (dynamics or diagnostics) over n points as one MX Function of (1, n) rows
        (its own inputs, without the cell rows: those are looked up inside)."""
        ins = [ca.MX.sym(fun.name_in(i), 1, n) for i in range(fun.n_in() - self.nrows)]
        out = fun.map(n)(*ins, *self.rows(ins[0], ins[1]))
        return ca.Function(fun.name(), ins, list(out) if isinstance(out, (list, tuple)) else [out])


_MODELS = {}  # id(case) -> (case, {scaling: PointModel}): a case's SX functions, built once
MODEL_CACHE_CASES = 4  # cases kept (a sweep loads one case per job; a run keeps reusing one)


def clear_models():
    """Forget every case's point model: the next :func:`point_model` builds its SX functions
    afresh (what a bench times as a case's first solve, and what a test needs after changing
    what the build reads, such as COMPILED)."""
    _MODELS.clear()


def point_model(case, speed_control, origin, L_s, tf_scale, slack=False):
    """The :class:`PointModel` of ``case`` for this scaling (and the exterior penalty as a slack,
    or not), shared by every mesh of the case."""
    entry = _MODELS.get(id(case))
    if entry is None or entry[0] is not case:
        while len(_MODELS) >= MODEL_CACHE_CASES:
            _MODELS.pop(next(iter(_MODELS)))
        entry = _MODELS[id(case)] = (case, {})
    key = (tuple(map(float, origin)), float(L_s), float(tf_scale), bool(speed_control), bool(slack))
    if key not in entry[1]:
        entry[1][key] = PointModel(case, speed_control, origin, L_s, tf_scale, slack)
    return entry[1][key]


class PointwiseNLP:
    """The NLP ``{x, p, f, g}`` (MX) and IPOPT's derivative functions ``grad_f``, ``jac_g``,
    ``hess_lag`` (nlpsol options) for g = G w + E vec(q_v), f = c . q_L (``G``, ``E``:
    :class:`~ocp.direct.sparse.CSC`, from :meth:`ocp.direct.schemes.Scheme.linear_structure`).

    ``var_index`` (P, nz): the decision-vector index of each point's z; ``tf_index``: tf_s's;
    ``origin``, ``L_s``: the scaling of positions (x = origin + L_s X). The parameters p are
    (K, V/vmax when fixed)."""

    def __init__(self, pm, n, var_index, tf_index, G, E, c, origin, L_s):
        P, nz = var_index.shape
        nq, ng0 = pm.nq, G.shape[0]  # the slack's 2 P rows or the bound's P rows follow the ng0 linear ones
        ng = ng0 + (nq - 3) * P
        W, p = ca.MX.sym("x", n), ca.MX.sym("p", 2)
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ng)
        Z = ca.reshape(W[var_index.reshape(-1).tolist()], nz, P)
        rows = pm.rows(origin[0] + L_s * Z[0, :], origin[1] + L_s * Z[1, :])
        args = [Z, W[tf_index], p[0], p[1]] + rows
        Gd, Ed, cd = G.dm(), E.dm(), ca.DM(np.reshape(c, (1, -1)))  # from compressed columns
        #   (casadi.DM of a SciPy matrix converted entry by entry: 0.2 s for the N = 400 matrices)
        def f_g(q):  # f = c . q_L, g = G w + E vec(q_v) (then the slack's rows vec(q_c))
            g = ca.mtimes(Gd, W) + ca.mtimes(Ed, ca.vec(q[0:2, :]))
            return ca.mtimes(cd, q[2, :].T), (g if nq == 3 else ca.vertcat(g, ca.vec(q[3:, :])))
        f, g = f_g(pm.q.map(P)(*args, pm.scaling))
        dq_fun, hq_fun = pm.derivative_functions()
        self.nlp = {"x": W, "p": p, "f": f, "g": g}
        # columns of each point's v = (z, tf_s); entry (r, k) of its dq block sits at
        # nq (nz + 1) point + nq k + r in vec(dq) (column-major)
        cols = np.concatenate([var_index, np.full((P, 1), tf_index)], axis=1)
        base = nq * (nz + 1) * np.arange(P)[:, None] + nq * np.arange(nz + 1)[None, :]
        q1, dq = dq_fun.map(P)(*args, pm.scaling)
        f1, g1 = f_g(q1)  # the same f and g, from the Jacobian's own evaluation of q
        dq = ca.vec(dq)

        def point_rows(first, count):  # the (count P, n) Jacobian of q rows first.. at every point
            r = np.concatenate([np.repeat(count * np.arange(P)[:, None] + i, nz + 1, 1) for i in range(count)], 1).ravel()
            src = np.concatenate([base + first + i for i in range(count)], 1).ravel()
            sp_v, where = ca.Sparsity.triplet(count * P, n, r.tolist(), np.tile(cols, (1, count)).ravel().tolist(), True)
            order = np.empty(len(src), int)
            order[np.asarray(where)] = src
            return ca.sparsity_cast(dq[order.tolist()], sp_v)
        jac_g = Gd + ca.mtimes(Ed, point_rows(0, 2))
        if nq > 3:
            jac_g = ca.vertcat(jac_g, point_rows(3, nq - 3))
        A_grad = CSC(cols.ravel(), np.arange(P * (nz + 1)), np.repeat(c, nz + 1), (n, P * (nz + 1)))
        grad_f = ca.densify(ca.mtimes(A_grad.dm(), dq[(base + 2).ravel().tolist()]))  # IPOPT wants it dense
        # Hessian: point weights mu = ((E^T lam_g) of the point's two rows, lam_f c_point[, the
        # multipliers of its slack rows])
        mu = ca.vertcat(ca.reshape(ca.mtimes(Ed.T, lam_g[:ng0] if nq > 3 else lam_g), 2, P), lam_f * cd,
                        *([ca.reshape(lam_g[ng0:], nq - 3, P)] if nq > 3 else []))
        hq = ca.vec(hq_fun.map(P)(*args, mu, pm.scaling))
        iu, ju = pm.triu
        lo = np.minimum(cols[:, iu], cols[:, ju]).ravel()
        hi = np.maximum(cols[:, iu], cols[:, ju]).ravel()
        sp_H, whereH = ca.Sparsity.triplet(n, n, lo.tolist(), hi.tolist(), True)  # (tf, tf) entries merge
        A_H = CSC(np.asarray(whereH), np.arange(lo.size), np.ones(lo.size), (sp_H.nnz(), lo.size))
        H = ca.sparsity_cast(ca.densify(ca.mtimes(A_H.dm(), hq)), sp_H)
        self.derivatives = {
            "grad_f": ca.Function("grad_f", [W, p], [f1, grad_f], ["x", "p"], ["f", "grad_f_x"]),
            "jac_g": ca.Function("jac_g", [W, p], [g1, jac_g], ["x", "p"], ["g", "jac_g_x"]),
            "hess_lag": ca.Function("hess_lag", [W, p, lam_f, lam_g], [H], ["x", "p", "lam_f", "lam_g"],
                                    ["triu_hess_gamma_x_x"])}


class Mapped:
    """A point function of :class:`PointModel` (its physical ``dynamics`` or ``diagnostics``) with
    ``.map(n)`` giving it at n points as one MX Function of (1, n) rows, the cell rows looked up
    inside (the form the post-processing calls with NumPy rows); the mapped functions are kept."""

    def __init__(self, points, fun):
        self.points, self.fun, self._maps = points, fun, {}

    def map(self, n):
        if n not in self._maps:
            self._maps[n] = self.points.mapped(self.fun, n)
        return self._maps[n]

    def __call__(self, *args):
        """At one point (MX scalars or numbers): the outputs of ``map(1)``."""
        return self.map(1)(*args)
