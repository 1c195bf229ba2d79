"""The direct engine's options and tolerances: every number that bounds one thing, the option
tables of :class:`~ocp.direct.transcription.DirectProblem` and :func:`~ocp.direct.driver.solve_direct`,
IPOPT's success statuses and the result messages."""
import numbers
import os
from dataclasses import asdict, dataclass

from .. import cbuild
from ..options import check_choice


# ------------------------------------------------------------------ the transcriptions
@dataclass(frozen=True)
class Transcription:
    """One entry of :data:`TRANSCRIPTIONS` (as scipy's ``solve_ivp`` keys its methods by name):
    ``factory``, the function of :mod:`ocp.direct.schemes` that builds its per-interval data (a
    name, so that this table loads without NumPy: the command line reads it before anything
    heavy), and its degree: ``degrees`` the (lowest, highest) it takes and ``default_degree``,
    or both None for a fixed stencil, which has no degree."""
    name: str
    factory: str
    summary: str
    degrees: tuple = None
    default_degree: int = None

    @property
    def has_degree(self):
        return self.degrees is not None


DEGREES = (1, 7)  # collocation degrees: the Lagrange bases are built in the power basis, accurate to ~1e-13
DEFAULT_DEGREE = 3  # legendre's and radau's degree when none is given
TRANSCRIPTIONS = {t.name: t for t in (
    Transcription("trapezoidal", "trapezoidal", "the trapezoidal rule, controls at the nodes (order 2)"),
    Transcription("hermite-simpson", "hermite_simpson", "Hermite-Simpson, controls at nodes and midpoints (order 4)"),
    Transcription("legendre", "legendre", "collocation at Gauss-Legendre points (J order 2d)", DEGREES, DEFAULT_DEGREE),
    Transcription("radau", "radau", "collocation at Radau IIA points (J order 2d - 1)", DEGREES, DEFAULT_DEGREE))}
DEFAULT_TRANSCRIPTION = "legendre"
WITH_DEGREE = tuple(n for n, t in TRANSCRIPTIONS.items() if t.has_degree)  # legendre, radau
FIXED_STENCILS = tuple(n for n, t in TRANSCRIPTIONS.items() if not t.has_degree)  # trapezoidal, hermite-simpson


def _degree_error(error, field, message):
    """``error(field, message)``, or ``error("degree " + message)`` for a library call."""
    raise error(f"degree {message}") if field is None else error(field, message)


def check_method(transcription, degree=None, *, error=ValueError, fields=(None, None)):
    """The degree in effect for ``transcription`` at ``degree`` (None: its default; None for a
    fixed stencil), or ``error`` naming what is wrong: an unknown transcription (the valid ones
    listed), a degree given to a transcription that has none, a degree that is not an integer in
    the transcription's range. The one check of the direct engine's method: the command line,
    the sweep and the study, :func:`~ocp.direct.driver.solve_direct`,
    :class:`~ocp.direct.transcription.DirectProblem` and the schemes all call it. ``fields``
    (the transcription's, the degree's) make ``error(field, message)`` (CaseError: the CLI's one line)."""
    check_choice(transcription, TRANSCRIPTIONS, "transcription", error=error, field=fields[0])
    t = TRANSCRIPTIONS[transcription]
    if not t.has_degree:
        if degree is not None:
            _degree_error(error, fields[1], f"given ({degree!r}), but {transcription} has none "
                                            f"(only {' and '.join(WITH_DEGREE)} take one)")
        return None
    if degree is None:
        return t.default_degree
    lo, hi = t.degrees
    if isinstance(degree, bool) or not isinstance(degree, numbers.Integral) or not lo <= degree <= hi:
        _degree_error(error, fields[1], f"must be an integer in [{lo}, {hi}] for {transcription}, got {degree!r}")
    return int(degree)


# Every number below bounds one thing; results carry the values used (DirectResult.tolerances).
IPOPT_TOL = 1e-11  # IPOPT's scaled NLP error (dual infeasibility, complementarity) at success:
#   the cost is scaled to O(1), so J is resolved to ~1e-11 relative, below the 1e-9 test bound
IPOPT_CONSTR_VIOL_TOL = 1e-12  # largest collocation residual at success, in scaled states
#   (1 = the terrain extent), i.e. 1e-12 of the extent: well below the defect of any mesh used
IPOPT_MAX_ITER = 500  # iterations per solve; a good start converges in 10-40
IPOPT_MAX_WALL_TIME = 60.0  # seconds per solve (IPOPT's max_wall_time; status
#   Maximum_WallTime_Exceeded, a failed start): one hopeless start cannot stall a run. The
#   slowest solve of every start and refinement level, measured on a loaded 2-core machine:
#   jacksboro 1.76 s, jacksboro-smooth 1.94 s, two-hills 0.89 s; this is 30 times the slowest
REFINE_TOL = 1e-8  # mesh refinement stops when |J_N - J_{N/2}| / |J_N| falls below this
REFINE_MAX_INTERVALS = 800  # mesh refinement never goes beyond this many intervals
REFINE_STALL_RATIO = 2.0  # with a max |H| target, the refinement stops as stalled when max |H| (its
#   target unmet) has not fallen by this factor over the last two refinements (an order below 1/2).
#   Measured over every shipped case's report: the minima matched to an extremal fall by 3.3 to 140
#   over two doublings (the kinked exterior penalty's and the bounds' included), and the rule stops
#   only minima with no extremal whose |H| stays at 0.5-4 (two-hills-flight-path-excess's three,
#   the bounded cases' zig-zags over the hill: 34 s of two-hills-flight-path-bound's 43 s of direct CPU)
REFINE_MAX_DEGREE = DEGREES[1]  # refinement by degree never goes beyond this degree
TF_LOWER_FRACTION = 0.5  # tf >= this fraction of |goal - start| / (vmax + max wind): the true
#   minimum time is at least |d| / (vmax + max wind) (the horizontal air speed is <= V), so
#   the bound keeps tf away from zero without ever being active at a solution
MERGE_J_REL = 1e-5  # two converged solves are one minimum if their J agree to this (relative) ...
MERGE_PATH_REL = 1e-3  # ... and their paths (resampled on t / tf) to this fraction of the diagonal
ACTIVE_BOUND_TOL = 1e-7  # a variable bound is active in the second-order check when the scaled
#   variable is this close to it (IPOPT's interior point stays ~1e-9 off an active bound)
STRONGLY_ACTIVE_REL = 1e-6  # a hard bound is strongly active in the second-order check when its
#   multiplier exceeds this fraction of the bound's largest. Measured (two-hills-flight-path-bound,
#   N = 100): IPOPT ends with the inactive rows' multipliers at 1e-12 to 1e-8 of the largest, the
#   active ones' above 1e-2 but for one junction point's 1e-4
RANK_TOL = 1e-10  # relative cut (on |diag R| or singular values) for the rank of the active Jacobian
REDUCED_HESSIAN_MAX_VARIABLES = 1200  # the second-order check runs on the finest refinement
#   level with at most this many variables (N = 100 at d = 3): the level it has always used, so
#   its numbers stay comparable (the sparse null space of ocp.direct.second_order would allow more)
SPEED_AT_BOUND_REL = 1e-6  # "V = vmax held": max (vmax - V) / vmax along the solution below this
DEFECT_SUBSTEPS = 32  # RK4 substeps per interval for the a posteriori defect; the RK4 error
#   estimate (the 16- vs 32-step difference / 15) is reported beside it and must be far smaller
COMPILED = cbuild.COMPILED  # the a posteriori defect's RK4 and the derivative callbacks' point
#   functions in C where a compiler is found and the case allows (ocp.direct.compiled; bitwise
#   the CasADi forms' numbers); TFCHECK_COMPILED=0: CasADi only
BEND_AMOUNTS = (0.15, 0.3, 0.5)  # multi-start: paths bent to each side by these fractions of |d|
SKEW_PEAKS = (0.3, 0.7)  # ... and bent by the largest amount with the bulge's peak at these
#   fractions of the way (two-hills has a third minimum that only a skewed start finds)
GUESS_MARGIN = 1e-3  # bent guesses are kept this fraction of the extent inside its edges


@dataclass(frozen=True)
class DirectTolerances:
    """The numbers above as one solve used them (``DirectResult.tolerances``; ``result.json``
    and the report print them): a caller's ``ipopt_tol``, ``refine_tol`` or IPOPT ``tol`` /
    ``constr_viol_tol`` (in ``ipopt_options``) replaces the default. See :meth:`in_effect`."""
    ipopt_tol: float = IPOPT_TOL
    ipopt_constr_viol_tol: float = IPOPT_CONSTR_VIOL_TOL
    refine_tol: float = REFINE_TOL
    merge_J_rel: float = MERGE_J_REL
    merge_path_rel: float = MERGE_PATH_REL
    active_bound_tol: float = ACTIVE_BOUND_TOL
    rank_tol: float = RANK_TOL
    speed_at_bound_rel: float = SPEED_AT_BOUND_REL
    tf_lower_fraction: float = TF_LOWER_FRACTION
    guess_margin: float = GUESS_MARGIN
    defect_substeps: int = DEFECT_SUBSTEPS
    reduced_hessian_max_variables: int = REDUCED_HESSIAN_MAX_VARIABLES

    @classmethod
    def in_effect(cls, options):
        """The tolerances a solve with ``options`` (solve_direct's, completed) runs with."""
        ip = options.get("ipopt_options") or {}
        return cls(ipopt_tol=float(ip.get("tol", options["ipopt_tol"])),
                   ipopt_constr_viol_tol=float(ip.get("constr_viol_tol", IPOPT_CONSTR_VIOL_TOL)),
                   refine_tol=float(options["refine_tol"]))

    def to_dict(self):
        return asdict(self)

THREADS = max(1, int(os.environ.get("TFCHECK_THREADS", "0")) or min(2, os.cpu_count() or 1))  # worker
#   threads for independent starts and refinements (TFCHECK_THREADS=1: none); results are the
#   same bitwise. They share the problems (each mesh's NLP built once, ocp.direct.driver._Problems),
#   each solve with an IPOPT solver of its own. At most 2: measured on 2 cores only.

# IPOPT return statuses that are a converged solution (the rest are failures, kept as results)
SUCCESS_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level")

# DirectResult.status codes, as in scipy's solve_ivp: a table of messages
RESULT_MESSAGES = {
    0: "converged: every solution solved and its mesh refinement met refine_tol",
    1: "converged, but the mesh refinement of at least one solution stopped before refine_tol "
       "(max_intervals or max_degree reached, or a refined solve failed)",
    -1: "no start converged: the solutions listed are the last iterates of the failed solves",
}

# How the NLP writes the exterior penalty w max(0, |gamma| - max)^2: "max" (the C^1 max itself) or
# "slack" (w s^2 with s >= +-gamma - max at every point: every function smooth, with 2 inequality
# rows a point). Measured on two-hills-flight-path-excess: the same minima (J to 4e-13), but the
# whole check 15.8 -> 42.9 s and 8 of 10 minima at the mesh cap against 6 of 8 (the cap is the
# continuous problem's kink, which no smooth NLP removes), so the max is the default
EXCESS_PENALTY_FORMS = ("max", "slack")

# How each start of a problem with the hard bound |gamma| <= flight_path_max begins: "penalty" (solve
# the exterior-penalty problem at BOUND_START_WEIGHT from the guess first, then the bounded one from
# its minimum, with its costates) or "guess" (the bounded problem from the guess itself). Measured on
# two-hills (K = 0.99, bound 0.2 rad), the default multi-start: the same two resolved minima
# (J = 1.0615482449186 and 1.3634744610629, to 1e-13) in 24.6 s against 34.5 s; from the straight
# line at N = 50, 23 iterations after the penalty's own against 442
BOUND_STARTS = ("penalty", "guess")
BOUND_START_WEIGHT = 100.0  # the exterior penalty's weight of a "penalty" start: its minima exceed
#   the bound by 1.8e-3 rad (two-hills, N = 100; 1.5e-2 at w = 10), near enough for IPOPT's warm
#   start. Measured there (the
#   default multi-start, the same best two minima to 1e-10 at every weight): w = 10 28.6 s and
#   7 minima, 100 23.3 s and 5, 1000 55.3 s and 10 (more starts end in minima of their own)

PROBLEM_OPTIONS = {"transcription": DEFAULT_TRANSCRIPTION, "degree": None, "intervals": 50, "speed_control": False,
                   "excess_penalty": EXCESS_PENALTY_FORMS[0],
                   "max_iter": IPOPT_MAX_ITER, "max_wall_time": IPOPT_MAX_WALL_TIME, "ipopt_tol": IPOPT_TOL,
                   "verbose": False,
                   "ipopt_options": None}
SOLVE_OPTIONS = {"guesses": None, "bend_amounts": BEND_AMOUNTS, "skew_peaks": SKEW_PEAKS, "refine": True,
                 "refine_tol": REFINE_TOL, "refine_by": "intervals",
                 "max_intervals": REFINE_MAX_INTERVALS, "max_degree": REFINE_MAX_DEGREE,
                 "second_order": True, "bound_start": BOUND_STARTS[0],
                 # more refinement targets, each on the change between two levels (None: not a
                 # target): tf, the path (/ the extent's diagonal), the costates (/ max |lambda|),
                 # and max |H| (/ the integrand's size); the harness sets them to its tolerances
                 "refine_tf_tol": None, "refine_path_tol": None, "refine_costate_tol": None,
                 "refine_hamiltonian_tol": None}
REFINE_MODES = ("intervals", "degree")

