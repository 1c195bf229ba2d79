"""``tfcheck study``: accuracy against cost of the direct transcriptions and of the indirect
integrators, measured against the indirect engine's extremal.

The truth is the indirect engine's global candidate (the cheapest extremal without a conjugate
point; adaptive Dormand-Prince at rtol 1e-12, |miss| < 1e-10): its J, tf, chi(0), its path and
costates (Eqs. 23-24) re-integrated on a fine Kutta-Merson grid (:data:`TRUTH_STEPS` steps per
T_ref; where the running cost has the exterior penalty's kink, by the adaptive integrator at
:data:`TRUTH_KINK_RTOL`) so that they can be read at any time to ~1e-12 (cubic splines in t / tf). Its own
accuracy is measured beside it (``truth.checks``): J re-solved at rtol 1e-14, the fine path
against one at twice the steps, and the closed form where the case has one.

Every direct row is one :class:`ocp.direct.DirectProblem` solve (transcription, degree, N) from
the straight line; a row that lands on another minimum (its path further than the judge's
``match_path`` from the truth's) is solved again from the truth's path *and costates* (IPOPT's
warm start: from the path alone, with zero multipliers, Radau d = 2 on two-hills at N >= 256 left
the truth's basin in its first iterations and converged to the second minimum, J = 1.270; with the
costates it stays, 4 iterations), and if it still lands elsewhere it is kept, marked
``same_minimum = false`` and left out of the fits, as are rows IPOPT solved only to its
"acceptable" level or not at all (``ipopt``). Errors:

    J_error = |J - J*| / J*  (J_difference = (J - J*) / J*, signed),  tf_error = |tf - tf*| / tf*,
    path_error = max over the direct path's nodes of |r(t) - r*(t tf* / tf)| / diagonal,
    path_geometric_error = max over the nodes of the distance to the truth's curve / diagonal,
    costate_error = max |lambda - lambda*| / max |lambda*| (at equal t / tf).

The geometric error is the distance of the direct path's nodes from the truth's curve as a set
(the nearest point, by Newton's method on the truth's spline from s = t / tf): it does not see
the timing, so tf's error does not leak into it as it does into the equal-t / tf error. The
judge's arc-length distance (:func:`compare.judging.match.path_distance`) resamples both paths
on 401 points, a floor of ~1e-8 that hides the high orders.

Orders: :mod:`compare.study.orders` (successive orders, the asymptotic range, theory). The
default meshes (:func:`default_intervals`) depend on the transcription and degree: high orders
reach the floor on coarse meshes. The indirect side: the truth's extremal refined by Brent from
its scan bracket with Kutta-Merson at fixed steps and with the adaptive integrator at several
tolerances (J error against shots and time); the cold starts: :mod:`compare.study.cold`.
"""
import math
import time

import numpy as np

from ocp.errors import CaseError
from ocp.direct.options import DEFAULT_DEGREE, TRANSCRIPTIONS, WITH_DEGREE, check_method

DEFAULT_DEGREES = (DEFAULT_DEGREE,)
# Default meshes: on two-hills-flank (closed form) each of these row sets has an asymptotic range
# (compare.study.orders) of at least 3 meshes, the first mesh or two pre-asymptotic where the
# order is high (Legendre d = 3: successive orders 3.4, 4.2, 6.6 from N = 6 to 16, then 5.94, 5.99,
# 6.05) and the finest still 10x above the floor (Legendre d = 3 is at 4.4e-12 by N = 48)
DEFAULT_MESHES = {"trapezoidal": (16, 32, 64, 128, 256), "hermite-simpson": (8, 16, 32, 64, 128),
                  ("legendre", 1): (16, 32, 64, 128, 256), ("radau", 1): (16, 32, 64, 128, 256),
                  ("legendre", 2): (8, 16, 32, 64, 128), ("radau", 2): (8, 16, 32, 64, 128),
                  ("legendre", 3): (8, 12, 16, 24, 32), ("radau", 3): (4, 8, 16, 32, 64)}
HIGH_DEGREE_MESHES = (4, 6, 8, 12, 16)  # d >= 4: at the floor by N = 16 (Legendre d = 4: 1.5e-11)
KM_STEPS = (12, 25, 50, 100, 200, 400, 800)  # Kutta-Merson steps per T_ref on the indirect side
ADAPTIVE_RTOLS = (1e-4, 1e-6, 1e-8, 1e-10, 1e-12)  # the adaptive integrator's tolerances studied
TRUTH_STEPS = 20000  # Kutta-Merson steps per T_ref for the truth's path and costates: at h =
#   5e-5 T_ref its error is ~1e-13 on smooth terrain (order 4) and ~1e-11 where a spline's
#   third derivative jumps at knot lines (order 3 at each crossing); checked against 2x steps
TRUTH_KINK_RTOL = 1e-13  # where the running cost has the exterior penalty's kink (C^1 only), the truth's
#   path and costates come from the adaptive integrator at this tolerance instead: Kutta-Merson at fixed
#   steps integrates through |gamma| = gamma_max unaligned and its error there is erratic, not O(h^4)
#   (two-hills-flight-path-excess: the end 6.7e-3 of the diagonal off the adaptive path at 20000 steps,
#   1.7e-5 at 2000, 4e-5 at 40000), while the adaptive one steps mode by mode, its steps ending on the
#   band's edges (indirect.kernel): at 1e-13 its path is within 5.0e-11 of the diagonal and J within
#   1.0e-13 of rtol 1e-14's, the check it records ("path_change_at_rtol_1e-14")
TRUTH_RTOL_CHECK = 1e-14  # the truth's J re-solved at this adaptive tolerance, for its accuracy
NEAREST_NEWTON_STEPS = 6  # Newton steps to each node's nearest truth point: from s = t / tf (off by
#   the path's timing error, <= 1e-2 on the coarsest default meshes) the step converges
#   quadratically, 1e-2 -> 1e-4 -> 1e-8 -> 1e-16 in three; three more spare
TIME_REPEATS = 3  # each timed solve is repeated (bitwise the same result) and the median kept
# Rounding floors: errors below these are noise of the solvers, not of the transcription, and
# stay out of the fitted orders. Measured on zermelo-shear (closed form) at N = 8-128: J_error
# 2e-14..1e-13 (IPOPT tol 1e-11 on the scaled cost), path_error 7e-12..1.4e-11 (the constraint
# tolerance 1e-12 of the extent, amplified by the path's sensitivity), costate_error about
# 6.7e-12 N (lambda = nu / (h w): the multipliers' rounding divided by h).
FLOORS = {"J_error": 1e-12, "path_error": 1e-10, "costate_error_per_interval": 3e-11}
INDIRECT_J_FLOOR = 1e-14  # the indirect integrators' J error floor (IPOPT's tolerance does not apply):
#   Kutta-Merson's rows level at 3.8e-15..8.0e-15 on zermelo-shear from 200 steps on, the rounding of J
# tf is a variable of the same NLP as J, at the same tolerance: tf_error gets J's floor; the
# geometric path error gets the path's
TRUTH_FLOOR_FACTOR = 10  # ... and errors below this many times the truth's own measured error
#   (truth.checks: J re-solved at rtol 1e-14, the path at twice the steps) stay out too


def floors_for(truth_checks):
    """The study's floors: :data:`FLOORS`, raised to TRUTH_FLOOR_FACTOR times the truth's own
    error where that is larger (on a spline terrain its path is good to ~5e-10, not 1e-14)."""
    J_truth = max(v for v in (truth_checks.get("J_rel_change_at_rtol_1e-14"), truth_checks.get("J_fine_path_rel"),
                              0.0) if v is not None and math.isfinite(v))
    path_truth = (truth_checks.get("path_change_at_2x_steps") or truth_checks.get("path_change_at_rtol_1e-14")
                  or 0.0)
    J_floor = max(FLOORS["J_error"], TRUTH_FLOOR_FACTOR * J_truth)
    J_rtol = truth_checks.get("J_rel_change_at_rtol_1e-14")  # the truth's J error proper; the fine path's J
    #   (J_fine_path_rel) bounds what the direct rows are compared with, not the indirect rows' J
    indirect_floor = max(INDIRECT_J_FLOOR, TRUTH_FLOOR_FACTOR * (J_rtol if J_rtol and math.isfinite(J_rtol) else 0.0))
    path_floor = max(FLOORS["path_error"], TRUTH_FLOOR_FACTOR * path_truth)
    return {"J_error": J_floor, "tf_error": J_floor, "path_error": path_floor, "path_geometric_error": path_floor,
            "costate_error_per_interval": FLOORS["costate_error_per_interval"], "indirect_J_error": indirect_floor}


def default_intervals(transcription, degree):
    """The default meshes of a transcription and degree (:data:`DEFAULT_MESHES`)."""
    key = transcription if degree is None else (transcription, degree)
    return DEFAULT_MESHES.get(key, HIGH_DEGREE_MESHES)


# ------------------------------------------------------------------------------ options
def check_options(transcriptions, degrees, intervals):
    """The study's options checked before anything runs (CaseError naming the option);
    ``intervals`` None: :func:`default_intervals` per transcription and degree."""
    if not transcriptions:
        raise CaseError("--transcriptions", "must name at least one transcription")
    for t in transcriptions:
        check_method(t, error=CaseError, fields=("--transcriptions", None))
    if len(set(transcriptions)) != len(transcriptions):
        raise CaseError("--transcriptions", "lists a transcription twice")
    if not degrees:
        raise CaseError("--degrees", "must give at least one degree")
    for d in degrees:
        for t in [t for t in transcriptions if t in WITH_DEGREE] or WITH_DEGREE:
            check_method(t, d, error=CaseError, fields=("--transcriptions", "--degrees"))
    if intervals is None:  # the defaults per transcription and degree
        return tuple(transcriptions), tuple(sorted(set(degrees))), None
    if not intervals:
        raise CaseError("--intervals", "must give at least one N")
    for n in intervals:
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise CaseError("--intervals", f"must be integers >= 1, got {n!r}")
    return tuple(transcriptions), tuple(sorted(set(degrees))), tuple(sorted(set(intervals)))


def parse_list(text, what, kind=str):
    """A comma list from the command line (CaseError naming ``what`` if an item is not ``kind``)."""
    items = [s.strip() for s in str(text).split(",") if s.strip()]
    if kind is str:
        return items
    out = []
    for s in items:
        try:
            out.append(int(s))
        except ValueError:
            raise CaseError(what, f"must be a comma list of integers, got {s!r}") from None
    return out


def study_methods(transcriptions, degrees):
    """(transcription, degree or None) pairs: one per degree for collocation, one otherwise."""
    return [(t, d) for t in transcriptions for d in (degrees if t in WITH_DEGREE else (None,))]


# ------------------------------------------------------------------------------ the truth
class Truth:
    """The indirect engine's global candidate, readable at any t / tf (see module docstring)."""

    def __init__(self, case):
        from indirect.engine import solve_indirect
        from compare.judging import oracles
        t0 = time.perf_counter()
        res = solve_indirect(case, fan=False)
        self.solve_time = time.perf_counter() - t0
        if not res.success:
            raise CaseError("study", f"the indirect engine found no extremal to compare against: {res.message}")
        cands = [i for i, e in enumerate(res.extremals) if e.conjugate is None and e.local_min]
        if not cands:
            raise CaseError("study", "every extremal has a conjugate point: no global candidate to compare against")
        self.index = cands[0]
        self.extremal = e = res.extremals[self.index]
        self.result = res
        self.J, self.tf, self.chi0 = e.J, e.tf, e.chi0
        self.approach = int(e.checks.get("approach", 0))
        self.shooter = e.trajectory.shooter
        bis = e.checks.get("bisection") or {}
        self.bracket = tuple(bis.get("bracket") or (e.chi0 - 1e-2, e.chi0 + 1e-2))
        self.diagonal = case.diagonal
        self.kink = case.formulation.has_kink  # the fine path by the adaptive integrator (TRUTH_KINK_RTOL)
        self._fine = self._fine_path(rtol=TRUTH_KINK_RTOL) if self.kink else self._fine_path(steps=TRUTH_STEPS)
        fine2 = self._fine_path(rtol=TRUTH_RTOL_CHECK) if self.kink else self._fine_path(steps=2 * TRUTH_STEPS)
        s = np.linspace(0.0, 1.0, 2001)
        path_check = float(np.max(np.hypot(*(self.position(s) - self._position(fine2, s))))) / case.diagonal
        from indirect import roots
        tight = roots.brent(self.shooter, *self.bracket, integrator="adaptive", approach=self.approach,
                             rtol=TRUTH_RTOL_CHECK)
        J_check = abs(tight.trajectory.J_final - self.J) / self.J if tight.success else math.nan
        o = oracles.for_case(case)
        self.checks = {"J_rel_change_at_rtol_1e-14": J_check,
                       ("path_change_at_rtol_1e-14" if self.kink else "path_change_at_2x_steps"): path_check,
                       "J_fine_path_rel": abs(self._fine["J"] - self.J) / self.J,
                       "closed_form_J_rel": (abs(self.J - o["J"]) / o["J"]) if o and "J" in o else None}

    def warm_guess(self):
        """The truth's path and costates as a direct start (IPOPT's warm start, module docstring)."""
        e = self.extremal
        return {**{k: np.asarray(e.path[k]) for k in ("t", "x", "y", "chi")}, "costates": e.costates}

    def _fine_path(self, steps=None, rtol=None):
        """The truth re-integrated by Kutta-Merson at ``steps`` per T_ref, or by the adaptive
        integrator at ``rtol`` (atol 1e-2 rtol), as cubic splines in t / tf."""
        from scipy.interpolate import CubicHermiteSpline, CubicSpline
        how = ({"integrator": "kutta-merson", "steps": steps} if rtol is None else
               {"integrator": "adaptive", "rtol": rtol, "atol": 1e-2 * rtol})
        tr = self.shooter.shoot(self.chi0, stop_after=self.approach + 1, **how)
        c = tr.conditions()["costates"]
        s = tr.t / tr.t[-1]
        # x, y by Hermite cubics on their rates (Eqs. 11-12): local, so a node where chi_dot jumps
        # (the exterior penalty's band edge, where the adaptive steps end) bends no other interval
        # as a C^2 spline through the nodes did (6.5e-8 of the diagonal near the edges)
        rate = np.asarray(self.shooter.rhs(np.vstack([tr.x, tr.y, tr.chi, tr.J])), float) * tr.t[-1]
        return {"x": CubicHermiteSpline(s, tr.x, rate[0]), "y": CubicHermiteSpline(s, tr.y, rate[1]),
                "J": tr.J_final, "tf": tr.tf,
                "lx": CubicSpline(s, np.asarray(c["lambda_x"])), "ly": CubicSpline(s, np.asarray(c["lambda_y"])),
                "lam_abs_max": float(max(np.max(np.abs(c["lambda_x"])), np.max(np.abs(c["lambda_y"]))))}

    @staticmethod
    def _position(f, s):
        return np.vstack([f["x"](s), f["y"](s)])

    def position(self, s):
        """(2, n) truth positions at time fractions s = t / tf."""
        return self._position(self._fine, np.clip(s, 0.0, 1.0))

    def distance_to_curve(self, x, y, s0):
        """Distance of the points (x, y) from the truth's curve as a set: the nearest point by
        Newton's method on phi(s) = (r*(s) - p) . r*'(s) = 0 from s0 (t / tf: the nearest
        point is near it), s kept in [0, 1] (start and goal are the curve's ends)."""
        p = np.vstack([np.asarray(x, float), np.asarray(y, float)])
        s = np.clip(np.asarray(s0, float), 0.0, 1.0)
        f = self._fine
        for _ in range(NEAREST_NEWTON_STEPS):
            r = self._position(f, s)
            d1 = np.vstack([f["x"](s, 1), f["y"](s, 1)])
            d2 = np.vstack([f["x"](s, 2), f["y"](s, 2)])
            phi = np.sum((r - p) * d1, axis=0)
            dphi = np.sum(d1 * d1, axis=0) + np.sum((r - p) * d2, axis=0)
            s = np.clip(s - phi / dphi, 0.0, 1.0)
        return np.hypot(*(self._position(f, s) - p))

    def costates(self, s):
        return np.vstack([self._fine["lx"](np.clip(s, 0.0, 1.0)), self._fine["ly"](np.clip(s, 0.0, 1.0))])

    def to_json(self):
        e = self.extremal
        return {"J": self.J, "tf": self.tf, "chi0": self.chi0, "source": "indirect", "extremal": self.index,
                "approach": self.approach, "miss": e.miss, "integrator": "adaptive", "rtol": 1e-12,
                "truth_steps": None if self.kink else TRUTH_STEPS, "checks": self.checks, "solve_time": self.solve_time,
                "fine_path": ({"integrator": "adaptive", "rtol": TRUTH_KINK_RTOL} if self.kink else
                              {"integrator": "kutta-merson", "steps": TRUTH_STEPS}),
                "extremals_found": len(self.result.extremals)}

    def errors(self, sol):
        """The row errors of a DirectSolution against the truth (module docstring)."""
        s = np.asarray(sol.path["t"]) / sol.tf
        r = np.vstack([sol.path["x"], sol.path["y"]])
        path_error = float(np.max(np.hypot(*(r - self.position(s))))) / self.diagonal
        geometric = float(np.max(self.distance_to_curve(r[0], r[1], s))) / self.diagonal
        cs = sol.costates
        lam = np.vstack([cs["lambda_x"], cs["lambda_y"]])
        lam_t = self.costates(np.asarray(cs["t"]) / sol.tf)
        costate_error = float(np.max(np.abs(lam - lam_t))) / max(self._fine["lam_abs_max"], 1e-300)
        return {"J_error": abs(sol.J - self.J) / abs(self.J), "J_difference": (sol.J - self.J) / abs(self.J),
                "tf_error": abs(sol.tf - self.tf) / self.tf, "path_error": path_error,
                "path_geometric_error": geometric, "costate_error": costate_error}


# ------------------------------------------------------------------------------ the rows
def _timed(fn):
    """(result of the last call, median time): ``fn() -> (result, seconds)`` called TIME_REPEATS times."""
    out, times = None, []
    for _ in range(TIME_REPEATS):
        out, dt = fn()
        times.append(dt)
    return out, float(np.median(times))


ERROR_KEYS = ("J_error", "J_difference", "tf_error", "path_error", "path_geometric_error", "costate_error")


def direct_row(case, truth, transcription, degree, N, guess=None, match_path=None):
    """One row: the solve from ``guess`` (None: the straight line, then the truth's path and
    costates if the straight line lands on another minimum; a given path is used alone)."""
    from ocp.direct import DirectProblem, straight_line_guess
    from compare.tolerances import DEFAULT
    from .orders import ipopt_outcome
    match_path = DEFAULT.match_path if match_path is None else match_path
    prob = DirectProblem(case, transcription=transcription, degree=degree, intervals=N)
    tries = [(guess, "given path")] if guess is not None else [
        (straight_line_guess(case), "straight line"), (truth.warm_guess(), "truth path and costates")]
    for g, label in tries:
        def solve_once(g=g):
            s = prob.solve(guess=g)
            return s, s.solve_time
        sol, seconds = _timed(solve_once)
        err = truth.errors(sol) if sol.success else dict.fromkeys(ERROR_KEYS, math.nan)
        same = bool(sol.success and err["path_error"] <= match_path)
        if same:
            break
    return {"transcription": transcription, "degree": degree, "intervals": N, "variables": int(prob.layout.n),
            "J": sol.J, "tf": sol.tf, **err, "hamiltonian_max_abs": sol.hamiltonian_max_abs,
            "solve_time": seconds, "build_time": prob.build_time, "iterations": sol.iterations,
            "status": sol.status, "ipopt": ipopt_outcome(sol.status), "success": bool(sol.success),
            "same_minimum": same, "guess": label}


class _Counting:
    """A shooter whose ``shoot`` also adds up the right-hand-side evaluations of its runs."""

    def __init__(self, shooter):
        self.shooter, self.nfev = shooter, 0

    def shoot(self, *args, **kw):
        tr = self.shooter.shoot(*args, **kw)
        self.nfev += int(tr.nfev)
        return tr


def indirect_rows(truth):
    """The truth's extremal refined from its scan bracket by each integrator setting."""
    from indirect import roots
    rows = []
    settings = [("kutta-merson", {"steps": n}) for n in KM_STEPS] + [("adaptive", {"rtol": r}) for r in ADAPTIVE_RTOLS]
    for integrator, kw in settings:
        def solve_once(kw=kw, integrator=integrator):
            sh = _Counting(truth.shooter)
            t0 = time.perf_counter()
            b = roots.brent(sh, *truth.bracket, integrator=integrator, approach=truth.approach, **kw)
            return (b, sh.nfev), time.perf_counter() - t0
        (b, nfev), seconds = _timed(solve_once)
        J = b.trajectory.J_final if b.success else math.nan
        rows.append({"integrator": integrator, "steps": kw.get("steps"), "rtol": kw.get("rtol"), "J": J,
                     "J_error": abs(J - truth.J) / truth.J if b.success else math.nan,
                     "chi0_error": abs(b.chi0 - truth.chi0) if b.success else math.nan,
                     "shots": int(b.nshots), "rhs_evaluations": nfev,
                     "time": seconds, "success": bool(b.success), "message": b.message})
    return rows


# ------------------------------------------------------------------------------ orders
QUANTITIES = (("J", "J_error"), ("tf", "tf_error"), ("path", "path_error"),
              ("path_geometric", "path_geometric_error"), ("costate", "costate_error"))


def _floor_of(floors, key, N):
    return [floors["costate_error_per_interval"] * n for n in N] if key == "costate_error" else floors[key]


def orders(rows, floors=None):
    """Per (transcription, degree): the successive orders of every quantity between every pair of
    successive meshes, and each quantity's order fitted over its asymptotic range (or None with
    ``*_order_reason``), beside theory (:mod:`compare.study.orders`), from the rows that
    :func:`compare.study.orders.counted` accepts, above ``floors`` (default :data:`FLOORS` and their tf and geometric
    counterparts)."""
    from .orders import asymptotic_range, method_rows, successive_orders
    fl = floors_for({}) if floors is None else floors
    out = []
    for m in method_rows(rows):
        t, d, sel, N, ok, th = m.transcription, m.degree, m.rows, m.N, m.counted, m.theory
        entry = {"transcription": t, "degree": d, "rows_excluded": ok.count(False),
                 "tf_theory_source": th["tf_source"], "costate_theory_source": th["costate_source"],
                 "successive": [{"N": [a, b]} for a, b in zip(N, N[1:])]}
        for q, key in QUANTITIES:
            err = [r[key] for r in sel]
            fit = asymptotic_range(N, err, _floor_of(fl, key, N), ok)
            entry.update({f"{q}_order": fit["order"], f"{q}_N_range": fit["N_range"], f"{q}_points": fit["points"],
                          f"{q}_order_reason": fit["reason"], f"{q}_theory": th["path" if q == "path_geometric" else q]})
            for pair, p in zip(entry["successive"], successive_orders(N, err)):
                pair[q] = p
        entry["J_floor"], entry["path_floor"] = fl["J_error"], fl["path_error"]
        entry["costate_floor_per_interval"] = fl["costate_error_per_interval"]
        out.append(entry)
    return out


def indirect_order(rows, floors=None):
    """Kutta-Merson's order of J_error in the steps over its asymptotic range (theory 4: Merson's method)."""
    from .orders import asymptotic_range, successive_orders
    fl = floors_for({}) if floors is None else floors
    sel = sorted((r for r in rows if r["integrator"] == "kutta-merson" and r["success"]), key=lambda r: r["steps"])
    steps, err = [r["steps"] for r in sel], [r["J_error"] for r in sel]
    fit = asymptotic_range(steps, err, fl["indirect_J_error"])
    return {"integrator": "kutta-merson", "J_order": fit["order"], "J_order_reason": fit["reason"], "J_theory": 4,
            "steps_range": fit["N_range"], "points": fit["points"], "floor": fl["indirect_J_error"],
            "successive": [{"steps": [a, b], "J": p} for a, b, p in zip(steps, steps[1:], successive_orders(steps, err))]}


# ------------------------------------------------------------------------------ the study
def run_study(case, transcriptions=None, degrees=DEFAULT_DEGREES, intervals=None,
              guess=None, cold_starts=True, progress=None):
    """The whole study of one case as a JSON-ready dict (see :func:`write_study`). ``intervals``
    None: :func:`default_intervals` per transcription and degree. ``guess`` (a path dict)
    replaces the straight line and its fallback for every direct row. ``cold_starts``: the
    work-precision of the direct engine's own cold starts (:mod:`compare.study.cold`)."""
    from ocp.provenance import stamp
    from compare.tolerances import DEFAULT
    transcriptions, degrees, intervals = check_options(
        list(TRANSCRIPTIONS if transcriptions is None else transcriptions), list(degrees),
        None if intervals is None else list(intervals))
    say = (lambda m: progress.write(m + "\n")) if progress else (lambda m: None)
    t0 = time.perf_counter()
    say(f"{case.name}: the truth (indirect engine) ...")
    truth = Truth(case)
    rows = []
    meshes = {}
    for t, d in study_methods(transcriptions, degrees):
        meshes[t if d is None else f"{t} d={d}"] = Ns = list(intervals or default_intervals(t, d))
        for N in Ns:
            say(f"  {t}{'' if d is None else f' d={d}'} N={N}")
            rows.append(direct_row(case, truth, t, d, N, guess=guess))
    say("  indirect integrators ...")
    ind = indirect_rows(truth)
    cold = None
    if cold_starts:
        from .cold import cold_start_study
        say("  cold starts ...")
        cold = cold_start_study(case, truth, study_methods(transcriptions, degrees), meshes)
    splines = [S for S in (case.F, case.M) if S.kind == "spline"]
    knots = min((float(np.min(np.diff(np.unique(k)))) for S in splines for k in (S.tx, S.ty)), default=None)
    floors = floors_for(truth.checks)
    return stamp({"case": case.to_dict(),
                  "options": {"transcriptions": list(transcriptions), "degrees": list(degrees),
                              "intervals": meshes, "guess": "given path" if guess is not None else
                              "straight line, else the truth's path and costates", "time_repeats": TIME_REPEATS,
                              "match_path": DEFAULT.match_path, "solver": "ipopt"},
                  "formulation": formulation_record(case), "floors": floors, "truth": truth.to_json(),
                  "terrain": {"spline": bool(splines), "knot_spacing": knots,
                              **(spline_note(rows) if splines else {})},
                  "rows": rows, "orders": orders(rows, floors), "cold_starts": cold,
                  "asymptotic_rule": asymptotic_rule(),
                  "indirect": {"rows": ind, "order": indirect_order(ind, floors), "bracket": list(truth.bracket),
                               "km_steps": list(KM_STEPS), "adaptive_rtols": list(ADAPTIVE_RTOLS)},
                  "seconds": time.perf_counter() - t0})


KINK_NOTE = (  # study.md's and study.json's word on the exterior penalty (measured: the README's Findings)
    "The running cost holds the exterior penalty w max(0, |gamma| - gamma_max)^2 (ocp.variants), which is only C^1 in "
    "gamma: its second derivative jumps where |gamma| crosses gamma_max, so the optimal heading's derivative jumps "
    "there (the heading rate follows from H_chichi, which jumps with it) at points no mesh is aligned with. The "
    "theory orders above assume a smooth solution; across such a point a transcription's local error is bounded by "
    "the kink, not by its order, so the fitted orders here are the kink's, or there is no asymptotic range.")


def formulation_record(case):
    """The problem the study solved (study.json's ``formulation``): the variants in use
    (:meth:`ocp.variants.Formulation.names`, empty for the paper's base problem), the case file's
    own keys of its speed law and penalties, whether the running cost is smooth (the exterior
    penalty is C^1 only: :data:`KINK_NOTE`), and the report's one-line Problem sentence (None for
    the base problem)."""
    from compare.report import formulation_line
    form = case.formulation
    return {"variants": form.names(), **form.to_dict(), "clearance": case.clearance,
            "smooth_running_cost": not form.has_kink, "kink": KINK_NOTE if form.has_kink else None,
            "problem": formulation_line(case.to_dict())}


def spline_note(rows):
    """On a spline terrain: where each transcription's J error rises from one mesh to the next or
    J - J* changes sign (``oscillation``, one sentence) and the ``remedy``."""
    parts = []
    for t, d in dict.fromkeys((r["transcription"], r["degree"]) for r in rows):
        sel = sorted((r for r in rows if (r["transcription"], r["degree"]) == (t, d) and r["success"]),
                     key=lambda r: r["intervals"])
        bad = [f"{a['intervals']}-{b['intervals']}" for a, b in zip(sel, sel[1:])
               if b["J_error"] > a["J_error"] or a["J_difference"] * b["J_difference"] < 0]
        if bad:
            parts.append(f"{t if d is None else f'{t} d={d}'} between N = {', '.join(bad)}")
    osc = ("The J error rises, or J - J* changes sign, " + "; ".join(parts) + "." if parts else
           "Over these meshes the J errors fall steadily, but the knot jumps still bound the orders.")
    return {"oscillation": osc,
            "remedy": "study the closed-form terrain where the case has one (terrain.exact = true: the shipped "
                      "two-hills-flank is two-hills' Gaussians so), or meshes whose nodes fall on the knot "
                      "crossings (the mesh is uniform in t / tf here, so tfcheck cannot align it: the orders on a "
                      "spline stay bounded by the knots)"}


def asymptotic_rule():
    """The asymptotic-range rule's constants, as study.json states them."""
    from .orders import FLOOR_MARGIN, MIN_RANGE_MESHES, ORDER_BAND
    return {"order_band": ORDER_BAND, "floor_margin": FLOOR_MARGIN, "min_meshes": MIN_RANGE_MESHES,
            "counted": "IPOPT Solve_Succeeded, on the truth's minimum"}


def write_study(study, out_dir):
    """``study.json`` (atomic, sorted keys), ``study.md`` and its figures in ``out_dir``: those of
    :mod:`compare.study.report`, or of :mod:`compare.study.bounded_report` for a bounded case's
    study (``kind`` "bounded", :func:`compare.study.bounded.run_bounded_study`)."""
    from pathlib import Path
    from ocp.io import atomic_write_json
    if study.get("kind") == "bounded":
        from .bounded_report import write_bounded_markdown as write_markdown
    else:
        from .report import write_markdown
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    study["figures"] = write_markdown(study, out_dir)
    atomic_write_json(out_dir / "study.json", study)
    return out_dir / "study.json"
