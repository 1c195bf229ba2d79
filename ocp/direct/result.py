"""The direct engine's results: one solve (:class:`DirectSolution`) and what
:func:`~ocp.direct.driver.solve_direct` returns (:class:`DirectResult`).

Units: x, y in the case's length unit, t and tf in its time unit, J in time units, costates in J
per length (see :mod:`ocp.direct.transcription`)."""
import math
from dataclasses import dataclass, field

import numpy as np

from .options import SPEED_AT_BOUND_REL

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
    interpolated control (length units), ``defect_max`` its maximum; it is computed on first use
    (``defect_of``: a callable returning (defect, RK4 error estimate); about 30-60 ms at N = 100,
    most of a warm re-solve's time, so the solves whose defect nobody reads -- multi-start
    attempts, warm starts -- never pay it). ``mesh`` is the refinement table (one dict per level).
    ``status`` is IPOPT's return status. ``bounds``: with hard bounds, their multipliers, active
    arcs and the check between the control points (:func:`ocp.direct.bounds.bounds_report`), else None.
    """
    J: float
    tf: float
    success: bool
    status: str
    message: str
    iterations: int
    solve_time: float
    constraint_violation: float
    transcription: str
    degree: int
    intervals: int
    speed_control: bool
    path: dict
    costates: dict
    hamiltonian: np.ndarray
    h_chi: np.ndarray
    switching: np.ndarray
    h_chichi: np.ndarray
    defect_of: object = field(default=None, repr=False, compare=False)
    vmax: float = math.nan
    guess: str = ""
    mesh: list = field(default_factory=list)
    refine_converged: bool | None = None
    reduced_hessian: dict | None = None
    w: np.ndarray = field(default=None, repr=False)
    lam_g: np.ndarray = field(default=None, repr=False)
    lam_x: np.ndarray = field(default=None, repr=False)
    bounds: dict | None = None

    def __repr__(self):
        return (f"DirectSolution(J={self.J:.10g}, tf={self.tf:.10g}, success={self.success}, "
                f"status={self.status!r}, iterations={self.iterations},\n"
                f"               {self.transcription} d={self.degree} N={self.intervals}, "
                f"is_local_min={self.is_local_min}, defect_max={self.defect_max:.3g}, "
                f"path: {len(self.path['t'])} nodes)")

    @classmethod
    def raised(cls, label, exc, options):
        """A start that raised before IPOPT ran (a guess the problem cannot take): a failed
        solution with no path, the exception in ``message`` and status ``"raised"``."""
        empty = np.zeros(0)
        return cls(J=math.nan, tf=math.nan, success=False, status="raised",
                   message=f"{type(exc).__name__}: {exc}", iterations=0, solve_time=0.0,
                   constraint_violation=math.nan, transcription=options["transcription"], degree=options["degree"],
                   intervals=options["intervals"], speed_control=bool(options["speed_control"]),
                   path={k: empty for k in ("t", "x", "y", "chi", "V")},
                   costates={k: empty for k in ("t", "lambda_x", "lambda_y")},
                   hamiltonian=empty, h_chi=empty, switching=empty, h_chichi=empty, guess=str(label))

    def _defects(self):
        if not hasattr(self, "_defect_cache"):
            self._defect_cache = self.defect_of() if self.defect_of is not None else (np.full(0, math.nan), math.nan)
        return self._defect_cache

    @property
    def defect(self):
        """Per-interval a posteriori defect (length units), computed on first use."""
        return self._defects()[0]

    @property
    def defect_max(self):
        d = self.defect
        return float(np.max(d)) if d.size and np.all(np.isfinite(d)) else math.nan

    @property
    def defect_integration_error(self):
        """The RK4 error estimate of the defect (the 16- vs 32-substep difference / 15)."""
        return self._defects()[1]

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
    def error_estimate(self):
        """The solution's own error estimate, from its refinement table's last converged level
        (:func:`ocp.direct.driver._mesh_row`: the change from the level before, relative to J,
        tf, the extent's diagonal and max |lambda|; ``hamiltonian``: max |H| over the
        integrand's size): ``{"J_rel", "tf_rel", "path", "costate_rel", "hamiltonian",
        "at_cap"}``, None where the table has one converged level (nothing to estimate from).
        ``at_cap``: the refinement stopped (at max_intervals or max_degree, or on a failed
        solve) before meeting its targets."""
        last = next((m for m in reversed(self.mesh or []) if m.get("success")), {})
        return {"J_rel": last.get("rel_change"), "tf_rel": last.get("tf_change"), "path": last.get("path_change"),
                "costate_rel": last.get("costate_change"), "hamiltonian": last.get("hamiltonian_rel"),
                "at_cap": self.refine_converged is False}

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
        """The solution as result.json's ``direct.solutions`` entry (JSON-ready dict), with extra diagnostic fields."""
        d = {"J": self.J, "tf": self.tf, "success": self.success, "status": self.status,
             "message": self.message, "iterations": self.iterations, "solve_time": self.solve_time,
             "constraint_violation": self.constraint_violation, "transcription": self.transcription,
             "intervals": self.intervals, "degree": self.degree, "speed_control": self.speed_control,
             "reduced_hessian_min_eig": self.reduced_hessian_min_eig,
             "reduced_hessian": self.reduced_hessian, "is_local_min": self.is_local_min,
             "hamiltonian_max_abs": self.hamiltonian_max_abs, "h_chi_max_abs": self.h_chi_max_abs,
             "defect_max": self.defect_max, "defect_integration_error": self.defect_integration_error,
             "guess": self.guess, "refine_converged": self.refine_converged,
             "error_estimate": self.error_estimate,
             "path": {k: np.asarray(v).tolist() for k, v in self.path.items()},
             "costates": {k: np.asarray(v).tolist() for k, v in self.costates.items()},
             "hamiltonian": np.asarray(self.hamiltonian).tolist(),
             "h_chi": np.asarray(self.h_chi).tolist(),
             "h_chichi_min": float(np.min(self.h_chichi)) if self.h_chichi.size else None,
             "mesh": [dict(m) for m in self.mesh]}
        if self.speed_control:
            d["speed"] = self.speed
        if self.bounds is not None:
            d["bounds"] = self.bounds
        return d


@dataclass
class DirectResult:
    """What :func:`solve_direct` returns (fields as in scipy's ``OdeResult``).

    ``success``: at least one start converged; ``status``: a key of :data:`RESULT_MESSAGES`;
    ``message``: its text; ``solutions``: the distinct converged local minima (saddles included,
    flagged by ``is_local_min``) sorted by J -- or, when nothing converged, the failed solves'
    last iterates; ``attempts``: one summary per start (guess, status, J, the solution it merged
    into; a start that raised has status "raised" and its exception in ``message``);
    ``options`` and ``tolerances`` (a :class:`~ocp.direct.options.DirectTolerances`): what was
    used; ``warnings``: what the caller should know (a start that raised and was dropped).
    """
    success: bool
    status: int
    message: str
    solutions: list
    attempts: list
    options: dict
    tolerances: object
    warnings: list = field(default_factory=list)

    def __repr__(self):
        best = (f"best J={self.solutions[0].J:.10g} (tf={self.solutions[0].tf:.10g}, "
                f"is_local_min={self.solutions[0].is_local_min})" if self.solutions else "none")
        return (f"DirectResult(success={self.success}, status={self.status}, message={self.message!r},\n"
                f"             solutions={len(self.solutions)}, {best}, attempts={len(self.attempts)})")

    def to_json(self):
        """``{"solutions": [...], "success", "status", "message", "attempts", "options",
        "tolerances"}`` as a JSON-ready dict (the lead wraps it with schema_version and case)."""
        return {"solutions": [s.to_json() for s in self.solutions], "success": self.success,
                "status": self.status, "message": self.message, "attempts": self.attempts,
                "warnings": list(self.warnings),
                "options": {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.options.items()
                            if k != "guesses"},
                "tolerances": self.tolerances.to_dict()}
