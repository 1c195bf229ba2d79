"""``tfcheck study``: accuracy against cost of the direct transcriptions and of the indirect
integrators, measured against the indirect engine's extremal.

The truth is the indirect engine's global candidate (the cheapest extremal without a conjugate
point; adaptive Dormand-Prince at rtol 1e-12, |miss| < 1e-10): its J, tf, chi(0), its path and
costates (Eqs. 23-24) re-integrated on a fine Kutta-Merson grid (:data:`TRUTH_STEPS` steps per
T_ref) so that they can be read at any time to ~1e-12 (cubic splines in t / tf). Its own
accuracy is measured beside it (``truth.checks``): J re-solved at rtol 1e-14, the fine path
against one at twice the steps, and the closed form where the case has one.

Every direct row is one :class:`ocp.direct.DirectProblem` solve (transcription, degree, N) from
the straight line; a row that lands on another minimum (its path further than the judge's
``match_path`` from the truth's) is solved again from the truth's path, and if it still lands
elsewhere it is kept, marked ``same_minimum = false`` and left out of the fits. Errors:

    J_error = |J - J*| / J*,  tf_error = |tf - tf*| / tf*,
    path_error = max over the direct path's nodes of |r(t) - r*(t tf* / tf)| / diagonal,
    costate_error = max |lambda - lambda*| / max |lambda*| (at equal t / tf),

and the fitted order of an error is the least-squares slope of -log(error) against log(N) over
the rows above the error's floor (:func:`floors_for`: rounding, or the truth's own error). The indirect side: the truth's
extremal refined by Brent from its scan bracket with Kutta-Merson at fixed steps and with the
adaptive scheme at several tolerances (J error against shots and time).
"""
import math
import time

import numpy as np

from ocp.errors import CaseError
from ocp.direct.options import DEFAULT_DEGREE, TRANSCRIPTIONS, WITH_DEGREE, check_method

DEFAULT_DEGREES = (DEFAULT_DEGREE,)
DEFAULT_INTERVALS = (8, 16, 32, 64, 128)
KM_STEPS = (12, 25, 50, 100, 200, 400, 800)  # Kutta-Merson steps per T_ref on the indirect side
ADAPTIVE_RTOLS = (1e-4, 1e-6, 1e-8, 1e-10, 1e-12)  # the adaptive scheme's tolerances studied
TRUTH_STEPS = 20000  # Kutta-Merson steps per T_ref for the truth's path and costates: at h =
#   5e-5 T_ref its error is ~1e-13 on smooth terrain (order 4) and ~1e-11 where a spline's
#   third derivative jumps at knot lines (order 3 at each crossing); checked against 2x steps
TRUTH_RTOL_CHECK = 1e-14  # the truth's J re-solved at this adaptive tolerance, for its accuracy
TIME_REPEATS = 3  # each timed solve is repeated (bitwise the same result) and the median kept
# Rounding floors: errors below these are noise of the solvers, not of the transcription, and
# stay out of the fitted orders. Measured on zermelo-shear (closed form) at N = 8-128: J_error
# 2e-14..1e-13 (IPOPT tol 1e-11 on the scaled cost), path_error 7e-12..1.4e-11 (the constraint
# tolerance 1e-12 of the extent, amplified by the path's sensitivity), costate_error about
# 6.7e-12 N (lambda = nu / (h w): the multipliers' rounding divided by h).
FLOORS = {"J_error": 1e-12, "path_error": 1e-10, "costate_error_per_interval": 3e-11}
TRUTH_FLOOR_FACTOR = 10  # ... and errors below this many times the truth's own measured error
#   (truth.checks: J re-solved at rtol 1e-14, the path at twice the steps) stay out too


def floors_for(truth_checks):
    """The study's floors: :data:`FLOORS`, raised to TRUTH_FLOOR_FACTOR times the truth's own
    error where that is larger (on a spline terrain its path is good to ~5e-10, not 1e-14)."""
    J_truth = max(v for v in (truth_checks.get("J_rel_change_at_rtol_1e-14"), truth_checks.get("J_fine_path_rel"),
                              0.0) if v is not None and math.isfinite(v))
    path_truth = truth_checks.get("path_change_at_2x_steps") or 0.0
    return {"J_error": max(FLOORS["J_error"], TRUTH_FLOOR_FACTOR * J_truth),
            "path_error": max(FLOORS["path_error"], TRUTH_FLOOR_FACTOR * path_truth),
            "costate_error_per_interval": FLOORS["costate_error_per_interval"]}
MIN_FIT_POINTS = 2  # a fitted order needs at least this many rows above the floor


# ------------------------------------------------------------------------------ options
def check_options(transcriptions, degrees, intervals):
    """The study's options checked before anything runs (CaseError naming the option)."""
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


def _methods(transcriptions, degrees):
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
        self._fine = self._fine_path(TRUTH_STEPS)
        fine2 = self._fine_path(2 * TRUTH_STEPS)
        s = np.linspace(0.0, 1.0, 2001)
        path_check = float(np.max(np.hypot(*(self.position(s) - self._position(fine2, s))))) / case.diagonal
        from indirect import roots
        tight = roots.brent(self.shooter, *self.bracket, scheme="adaptive", approach=self.approach,
                             rtol=TRUTH_RTOL_CHECK)
        J_check = abs(tight.trajectory.J_final - self.J) / self.J if tight.success else math.nan
        o = oracles.for_case(case)
        self.checks = {"J_rel_change_at_rtol_1e-14": J_check, "path_change_at_2x_steps": path_check,
                       "J_fine_path_rel": abs(self._fine["J"] - self.J) / self.J,
                       "closed_form_J_rel": (abs(self.J - o["J"]) / o["J"]) if o and "J" in o else None}

    def _fine_path(self, steps):
        from scipy.interpolate import CubicSpline
        tr = self.shooter.shoot(self.chi0, scheme="kutta-merson", steps=steps, stop_after=self.approach + 1)
        c = tr.conditions()["costates"]
        s = tr.t / tr.t[-1]
        return {"x": CubicSpline(s, tr.x), "y": CubicSpline(s, tr.y), "J": tr.J_final, "tf": tr.tf,
                "lx": CubicSpline(s, np.asarray(c["lambda_x"])), "ly": CubicSpline(s, np.asarray(c["lambda_y"])),
                "lam_abs_max": float(max(np.max(np.abs(c["lambda_x"])), np.max(np.abs(c["lambda_y"]))))}

    @staticmethod
    def _position(f, s):
        return np.vstack([f["x"](s), f["y"](s)])

    def position(self, s):
        """(2, n) truth positions at time fractions s = t / tf."""
        return self._position(self._fine, np.clip(s, 0.0, 1.0))

    def costates(self, s):
        return np.vstack([self._fine["lx"](np.clip(s, 0.0, 1.0)), self._fine["ly"](np.clip(s, 0.0, 1.0))])

    def to_json(self):
        e = self.extremal
        return {"J": self.J, "tf": self.tf, "chi0": self.chi0, "source": "indirect", "extremal": self.index,
                "approach": self.approach, "miss": e.miss, "scheme": "adaptive", "rtol": 1e-12,
                "truth_steps": TRUTH_STEPS, "checks": self.checks, "solve_time": self.solve_time,
                "extremals_found": len(self.result.extremals)}

    def errors(self, sol):
        """The row errors of a DirectSolution against the truth (module docstring)."""
        s = np.asarray(sol.path["t"]) / sol.tf
        r = np.vstack([sol.path["x"], sol.path["y"]])
        path_error = float(np.max(np.hypot(*(r - self.position(s))))) / self.diagonal
        cs = sol.costates
        lam = np.vstack([cs["lambda_x"], cs["lambda_y"]])
        lam_t = self.costates(np.asarray(cs["t"]) / sol.tf)
        costate_error = float(np.max(np.abs(lam - lam_t))) / max(self._fine["lam_abs_max"], 1e-300)
        return {"J_error": abs(sol.J - self.J) / abs(self.J), "tf_error": abs(sol.tf - self.tf) / self.tf,
                "path_error": path_error, "costate_error": costate_error}


# ------------------------------------------------------------------------------ the rows
def _timed(fn):
    """(result of the last call, median time): ``fn() -> (result, seconds)`` called TIME_REPEATS times."""
    out, times = None, []
    for _ in range(TIME_REPEATS):
        out, dt = fn()
        times.append(dt)
    return out, float(np.median(times))


def direct_row(case, truth, transcription, degree, N, guess=None, match_path=None):
    """One row: the solve from ``guess`` (None: the straight line, then the truth's path if the
    straight line lands on another minimum; a given path is used alone)."""
    from ocp.direct import DirectProblem, straight_line_guess
    from compare.tolerances import DEFAULT
    match_path = DEFAULT.match_path if match_path is None else match_path
    prob = DirectProblem(case, transcription=transcription, degree=degree, intervals=N)
    tries = [(guess, "given path")] if guess is not None else [
        (straight_line_guess(case), "straight line"),
        ({k: np.asarray(truth.extremal.path[k]) for k in ("t", "x", "y", "chi")}, "truth path")]
    for g, label in tries:
        def solve_once(g=g):
            s = prob.solve(guess=g)
            return s, s.solve_time
        sol, seconds = _timed(solve_once)
        err = truth.errors(sol) if sol.success else dict.fromkeys(("J_error", "tf_error", "path_error",
                                                                  "costate_error"), math.nan)
        same = bool(sol.success and err["path_error"] <= match_path)
        if same:
            break
    return {"transcription": transcription, "degree": degree, "intervals": N, "variables": int(prob.layout.n),
            "J": sol.J, "tf": sol.tf, **err, "hamiltonian_max_abs": sol.hamiltonian_max_abs,
            "solve_time": seconds, "build_time": prob.build_time, "iterations": sol.iterations,
            "status": sol.status, "success": bool(sol.success), "same_minimum": same, "guess": label}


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
    for scheme, kw in settings:
        def solve_once(kw=kw, scheme=scheme):
            sh = _Counting(truth.shooter)
            t0 = time.perf_counter()
            b = roots.brent(sh, *truth.bracket, scheme=scheme, approach=truth.approach, **kw)
            return (b, sh.nfev), time.perf_counter() - t0
        (b, nfev), seconds = _timed(solve_once)
        J = b.trajectory.J_final if b.success else math.nan
        rows.append({"scheme": scheme, "steps": kw.get("steps"), "rtol": kw.get("rtol"), "J": J,
                     "J_error": abs(J - truth.J) / truth.J if b.success else math.nan,
                     "chi0_error": abs(b.chi0 - truth.chi0) if b.success else math.nan,
                     "shots": int(b.nshots), "rhs_evaluations": nfev,
                     "time": seconds, "success": bool(b.success), "message": b.message})
    return rows


# ------------------------------------------------------------------------------ orders
def fit_order(N, err, floor):
    """Least-squares slope of -log(err) on log(N) over the points above ``floor`` (finite);
    returns (order or None, [N_min, N_max] or None, points used)."""
    N, err = np.asarray(N, float), np.asarray(err, float)
    floor = np.broadcast_to(np.asarray(floor, float), err.shape)
    keep = np.isfinite(err) & (err > floor)
    if keep.sum() < MIN_FIT_POINTS:
        return None, None, int(keep.sum())
    p = -np.polyfit(np.log(N[keep]), np.log(err[keep]), 1)[0]
    return float(p), [int(N[keep].min()), int(N[keep].max())], int(keep.sum())


def orders(rows, floors=None):
    """Fitted J, path and costate orders per (transcription, degree), beside theory, from the
    rows on the truth's minimum only, above ``floors`` (default :data:`FLOORS`)."""
    fl = FLOORS if floors is None else floors
    from ocp.direct.schemes import theory_orders
    out = []
    keys = list(dict.fromkeys((r["transcription"], r["degree"]) for r in rows))
    for t, d in keys:
        sel = [r for r in rows if (r["transcription"], r["degree"]) == (t, d) and r["success"] and r["same_minimum"]]
        N = [r["intervals"] for r in sel]
        pJ, rJ, nJ = fit_order(N, [r["J_error"] for r in sel], fl["J_error"])
        pp, rp, npth = fit_order(N, [r["path_error"] for r in sel], fl["path_error"])
        pc, rc, nc = fit_order(N, [r["costate_error"] for r in sel],
                               [fl["costate_error_per_interval"] * n for n in N])
        thJ, thp = theory_orders(t, d)
        excluded = sum(1 for r in rows if (r["transcription"], r["degree"]) == (t, d) and not (
            r["success"] and r["same_minimum"]))
        out.append({"transcription": t, "degree": d, "J_order": pJ, "J_theory": thJ, "J_N_range": rJ,
                    "J_points": nJ, "J_floor": fl["J_error"], "path_order": pp, "path_theory": thp,
                    "path_N_range": rp, "path_points": npth, "path_floor": fl["path_error"],
                    "costate_order": pc, "costate_N_range": rc,
                    "costate_floor_per_interval": fl["costate_error_per_interval"],
                    "rows_excluded": excluded})
    return out


def indirect_order(rows, floors=None):
    """Kutta-Merson's fitted order of J_error in the steps (theory 4: Merson's method)."""
    fl = FLOORS if floors is None else floors
    sel = [r for r in rows if r["scheme"] == "kutta-merson" and r["success"]]
    p, rng, n = fit_order([r["steps"] for r in sel], [r["J_error"] for r in sel], fl["J_error"])
    return {"scheme": "kutta-merson", "J_order": p, "J_theory": 4, "steps_range": rng, "points": n,
            "floor": fl["J_error"]}


# ------------------------------------------------------------------------------ the study
def run_study(case, transcriptions=None, degrees=DEFAULT_DEGREES, intervals=DEFAULT_INTERVALS,
              guess=None, progress=None):
    """The whole study of one case as a JSON-ready dict (see :func:`write_study`). ``guess``
    (a path dict) replaces the straight line and its fallback for every direct row."""
    from ocp.provenance import FORMAT_VERSION, provenance
    from compare.tolerances import DEFAULT
    transcriptions, degrees, intervals = check_options(
        list(TRANSCRIPTIONS if transcriptions is None else transcriptions), list(degrees), list(intervals))
    say = (lambda m: progress.write(m + "\n")) if progress else (lambda m: None)
    t0 = time.perf_counter()
    say(f"{case.name}: the truth (indirect engine) ...")
    truth = Truth(case)
    rows = []
    for t, d in _methods(transcriptions, degrees):
        for N in intervals:
            say(f"  {t}{'' if d is None else f' d={d}'} N={N}")
            rows.append(direct_row(case, truth, t, d, N, guess=guess))
    say("  indirect integrators ...")
    ind = indirect_rows(truth)
    splines = [S for S in (case.F, case.M) if S.kind == "spline"]
    knots = min((float(np.min(np.diff(np.unique(k)))) for S in splines for k in (S.tx, S.ty)), default=None)
    floors = floors_for(truth.checks)
    return {"schema_version": FORMAT_VERSION, "case": case.to_dict(), "provenance": provenance(),
            "options": {"transcriptions": list(transcriptions), "degrees": list(degrees),
                        "intervals": list(intervals), "guess": "given path" if guess is not None else
                        "straight line, else the truth's path", "time_repeats": TIME_REPEATS,
                        "match_path": DEFAULT.match_path, "solver": "ipopt"},
            "floors": floors, "truth": truth.to_json(),
            "terrain": {"spline": bool(splines), "knot_spacing": knots},
            "rows": rows, "orders": orders(rows, floors),
            "indirect": {"rows": ind, "order": indirect_order(ind, floors), "bracket": list(truth.bracket),
                         "km_steps": list(KM_STEPS), "adaptive_rtols": list(ADAPTIVE_RTOLS)},
            "seconds": time.perf_counter() - t0}


def write_study(study, out_dir):
    """``study.json`` (atomic, sorted keys), ``study.md`` and its figures in ``out_dir``."""
    from pathlib import Path
    from ocp.io import atomic_write_json
    from .report import write_markdown
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    study["figures"] = write_markdown(study, out_dir)
    atomic_write_json(out_dir / "study.json", study)
    return out_dir / "study.json"
