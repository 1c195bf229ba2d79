"""The reference shooter: Euler solutions (Eqs. 11, 12 and a heading-rate law, V = V_max) integrated
by :func:`scipy.integrate.solve_ivp` or a plain per-step Kutta-Merson, with right-hand sides that
are CasADi functions of the case's own fields (:func:`ocp.model.case_fields`, MX through the
exact spline).

This is the project's plain baseline for benchmarks and an independent check of the compiled
kernel (:mod:`indirect.kernel`); :class:`ReferenceShooter` has the kernel's API
(``shoot``/``fan``/``misses``) and returns the shared :class:`~indirect.trajectory.Trajectory`.

State z = (x, y, chi, J): position in length units, heading chi in radians (chi = 0 toward +x, a
positive chi turns toward -y, Eq. 12), running cost J of Eq. (17). Time in the case's time unit.

Variational equations (``variational=True``): w = d(x, y, chi)/d chi(0) obeys w' = A w, w(0) =
(0, 0, 1), with A = d(x_dot, y_dot, chi_dot)/d(x, y, chi). A is a CasADi jacobian of the
right-hand side written on the field jet (:func:`ocp.model.euler_rhs_function` or
:func:`ocp.paper.paper_rhs_function`), chained with the exact partial derivatives of the fields
(the spline's third partials from the same B-spline coefficients). It is not taken by AD through
``casadi.bspline`` itself because CasADi 3.8.2 aborts the process ("double free or corruption")
when it evaluates a degree-0 B-spline exactly at an interior knot, and AD gives the third
derivatives S_xxx, S_yyy of a bicubic as such splines, and a start on a lattice point (two-hills'
(0.1, 0.5)) lies on knot lines (see reports/casadi-defect.md for a reproducer and the
direct engine's way round it: :meth:`ocp.terrain.Surface.cell_table`).
"""
import dataclasses
import math

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import NdBSpline

from ocp import model, paper
from ocp.brent import brentq
from ocp.options import check_choice
from ocp.variants import EXCESS_PIECES
from .options import DEFAULT_HEADING_RATE
from .shooter import Shooter
from .trajectory import (DEFAULT_ATOL, DEFAULT_RTOL, DEFAULT_STEPS, HEADING_RATES, INTEGRATORS, LEGENDRE_FAILS,
                         LEGENDRE_MARGIN, STATUSES, Approach, Trajectory, check_stop_after, stop_count)

ADAPTIVE_METHOD = "DOP853"  # scipy's 8th-order Dormand-Prince pair with 7th-order dense output
# Event location inside one fixed step (root of the cubic Hermite interpolant): bisection
# tolerance on the step fraction s in [0, 1]; far below the interpolant's own O(h^4) error.
EVENT_XTOL = 1e-15
# steps: t_max / dt within this of an integer counts as that integer (no sliver of a last step)
STEP_COUNT_SLACK = 1e-12
_VAR0 = (0.0, 0.0, 1.0)  # d(x, y, chi)/d chi(0) at t = 0


# ------------------------------------------------------------------------------ field partials
class FieldPartials:
    """Exact partial derivatives of a case's fields at points, NumPy-vectorised.

    ``jet_and_gradient(x, y)`` returns the jet of :data:`ocp.model.JET_NAMES` (shape (N, 15)) and
    its gradient d jet/d(x, y) (shape (N, 15, 2)): F to third order, M and the winds u, v to
    second order. Spline surfaces use the B-spline coefficients of the case's surface (scipy's
    :class:`~scipy.interpolate.NdBSpline`, the same spline ``casadi.bspline`` evaluates);
    closed forms use CasADi AD.
    """

    def __init__(self, case):
        self._F = self._partials(case.F, 3)
        self._M = self._F if case.M is case.F else self._partials(case.M, 2)
        self._u = self._expr_partials(case.wind_u, 2)
        self._v = self._expr_partials(case.wind_v, 2)

    @staticmethod
    def _orders(order):
        return [(i, k - i) for k in range(order + 1) for i in range(k, -1, -1)]

    def _partials(self, surface, order):
        if surface.kind == "spline":
            spl = NdBSpline((surface.tx, surface.ty), surface.c, 3)
            orders = self._orders(order)

            def ev(x, y):
                pts = np.stack([x, y], axis=-1)
                return {o: spl(pts, nu=list(o)) for o in orders}
            return ev
        return self._expr_partials(surface.expr, order)

    def _expr_partials(self, expr, order):
        xs, ys = ca.SX.sym("x"), ca.SX.sym("y")
        orders = self._orders(order)
        e = ca.SX(expr(xs, ys))
        outs = []
        for i, j in orders:
            d = e
            for _ in range(i):
                d = ca.jacobian(d, xs)
            for _ in range(j):
                d = ca.jacobian(d, ys)
            outs.append(d)
        fun = ca.Function("partials", [xs, ys], outs)

        def ev(x, y):
            res = fun.map(x.size)(x[None, :], y[None, :])
            return {o: np.asarray(r, float).ravel() for o, r in zip(orders, res)}
        return ev

    def jet_and_gradient(self, x, y):
        x = np.atleast_1d(np.asarray(x, float))
        y = np.atleast_1d(np.asarray(y, float))
        F, M, u, v = self._F(x, y), self._M(x, y), self._u(x, y), self._v(x, y)
        # jet entries as partial orders (i, j), in JET_NAMES order
        F_orders = [(0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2)]
        first = [(0, 0), (1, 0), (0, 1)]
        jet = np.stack([F[o] for o in F_orders] + [M[o] for o in first]
                       + [u[o] for o in first] + [v[o] for o in first], axis=-1)
        gx, gy = [], []
        for P, orders in ((F, F_orders), (M, first), (u, first), (v, first)):
            for i, j in orders:
                gx.append(P[(i + 1, j)])
                gy.append(P[(i, j + 1)])
        grad = np.stack([np.stack(gx, axis=-1), np.stack(gy, axis=-1)], axis=-1)
        return jet, grad


# ------------------------------------------------------------------------------ the shooter
class ReferenceShooter(Shooter):
    """Euler solutions of one case with scipy / plain Python integration (see module docstring;
    a :class:`~indirect.shooter.Shooter`).

    Parameters
    ----------
    case : :class:`ocp.case.Case`
    heading_rate : ``"exact"`` (chi_dot from the costates of Eqs. 23-24 by CasADi AD, winds
        included, :func:`ocp.model.heading_rate`) or ``"paper"`` (Eq. 25 as printed,
        :func:`ocp.paper.heading_rate_printed`, no winds in chi_dot).
    """

    name = "reference"

    def __init__(self, case, heading_rate=DEFAULT_HEADING_RATE):
        check_choice(heading_rate, HEADING_RATES, "heading rate")
        self.case = case
        self.heading_rate = heading_rate
        self.goal = np.asarray(case.goal, float)
        self.start = np.asarray(case.start, float)
        self.extent = case.extent
        self.V = case.vmax  # V = V_max is optimal (Eqs. 26-28); Eq. (16) makes V a field instead
        self.T_ref = float(np.hypot(*(self.goal - self.start))) / case.max_speed
        self._maps = {}
        self._partials = FieldPartials(case)
        # the right-hand side and its jet Jacobian for each piece of the running cost: None the case's
        # own; with the exterior penalty also its smooth pieces (ocp.variants.Formulation.excess_mode),
        # which the adaptive integrator takes one at a time between band events
        modes = (None, 0, 1, -1) if case.formulation.has_kink else (None,)
        self._pieces = {m: (self._build_rhs(m), self._build_jet_jacobian(m)) for m in modes}
        if case.formulation.has_kink:
            self._band = model.band_edge_function(case.formulation)
            self._sin_max = math.sin(case.formulation.excess_max)

    # ------------------------------------------------------------------ right-hand sides
    def _build_rhs(self, mode=None):
        """MX Function z (4) -> z_dot (4) on the case's fields (exact spline through casadi.bspline),
        for the exterior penalty's piece ``mode``."""
        case = self.case
        fields = model.case_fields(case)
        X, Y, chi, J = (ca.MX.sym(n) for n in ("x", "y", "chi", "J"))
        F = fields.F(X, Y)
        g = ca.gradient(F, ca.vertcat(X, Y))
        Fx, Fy = g[0], g[1]
        u, v = fields.u(X, Y), fields.v(X, Y)
        form = dataclasses.replace(case.formulation, excess_mode=mode)
        Va = model.speed(form, F, self.V)  # vmax or Eq. (16)
        xdot, ydot = model.velocity(Fx, Fy, chi, Va, u, v)  # Eqs. (11)-(12) + winds (Eq. 15)
        if self.heading_rate == "exact":
            chid = model.heading_rate(fields, X, Y, chi, self.V, case.K, form=form)  # Eqs. (20), (23)-(24)
        else:
            Hs = ca.hessian(F, ca.vertcat(X, Y))[0]
            chid = paper.heading_rate_printed(F, Fx, Fy, Hs[0, 0], Hs[0, 1], case.K, chi, self.V)  # Eq. (25)
        Ldot = model.running_cost(case.K, fields.M(X, Y), Fx, Fy, chi, form)[0]  # Eq. (17) + penalties
        z = ca.vertcat(X, Y, chi, J)
        return ca.Function(f"reference_rhs_{EXCESS_PIECES.get(mode, 'case')}", [z], [ca.vertcat(xdot, ydot, chid, Ldot)])

    def _build_jet_jacobian(self, mode=None):
        """SX Function (state (3), jet (15)) -> (rhs (4), d rhs[:3]/d state (3x3), d rhs[:3]/d jet (3x15))."""
        form = dataclasses.replace(self.case.formulation, excess_mode=mode)
        base = (model.euler_rhs_function(form=form) if self.heading_rate == "exact"
                else paper.paper_rhs_function())
        st = ca.SX.sym("state", 3)
        jet = ca.SX.sym("jet", len(model.JET_NAMES))
        out = base(st, jet, self.case.K, self.V)
        return ca.Function(f"jet_jacobian_{EXCESS_PIECES.get(mode, 'case')}", [st, jet],
                           [out, ca.jacobian(out[:3], st), ca.jacobian(out[:3], jet)])

    def _mapped(self, fun, n):
        key = (fun.name(), n)
        if key not in self._maps:
            self._maps[key] = fun.map(n)
        return self._maps[key]

    def rhs(self, z, mode=None):
        """z_dot for states z of shape (4,) or (4, N) (MX case-field function; ``mode`` the exterior
        penalty's piece, None the case's own running cost)."""
        z = np.asarray(z, float)
        fun = self._pieces[mode][0]
        if z.ndim == 1:
            return np.asarray(fun(z), float).ravel()
        return np.asarray(self._mapped(fun, z.shape[1])(z), float)

    def jacobian(self, z, mode=None):
        """A = d(x_dot, y_dot, chi_dot)/d(x, y, chi) at states z (4, N): shape (N, 3, 3)."""
        z = np.asarray(z, float)
        z = z[:, None] if z.ndim == 1 else z
        n = z.shape[1]
        jet, grad = self._partials.jet_and_gradient(z[0], z[1])
        _, Js, Jj = self._mapped(self._pieces[mode][1], n)(z[:3], jet.T)
        # a mapped matrix output is the horizontal concatenation of the N blocks
        Js = np.asarray(Js, float).reshape(3, n, 3).transpose(1, 0, 2)
        Jj = np.asarray(Jj, float).reshape(3, n, len(model.JET_NAMES)).transpose(1, 0, 2)
        A = Js.copy()
        A[:, :, :2] += np.einsum("nij,njk->nik", Jj, grad)  # chain rule through the field jet
        return A

    def _aug_rhs(self, Z, mode=None):
        """Right-hand side of (z, w) with w' = A w (variational equations), Z of shape (7, N)."""
        dz = self.rhs(Z[:4], mode)
        A = self.jacobian(Z[:4], mode)
        dw = np.einsum("nij,jn->in", A, Z[4:7])
        return np.vstack([dz, dw])

    # ------------------------------------------------------------------ event functions
    def _closest_g(self, z, zdot):
        """g = (r - goal) . r_dot; a closest approach is g crossing zero from below."""
        return (z[0] - self.goal[0]) * zdot[0] + (z[1] - self.goal[1]) * zdot[1]

    def _miss(self, z, zdot):
        """Signed miss (goal - r) across the path, positive with the goal on the left."""
        vx, vy = zdot[0], zdot[1]
        return (vx * (self.goal[1] - z[1]) - vy * (self.goal[0] - z[0])) / np.hypot(vx, vy)

    def _boundary(self, z):
        (x0, x1), (y0, y1) = self.extent
        return np.array([z[0] - x0, x1 - z[0], z[1] - y0, y1 - z[1]])

    # ------------------------------------------------------------------ public API
    def shoot(self, chi0, integrator="kutta-merson", steps=DEFAULT_STEPS, stop_at_closest=True,
              variational=False, t_max=None, rtol=DEFAULT_RTOL, atol=DEFAULT_ATOL, stop_after=None):
        """One Euler solution from (x, y) = start, chi(0) = chi0 (rad), V = V_max.

        ``integrator``: ``"kutta-merson"`` (fixed step dt = T_ref / ``steps``, Merson's 5-stage
        method; the last step is shortened to end at ``t_max``) or ``"adaptive"`` (DOP853 with
        ``rtol``, ``atol``). ``t_max`` defaults to the case's ``tf_max``. Events as described in
        :mod:`indirect.trajectory`; ``stop_after`` = j ends the run at its j-th closest approach
        (overriding ``stop_at_closest``, which is j = 1). Returns a :class:`Trajectory`;
        integration failures are its ``status == "failed"``, never exceptions.
        """
        return self.fan([chi0], integrator=integrator, steps=steps, stop_at_closest=stop_at_closest,
                        variational=variational, t_max=t_max, rtol=rtol, atol=atol, stop_after=stop_after)[0]

    def fan(self, chi0s, integrator="kutta-merson", steps=DEFAULT_STEPS, stop_at_closest=True,
            variational=False, t_max=None, rtol=DEFAULT_RTOL, atol=DEFAULT_ATOL, stop_after=None):
        """Euler solutions for every heading in ``chi0s`` (shape (N,)): a list of N Trajectory.
        The fixed integrator runs all headings as one batch (each step one mapped CasADi call)."""
        check_choice(integrator, INTEGRATORS, "integrator")
        stop = stop_count(stop_at_closest, stop_after)
        chi0s = np.atleast_1d(np.asarray(chi0s, float))
        t_max = self.case.tf_max if t_max is None else float(t_max)
        if integrator == "adaptive":
            trajs = [self._shoot_adaptive(float(c), stop, variational, t_max, rtol, atol) for c in chi0s]
        else:
            trajs = self._km_batch(chi0s, steps, stop, variational, t_max)
        if self.case.formulation.has_penalty:
            trajs = [self._legendre_cut(tr) for tr in trajs]
        return trajs

    def _legendre_cut(self, tr):
        """``tr`` ended at its last node before H_chichi <= LEGENDRE_MARGIN L (Eq. 30; the heading
        rate divides by it), as the kernel stops there: status "failed" with
        :data:`LEGENDRE_FAILS`. Here the integration ran on (or failed near the singularity) and
        is cut afterwards (the same nodes up to the cut for the fixed-step integrator, no time saved)."""
        d = model.diagnostics_function(self.case.formulation)
        n = tr.t.size
        jets = model.fields_jet(self.case, tr.x, tr.y)
        out = d.map(n).call({"state": np.vstack([tr.x, tr.y, tr.chi]), "jet": jets.T, "K": self.case.K,
                             "V": self.case.vmax})
        L = self.rhs(np.vstack([tr.x, tr.y, tr.chi, tr.J]))[3]
        bad = np.flatnonzero(~(np.asarray(out["H_chichi"]).ravel() > LEGENDRE_MARGIN * L))
        if bad.size == 0:
            return tr
        k = max(int(bad[0]), 1)  # nodes kept: 0 .. k - 1
        cut = lambda a: None if a is None else a[:k].copy()  # noqa: E731
        return Trajectory(chi0=tr.chi0, t=cut(tr.t), x=cut(tr.x), y=cut(tr.y), chi=cut(tr.chi), J=cut(tr.J),
                          status="failed", message=f"integration failed at t = {tr.t[k - 1]:.12g}: {LEGENDRE_FAILS}",
                          approaches=[a for a in tr.approaches if a.t <= tr.t[k - 1]],
                          dxy_dchi0=cut(tr.dxy_dchi0), dchi_dchi0=cut(tr.dchi_dchi0), nfev=tr.nfev, shooter=self)

    def misses(self, chi0s, integrator="kutta-merson", steps=DEFAULT_STEPS, stop_at_closest=True, t_max=None,
               rtol=DEFAULT_RTOL, atol=DEFAULT_ATOL, approaches=1, stop_after=None):
        """Signed miss at the FIRST closest approach for every heading (NaN if there is none).

        Returns a dict of arrays of shape (N,): ``miss``, ``t``, ``J``, ``x``, ``y`` (at that
        approach, else at termination), ``status`` (index into :data:`STATUSES`) and
        ``n_approaches``. With ``approaches`` = k > 1 (and ``stop_at_closest=False``) also
        ``approach_miss``, ``approach_t``, ``approach_x``, ``approach_y``, ``approach_J`` of shape
        (N, k): the first k closest approaches (NaN where there are fewer), as the kernel does.
        ``stop_after`` = j: as the kernel, each run counts as ended at its j-th approach (here the
        runs go on to the end and are cut afterwards: the same approaches, no time saved); one
        per heading (shape (N,)) as well."""
        if stop_after is not None:
            stop_at_closest = False
        trajs = self.fan(chi0s, integrator=integrator, steps=steps, stop_at_closest=stop_at_closest, t_max=t_max,
                         rtol=rtol, atol=atol)
        out = trajectories_to_misses(trajs, approaches)
        if stop_after is not None:
            stop = np.broadcast_to(check_stop_after(stop_after, len(trajs)), (len(trajs),))
            reached = out["n_approaches"] >= stop
            out["status"][reached] = STATUSES.index("closest")
            out["n_approaches"] = np.minimum(out["n_approaches"], stop)
            if approaches > 1:  # approaches after the j-th are not seen (the kernel stops there)
                gone = np.arange(int(approaches))[None, :] >= stop[:, None]
                for key in ("miss", "t", "x", "y", "J"):
                    out[f"approach_{key}"][gone] = np.nan
        return out

    # ------------------------------------------------------------------ adaptive integrator
    def _shoot_adaptive(self, chi0, stop, variational, t_max, rtol, atol):
        """One Euler solution by solve_ivp. With the exterior penalty, piece by piece: each call
        integrates one smooth piece of the running cost and ends where the path leaves it (a band
        event), where the next starts with the variational states' jump (:meth:`_band_switch`)."""
        z0 = np.concatenate([self.start, [chi0, 0.0], _VAR0 if variational else []])
        nfev = [0]
        kink = self.case.formulation.has_kink
        mode = self._band_mode(z0) if kink else None
        t0, z, ts, Zs, app_t, app_z = 0.0, z0, [], [], [], []
        while True:
            try:
                sol = self._solve_piece(mode, t0, z, stop - len(app_t) if stop else 0, variational, t_max,
                                        rtol, atol, nfev)
            except (ValueError, RuntimeError, ArithmeticError) as exc:  # solver failure is a result
                return self._failed(chi0, z0, f"integration failed: {exc}")
            ts.append(sol.t if not ts else sol.t[1:])
            Zs.append(sol.y if not Zs else sol.y[:, 1:])
            app_t += list(sol.t_events[0])
            app_z += list(sol.y_events[0])
            ended_on_band = kink and sol.status == 1 and sol.t_events[5].size and sol.t_events[5][-1] == sol.t[-1]
            if not ended_on_band:
                break
            t0, z = float(sol.t[-1]), sol.y[:, -1].copy()
            mode = self._band_switch(z, mode, variational)
        t, Z = np.concatenate(ts), np.hstack(Zs)
        if sol.status == -1 or not np.all(np.isfinite(Z)):
            status, msg = "failed", f"integration failed: {sol.message}"
        elif sol.status == 1:
            if stop and len(app_t) >= stop and app_t[-1] == t[-1]:
                status, msg = "closest", _stopped_message(stop)
            else:
                status, msg = "left-terrain", "left the terrain extent"
        else:
            status, msg = "time-limit", f"reached t_max = {t_max:g}"
        approaches = []
        for te, ze in zip(app_t, app_z):
            zd = self.rhs(ze[:4])
            approaches.append(Approach(float(te), float(ze[0]), float(ze[1]),
                                       float(self._miss(ze, zd)), float(ze[3])))
        return Trajectory(chi0=chi0, t=t, x=Z[0], y=Z[1], chi=Z[2], J=Z[3], status=status,
                          message=msg, approaches=approaches,
                          dxy_dchi0=Z[4:6].T.copy() if variational else None,
                          dchi_dchi0=Z[6].copy() if variational else None, nfev=nfev[0],
                          shooter=self)

    def _solve_piece(self, mode, t0, z0, stop, variational, t_max, rtol, atol, nfev):
        """solve_ivp from (t0, z0) on the piece ``mode`` (None: the case's own running cost), with
        the closest-approach (ending at the ``stop``-th), boundary and, for a piece, band events."""
        def f(t, z):
            nfev[0] += 1
            if variational:
                return self._aug_rhs(z[:, None], mode).ravel()
            return self.rhs(z[:4], mode)

        def closest(t, z):
            return self._closest_g(z, self.rhs(z[:4], mode))
        closest.terminal = int(stop) if stop else False  # scipy: ends at that many occurrences
        closest.direction = 1.0
        events = [closest]
        for k in range(4):
            def bnd(t, z, k=k):
                return self._boundary(z)[k]
            bnd.terminal = True
            bnd.direction = -1.0
            events.append(bnd)
        if mode is not None:
            def band(t, z):
                return self._band_event(z, mode)
            band.terminal = True
            band.direction = 1.0
            events.append(band)
        with np.errstate(all="ignore"):
            return solve_ivp(f, (t0, t_max), z0, method=ADAPTIVE_METHOD, rtol=rtol, atol=atol, events=events)

    # ------------------------------------------------------------------ the exterior penalty's band
    def _sin_gamma(self, z):
        """sin(gamma) at state z and its gradient in (x, y, chi) (:func:`ocp.model.band_edge_function`
        on the exact field jet)."""
        jet, _ = self._partials.jet_and_gradient(z[0], z[1])
        s, grad = self._band(z[:3], jet[0], self.case.K, self.V)
        return float(s), np.asarray(grad, float).ravel()

    def _band_mode(self, z):
        """The piece holding state z: 0 inside the band, +1 beyond +gamma_max, -1 below -gamma_max."""
        s, _ = self._sin_gamma(z)
        return 1 if s >= self._sin_max else (-1 if s <= -self._sin_max else 0)

    def _band_event(self, z, mode):
        """>= 0 once the path has left the piece ``mode`` (as the kernel's tf_band_event)."""
        s, _ = self._sin_gamma(z)
        if mode == 0:
            return s * s - self._sin_max ** 2
        return self._sin_max - s if mode == 1 else s + self._sin_max

    def _band_switch(self, z, mode, variational):
        """The piece after ``mode`` at a band event in state z; the variational states z[4:7] take
        the jump of a transversal crossing of the surface sin(gamma) = +-sin(gamma_max) (the
        saltation matrix): w+ = w- + (f+ - f-) (grad s . w-) / (grad s . f-). Modifies z."""
        s, grad = self._sin_gamma(z)
        new = (1 if s > 0 else -1) if mode == 0 else 0
        if variational:
            fm, fp = self.rhs(z[:4], mode)[:3], self.rhs(z[:4], new)[:3]
            den = grad @ fm
            if den != 0.0:  # tangential: no transversal crossing, no jump to take
                z[4:7] += (fp - fm) * (grad @ z[4:7]) / den
        return new

    def _failed(self, chi0, z0, msg):
        return Trajectory(chi0=chi0, t=np.array([0.0]), x=z0[:1].copy(), y=z0[1:2].copy(),
                          chi=z0[2:3].copy(), J=np.zeros(1), status="failed", message=msg,
                          shooter=self)

    # ------------------------------------------------------------------ fixed-step Kutta-Merson
    def _f_batch(self, Z, variational):
        return self._aug_rhs(Z) if variational else self.rhs(Z)

    def _km_step(self, Z, k1, h, variational):
        """Merson's method (Kutta-Merson, the paper's integrator): 5 stages, order 4 in general
        (the paper calls it fifth-order; it is fifth order only for linear problems)."""
        f = lambda W: self._f_batch(W, variational)  # noqa: E731
        k2 = f(Z + h * k1 / 3)
        k3 = f(Z + h * (k1 + k2) / 6)
        k4 = f(Z + h * (k1 + 3 * k3) / 8)
        k5 = f(Z + h * (k1 / 2 - 1.5 * k3 + 2 * k4))
        return Z + h * (k1 + 4 * k4 + k5) / 6

    @staticmethod
    def _hermite(z0, f0, z1, f1, h, s):
        """Cubic Hermite interpolant on one step at fraction s: (state, state derivative)."""
        h00, h10, h01, h11 = 2 * s ** 3 - 3 * s ** 2 + 1, s ** 3 - 2 * s ** 2 + s, -2 * s ** 3 + 3 * s ** 2, s ** 3 - s ** 2
        d00, d10, d01, d11 = 6 * s ** 2 - 6 * s, 3 * s ** 2 - 4 * s + 1, -6 * s ** 2 + 6 * s, 3 * s ** 2 - 2 * s
        z = h00 * z0 + h10 * h * f0 + h01 * z1 + h11 * h * f1
        zd = (d00 * z0 + d10 * h * f0 + d01 * z1 + d11 * h * f1) / h
        return z, zd

    def _locate(self, fun, lo=0.0, hi=1.0):
        return brentq(fun, lo, hi, xtol=EVENT_XTOL, rtol=4 * np.finfo(float).eps)

    def _km_batch(self, chi0s, steps, stop, variational, t_max):
        """Fixed-step Kutta-Merson for N headings at once; per-column events located inside the
        step on the cubic Hermite interpolant of the step's end states and derivatives."""
        N = chi0s.size
        nz = 7 if variational else 4
        Z = np.zeros((nz, N))
        Z[0], Z[1], Z[2] = self.start[0], self.start[1], chi0s
        if variational:
            Z[4:7] = np.array(_VAR0)[:, None]
        h_nom = self.T_ref / int(steps)
        n_steps = int(math.ceil(t_max / h_nom - STEP_COUNT_SLACK))
        Fz = self._f_batch(Z, variational)
        ts, Zs = [0.0], [Z.copy()]
        active = np.ones(N, bool)
        end = [None] * N  # (step index, t_event, z_event, status)
        approaches = [[] for _ in range(N)]
        t = 0.0
        g_old = self._closest_g(Z, Fz)
        nfev = 1
        for k in range(n_steps):
            if not active.any():
                break
            h = min(h_nom, t_max - t)
            with np.errstate(all="ignore"):
                Zn = self._km_step(Z, Fz, h, variational)
                Fn = self._f_batch(Zn, variational)
            nfev += 5
            g_new = self._closest_g(Zn, Fn)
            bnd = self._boundary(Zn)
            bad = ~np.all(np.isfinite(Zn), axis=0)
            out = np.any(bnd < 0, axis=0)
            cross = (g_old < 0) & (g_new >= 0)
            for j in np.nonzero(active & (bad | out | cross))[0]:
                if bad[j]:
                    end[j] = (k, None, None, "failed")
                    active[j] = False
                    continue
                herm = lambda s, j=j: self._hermite(Z[:, j], Fz[:, j], Zn[:, j], Fn[:, j], h, s)  # noqa: E731
                s_out = 2.0
                if out[j]:
                    for b in np.nonzero(bnd[:, j] < 0)[0]:
                        s_b = self._locate(lambda s, b=b: self._boundary(herm(s)[0])[b])
                        s_out = min(s_out, s_b)
                if cross[j]:
                    s_c = self._locate(lambda s: self._closest_g(*herm(s)))
                    if s_c <= s_out:
                        ze = herm(s_c)[0]
                        zd = self.rhs(ze[:4])
                        approaches[j].append(Approach(t + s_c * h, float(ze[0]), float(ze[1]),
                                                      float(self._miss(ze, zd)), float(ze[3])))
                        if stop and len(approaches[j]) >= stop:
                            end[j] = (k, t + s_c * h, ze, "closest")
                            active[j] = False
                            continue
                if s_out <= 1.0:
                    end[j] = (k, t + s_out * h, herm(s_out)[0], "left-terrain")
                    active[j] = False
            t += h
            Z, Fz, g_old = Zn, Fn, g_new
            ts.append(t)
            Zs.append(Z.copy())
        ts = np.array(ts)
        Zs = np.stack(Zs)  # (n_nodes, nz, N)
        trajs = []
        for j in range(N):
            if end[j] is None:
                n_keep, te, ze, status = len(ts), None, None, "time-limit"
            else:
                k, te, ze, status = end[j]
                n_keep = k + 1  # nodes up to the start of the step holding the event
            tt, zz = ts[:n_keep], Zs[:n_keep, :, j]
            if te is not None:
                tt = np.append(tt, te)
                zz = np.vstack([zz, ze[None, :]])
            msg = {"closest": _stopped_message(stop),
                   "left-terrain": "left the terrain extent", "time-limit": f"reached t_max = {t_max:g}",
                   "failed": "integration failed: non-finite state"}[status]
            trajs.append(Trajectory(chi0=float(chi0s[j]), t=tt, x=zz[:, 0], y=zz[:, 1], chi=zz[:, 2],
                                    J=zz[:, 3], status=status, message=msg, approaches=approaches[j],
                                    dxy_dchi0=zz[:, 4:6].copy() if variational else None,
                                    dchi_dchi0=zz[:, 6].copy() if variational else None,
                                    nfev=nfev, shooter=self))
        return trajs


def _stopped_message(stop):
    return ("stopped at the first closest approach to the goal" if stop == 1 else
            f"stopped at closest approach {stop} to the goal")


def trajectories_to_misses(trajs, approaches=1):
    """The ``misses`` dict (see :meth:`ReferenceShooter.misses`) from Trajectories."""
    n = len(trajs)
    out = {k: np.full(n, np.nan) for k in ("miss", "t", "J", "x", "y")}
    out["status"] = np.zeros(n, int)
    out["n_approaches"] = np.zeros(n, int)
    k = int(approaches)
    if k > 1:
        for key in ("miss", "t", "x", "y", "J"):
            out[f"approach_{key}"] = np.full((n, k), np.nan)
    for i, tr in enumerate(trajs):
        out["status"][i] = STATUSES.index(tr.status)
        out["n_approaches"][i] = len(tr.approaches)
        a = tr.first_approach
        if a is not None:
            out["miss"][i], out["t"][i], out["J"][i], out["x"][i], out["y"][i] = a.miss, a.t, a.J, a.x, a.y
        else:
            out["t"][i], out["J"][i], out["x"][i], out["y"][i] = tr.t[-1], tr.J[-1], tr.x[-1], tr.y[-1]
        if k > 1:
            for j, ap in enumerate(tr.approaches[:k]):
                for key in ("miss", "t", "x", "y", "J"):
                    out[f"approach_{key}"][i, j] = getattr(ap, key)
    return out
