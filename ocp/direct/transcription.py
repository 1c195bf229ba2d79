"""The direct engine's transcription: orthogonal collocation of the terrain-following problem, solved by IPOPT.

Problem (Menon, Kim & Cheng): minimise

    J = integral_0^tf (1 - K) + K M(x, y) dt                                     (Eq. 17)

subject to the ground velocity of :func:`ocp.model.velocity` -- Eqs. (11)-(12) on the terrain
gradient (F_x, F_y) plus the winds (u, v) of Eq. (15) -- with (x, y)(0) = start,
(x, y)(tf) = goal, tf free, 0 <= K <= 1 (Eq. 18). Controls: the heading chi (rad, unbounded;
chi = 0 flies toward +x and a positive chi turns toward -y, Eq. 12) and, with
``speed_control=True``, the speed V in [vmin, vmax] (Eq. 7); otherwise V = vmax.

Transcription: time is scaled to tau = t / tf in [0, 1] with tf a decision variable bounded below
by a fraction of the shortest possible flight time; [0, 1] is cut into N equal intervals of
length h = 1 / N; on each, the state is the degree-d Lagrange polynomial through the interval
start and the d collocation points (Legendre or Radau, see :mod:`ocp.direct.collocation` for C, D, B)
and the controls are free values at the collocation points. The collocation equations, in the
scaled variables,

    tf f(X_kj, U_kj) / L_s - sum_r C[r, j] X_kr / h = 0       (state derivative = dynamics)
    X_{k+1} - sum_r D[r] X_kr = 0                               (continuity)
    J / J_s = tf h sum_kj B[j] ((1 - K) + K M(X_kj)) / J_s      (Eq. 17 by quadrature)

are built once per (case, scheme, degree, N) as one CasADi ``nlpsol``: the constant parts of g
and J from the scheme (:meth:`ocp.direct.schemes.Scheme.linear_structure`) and the model at each point as one
SX function per case, with IPOPT's exact derivatives assembled from its per-point derivatives
(:mod:`ocp.direct.pointwise`). The terrain is the case's own surface: the scipy spline as its
table of cell polynomials (:meth:`ocp.terrain.Surface.cell_table`; no B-spline in the NLP, so
CasADi 3.8.2's abort on a degree-0 spline at a knot cannot arise), or the closed form
differentiated by AD when the case says ``exact = true``.

The other transcriptions (trapezoidal; Hermite-Simpson in Betts' separated form) have states
and controls at the mesh nodes too (the block ``Un`` of the decision vector) and their own
defect rows and quadrature; :mod:`ocp.direct.schemes` holds each transcription as data (the
interval's own points, the defect rows A F - E X / h, continuity, weights), and builds the
defect expressions, so the NLP above is assembled the same way for all four.

Costates: with the Lagrangian f + nu^T g (CasADi's sign), the multiplier nu_kj of the
collocation equation at point (k, j) approximates h B[j] lambda(t_kj) times the scales, so
lambda(t_kj) = nu_kj J_s / (L_s h B[j]) (Benson et al., J. Guid. Control Dyn. 29, 2006; Garg et
al., Automatica 46, 2010), where lambda is the costate of H = L + lambda . f (Eq. 19), the
convention of :func:`ocp.model.hamiltonian`; the same rule, control stationarity, gives every
transcription's estimate (:meth:`ocp.direct.schemes.Scheme.costates`).

Units: x, y in the case's length unit, t and tf in its time unit (length / speed), J in time
units (the integrand is dimensionless), costates in J per length.
"""
import math
import threading
import time
from contextlib import contextmanager

import casadi as ca
import numpy as np

from .guesses import as_path, straight_line_guess
from ..interrupts import raised_after
from ..options import check_choice, check_options
from .options import (EXCESS_PENALTY_FORMS, IPOPT_CONSTR_VIOL_TOL, PROBLEM_OPTIONS, SUCCESS_STATUSES,
                      TF_LOWER_FRACTION, check_method)
from .pointwise import Mapped, PointwiseNLP, point_model
from .postprocess import make_solution
from .result import DirectSolution
from .schemes import make_scheme
from .second_order import reduced_hessian


class _Layout:
    """Where each block lives in the decision vector w = [tf_s, X, Xc, U(, Un)] (all scaled):
    ``tf_s`` (1), ``X`` (2, N+1) the mesh-node states, ``Xc`` (2, N m) the states at each
    interval's own points (the collocation points; the Hermite-Simpson midpoints), ``U``
    (nu, N m) the controls there (chi, then V / vmax with speed control) and, for transcriptions
    with controls at the nodes (trapezoidal, Hermite-Simpson), ``Un`` (nu, N+1); with the exterior
    penalty ``S`` (1, control points), its slack at each control point (in
    :meth:`ocp.direct.schemes.Scheme.control_points` order)."""

    def __init__(self, N, m, nu, node_controls=False, slack=False):
        self.N, self.m, self.nu = N, m, nu
        self.shapes = {"tf_s": (1, 1), "X": (2, N + 1), "Xc": (2, N * m), "U": (nu, N * m)}
        if node_controls:
            self.shapes["Un"] = (nu, N + 1)
        if slack:  # the exterior penalty's slack at every control point, last (the other blocks stay where they are)
            self.shapes["S"] = (1, N * m + (N + 1 if node_controls else 0))
        self.offsets, o = {}, 0
        for k, (r, c) in self.shapes.items():
            self.offsets[k] = (o, o + r * c)
            o += r * c
        self.n = o

    def unpack(self, w):
        """Blocks of w (MX or NumPy), each reshaped column-major to its shape."""
        out = {}
        for k, (a, b) in self.offsets.items():
            r, c = self.shapes[k]
            if isinstance(w, np.ndarray):
                out[k] = w[a:b].reshape((r, c), order="F")
            else:
                out[k] = ca.reshape(w[a:b], r, c)
        return out

    def pack(self, blocks):
        """The inverse of :meth:`unpack` for NumPy blocks."""
        w = np.zeros(self.n)
        for k, (a, b) in self.offsets.items():
            w[a:b] = np.asarray(blocks[k], float).reshape(-1, order="F")
        return w


class DirectProblem:
    """The collocation NLP of one case, scheme, degree and N, built once and solved many times.

    ``DirectProblem(case, transcription="legendre", degree=None, intervals=50, speed_control=False,
    max_iter=500, ipopt_tol=1e-11, verbose=False, ipopt_options=None)``; ``transcription`` is one
    of :data:`ocp.direct.options.TRANSCRIPTIONS`, ``degree`` (legendre and radau only; None: the
    registry's default) checked by :func:`~ocp.direct.options.check_method` (trapezoidal and
    hermite-simpson take none, and their solutions report degree None); unknown options raise
    ValueError listing the valid ones. :meth:`solve` takes a guess (a path dict with t, x, y, chi
    [, V], a :class:`DirectSolution` or an indirect ``Trajectory``; default the straight line) or
    a ``warm_start`` (a solution of this same problem: its primal and dual values seed IPOPT's
    warm-start mode). ``K`` can be changed per solve (it is an NLP parameter).

    Threads: a built problem is shared by every thread that solves it. Its NLP (the MX graph,
    the derivative functions, the constant sparse data, the bounds and other NumPy arrays) is
    read, never changed, by a solve; CasADi evaluates one Function from several threads at once,
    each call on a memory object of its own (``checkout``/``release`` under a mutex in this
    build, ``CASADI_WITH_THREAD``; symbolic construction is thread-safe too,
    ``CASADI_WITH_THREADSAFE_SYMBOLICS``). An IPOPT solver (``casadi.nlpsol``) is not shared by
    two solves at once: two threads calling one solver crashed the process here (segmentation
    fault, 4 runs of 4), and its ``stats()`` (IPOPT's status and iteration count) are those of
    one memory object, which a call from Python cannot name. So :meth:`solve` checks a solver
    out of the problem's idle ones (cold or warm mode), builds one (5-30 ms, more at larger N) when every one
    is busy, and puts it back when done: two solves at once use two solvers, solves one after
    the other share one. A solver carries nothing from one solve to the next that changes a
    result (330 solves of two-hills at N = 50 on two threads, cold and warm, equal their
    one-thread values bitwise; tested in tests/test_concurrency.py).
    """

    def __repr__(self):
        d = "" if self.d is None else f", degree={self.d}"
        return (f"DirectProblem(case={self.case.name!r}, transcription={self.transcription!r}{d}, intervals={self.N}, "
                f"speed_control={self.speed_control}, variables={self.layout.n}, constraints={self.ng}, "
                f"build_time={self.build_time:.3g} s)")

    def __init__(self, case, **options):
        check_options(options, PROBLEM_OPTIONS, "DirectProblem")
        o = dict(PROBLEM_OPTIONS, **options)
        o["degree"] = check_method(o["transcription"], o["degree"])
        if int(o["intervals"]) != o["intervals"] or o["intervals"] < 1:
            raise ValueError(f"intervals must be a positive integer, got {o['intervals']!r}")
        self.case, self.options = case, o
        self.transcription, self.N = o["transcription"], int(o["intervals"])
        self.tr = make_scheme(self.transcription, o["degree"])  # the transcription's per-interval data
        self.coef = self.tr.coef  # collocation coefficients (None for the fixed stencils)
        self.d, self.m = self.tr.degree, self.tr.m  # degree (None: fixed stencil), own points
        self.speed_control = bool(o["speed_control"])
        if self.speed_control and case.formulation.energy_speed:
            raise ValueError('speed_control: with speed = "energy" V follows Eq. (16) and is not a control')
        self.nu = 2 if self.speed_control else 1
        check_choice(o["excess_penalty"], EXCESS_PENALTY_FORMS, "excess_penalty")
        self.excess_penalty = o["excess_penalty"]  # "slack" writes a case's exterior penalty (if any) as a slack
        t0 = time.perf_counter()
        self._scales()
        self._point_functions()
        self.slack = self.points.slack  # the exterior penalty as a slack (ocp.direct.pointwise)
        self.bound = self.points.bound  # the row sin(gamma) of |gamma| <= flight_path_max (ocp.direct.pointwise)
        self.heading_bounds = case.formulation.heading_bounds  # (lo, hi) on every chi variable, or None
        self.layout = _Layout(self.N, self.m, self.nu, self.tr.node_controls, self.slack)
        self._build_nlp()
        self.build_time = time.perf_counter() - t0
        self._lock = threading.Lock()  # guards the solver lists below
        self._solvers = {False: [], True: []}  # every solver built, cold (False) and warm (True)
        self._idle = {False: [], True: []}  # those not in use by a solve
        self.second_order_functions = None  # (nlp_hess_l, nlp_jac_g) of a solver, set by
        #   ocp.direct.second_order: shared by the threads, as any Function (class docstring; two
        #   threads' checks of one problem at once, also beside its solves, gave the one-thread
        #   checks bitwise, 220 of 220)
        self.mapped = {}  # the model's point functions mapped over n points, by n (ocp.direct.postprocess)

    # ---------------------------------------------------------------- scaling
    def _scales(self):
        case = self.case
        (x0, x1), (y0, y1) = case.extent
        self.origin = np.array([x0, y0])
        self.L_s = max(x1 - x0, y1 - y0)  # length scale: the extent
        dist = float(np.hypot(case.goal[0] - case.start[0], case.goal[1] - case.start[1]))
        X, Y = np.meshgrid(case.F.xg, case.F.yg, indexing="ij")
        wmax = float(np.max(np.hypot(np.broadcast_to(case.wind_u(X, Y), X.shape),
                                     np.broadcast_to(case.wind_v(X, Y), X.shape)))) if case.has_wind else 0.0
        self.tf_s = max(dist, 1e-3 * self.L_s) / case.max_speed  # time scale: the straight flight
        self.tf_lb = TF_LOWER_FRACTION * max(dist, 1e-6 * self.L_s) / (case.max_speed + wmax)
        Lstart = (1 - case.K) + case.K * float(case.M(*case.start))
        self.J_s = max(Lstart, 1e-3) * self.tf_s  # cost scale: Eq. (17) along the straight flight

    # ---------------------------------------------------------------- model functions
    def _point_functions(self):
        """The model at one point, from :mod:`ocp.model` (:class:`~ocp.direct.pointwise.PointModel`,
        built once per case and shared by every mesh): dynamics (Eqs. 11-12, 15), cost rate
        (Eq. 17) and the diagnostics H (Eq. 19), H_chi (Eq. 21), S (Eq. 27), H_chichi (Eq. 30),
        as SX algebra on the terrain's cell polynomials (or its closed form).
        ``self.dynamics.map(n)`` and ``self.diagnostics.map(n)`` evaluate them at n points."""
        self.points = point_model(self.case, self.speed_control, self.origin, self.L_s, self.tf_s,
                                  slack=self.excess_penalty == "slack")
        self.dynamics = Mapped(self.points, self.points.dynamics)
        self.diagnostics = Mapped(self.points, self.points.diagnostics)

    def _build_nlp(self):
        """The NLP in the form g = G w + E vec(q_v), f = c . q_L (:mod:`ocp.direct.pointwise`):
        the transcription's constant data from :meth:`ocp.direct.schemes.Scheme.linear_structure`
        (the defect, continuity and boundary rows, the quadrature weights, each control point's
        variables), the model at the control points from the case's per-point SX functions."""
        N, m, lay, tr = self.N, self.m, self.layout, self.tr
        case = self.case
        h = 1.0 / N
        G, E, c, var_index, self.g_rows = tr.linear_structure(N, lay.offsets, self.nu, self.J_s)
        self.ng = G.shape[0]
        if self.slack:  # each point's z ends with its slack; its two rows follow the linear ones
            P = var_index.shape[0]
            var_index = np.concatenate([var_index, lay.offsets["S"][0] + np.arange(P)[:, None]], axis=1)
            self.g_rows["slack"] = (self.ng, self.ng + 2 * P)
            self.ng += 2 * P
        if self.bound:  # each point's sin(gamma) row follows the linear ones
            P = var_index.shape[0]
            self.g_rows["bound"] = (self.ng, self.ng + P)
            self.ng += P
        core = PointwiseNLP(self.points, lay.n, var_index, lay.offsets["tf_s"][0], G, E, c, self.origin, self.L_s)
        self._nlp, self._derivatives = core.nlp, core.derivatives
        # bounds
        lbw, ubw = {}, {}
        (ex0, ex1), (ey0, ey1) = case.extent
        lo = np.array([0.0, 0.0])
        hi = (np.array([ex1 - ex0, ey1 - ey0])) / self.L_s
        lbw["tf_s"], ubw["tf_s"] = self.tf_lb / self.tf_s, case.tf_max / self.tf_s
        lbw["X"], ubw["X"] = np.repeat(lo[:, None], N + 1, 1), np.repeat(hi[:, None], N + 1, 1)
        lbw["Xc"], ubw["Xc"] = np.repeat(lo[:, None], N * m, 1), np.repeat(hi[:, None], N * m, 1)
        chi_lo, chi_hi = self.heading_bounds or (-np.inf, np.inf)  # [constraints] heading, as it is
        lbu = [chi_lo] + ([case.vmin / case.vmax] if self.speed_control else [])
        ubu = [chi_hi] + ([1.0] if self.speed_control else [])
        for key, n in (("U", N * m), ("Un", N + 1)):
            if key in lay.shapes:
                lbw[key] = np.repeat(np.array(lbu)[:, None], n, 1)
                ubw[key] = np.repeat(np.array(ubu)[:, None], n, 1)
        if self.slack:  # s free: s >= 0 holds at every minimum without a bound (pointwise.py)
            lbw["S"], ubw["S"] = np.full(lay.shapes["S"], -np.inf), np.full(lay.shapes["S"], np.inf)
        self.lbw, self.ubw = lay.pack(lbw), lay.pack(ubw)
        self.lbg = np.zeros(self.ng)
        a, b = self.g_rows["bc"]
        self.lbg[a:b] = np.concatenate([self._scale_xy(case.start), self._scale_xy(case.goal)])
        self.ubg = self.lbg.copy()
        if self.slack:
            self.ubg[slice(*self.g_rows["slack"])] = np.inf  # s - (+-gamma - gamma_max) >= 0
        if self.bound:  # -sin(gamma_max) <= sin(gamma) <= sin(gamma_max)
            a, b = self.g_rows["bound"]
            self.lbg[a:b], self.ubg[a:b] = -math.sin(case.formulation.flight_path_max), math.sin(
                case.formulation.flight_path_max)
        # time fractions of the nodes
        k = np.arange(N)
        self.tau_coll = ((k[:, None] + tr.tau_own[None, :]) * h).ravel()  # (N m,) own points in [0, 1]
        self.tau_start = k * h
        self.tau_ctrl = tr.control_points(N)  # every control point, in the engine's order

    def controls_at(self, blk):
        """(chi, V / vmax or None) at every control point (:meth:`Scheme.control_points` order)
        from the unpacked blocks."""
        U = np.hstack([blk["Un"], blk["U"]]) if "Un" in blk else blk["U"]
        return U[0], (U[1] if self.speed_control else None)

    def _ipopt_opts(self, warm):
        o = self.options
        verbose = bool(o["verbose"])
        ip = {"print_level": 5 if verbose else 0, "sb": "yes", "tol": float(o["ipopt_tol"]),
              "constr_viol_tol": IPOPT_CONSTR_VIOL_TOL, "max_iter": int(o["max_iter"]),
              "max_wall_time": float(o["max_wall_time"]),
              "hessian_approximation": "exact", "linear_solver": "mumps"}
        if warm:
            ip.update({"warm_start_init_point": "yes", "warm_start_bound_push": 1e-9,
                       "warm_start_mult_bound_push": 1e-9, "mu_init": 1e-6})
        ip.update(o["ipopt_options"] or {})
        # the derivatives assembled from the per-point SX functions (ocp.direct.pointwise)
        return {"ipopt": ip, "print_time": verbose, "error_on_fail": False, **self._derivatives}

    def _new_solver(self, warm):
        """A new IPOPT solver of this NLP, in warm-start mode or not (:meth:`_ipopt_opts`)."""
        name = "direct_warm" if warm else "direct"
        return ca.nlpsol(name, "ipopt", self._nlp, self._ipopt_opts(warm=warm))

    def _any_solver(self, warm):
        """The first solver built in this mode (building it if there is none), in use or not:
        for what reads a solver without running it (its functions, a one-thread caller's
        ``stats()``)."""
        with self._lock:
            if self._solvers[warm]:
                return self._solvers[warm][0]
        slv = self._new_solver(warm)
        with self._lock:
            if not self._solvers[warm]:  # another thread may have built one meanwhile
                self._solvers[warm].append(slv)
                self._idle[warm].append(slv)
            return self._solvers[warm][0]

    @contextmanager
    def checkout(self, warm):
        """``with problem.checkout(warm) as solver:`` an idle solver of this mode, for one solve
        alone (a new one if every one is busy: class docstring), put back at the end."""
        with self._lock:
            slv = self._idle[warm].pop() if self._idle[warm] else None
        if slv is None:  # built outside the lock: a solve of another thread need not wait for it
            slv = self._new_solver(warm)
            with self._lock:
                self._solvers[warm].append(slv)
        try:
            yield slv
        finally:
            with self._lock:
                self._idle[warm].append(slv)

    def built_solvers(self, warm=False):
        """How many IPOPT solvers of this mode (cold or warm) the problem has built: as many as
        its solves of that mode ever ran at once (class docstring)."""
        with self._lock:
            return len(self._solvers[warm])

    @property
    def nlp(self):
        """The NLP ``{"x", "p", "f", "g"}`` (CasADi MX) that every solver of this problem solves."""
        return self._nlp

    @property
    def derivatives(self):
        """IPOPT's derivative functions of the NLP, ``{"grad_f", "jac_g", "hess_lag"}`` (CasADi
        Functions, nlpsol's options), which every solver of this problem is built with."""
        return self._derivatives

    @property
    def solver(self):
        """An IPOPT solver (``casadi.nlpsol``) for cold starts from a guess: the one a solve
        uses when no other solve of this problem runs at once (so, called in one thread after
        :meth:`solve`, its ``stats()`` are that solve's)."""
        return self._any_solver(False)

    @property
    def cold_solver(self):
        """A cold-start solver of this problem if one was built, else None (for
        :mod:`ocp.direct.second_order`, which takes the solver's derivative functions)."""
        with self._lock:
            return self._solvers[False][0] if self._solvers[False] else None

    def warm_solver(self):
        """A solver in IPOPT's warm-start mode (built on first use; refinement levels only ever
        need this one)."""
        return self._any_solver(True)

    def _unwrap_heading(self, w):
        """The NLP only sees cos(chi) and sin(chi), so IPOPT may return single headings shifted
        by multiples of 2 pi; unwrap them along the time-ordered collocation points (and put
        chi(t_01) in (-pi, pi]). The multipliers are unchanged by this shift. With heading bounds
        chi is what the bounds hold, as it is (a shift could leave them)."""
        if self.heading_bounds is not None:
            return np.array(w, float)
        blk = self.layout.unpack(np.array(w, float))
        if "Un" not in blk:
            chi = np.unwrap(blk["U"][0])
            blk["U"][0] = chi - 2 * np.pi * np.round(chi[0] / (2 * np.pi))
            return self.layout.pack(blk)
        order = np.argsort(self.tau_ctrl, kind="stable")  # nodes and own points in time order
        chi = np.empty(self.tau_ctrl.size)
        chi[order] = np.unwrap(self.controls_at(blk)[0][order])
        chi -= 2 * np.pi * np.round(chi[0] / (2 * np.pi))
        blk["Un"][0], blk["U"][0] = chi[:self.N + 1], chi[self.N + 1:]
        return self.layout.pack(blk)

    def _scale_xy(self, p):
        return (np.asarray(p, float) - self.origin) / self.L_s

    # ---------------------------------------------------------------- guesses
    def initial_point(self, guess=None):
        """The scaled decision vector for a guess (see :meth:`solve`) and the guess's label."""
        g = as_path(straight_line_guess(self.case) if guess is None else guess)
        lay = self.layout
        t = g["t"] - g["t"][0]
        tf0 = float(t[-1])
        s = t / tf0
        chi = np.unwrap(g["chi"])
        V = g["V"] if "V" in g else np.full_like(s, self.case.vmax)

        def at(tau):
            return (np.interp(tau, s, g["x"]), np.interp(tau, s, g["y"]),
                    np.interp(tau, s, chi), np.interp(tau, s, V))
        xs, ys, _, _ = at(np.concatenate([self.tau_start, [1.0]]))
        xc, yc, cc, vc = at(self.tau_coll)
        def controls(c, v):
            return np.vstack([c] + ([np.clip(v, self.case.vmin, self.case.vmax) / self.case.vmax]
                                    if self.speed_control else []))
        blocks = {"tf_s": tf0 / self.tf_s,
                  "X": self._scale_xy(np.c_[xs, ys]).T,
                  "Xc": self._scale_xy(np.c_[xc, yc]).T,
                  "U": controls(cc, vc)}
        if "Un" in lay.shapes:  # controls at the mesh nodes (trapezoidal, Hermite-Simpson)
            _, _, cn, vn = at(np.concatenate([self.tau_start, [1.0]]))
            blocks["Un"] = controls(cn, vn)
        if self.slack:  # the slack's value at its minimum, s = max(0, |gamma| - gamma_max)
            blocks["S"] = self.excess(blocks)
        w0 = lay.pack(blocks)
        return np.clip(w0, self.lbw, self.ubw), g["label"]

    def initial_multipliers(self, costates, tf, w0, K):
        """Multipliers for a warm start from a path with costates (a solution on another mesh,
        or an indirect extremal): ``costates`` {t, lambda_x, lambda_y} of a path of duration
        ``tf``, interpolated in t / tf and mapped by the relations the defect multipliers satisfy
        (module docstring; :meth:`ocp.direct.schemes.Scheme.multipliers`): collocation
        nu_kj = lambda(t_kj) L_s h B_j / J_s, continuity -lambda(t_{k+1}) L_s / J_s, start
        -lambda(0) L_s / J_s, goal +lambda(tf) L_s / J_s; the speed-bound multipliers from the
        switching function (Eq. 27), -tf h w_p vmax S / J_s at each control point p."""
        N = self.N
        s_old = np.asarray(costates["t"], float) / tf
        lam = lambda tau: np.vstack([np.interp(tau, s_old, np.asarray(costates[k], float))  # noqa: E731
                                     for k in ("lambda_x", "lambda_y")])
        sc = self.L_s / self.J_s
        lam_c = lam(self.tau_ctrl)
        parts = [self.tr.multipliers(lam_c, N, sc).reshape(-1, order="F")]
        if "cont" in self.g_rows:
            parts.append((-lam(self.tau_start + 1.0 / N) * sc).reshape(-1, order="F"))
        parts.append(np.concatenate([-lam(np.array([0.0]))[:, 0] * sc, lam(np.array([1.0]))[:, 0] * sc]))
        if self.slack:
            parts.append(self._slack_multipliers(w0))
        if self.bound:  # the bound's rows start inactive: zero multipliers
            parts.append(np.zeros(self.g_rows["bound"][1] - self.g_rows["bound"][0]))
        lam_g0 = np.concatenate(parts)
        lam_x0 = np.zeros(self.layout.n)
        if self.speed_control:
            blk = self.layout.unpack(w0)
            Xp = self.positions_at_controls(blk)
            tf = float(blk["tf_s"][0, 0]) * self.tf_s
            chi, V = self.controls_at(blk)
            S = np.asarray(self.diagnostics.map(lam_c.shape[1])(Xp[0], Xp[1], chi, V * self.case.vmax,
                                                                K, lam_c[0], lam_c[1])[2]).ravel()
            lx = self.layout.unpack(lam_x0)
            mult = -self.point_quadrature(tf) * self.case.vmax * S / self.J_s
            if "Un" in lx:
                lx["Un"][1], lx["U"][1] = mult[:N + 1], mult[N + 1:]
            else:
                lx["U"][1] = mult
            lam_x0 = self.layout.pack(lx)
        return lam_g0, lam_x0

    def excess(self, blk):
        """max(0, |gamma| - gamma_max) (1, P) at the control points of the unpacked blocks."""
        Xp, chi = self.positions_at_controls(blk), self.controls_at(blk)[0]
        return np.asarray(self.point_function("excess").map(chi.size)(Xp[0], Xp[1], chi)).reshape(1, -1)

    def _slack_multipliers(self, w0):
        """The slack rows' multipliers at w0 by stationarity in s (the row of the side s is on
        takes it all): -tf h w_p 2 w_e s_p / J_s on s - (+-gamma - gamma_max), 0 on the other."""
        blk = self.layout.unpack(w0)
        tf = float(blk["tf_s"][0, 0]) * self.tf_s
        sl = blk["S"][0]
        lam = np.zeros((2, sl.size))
        gam_pos = self._gamma(blk) >= 0
        val = -self.point_quadrature(tf) * 2 * self.case.formulation.excess_weight * sl / self.J_s
        lam[0] = np.where(gam_pos, val, 0.0)
        lam[1] = np.where(gam_pos, 0.0, val)
        return lam.reshape(-1, order="F")

    def _gamma(self, blk):
        """gamma (Eq. 14) at the control points of the unpacked blocks."""
        Xp, chi = self.positions_at_controls(blk), self.controls_at(blk)[0]
        return np.asarray(self.point_function("smooth_cost").map(chi.size)(Xp[0], Xp[1], chi, self.case.K)[1]).ravel()

    def slack_rows(self, blk):
        """The slack rows' values (2, P) at the unpacked blocks: s - (gamma - gamma_max) and
        s - (-gamma - gamma_max) at each control point (>= 0 when feasible)."""
        gam, m, sl = self._gamma(blk), self.case.formulation.excess_max, blk["S"][0]
        return np.vstack([sl - (gam - m), sl - (-gam - m)])

    def sin_gamma(self, blk):
        """sin(gamma) (Eq. 14) at the control points of the unpacked blocks (the bound's rows)."""
        Xp, chi = self.positions_at_controls(blk), self.controls_at(blk)[0]
        return np.asarray(self.point_function("sin_gamma").map(chi.size)(Xp[0], Xp[1], chi)).ravel()

    def point_function(self, name):
        """The point model's physical function ``name`` (``excess``, ``smooth_cost``, ``sin_gamma``:
        :class:`~ocp.direct.pointwise.PointModel`) as a :class:`~ocp.direct.pointwise.Mapped`, kept."""
        if name not in self.mapped:
            self.mapped[name] = Mapped(self.points, getattr(self.points, name))
        return self.mapped[name]

    def positions_at_controls(self, blk):
        """The physical positions (2, P) at every control point of the unpacked blocks."""
        return self.origin[:, None] + self.L_s * self.states_at_controls(blk)

    def point_quadrature(self, tf):
        """tf h w_p (P,): the scheme's quadrature weight of each control point in time units, so
        that the integral of a point function u is sum_p w u_p (:meth:`Scheme.weights`)."""
        return tf * (1.0 / self.N) * self.tr.weights(self.N)

    def states_at_controls(self, blk):
        """The (scaled) states at every control point, in :meth:`Scheme.control_points` order."""
        return np.hstack([blk["X"], blk["Xc"]]) if "Un" in blk else blk["Xc"]

    # ---------------------------------------------------------------- solving
    def solve(self, guess=None, warm_start=None, K=None, second_order=False):
        """Solve from ``guess`` (default: the straight line) or from ``warm_start`` (a
        :class:`DirectSolution` of this problem). Never raises on non-convergence: the result's
        ``success`` and ``status`` say what IPOPT did. ``K`` overrides the case's weight."""
        Kv = self.case.K if K is None else float(K)
        if not 0.0 <= Kv <= 1.0:
            raise ValueError(f"K must satisfy 0 <= K <= 1 (Eq. 18), got {K!r}")
        p = np.array([Kv, 1.0])
        args = {"lbx": self.lbw, "ubx": self.ubw, "lbg": self.lbg, "ubg": self.ubg, "p": p}
        if warm_start is not None:
            if not isinstance(warm_start, DirectSolution) or warm_start.w is None \
                    or warm_start.w.size != self.layout.n:
                raise ValueError("warm_start must be a DirectSolution of this same problem "
                                 "(same transcription, degree, intervals and speed control)")
            warm, label = True, f"warm start from {warm_start.guess or 'a solution'}"
            args.update(x0=warm_start.w, lam_g0=warm_start.lam_g, lam_x0=warm_start.lam_x)
        else:
            g = as_path(straight_line_guess(self.case) if guess is None else guess)
            w0, label = self.initial_point(g)
            args.update(x0=w0)
            if "costates" in g:  # primal and dual values from the guess, IPOPT's warm mode
                tf_g = float(g["t"][-1] - g["t"][0])
                args["lam_g0"], args["lam_x0"] = self.initial_multipliers(g["costates"], tf_g, w0, Kv)
                warm = True
            else:
                warm = False
        with self.checkout(warm) as solver:  # this solve's alone (class docstring)
            t0 = time.perf_counter()
            try:
                with raised_after():  # an interrupt inside IPOPT's callbacks is raised, not a failed start
                    out = solver(**args)
                stats = solver.stats()  # read before the solver is put back
                status = str(stats.get("return_status", "unknown"))
                iters = int(stats.get("iter_count", -1))
                w = np.asarray(out["x"]).ravel()
                lam_g = np.asarray(out["lam_g"]).ravel()
                lam_x = np.asarray(out["lam_x"]).ravel()
                gval = np.asarray(out["g"]).ravel()
                message = f"IPOPT: {status}"
            except RuntimeError as err:  # an evaluation error inside CasADi: a failed result
                status, iters = "CasADi_Error", -1
                w = args.get("x0", np.zeros(self.layout.n))
                lam_g, lam_x = np.zeros(self.ng), np.zeros(self.layout.n)
                gval = np.full(self.ng, np.nan)
                message = f"CasADi error: {str(err).splitlines()[0] if str(err) else type(err).__name__}"
            solve_time = time.perf_counter() - t0
        w = self._unwrap_heading(w)
        success = status in SUCCESS_STATUSES
        viol = float(np.max(np.maximum(np.maximum(self.lbg - gval, gval - self.ubg), 0.0))) \
            if np.all(np.isfinite(gval)) else math.nan
        sol = make_solution(self, w, lam_g, lam_x, Kv, success, status, message, iters, solve_time,
                            viol * self.L_s, label)
        if second_order and success:
            sol.reduced_hessian = self.reduced_hessian(sol, Kv)
        return sol

    def reduced_hessian(self, sol, K=None):
        """The second-order check at ``sol`` (:func:`ocp.direct.second_order.reduced_hessian`)."""
        return reduced_hessian(self, sol, K)
