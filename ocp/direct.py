"""The direct engine: orthogonal collocation of the terrain-following problem, solved by IPOPT.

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
start and the d collocation points (Legendre or Radau, see :mod:`ocp.collocation` for C, D, B)
and the controls are free values at the collocation points. The collocation equations, in the
scaled variables,

    tf f(X_kj, U_kj) / L_s - sum_r C[r, j] X_kr / h = 0       (state derivative = dynamics)
    X_{k+1} - sum_r D[r] X_kr = 0                               (continuity)
    J / J_s = tf h sum_kj B[j] ((1 - K) + K M(X_kj)) / J_s      (Eq. 17 by quadrature)

are built once per (case, scheme, degree, N) as one CasADi ``nlpsol`` with the dynamics as a
single-point ``casadi.Function`` mapped over all collocation points; IPOPT uses the exact
Hessian of the Lagrangian. The terrain is the case's own surface: the CasADi B-spline of the
scipy spline and its exact gradient as one 3-output spline
(:meth:`ocp.terrain.Surface.jet_bspline`: AD through the spline itself makes IPOPT's Hessian
abort on knot lines in CasADi 3.8.2), or the closed form differentiated by AD when the
case says ``exact = true``.

Costates: with the Lagrangian f + nu^T g (CasADi's sign), the multiplier nu_kj of the
collocation equation at point (k, j) approximates h B[j] lambda(t_kj) times the scales, so
lambda(t_kj) = nu_kj J_s / (L_s h B[j]) (Benson et al., J. Guid. Control Dyn. 29, 2006; Garg et
al., Automatica 46, 2010), where lambda is the costate of H = L + lambda . f (Eq. 19), the
convention of :func:`ocp.model.hamiltonian`.

Units: x, y in the case's length unit, t and tf in its time unit (length / speed), J in time
units (the integrand is dimensionless), costates in J per length.
"""
import difflib
import math
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import scipy.linalg
import scipy.sparse as sp

from . import model
from .collocation import SCHEMES, Coefficients

# ------------------------------------------------------------------------------ tolerances
# Every number below bounds one thing; results carry the values used (DirectResult.tolerances).
IPOPT_TOL = 1e-11  # IPOPT's scaled NLP error (dual infeasibility, complementarity) at success:
#   the cost is scaled to O(1), so J is resolved to ~1e-11 relative, below the 1e-9 test bound
IPOPT_CONSTR_VIOL_TOL = 1e-12  # largest collocation residual at success, in scaled states
#   (1 = the terrain extent), i.e. 1e-12 of the extent: well below the defect of any mesh used
IPOPT_MAX_ITER = 500  # iterations per solve; a good start converges in 10-40
REFINE_TOL = 1e-8  # mesh refinement stops when |J_N - J_{N/2}| / |J_N| falls below this
REFINE_MAX_INTERVALS = 800  # mesh refinement never goes beyond this many intervals
REFINE_MAX_DEGREE = 7  # refinement by degree never goes beyond this degree
TF_LOWER_FRACTION = 0.5  # tf >= this fraction of |goal - start| / (vmax + max wind): the true
#   minimum time is at least |d| / (vmax + max wind) (the horizontal air speed is <= V), so
#   the bound keeps tf away from zero without ever being active at a solution
MERGE_J_REL = 1e-5  # two converged solves are one minimum if their J agree to this (relative) ...
MERGE_PATH_REL = 1e-3  # ... and their paths (resampled on t / tf) to this fraction of the diagonal
ACTIVE_BOUND_TOL = 1e-7  # a variable bound is active in the second-order check when the scaled
#   variable is this close to it (IPOPT's interior point stays ~1e-9 off an active bound)
RANK_TOL = 1e-10  # relative cut (on |diag R| or singular values) for the rank of the active Jacobian
REDUCED_HESSIAN_MAX_VARIABLES = 1200  # the second-order check is dense linear algebra (QR,
#   ~0.3 s at this size); above it, the check uses the finest refinement level below the limit
SPEED_AT_BOUND_REL = 1e-6  # "V = vmax held": max (vmax - V) / vmax along the solution below this
DEFECT_SUBSTEPS = 32  # RK4 substeps per interval for the a posteriori defect; the RK4 error
#   estimate (the 16- vs 32-step difference / 15) is reported beside it and must be far smaller
BEND_AMOUNTS = (0.15, 0.3, 0.5)  # multi-start: paths bent to each side by these fractions of |d|
SKEW_PEAKS = (0.3, 0.7)  # ... and bent by the largest amount with the bulge's peak at these
#   fractions of the way (two-hills has a third minimum that only a skewed start finds)
GUESS_MARGIN = 1e-3  # bent guesses are kept this fraction of the extent inside its edges

TOLERANCES = {k: v for k, v in dict(globals()).items()
              if k.isupper() and isinstance(v, (int, float)) and not isinstance(v, bool)}

SPLINE_LOOKUP = "binary"  # knot search of casadi.bspline (scipy's knots are not equally spaced)

# IPOPT return statuses that are a converged solution (the rest are failures, kept as results)
SUCCESS_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level")

# DirectResult.status codes, as in scipy's solve_ivp: a table of messages
RESULT_MESSAGES = {
    0: "converged: every solution solved and its mesh refinement met refine_tol",
    1: "converged, but the mesh refinement of at least one solution stopped before refine_tol "
       "(max_intervals or max_degree reached, or a refined solve failed)",
    -1: "no start converged: the solutions listed are the last iterates of the failed solves",
}

PROBLEM_OPTIONS = {"collocation": "legendre", "degree": 3, "intervals": 50, "speed_control": False,
                   "max_iter": IPOPT_MAX_ITER, "ipopt_tol": IPOPT_TOL, "verbose": False,
                   "ipopt_options": None, "spline_lookup": SPLINE_LOOKUP}
SPLINE_LOOKUPS = ("binary", "linear")
SOLVE_OPTIONS = {"guesses": None, "bend_amounts": BEND_AMOUNTS, "skew_peaks": SKEW_PEAKS, "refine": True,
                 "refine_tol": REFINE_TOL, "refine_by": "intervals",
                 "max_intervals": REFINE_MAX_INTERVALS, "max_degree": REFINE_MAX_DEGREE,
                 "second_order": True}
REFINE_MODES = ("intervals", "degree")


def _check_options(given, valid, where):
    for k in given:
        if k not in valid:
            near = difflib.get_close_matches(k, sorted(valid), n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            raise ValueError(f"{where}: unknown option {k!r}{hint}; valid options: {', '.join(sorted(valid))}")


# ------------------------------------------------------------------------------ results
@dataclass
class DirectSolution:
    """One solve (one local minimum after refinement, or one failed start).

    Arrays: ``path`` has keys t, x, y, chi, V at the state nodes in time order (the interval
    starts, the collocation points and the end; at interval starts that are not collocation
    points chi and V come from the interval's control polynomial); ``costates`` has t,
    lambda_x, lambda_y at the collocation points, where also ``hamiltonian`` (H, Eq. 19; 0 for
    free tf, Eq. 22), ``h_chi`` (dH/dchi; 0 by Eq. 21), ``switching`` (S = dH/dV, Eq. 27) and
    ``h_chichi`` (Eq. 30; the paper's Eq. 31 says (1-K) + K F > 0 without wind) are given.
    ``defect`` is the a posteriori accuracy: the distance between the collocation state
    at each interval end and the RK4 integral of the dynamics from the interval start with the
    interpolated control (length units), ``defect_max`` its maximum. ``mesh`` is the refinement
    table (one dict per level). ``status`` is IPOPT's return status.
    """
    J: float
    tf: float
    success: bool
    status: str
    message: str
    iterations: int
    solve_time: float
    constraint_violation: float
    collocation: str
    degree: int
    intervals: int
    speed_control: bool
    path: dict
    costates: dict
    hamiltonian: np.ndarray
    h_chi: np.ndarray
    switching: np.ndarray
    h_chichi: np.ndarray
    defect: np.ndarray
    defect_max: float
    defect_integration_error: float
    vmax: float = math.nan
    guess: str = ""
    mesh: list = field(default_factory=list)
    refine_converged: bool | None = None
    reduced_hessian: dict | None = None
    w: np.ndarray = field(default=None, repr=False)
    lam_g: np.ndarray = field(default=None, repr=False)
    lam_x: np.ndarray = field(default=None, repr=False)

    @property
    def hamiltonian_max_abs(self):
        return float(np.max(np.abs(self.hamiltonian))) if self.hamiltonian.size else math.nan

    @property
    def h_chi_max_abs(self):
        return float(np.max(np.abs(self.h_chi))) if self.h_chi.size else math.nan

    @property
    def reduced_hessian_min_eig(self):
        return None if self.reduced_hessian is None else self.reduced_hessian.get("min_eig")

    @property
    def is_local_min(self):
        """True: converged and the reduced Hessian is positive definite (a strict local minimum);
        False: converged at a saddle or failed; None: the second-order check was not done."""
        if not self.success:
            return False
        if self.reduced_hessian is None or self.reduced_hessian.get("min_eig") is None:
            return None
        return bool(self.reduced_hessian["min_eig"] > 0)

    @property
    def speed(self):
        """The range of V, the largest switching function S = dH/dV (Eq. 27; S < 0 means
        V = vmax is optimal by Eq. 26) and whether V = vmax held within SPEED_AT_BOUND_REL."""
        V = self.path["V"]
        return {"V_min": float(np.min(V)), "V_max": float(np.max(V)), "vmax": self.vmax,
                "S_max": float(np.max(self.switching)) if self.switching.size else math.nan,
                "at_vmax": bool(np.min(V) >= self.vmax * (1 - SPEED_AT_BOUND_REL))}

    def to_json(self):
        """The solution in the issue's schema (JSON-ready dict), with extra diagnostic fields."""
        d = {"J": self.J, "tf": self.tf, "success": self.success, "status": self.status,
             "message": self.message, "iterations": self.iterations, "solve_time": self.solve_time,
             "constraint_violation": self.constraint_violation, "collocation": self.collocation,
             "intervals": self.intervals, "degree": self.degree, "speed_control": self.speed_control,
             "reduced_hessian_min_eig": self.reduced_hessian_min_eig,
             "reduced_hessian": self.reduced_hessian, "is_local_min": self.is_local_min,
             "hamiltonian_max_abs": self.hamiltonian_max_abs, "h_chi_max_abs": self.h_chi_max_abs,
             "defect_max": self.defect_max, "defect_integration_error": self.defect_integration_error,
             "guess": self.guess, "refine_converged": self.refine_converged,
             "path": {k: np.asarray(v).tolist() for k, v in self.path.items()},
             "costates": {k: np.asarray(v).tolist() for k, v in self.costates.items()},
             "hamiltonian": np.asarray(self.hamiltonian).tolist(),
             "h_chi": np.asarray(self.h_chi).tolist(),
             "h_chichi_min": float(np.min(self.h_chichi)) if self.h_chichi.size else None,
             "mesh": [dict(m) for m in self.mesh]}
        if self.speed_control:
            d["speed"] = self.speed
        return d


@dataclass
class DirectResult:
    """What :func:`solve_direct` returns (fields as in scipy's ``OdeResult``).

    ``success``: at least one start converged; ``status``: a key of :data:`RESULT_MESSAGES`;
    ``message``: its text; ``solutions``: the distinct converged local minima (saddles included,
    flagged by ``is_local_min``) sorted by J -- or, when nothing converged, the failed solves'
    last iterates; ``attempts``: one summary per start (guess, status, J, the solution it merged
    into); ``options`` and ``tolerances``: what was used.
    """
    success: bool
    status: int
    message: str
    solutions: list
    attempts: list
    options: dict
    tolerances: dict

    def to_json(self):
        """``{"solutions": [...], "success", "status", "message", "attempts", "options",
        "tolerances"}`` as a JSON-ready dict (the lead wraps it with schema_version and case)."""
        return {"solutions": [s.to_json() for s in self.solutions], "success": self.success,
                "status": self.status, "message": self.message, "attempts": self.attempts,
                "options": {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.options.items()
                            if k != "guesses"},
                "tolerances": dict(self.tolerances)}


# ------------------------------------------------------------------------------ guesses
def straight_line_guess(case, n=101):
    """The straight segment start -> goal flown at vmax: a path dict (t, x, y, chi)."""
    return bent_guess(case, 0.0, n=n)


def bent_guess(case, amount, peak=0.5, n=101):
    """A path bent to one side of the straight line: r(s) = start + s d + amount |d| sin(pi s^q) n
    with n the left normal of d (amount > 0 bends toward +y for d along +x) and q chosen so the
    bulge peaks at s = ``peak`` (q = 1 for 0.5); clipped into the extent; flown at vmax. chi
    from the flat-terrain relation (x_dot, y_dot) ~ V (cos chi, -sin chi) (Eqs. 11-12)."""
    if not 0.0 < peak < 1.0:
        raise ValueError(f"peak must lie in (0, 1), got {peak!r}")
    p0, p1 = np.asarray(case.start, float), np.asarray(case.goal, float)
    d = p1 - p0
    dist = float(np.hypot(*d))
    nrm = np.array([-d[1], d[0]]) / dist if dist > 0 else np.array([0.0, 1.0])
    s = np.linspace(0.0, 1.0, n)
    q = math.log(0.5) / math.log(peak)
    bulge = amount * dist * np.sin(np.pi * s ** q)
    r = p0[None, :] + s[:, None] * d[None, :] + bulge[:, None] * nrm[None, :]
    (x0, x1), (y0, y1) = case.extent
    mx, my = GUESS_MARGIN * (x1 - x0), GUESS_MARGIN * (y1 - y0)
    r[:, 0] = np.clip(r[:, 0], x0 + mx, x1 - mx)
    r[:, 1] = np.clip(r[:, 1], y0 + my, y1 - my)
    r[0], r[-1] = p0, p1
    seg = np.hypot(*np.diff(r, axis=0).T)
    t = np.concatenate([[0.0], np.cumsum(seg)]) / case.vmax
    dr = np.gradient(r, s, axis=0)
    chi = np.unwrap(-np.arctan2(dr[:, 1], dr[:, 0]))  # Eq. (12): positive chi turns toward -y
    label = "straight" if not amount else f"bent {amount:+g}" + ("" if peak == 0.5 else f" peak {peak:g}")
    return {"t": t, "x": r[:, 0], "y": r[:, 1], "chi": chi, "label": label}


def multistart_guesses(case, amounts=BEND_AMOUNTS, skew_peaks=SKEW_PEAKS):
    """The straight line; paths bent to either side by each of ``amounts`` (fractions of |d|);
    and bent by the largest amount with the bulge's peak at each of ``skew_peaks``."""
    out = [straight_line_guess(case)]
    for a in amounts:
        out += [bent_guess(case, a), bent_guess(case, -a)]
    if amounts:
        a = max(amounts)
        for p in skew_peaks:
            out += [bent_guess(case, a, p), bent_guess(case, -a, p)]
    return out


def _as_path(guess):
    """A guess as a path dict {t, x, y, chi[, V], label[, costates]} with increasing t.

    Accepted: a :class:`DirectSolution` (its path, and its costates when it converged); an
    indirect ``Extremal`` (anything with ``path`` and ``costates`` dicts); an indirect
    ``Trajectory`` (anything with t, x, y, chi arrays); or a dict with keys t, x, y, chi and
    optionally V and ``costates`` = {t, lambda_x, lambda_y}. With costates the solve runs in
    IPOPT's warm-start mode with multipliers built from them (:meth:`DirectProblem.initial_multipliers`)."""
    if isinstance(guess, DirectSolution):
        g = dict(guess.path, label=f"refined from N={guess.intervals} d={guess.degree}")
        if guess.success:
            g["costates"] = guess.costates
        return g
    if not isinstance(guess, dict) and hasattr(guess, "path") and hasattr(guess, "costates"):
        g = dict(guess.path, label="extremal")
        if guess.costates:
            g["costates"] = guess.costates
        return _as_path(g)
    if hasattr(guess, "t") and hasattr(guess, "chi") and not isinstance(guess, dict):  # a Trajectory
        return {"t": np.asarray(guess.t), "x": np.asarray(guess.x), "y": np.asarray(guess.y),
                "chi": np.asarray(guess.chi), "label": "trajectory"}
    if not isinstance(guess, dict):
        raise ValueError("a guess is a dict with keys t, x, y, chi (and optionally V, costates), "
                         f"a DirectSolution, an Extremal or a Trajectory, got {type(guess).__name__}")
    missing = [k for k in ("t", "x", "y", "chi") if k not in guess]
    if missing:
        raise ValueError(f"a guess path needs keys t, x, y, chi; missing {', '.join(missing)}")
    g = {k: np.asarray(guess[k], float) for k in ("t", "x", "y", "chi")}
    if "V" in guess:
        g["V"] = np.asarray(guess["V"], float)
    n = g["t"].size
    if n < 2 or any(v.shape != (n,) for v in g.values()):
        raise ValueError("a guess path needs at least 2 points and arrays of equal length")
    if not np.all(np.diff(g["t"]) > 0):
        raise ValueError("a guess path's t must increase strictly")
    g["label"] = str(guess.get("label", "given path"))
    cs = guess.get("costates")
    if cs is not None:
        try:
            c = {k: np.asarray(cs[k], float) for k in ("t", "lambda_x", "lambda_y")}
        except (KeyError, TypeError):
            raise ValueError("a guess's costates need keys t, lambda_x, lambda_y") from None
        if c["t"].size < 2 or any(v.shape != c["t"].shape for v in c.values()) or np.any(np.diff(c["t"]) < 0):
            raise ValueError("a guess's costates need at least 2 points, equal lengths and sorted t")
        g["costates"] = c
    return g


# ------------------------------------------------------------------------------ the NLP
class _Layout:
    """Where each block lives in the decision vector w = [tf_s, X, Xc, U] (all scaled):
    ``tf_s`` (1), ``X`` (2, N+1) the interval-start states, ``Xc`` (2, N d) the collocation
    states, ``U`` (nu, N d) the controls (chi, then V / vmax with speed control)."""

    def __init__(self, N, d, nu):
        self.N, self.d, self.nu = N, d, nu
        self.shapes = {"tf_s": (1, 1), "X": (2, N + 1), "Xc": (2, N * d), "U": (nu, N * d)}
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


def _surface_expr(surface, x, y, lookup=SPLINE_LOOKUP):
    """The surface as a CasADi expression: the closed form for ``exact`` surfaces, else the same
    ``casadi.bspline`` as :meth:`ocp.terrain.Surface.casadi_function` (scipy's knots and
    coefficients, degree 3) with the knot search ``lookup``: "binary" (default) gives the same
    values (the tests check) at about half the cost of "linear", casadi's default, on a
    100 x 100 lattice, and its cost does not grow with the lattice."""
    if lookup not in SPLINE_LOOKUPS:
        raise ValueError(f"unknown spline_lookup {lookup!r} (one of {', '.join(SPLINE_LOOKUPS)})")
    if surface.kind == "exact":
        return surface.casadi(x, y)
    return surface.bspline(x, y, lookup)


def _surface_jet(surface, x, y, lookup=SPLINE_LOOKUP):
    """(S, S_x, S_y) as a CasADi column: the closed form and its AD gradient for ``exact``
    surfaces; for splines the one 3-output spline of :meth:`ocp.terrain.Surface.jet_bspline`,
    whose second derivatives (which IPOPT's exact Hessian takes) never need CasADi's degree-0
    B-spline evaluation that aborts on a knot."""
    if surface.kind == "exact":
        value = _surface_expr(surface, x, y, lookup)
        return ca.vertcat(value, ca.gradient(value, ca.vertcat(x, y)))
    return surface.jet_bspline(x, y, lookup)


def _sparse_dm(A):
    return ca.DM(sp.csc_matrix(A))


class DirectProblem:
    """The collocation NLP of one case, scheme, degree and N, built once and solved many times.

    ``DirectProblem(case, collocation="legendre", degree=3, intervals=50, speed_control=False,
    max_iter=500, ipopt_tol=1e-11, verbose=False, ipopt_options=None)``; unknown options raise
    ValueError listing the valid ones. :meth:`solve` takes a guess (a path dict with t, x, y, chi
    [, V], a :class:`DirectSolution` or an indirect ``Trajectory``; default the straight line) or
    a ``warm_start`` (a solution of this same problem: its primal and dual values seed IPOPT's
    warm-start mode). ``K`` can be changed per solve (it is an NLP parameter).
    """

    def __init__(self, case, **options):
        _check_options(options, PROBLEM_OPTIONS, "DirectProblem")
        o = dict(PROBLEM_OPTIONS, **options)
        if o["collocation"] not in SCHEMES:
            raise ValueError(f"unknown collocation {o['collocation']!r} (one of {', '.join(SCHEMES)})")
        if int(o["intervals"]) != o["intervals"] or o["intervals"] < 1:
            raise ValueError(f"intervals must be a positive integer, got {o['intervals']!r}")
        self.case, self.options = case, o
        self.scheme, self.N = o["collocation"], int(o["intervals"])
        self.coef = Coefficients(self.scheme, o["degree"])
        self.d = self.coef.d
        self.speed_control = bool(o["speed_control"])
        self.nu = 2 if self.speed_control else 1
        self.layout = _Layout(self.N, self.d, self.nu)
        t0 = time.perf_counter()
        self._scales()
        self._point_functions()
        self._build_nlp()
        self.build_time = time.perf_counter() - t0
        self._warm_solver = None
        self._second_order_functions = None
        self._cache = {}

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
        self.tf_s = max(dist, 1e-3 * self.L_s) / case.vmax  # time scale: the straight flight
        self.tf_lb = TF_LOWER_FRACTION * max(dist, 1e-6 * self.L_s) / (case.vmax + wmax)
        Lstart = (1 - case.K) + case.K * float(case.M(*case.start))
        self.J_s = max(Lstart, 1e-3) * self.tf_s  # cost scale: Eq. (17) along the straight flight

    # ---------------------------------------------------------------- model functions
    def _point_functions(self):
        """The model at one point, from :mod:`ocp.model`: dynamics (Eqs. 11-12, 15), cost rate
        (Eq. 17) and the diagnostics H (Eq. 19), H_chi (Eq. 21), S (Eq. 27).

        The dynamics are a composite: ``terrain_jet(x, y) = (F, F_x, F_y, M)`` (the B-spline and
        its exact gradient as one 3-output spline, MX; SX and AD for closed forms) feeding an SX
        function of the algebra of Eqs. (11)-(12) and (17), which keeps the scalar algebra and its derivatives out of the
        MX virtual machine (about 30 % less time per IPOPT iteration on two-hills)."""
        case = self.case
        lookup = self.options["spline_lookup"]
        exact = case.F.kind == "exact" and case.M.kind == "exact"
        Sym = ca.SX if exact else ca.MX
        X, Y = Sym.sym("x"), Sym.sym("y")
        F_jet = _surface_jet(case.F, X, Y, lookup)  # F and its gradient, for Eqs. (11)-(12)
        M = F_jet[0] if case.M is case.F else _surface_expr(case.M, X, Y, lookup)
        self.terrain_jet = ca.Function("terrain_jet", [X, Y], [ca.vertcat(F_jet, M)], ["x", "y"], ["jet"])
        xs, ys, chi, V, K = (ca.SX.sym(n) for n in ("x", "y", "chi", "V", "K"))
        jet = ca.SX.sym("jet", 4)
        u, v = case.wind_u(xs, ys), case.wind_v(xs, ys)
        xdot, ydot = model.velocity(jet[1], jet[2], chi, V, u, v)  # Eqs. (11)-(12) + winds (Eq. 15)
        L = model.integrand(K, jet[3])  # Eq. (17)
        algebra = ca.Function("algebra", [xs, ys, jet, chi, V, K], [ca.vertcat(xdot, ydot), L])
        lx, ly = ca.SX.sym("lambda_x"), ca.SX.sym("lambda_y")
        H = model.hamiltonian(lx, ly, K, jet[3], jet[1], jet[2], chi, V, u, v)  # Eq. (19)
        H_chi = ca.jacobian(H, chi)  # Eq. (21): 0 on an extremal
        S = model.switching_function(lx, ly, jet[1], jet[2], chi)  # Eq. (27)
        H_cc = model.h_chichi(lx, ly, jet[1], jet[2], chi, V)  # Eqs. (30)-(31): Legendre-Clebsch
        diag = ca.Function("diag", [xs, ys, jet, chi, V, K, lx, ly], [H, H_chi, S, H_cc])
        Xm, Ym, chim, Vm, Km, lxm, lym = (Sym.sym(n) for n in ("x", "y", "chi", "V", "K", "lambda_x", "lambda_y"))
        jm = self.terrain_jet(Xm, Ym)
        self.dynamics = ca.Function("dynamics", [Xm, Ym, chim, Vm, Km], algebra(Xm, Ym, jm, chim, Vm, Km),
                                    ["x", "y", "chi", "V", "K"], ["xy_dot", "L"])
        self.diagnostics = ca.Function("diagnostics", [Xm, Ym, chim, Vm, Km, lxm, lym],
                                       diag(Xm, Ym, jm, chim, Vm, Km, lxm, lym),
                                       ["x", "y", "chi", "V", "K", "lambda_x", "lambda_y"],
                                       ["H", "H_chi", "S", "H_chichi"])

    def _build_nlp(self):
        N, d, lay, co = self.N, self.d, self.layout, self.coef
        case = self.case
        h = 1.0 / N
        w = ca.MX.sym("w", lay.n)
        p = ca.MX.sym("p", 2)  # NLP parameters: K (Eq. 17) and the fixed speed V / vmax
        blk = lay.unpack(w)
        tf = blk["tf_s"] * self.tf_s
        Xs, Xc, U = blk["X"], blk["Xc"], blk["U"]
        chi = U[0, :]
        Vs = U[1, :] if self.speed_control else ca.repmat(p[1], 1, N * d)
        xc = self.origin[0] + self.L_s * Xc[0, :]
        yc = self.origin[1] + self.L_s * Xc[1, :]
        dyn = self.dynamics.map(N * d)
        vel, L = dyn(xc, yc, chi, Vs * case.vmax, p[0])
        # sum_r C[r, j] X_kr for all (k, j) at once: block-diagonal copies of C (the maths' C)
        I_N = sp.identity(N, format="csc")
        C0 = _sparse_dm(sp.kron(I_N, co.C[0:1, :]))  # (N, N d): the interval-start term
        Cc = _sparse_dm(sp.kron(I_N, co.C[1:, :]))  # (N d, N d): the collocation-state terms
        D0, Dc = float(co.D[0]), _sparse_dm(sp.kron(I_N, co.D[1:, None]))  # (N d, N)
        Bq = _sparse_dm(sp.kron(np.ones((N, 1)), co.B[1:, None]))  # (N d, 1) quadrature weights
        Xdot_poly = Xs[:, :N] @ C0 + Xc @ Cc  # = h dX/dtau at the collocation points
        g_coll = tf * vel / self.L_s - Xdot_poly / h  # collocation of Eqs. (11)-(12) + (15), scaled
        g_cont = Xs[:, 1:] - (Xs[:, :N] * D0 + Xc @ Dc)  # continuity
        g_bc = ca.vertcat(Xs[:, 0], Xs[:, N])  # start and goal (their values go in lbg = ubg)
        J = tf * h * (L @ Bq)  # Eq. (17) by the collocation quadrature
        g = ca.vertcat(ca.vec(g_coll), ca.vec(g_cont), g_bc)
        self._g_rows = {"coll": (0, 2 * N * d), "cont": (2 * N * d, 2 * N * d + 2 * N),
                        "bc": (2 * N * d + 2 * N, 2 * N * d + 2 * N + 4)}
        self.ng = g.shape[0]
        nlp = {"x": w, "p": p, "f": J / self.J_s, "g": g}
        self._nlp = nlp
        self._cold_solver = None  # built on first use (refinement levels only need the warm one)
        # bounds
        lbw, ubw = {}, {}
        (ex0, ex1), (ey0, ey1) = case.extent
        lo = np.array([0.0, 0.0])
        hi = (np.array([ex1 - ex0, ey1 - ey0])) / self.L_s
        lbw["tf_s"], ubw["tf_s"] = self.tf_lb / self.tf_s, case.tf_max / self.tf_s
        lbw["X"], ubw["X"] = np.repeat(lo[:, None], N + 1, 1), np.repeat(hi[:, None], N + 1, 1)
        lbw["Xc"], ubw["Xc"] = np.repeat(lo[:, None], N * d, 1), np.repeat(hi[:, None], N * d, 1)
        lbu = [-np.inf] + ([case.vmin / case.vmax] if self.speed_control else [])
        ubu = [np.inf] + ([1.0] if self.speed_control else [])
        lbw["U"] = np.repeat(np.array(lbu)[:, None], N * d, 1)
        ubw["U"] = np.repeat(np.array(ubu)[:, None], N * d, 1)
        self.lbw, self.ubw = lay.pack(lbw), lay.pack(ubw)
        self.lbg = np.zeros(self.ng)
        a, b = self._g_rows["bc"]
        self.lbg[a:b] = np.concatenate([self._scale_xy(case.start), self._scale_xy(case.goal)])
        self.ubg = self.lbg.copy()
        # time fractions of the nodes
        k = np.arange(N)
        self.tau_coll = ((k[:, None] + co.tau_c[None, :]) * h).ravel()  # (N d,) in [0, 1]
        self.tau_start = k * h

    def _ipopt_opts(self, warm):
        o = self.options
        verbose = bool(o["verbose"])
        ip = {"print_level": 5 if verbose else 0, "sb": "yes", "tol": float(o["ipopt_tol"]),
              "constr_viol_tol": IPOPT_CONSTR_VIOL_TOL, "max_iter": int(o["max_iter"]),
              "hessian_approximation": "exact", "linear_solver": "mumps"}
        if warm:
            ip.update({"warm_start_init_point": "yes", "warm_start_bound_push": 1e-9,
                       "warm_start_mult_bound_push": 1e-9, "mu_init": 1e-6})
        ip.update(o["ipopt_options"] or {})
        return {"ipopt": ip, "print_time": verbose, "error_on_fail": False}

    @property
    def solver(self):
        """The IPOPT solver (``casadi.nlpsol``) for cold starts from a guess."""
        if self._cold_solver is None:
            self._cold_solver = ca.nlpsol("direct", "ipopt", self._nlp, self._ipopt_opts(warm=False))
        return self._cold_solver

    def _warm(self):
        """The solver in IPOPT's warm-start mode (built on first use, then kept)."""
        if self._warm_solver is None:
            self._warm_solver = ca.nlpsol("direct_warm", "ipopt", self._nlp, self._ipopt_opts(warm=True))
        return self._warm_solver

    def _unwrap_heading(self, w):
        """The NLP only sees cos(chi) and sin(chi), so IPOPT may return single headings shifted
        by multiples of 2 pi; unwrap them along the time-ordered collocation points (and put
        chi(t_01) in (-pi, pi]). The multipliers are unchanged by this shift."""
        blk = self.layout.unpack(np.array(w, float))
        chi = np.unwrap(blk["U"][0])
        blk["U"][0] = chi - 2 * np.pi * np.round(chi[0] / (2 * np.pi))
        return self.layout.pack(blk)

    def _scale_xy(self, p):
        return (np.asarray(p, float) - self.origin) / self.L_s

    # ---------------------------------------------------------------- guesses
    def initial_point(self, guess=None):
        """The scaled decision vector for a guess (see :meth:`solve`) and the guess's label."""
        g = _as_path(straight_line_guess(self.case) if guess is None else guess)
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
        blocks = {"tf_s": tf0 / self.tf_s,
                  "X": self._scale_xy(np.c_[xs, ys]).T,
                  "Xc": self._scale_xy(np.c_[xc, yc]).T,
                  "U": np.vstack([cc] + ([np.clip(vc, self.case.vmin, self.case.vmax) / self.case.vmax]
                                         if self.speed_control else []))}
        w0 = lay.pack(blocks)
        return np.clip(w0, self.lbw, self.ubw), g["label"]

    def initial_multipliers(self, costates, tf, w0, K):
        """Multipliers for a warm start from a path with costates (a solution on another mesh,
        or an indirect extremal): ``costates`` {t, lambda_x, lambda_y} of a path of duration
        ``tf``, interpolated in t / tf and mapped by the relations the collocation multipliers satisfy
        (module docstring): collocation nu_kj = lambda(t_kj) L_s h B_j / J_s, continuity
        -lambda(t_{k+1}) L_s / J_s, start -lambda(0) L_s / J_s, goal +lambda(tf) L_s / J_s;
        the speed-bound multipliers from the switching function (Eq. 27),
        -tf h B_j vmax S / J_s."""
        N, d, co = self.N, self.d, self.coef
        s_old = np.asarray(costates["t"], float) / tf
        lam = lambda tau: np.vstack([np.interp(tau, s_old, np.asarray(costates[k], float))  # noqa: E731
                                     for k in ("lambda_x", "lambda_y")])
        sc = self.L_s / self.J_s
        Bw = np.tile(co.B[1:], N)
        lam_c = lam(self.tau_coll)
        nu = lam_c * sc * (1.0 / N) * Bw[None, :]
        mu = -lam(self.tau_start + 1.0 / N) * sc
        bc = np.concatenate([-lam(np.array([0.0]))[:, 0] * sc, lam(np.array([1.0]))[:, 0] * sc])
        lam_g0 = np.concatenate([nu.reshape(-1, order="F"), mu.reshape(-1, order="F"), bc])
        lam_x0 = np.zeros(self.layout.n)
        if self.speed_control:
            blk = self.layout.unpack(w0)
            Xc = self.origin[:, None] + self.L_s * blk["Xc"]
            tf = float(blk["tf_s"][0, 0]) * self.tf_s
            S = np.asarray(self.diagnostics.map(N * d)(Xc[0], Xc[1], blk["U"][0], blk["U"][1] * self.case.vmax,
                                                       K, lam_c[0], lam_c[1])[2]).ravel()
            lx = self.layout.unpack(lam_x0)
            lx["U"][1] = -tf * (1.0 / N) * Bw * self.case.vmax * S / self.J_s
            lam_x0 = self.layout.pack(lx)
        return lam_g0, lam_x0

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
                                 "(same collocation, degree, intervals and speed control)")
            solver, label = self._warm(), f"warm start from {warm_start.guess or 'a solution'}"
            args.update(x0=warm_start.w, lam_g0=warm_start.lam_g, lam_x0=warm_start.lam_x)
        else:
            g = _as_path(straight_line_guess(self.case) if guess is None else guess)
            w0, label = self.initial_point(g)
            args.update(x0=w0)
            if "costates" in g:  # primal and dual values from the guess, IPOPT's warm mode
                tf_g = float(g["t"][-1] - g["t"][0])
                args["lam_g0"], args["lam_x0"] = self.initial_multipliers(g["costates"], tf_g, w0, Kv)
                solver = self._warm()
            else:
                solver = self.solver
        t0 = time.perf_counter()
        try:
            out = solver(**args)
            stats = solver.stats()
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
        sol = self._make_solution(w, lam_g, lam_x, Kv, success, status, message, iters, solve_time,
                                  viol * self.L_s, label)
        if second_order and success:
            sol.reduced_hessian = self.reduced_hessian(sol, Kv)
        return sol

    # ---------------------------------------------------------------- post-processing
    def _make_solution(self, w, lam_g, lam_x, K, success, status, message, iters, solve_time, viol, label):
        lay, N, d, co, case = self.layout, self.N, self.d, self.coef, self.case
        blk = lay.unpack(w)
        tf = float(blk["tf_s"][0, 0] * self.tf_s)
        X = self.origin[:, None] + self.L_s * blk["X"]
        Xc = self.origin[:, None] + self.L_s * blk["Xc"]
        chi = blk["U"][0]
        V = blk["U"][1] * case.vmax if self.speed_control else np.full(N * d, case.vmax)
        # controls at the interval starts from each interval's control polynomial
        W0 = co.control_weights(0.0)[0]
        chi0 = chi.reshape(N, d) @ W0
        V0 = V.reshape(N, d) @ W0
        vel, L = (np.asarray(a) for a in self.dynamics.map(N * d)(Xc[0], Xc[1], chi, V, K))
        J = float(tf * (1.0 / N) * L.ravel() @ np.tile(co.B[1:], N))
        # the path at the nodes in time order: interval starts (for Radau only t = 0, since
        # there each interval start is the previous interval's tau = 1 collocation point),
        # collocation points, and for Legendre the end of the last interval
        radau = self.scheme == "radau"
        starts = [0] if radau else list(range(N))
        t_s = np.concatenate([self.tau_start[starts], self.tau_coll] + ([] if radau else [[1.0]]))
        We = co.control_weights(1.0)[0]
        end = [] if radau else [[X[0, N]], [X[1, N]], [chi[-d:] @ We], [V[-d:] @ We]]
        cols = [np.concatenate([X[0, starts], Xc[0]] + end[0:1]),
                np.concatenate([X[1, starts], Xc[1]] + end[1:2]),
                np.concatenate([chi0[starts], chi] + end[2:3]),
                np.concatenate([V0[starts], V] + end[3:4])]
        order = np.argsort(t_s, kind="stable")
        t_nodes = t_s[order] * tf
        x_nodes, y_nodes, c_nodes, v_nodes = (c[order] for c in cols)
        path = {"t": np.array(t_nodes), "x": np.array(x_nodes), "y": np.array(y_nodes),
                "chi": np.array(c_nodes), "V": np.array(v_nodes)}
        # costates from the collocation multipliers (module docstring)
        a, b = self._g_rows["coll"]
        nu = lam_g[a:b].reshape(2, N * d, order="F")
        Bw = np.tile(co.B[1:], N)
        lam = nu * self.J_s / (self.L_s * (1.0 / N) * Bw[None, :])
        t_coll = self.tau_coll * tf
        costates = {"t": t_coll, "lambda_x": lam[0], "lambda_y": lam[1]}
        H, H_chi, S, H_cc = (np.asarray(r).ravel() for r in
                       self.diagnostics.map(N * d)(Xc[0], Xc[1], chi, V, K, lam[0], lam[1]))
        defect, integ_err = self._defect(X, chi, V, tf, K)
        return DirectSolution(
            J=J, tf=tf, success=success, status=status, message=message, iterations=iters,
            solve_time=solve_time, constraint_violation=viol, collocation=self.scheme, degree=d,
            intervals=N, speed_control=self.speed_control, path=path, costates=costates,
            hamiltonian=H, h_chi=H_chi, switching=S, h_chichi=H_cc, defect=defect,
            defect_max=float(np.max(defect)) if np.all(np.isfinite(defect)) else math.nan,
            defect_integration_error=integ_err, vmax=case.vmax, guess=label, w=w, lam_g=lam_g, lam_x=lam_x)

    def _defect(self, X, chi, V, tf, K):
        """A posteriori accuracy: RK4 through each interval from the collocation state at its
        start, with the collocation control polynomial, against the collocation state at its end.
        Returns the per-interval distance (length units) and the RK4 error estimate."""
        N, d = self.N, self.d
        args = (X[:, :N], chi.reshape(N, d).T, V.reshape(N, d).T, tf / N, K)
        with np.errstate(all="ignore"):
            z_fine = np.asarray(self._rk4(DEFECT_SUBSTEPS)(*args))
            z_coarse = np.asarray(self._rk4(DEFECT_SUBSTEPS // 2)(*args))
        defect = np.hypot(*(z_fine - X[:, 1:]))
        err = np.max(np.hypot(*(z_fine - z_coarse))) / 15.0
        return defect, float(err) if np.isfinite(err) else math.nan

    def _rk4(self, m):
        """``casadi.Function`` mapped over the N intervals: m classical RK4 substeps of the
        dynamics from z (2,) over one interval of duration dt, with the control polynomial
        through the d collocation values chi_c, V_c (see Coefficients.control_weights)."""
        key = ("rk4", m)
        if key not in self._cache:
            d = self.d
            z0, chic, Vc = ca.MX.sym("z", 2), ca.MX.sym("chi_c", d), ca.MX.sym("V_c", d)
            dt, K = ca.MX.sym("dt"), ca.MX.sym("K")
            Wc = self.coef.control_weights(np.linspace(0.0, 1.0, 2 * m + 1))  # ends and midpoints
            f = lambda z, i: self.dynamics(z[0], z[1], ca.dot(ca.DM(Wc[i]), chic),  # noqa: E731
                                           ca.dot(ca.DM(Wc[i]), Vc), K)[0]
            z, hs = z0, dt / m
            for q in range(m):
                k1 = f(z, 2 * q)
                k2 = f(z + 0.5 * hs * k1, 2 * q + 1)
                k3 = f(z + 0.5 * hs * k2, 2 * q + 1)
                k4 = f(z + hs * k3, 2 * q + 2)
                z = z + hs / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            self._cache[key] = ca.Function("rk4", [z0, chic, Vc, dt, K], [z]).map(self.N)
        return self._cache[key]

    # ---------------------------------------------------------------- second order
    def reduced_hessian(self, sol, K=None):
        """Second-order check at a solution: the Hessian of the Lagrangian f + nu^T g (in the
        scaled variables) projected on the null space of the active constraints (all equality
        constraints and the variable bounds within ACTIVE_BOUND_TOL). Returns a dict with
        ``min_eig`` (> 0: strict local minimum; < 0: saddle), ``max_eig``, ``rel_min_eig`` =
        min / max |eig|, ``n_negative`` and ``dim`` (the null-space dimension); or, above
        REDUCED_HESSIAN_MAX_VARIABLES variables, ``{"min_eig": None, "skipped": reason}``."""
        n = self.layout.n
        if n > REDUCED_HESSIAN_MAX_VARIABLES:
            return {"min_eig": None, "skipped": f"{n} variables > {REDUCED_HESSIAN_MAX_VARIABLES}"}
        Kv = self.case.K if K is None else float(K)
        if self._second_order_functions is None:  # the solver's own exact derivatives
            slv = self._cold_solver or self._warm()
            self._second_order_functions = (slv.get_function("nlp_hess_l"), slv.get_function("nlp_jac_g"))
        Hfun, Afun = self._second_order_functions
        p = np.array([Kv, 1.0])
        Hu = sp.csc_matrix(Hfun(sol.w, p, 1.0, sol.lam_g).sparse())  # upper triangle of the Hessian
        Hm = (Hu + sp.triu(Hu, 1).T).toarray()
        A = Afun(sol.w, p)[1].sparse().toarray()
        active = (np.abs(sol.w - self.lbw) <= ACTIVE_BOUND_TOL) | (np.abs(sol.w - self.ubw) <= ACTIVE_BOUND_TOL)
        E = np.eye(n)[active]
        Aa = np.vstack([A, E])
        # null space: the trailing columns of the complete QR of A^T (Householder, no pivoting:
        # the active Jacobian has full row rank at a regular solution; if the diagonal of R says
        # otherwise, fall back to the SVD)
        Q, R = scipy.linalg.qr(Aa.T, mode="full")
        diag = np.abs(np.diag(R))
        if diag.size and np.min(diag) > RANK_TOL * np.max(diag):
            Z = Q[:, Aa.shape[0]:]
        else:
            Z = scipy.linalg.null_space(Aa, rcond=RANK_TOL)
        if Z.shape[1] == 0:
            return {"min_eig": None, "skipped": "no free directions"}
        Hr = Z.T @ Hm @ Z
        Hr = 0.5 * (Hr + Hr.T)
        ev = scipy.linalg.eigvalsh(Hr)
        return {"min_eig": float(ev[0]), "max_eig": float(ev[-1]),
                "rel_min_eig": float(ev[0] / np.max(np.abs(ev))), "n_negative": int(np.sum(ev < 0)),
                "dim": int(Z.shape[1]), "active_bounds": int(active.sum()), "intervals": self.N,
                "degree": self.d}


# ------------------------------------------------------------------------------ the driver
def _path_distance(a, b):
    """Max distance between two solutions' paths resampled on t / tf."""
    s = np.linspace(0.0, 1.0, 201)
    pa = [np.interp(s, a.path["t"] / a.tf, a.path[k]) for k in ("x", "y")]
    pb = [np.interp(s, b.path["t"] / b.tf, b.path[k]) for k in ("x", "y")]
    return float(np.max(np.hypot(pa[0] - pb[0], pa[1] - pb[1])))


def same_solution(a, b, case):
    """Two solutions are the same local minimum: J within MERGE_J_REL and paths within
    MERGE_PATH_REL of the extent's diagonal."""
    return (abs(a.J - b.J) <= MERGE_J_REL * max(abs(a.J), abs(b.J))
            and _path_distance(a, b) <= MERGE_PATH_REL * case.diagonal)


def _merge(solutions, case):
    """Distinct solutions (the lowest-J representative of each group), sorted by J, and for each
    input the index of its representative."""
    order = sorted(range(len(solutions)), key=lambda i: solutions[i].J)
    kept, index = [], {}
    for i in order:
        for m, s in enumerate(kept):
            if same_solution(solutions[i], s, case):
                index[i] = m
                break
        else:
            index[i] = len(kept)
            kept.append(solutions[i])
    return kept, [index[i] for i in range(len(solutions))]


def _mesh_row(sol, prev_J):
    rel = abs(sol.J - prev_J) / abs(sol.J) if prev_J is not None and sol.J != 0 else None
    return {"intervals": sol.intervals, "degree": sol.degree, "J": sol.J, "tf": sol.tf,
            "rel_change": rel, "status": sol.status, "success": sol.success,
            "iterations": sol.iterations, "solve_time": sol.solve_time,
            "defect_max": sol.defect_max, "hamiltonian_max_abs": sol.hamiltonian_max_abs}


class _Problems:
    """DirectProblem cache keyed by (degree, intervals): built once, reused by every start."""

    def __init__(self, case, options):
        self.case, self.options, self.cache = case, options, {}

    def get(self, degree, intervals):
        key = (degree, intervals)
        if key not in self.cache:
            self.cache[key] = DirectProblem(self.case, **dict(self.options, degree=degree, intervals=intervals))
        return self.cache[key]


def _refine(problems, sol, o):
    """Mesh refinement from a converged solution: double N (or raise the degree by one), solve
    from the previous level's path, until |dJ| / |J| < refine_tol. Returns the finest converged
    solution, with the convergence table in ``mesh`` and ``refine_converged`` set, and the list
    of converged levels (coarse to fine)."""
    mesh = [_mesh_row(sol, None)]
    cur, converged, levels = sol, False, [sol]
    while True:
        if o["refine_by"] == "intervals":
            nd, nN = cur.degree, cur.intervals * 2
            if nN > o["max_intervals"]:
                break
        else:
            nd, nN = cur.degree + 1, cur.intervals
            if nd > o["max_degree"]:
                break
        nxt = problems.get(nd, nN).solve(guess=cur)
        mesh.append(_mesh_row(nxt, cur.J))
        if not nxt.success:
            break
        prev, cur = cur, nxt
        levels.append(cur)
        if abs(cur.J - prev.J) <= o["refine_tol"] * abs(cur.J):
            converged = True
            break
    cur.mesh, cur.refine_converged = mesh, converged
    cur.guess = sol.guess
    return cur, levels


def _second_order(problems, levels):
    """The reduced-Hessian check on the finest converged level small enough for the dense
    linear algebra (REDUCED_HESSIAN_MAX_VARIABLES); the dict says which level was used."""
    for s in reversed(levels):
        prob = problems.get(s.degree, s.intervals)
        if prob.layout.n <= REDUCED_HESSIAN_MAX_VARIABLES:
            return prob.reduced_hessian(s)
    return {"min_eig": None, "skipped": f"every converged level has more than "
                                        f"{REDUCED_HESSIAN_MAX_VARIABLES} variables"}


def solve_direct(case, **options):
    """Solve a case by direct collocation from several starts; refine each distinct minimum.

    Options (unknown names raise ValueError listing these): ``collocation`` ("legendre" or
    "radau"), ``degree`` (3), ``intervals`` (50, the first mesh), ``speed_control`` (False:
    V = vmax; True: V in [vmin, vmax] is a control), ``guesses`` (None: the multi-start of
    :func:`multistart_guesses` -- the straight line, paths bent by ``bend_amounts`` ((0.15,
    0.3, 0.5) of |goal - start|) to each side, and by the largest amount bulging early and late
    (``skew_peaks``, (0.3, 0.7)); else a list of paths {t, x, y, chi[, V][, costates]},
    DirectSolutions, indirect Extremals or Trajectories -- with costates a start uses IPOPT's
    warm mode), ``refine`` (True), ``refine_tol`` (1e-8, on |dJ|/|J| between levels),
    ``refine_by`` ("intervals": double N; "degree": raise d by one), ``max_intervals`` (800),
    ``max_degree`` (7), ``second_order`` (True: the reduced-Hessian check), ``max_iter``
    (500), ``ipopt_tol`` (1e-11), ``ipopt_options`` (dict passed to IPOPT), ``verbose`` (False:
    IPOPT silent), ``spline_lookup`` ("binary"; "linear" is casadi's default knot search).

    Returns a :class:`DirectResult`; non-convergence is a status in it, never an exception.
    """
    _check_options(options, {**PROBLEM_OPTIONS, **SOLVE_OPTIONS}, "solve_direct")
    o = {**PROBLEM_OPTIONS, **SOLVE_OPTIONS, **options}
    if o["refine_by"] not in REFINE_MODES:
        raise ValueError(f"unknown refine_by {o['refine_by']!r} (one of {', '.join(REFINE_MODES)})")
    prob_opts = {k: o[k] for k in PROBLEM_OPTIONS if k not in ("degree", "intervals")}
    problems = _Problems(case, prob_opts)
    first = problems.get(o["degree"], o["intervals"])
    guesses = (multistart_guesses(case, o["bend_amounts"], o["skew_peaks"]) if o["guesses"] is None
               else list(o["guesses"]))
    if not guesses:
        raise ValueError("guesses must not be empty (None means the default multi-start)")
    sols = [first.solve(guess=g) for g in guesses]
    attempts = [{"guess": s.guess, "status": s.status, "success": s.success, "J": s.J,
                 "iterations": s.iterations, "solve_time": s.solve_time} for s in sols]
    ok = [i for i, s in enumerate(sols) if s.success]
    if not ok:
        failed = sorted(sols, key=lambda s: (not np.isfinite(s.J), s.J))
        for s in failed:
            s.mesh = [_mesh_row(s, None)]
        return DirectResult(False, -1, RESULT_MESSAGES[-1], failed, attempts, o, dict(TOLERANCES))
    distinct, idx = _merge([sols[i] for i in ok], case)
    if o["refine"]:
        refined = [_refine(problems, s, o) for s in distinct]
        levels = {id(r[0]): r[1] for r in refined}
        distinct, idx2 = _merge([r[0] for r in refined], case)  # two coarse minima may refine to one
        idx = [idx2[i] for i in idx]
    else:
        levels = {id(s): [s] for s in distinct}
        for s in distinct:
            s.mesh, s.refine_converged = [_mesh_row(s, None)], None
    for a, i in zip((attempts[i] for i in ok), idx):
        a["solution"] = i
    if o["second_order"]:
        for s in distinct:
            s.reduced_hessian = _second_order(problems, levels[id(s)])
    order = sorted(range(len(distinct)), key=lambda i: distinct[i].J)
    remap = {old: new for new, old in enumerate(order)}
    distinct = [distinct[i] for i in order]
    for a in attempts:
        if "solution" in a:
            a["solution"] = remap[a["solution"]]
    status = 0 if (not o["refine"] or all(s.refine_converged for s in distinct)) else 1
    return DirectResult(True, status, RESULT_MESSAGES[status], distinct, attempts, o, dict(TOLERANCES))
