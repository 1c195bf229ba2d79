"""The global referee: the value function of the whole problem by anisotropic fast marching.

Both engines are local: the indirect engine finds stationary paths by shooting, the direct engine
local minima from its starts. The referee searches for no extremal: it solves the eikonal
equation of the problem's length metric (:mod:`compare.referee.metric`: the Riemannian metric
G = (w/V)^2 (I + grad F grad F^T) of Eqs. 4, 11-12 and 17 without wind, the Randers metric of
Zermelo's problem scaled by w with winds, Eq. 15) from the start over the whole extent, reads the
value at the goal and backtracks the geodesic to it. Solver: agd's ``Eikonal.dictIn`` on the
HamiltonFastMarching CPU library (``hfmpy``), model ``Rander2`` (semi-Lagrangian; a Randers
metric with zero drift is the Riemannian one), second order with source factoring over the
whole domain, on two grids whose steps differ by exactly 2.

:func:`solve_referee` -> :class:`RefereeResult` (``to_json`` is the ``referee`` section of
``result.json``): ``J`` extrapolated from the two grids (Richardson at the scheme's order 2),
``error_estimate`` = |J_fine - J_coarse| / (2^2 - 1) / J (relative: the fine grid's error when
the order holds; a bound on the extrapolated value's), ``J_path`` the cost of the backtracked
geodesic integrated on the case's own surface (a real path: an upper bound on the minimum; the
value at the goal is not a bound), the geodesic ``path``. :func:`judge_referee` compares it with
the indirect engine's extremals ("confirmed", "refuted", "tie", "unavailable").

agd and hfmpy are optional (``pip install ".[referee]"``; hfmpy is GPL-3.0-or-later with wheels
for CPython >= 3.12 only) and imported only when the referee runs.
"""
import math
import os
import time
from dataclasses import dataclass, field

import numpy as np

from ocp.errors import CaseError

from . import metric as rm
from compare.judging.match import match_solutions, path_curve
from .options import DEFAULT_GRID, MIN_GRID

INSTALL_HINT = ('needs the optional packages agd and hfmpy (CPython >= 3.12): '
                'pip install "tfcheck[referee]" (from a clone: pip install ".[referee]")')
SCHEME_ORDER = 2  # HFM's second-order scheme ('order': 2): measured order 2.0-2.2 on the two-hill
# cases with factoring over the whole domain (tests/test_referee.py); without factoring first order
FACTORING_RADIUS = -1  # source factoring over the whole domain: a radius of 20 pixels left a fixed
# offset (1.6e-5 on two-hills at 801^2), which the two-grid estimate cannot see
REFINEMENT = 2  # fine steps = coarse steps / 2 exactly (metric.aligned_grids)
BYTES_PER_NODE = 800  # peak memory per fine-grid node, both solves and the geodesic included
# (measured 400-424 bytes on the two-hill cases at 401^2 and 801^2, Rander2; doubled for margin)
GEODESIC_SOLVER = "ODE"  # HFM's ODE backtracking: on two-hills at 801^2 the geodesic's own cost is
# 1.0e-7 above the global candidate's J; the default "Discrete" zigzags, 3.1e-4 above
GEODESIC_START_ARC = 0.02  # the heading offered to the scan: the geodesic's direction from the
# start to its point 2% of the diagonal along (the first pixels of a backtracked geodesic zigzag)
SEED_SPREAD = (-2e-2, -1e-2, 0.0, 1e-2, 2e-2)  # rad about that heading: the scan's extra headings
GLOBAL_STATES = ("confirmed", "refuted", "tie", "unavailable")


OPTIONS = {"grid": DEFAULT_GRID, "seed_scan": True, "start_direct": True}  # run_case(referee_options=)


def referee_options(options):
    """``run_case``'s ``referee_options`` completed from :data:`OPTIONS` (``grid``: fine-grid points
    on the longer axis, None for the default; ``seed_scan``: the geodesic's heading joins the
    indirect scan; ``start_direct``: the geodesic starts the direct engine). Unknown names raise
    ValueError listing the valid ones."""
    bad = sorted(set(options or {}) - set(OPTIONS))
    if bad:
        raise ValueError(f"unknown referee option(s) {', '.join(bad)}; valid: {', '.join(OPTIONS)}")
    out = {**OPTIONS, **{k: v for k, v in (options or {}).items() if v is not None}}
    return out


def referee_available():
    """(True, "") when agd and hfmpy import, else (False, the reason and how to install)."""
    try:
        import agd.Eikonal  # noqa: F401
        import HFMpy  # noqa: F401 -- the hfmpy wheel's package
    except ImportError as exc:
        return False, f"the referee {INSTALL_HINT} ({exc})"
    return True, ""


def require_referee():
    """Raise CaseError naming --referee when agd/hfmpy are missing (checked before anything runs)."""
    ok, _ = referee_available()
    if not ok:
        raise CaseError("--referee", INSTALL_HINT)


def _available_memory():
    """Bytes of memory available (Linux: MemAvailable), or None where unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def check_grid(points, case=None):
    """``points`` (fine-grid nodes on the longer axis) as an int, or CaseError naming
    --referee-grid: below :data:`MIN_GRID`, or more nodes than memory can hold."""
    if isinstance(points, bool) or not isinstance(points, (int, np.integer)) or points < MIN_GRID:
        raise CaseError("--referee-grid", f"must be an integer >= {MIN_GRID}, got {points!r}")
    nodes = float(points) ** 2
    if case is not None:
        (x0, x1), (y0, y1) = case.extent
        nodes *= min(x1 - x0, y1 - y0) / max(x1 - x0, y1 - y0)
    need, have = nodes * BYTES_PER_NODE, _available_memory()
    if have is not None and need > have:
        raise CaseError("--referee-grid", f"{points} points per axis needs about {need / 1e9:.3g} GB of "
                                          f"memory, more than the {have / 1e9:.3g} GB available")
    return int(points)


@dataclass
class RefereeResult:
    """``available``, ``message``, ``J``, ``J_path``, ``error_estimate`` (relative), ``grid``
    ([nx, ny] of the fine grid), ``path`` {x, y} (start to goal), ``timings`` (s); ``global_``
    and ``extremal`` are set by :func:`judge_referee`. Not in JSON: ``J_grids`` (coarse, fine),
    ``tf_path``, ``values`` and ``fine`` (the fine grid's value function and its
    :class:`~compare.referee.metric.Grid`, for the figure), ``guess`` (the geodesic as a direct
    start {t, x, y, chi}), ``heading`` (chi at the start, rad)."""
    available: bool
    message: str
    J: float | None = None
    J_path: float | None = None
    error_estimate: float | None = None
    grid: list | None = None
    path: dict | None = None
    timings: dict = field(default_factory=dict)
    global_: str = "unavailable"
    extremal: int | None = None
    J_grids: tuple | None = None
    tf_path: float | None = None
    values: np.ndarray | None = field(default=None, repr=False)
    fine: object = field(default=None, repr=False)
    guess: dict | None = field(default=None, repr=False)
    heading: float | None = None

    def to_json(self):
        return {"available": self.available, "message": self.message, "J": self.J, "J_path": self.J_path,
                "error_estimate": self.error_estimate, "grid": self.grid, "global": self.global_,
                "extremal": self.extremal, "path": self.path, "timings": self.timings}

    def seed_headings(self):
        """The headings offered to the indirect engine's scan (rad): :data:`SEED_SPREAD` about
        :attr:`heading`; empty when the referee did not run."""
        return [] if self.heading is None else [self.heading + d for d in SEED_SPREAD]


def _run_hfm(model, metric, grid, tip=None):
    """One HFM solve in grid coordinates (seed = the start at (0, 0)); returns its output."""
    from agd import Eikonal
    from agd.Eikonal import LibraryCall
    LibraryCall.binary_dir["FileHFM"] = None  # the hfmpy module, never FileHFM_binary_dir.txt in cwd
    (i0, j0) = grid.start_index
    hfm = Eikonal.dictIn({"model": model, "seed": [0.0, 0.0], "exportValues": 1, "verbosity": 0,
                          "order": SCHEME_ORDER, "factoringRadius": FACTORING_RADIUS,
                          "geodesicSolver": GEODESIC_SOLVER})
    hfm["gridScale"] = 1.0
    hfm["dims"] = np.array(grid.dims, float)
    hfm["origin"] = np.array([-i0 - 0.5, -j0 - 0.5])  # agd's nodes sit at cell centres
    hfm["metric"] = metric
    if tip is not None:
        hfm["tips"] = np.array([tip], float)
    return hfm.Run()


def solve_referee(case, grid=DEFAULT_GRID):
    """The referee on ``case`` with ``grid`` points on the fine grid's longer axis. Bad ``grid``
    raises CaseError; a missing agd/hfmpy, a wind the vehicle cannot beat on a slope
    (W^T A W >= V^2) or a solver failure is ``available=False`` with the message."""
    grid = check_grid(grid, case)
    ok, why = referee_available()
    if not ok:
        return RefereeResult(False, why)
    t_all = time.perf_counter()
    timings = {}
    V = case.vmax
    grids = rm.aligned_grids(case, grid)
    J_grid, out = [], None
    for name, g in zip(("coarse", "fine"), grids):
        t0 = time.perf_counter()
        gm = rm.sample(case, g)
        q, where = gm.controllability(V)
        if q >= 1.0:
            return RefereeResult(False, f"the wind reaches W^T (I + grad F grad F^T) W = {q:.4g} V^2 at "
                                        f"(x, y) = ({where[0]:.6g}, {where[1]:.6g}): the vehicle cannot make "
                                        f"way against it up the slope there (Eq. 15), no metric exists",
                                 grid=g.dims, timings=timings)
        model, metric = rm.hfm_metric(gm, V)
        timings[f"sample_{name}"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        tip = g.to_grid(*case.goal) if name == "fine" else None
        try:
            out = _run_hfm(model, metric, g, tip)
        except Exception as exc:  # noqa: BLE001 -- a solver failure is a result
            return RefereeResult(False, f"the eikonal solver failed on the {name} grid: "
                                        f"{type(exc).__name__}: {exc}", grid=g.dims, timings=timings)
        timings[f"solve_{name}"] = time.perf_counter() - t0
        J_grid.append(float(out["values"][g.goal_index]))
    fine = grids[1]
    if not all(math.isfinite(v) for v in J_grid):
        return RefereeResult(False, f"the goal was not reached (values {J_grid})", grid=fine.dims, timings=timings)
    Jc, Jf = J_grid
    corr = (Jf - Jc) / (REFINEMENT ** SCHEME_ORDER - 1)  # Richardson at the scheme's order
    J = Jf + corr
    err = abs(corr) / abs(J)
    t0 = time.perf_counter()
    x, y = _geodesic_xy(case, fine, out["geodesics"][0])
    cost, dt = rm.segment_costs(case, x, y)
    J_path, tf_path = float(np.sum(cost)), float(np.sum(dt))  # an upper bound on the minimum
    t = np.concatenate([[0.0], np.cumsum(dt)])
    chi = rm.headings(case, x, y)
    timings["path"] = time.perf_counter() - t0
    timings["total"] = time.perf_counter() - t_all
    c, f = grids
    msg = (f"J = {J:.12g} extrapolated at order {SCHEME_ORDER} from {f.dims[0]} x {f.dims[1]} "
           f"({Jf:.12g}) and {c.dims[0]} x {c.dims[1]} ({Jc:.12g}); model {model}")
    return RefereeResult(True, msg, J, J_path, err, fine.dims, {"x": x.tolist(), "y": y.tolist()}, timings,
                         J_grids=(Jc, Jf), tf_path=tf_path, values=out["values"], fine=fine,
                         guess={"t": t, "x": x, "y": y, "chi": chi, "label": "referee geodesic"},
                         heading=_start_heading(case, x, y))


def _geodesic_xy(case, grid, geo):
    """The backtracked geodesic (grid coordinates, goal to start) as (x, y) from the start to the
    goal, the exact start prepended (HFM's ODE backtracking stops about 2-3 cells from the seed:
    measured 2.6 on two-hills; the path flies that last step straight) and the goal appended."""
    x, y = grid.from_grid(geo[0][::-1], geo[1][::-1])
    x = np.concatenate([[case.start[0]], x, [case.goal[0]]])
    y = np.concatenate([[case.start[1]], y, [case.goal[1]]])
    keep = np.concatenate([[True], np.hypot(np.diff(x), np.diff(y)) > 0])
    return x[keep], y[keep]


def _start_heading(case, x, y):
    """chi(0) offered to the scan: the direction from the start to the geodesic's point
    :data:`GEODESIC_START_ARC` of the diagonal along it."""
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    k = int(np.searchsorted(s, GEODESIC_START_ARC * case.diagonal))
    k = min(max(k, 1), len(x) - 1)
    return float(rm.headings(case, np.array([x[0], x[k]]), np.array([y[0], y[k]]))[0])


def _where(path, extremal_path):
    """(x, y) of the point of ``path`` farthest from ``extremal_path`` (both arc-length resampled)
    and that distance."""
    a, b = path_curve(path), path_curve(extremal_path)
    d = np.hypot(*(a - b).T)
    k = int(np.argmax(d))
    return a[k], float(d[k])


def judge_referee(ref, indirect, tol, L_ref):
    """Judge the ``referee`` section ``ref`` against the indirect section's extremals: sets
    ``ref["global"]`` and ``ref["extremal"]`` (the extremal whose path is within
    ``tol.match_path * L_ref`` of the geodesic, compare.judging.match), returns (reasons, warnings).

    The band is b = max(error_estimate, tol.J_rel) * J (the referee's error, floored at the
    engines' agreement tolerance: on flat ground the referee is exact to rounding). With the global
    candidate c (cheapest extremal without conjugate point, J_c):
    "refuted" when J < J_c - b or J_path < J_c (1 - J_rel) (a path flown cheaper than the
    candidate: the verdict is "disagree"); "tie" when |J - J_c| <= b and another local minimum
    is within b of J_c; "confirmed" when |J - J_c| <= b and the geodesic follows c; otherwise
    "unavailable" with a warning saying which assumption failed."""
    ref["extremal"] = None
    if not ref.get("available"):
        ref["global"] = "unavailable"
        return [], [f"referee unavailable: {ref.get('message')}"]
    ex = list(indirect.get("extremals", []))
    geo = {"success": True, "path": ref["path"], "J": ref["J"]}
    m = match_solutions([geo], ex, L_ref, tol.match_path)[0] if ex else None  # by path alone: J is
    # judged below against the referee's own error, not the engines' match_J_rel
    ref["extremal"] = m
    J, J_path = ref["J"], ref["J_path"]
    band = max(ref["error_estimate"], tol.J_rel) * abs(J)
    cand = next((i for i, e in enumerate(ex) if e.get("local_min")), None)
    follows = "no extremal" if m is None else f"extremal {m} (J = {ex[m]['J']:.10g})"
    if cand is None:
        ref["global"] = "unavailable"
        return [], [f"referee: J = {J:.10g} (geodesic follows {follows}), but the indirect engine has no "
                    f"global candidate to compare"]
    Jc = ex[cand]["J"]
    if J < Jc - band or J_path < Jc * (1 - tol.J_rel):
        ref["global"] = "refuted"
        (px, py), d = _where(ref["path"], ex[cand]["path"])
        return [f"referee: the global candidate, extremal {cand} (J = {Jc:.10g}), is not the global minimum: "
                f"the referee's geodesic costs J = {J:.10g} +- {band:.2g} (flown on the terrain: "
                f"J_path = {J_path:.10g}), following {follows}; it passes through (x, y) = "
                f"({px:.4g}, {py:.4g}), {d / L_ref:.3g} diagonals from the candidate's path"], []
    if abs(J - Jc) <= band:
        ties = [j for j, e in enumerate(ex) if j != cand and e.get("local_min") and abs(e["J"] - Jc) <= band]
        if ties:
            ref["global"] = "tie"
            return [], [f"referee: tie: extremals {', '.join(map(str, [cand] + ties))} (J = "
                        + ", ".join(f"{ex[j]['J']:.10g}" for j in [cand] + ties)
                        + f") are within the referee's error ({band:.2g}) of each other; its geodesic "
                          f"follows {follows}"]
        if m == cand:
            ref["global"] = "confirmed"
            return [], []
        ref["global"] = "unavailable"
        return [], [f"referee: J = {J:.10g} agrees with the global candidate, extremal {cand}, within "
                    f"{band:.2g}, but its geodesic follows {follows}"]
    ref["global"] = "unavailable"
    return [], [f"referee: J = {J:.10g} exceeds the global candidate's J = {Jc:.10g} by "
                f"{(J - Jc) / abs(Jc):.2g} (relative), beyond its error estimate {ref['error_estimate']:.2g}: "
                f"the grid does not resolve the problem (or the candidate leaves the grid)"]


def judge_into(result, referee, tol, L_ref):
    """Judge ``result["referee"]`` against ``result["indirect"]`` (:func:`judge_referee`) and fold
    it into the result: ``verdicts["referee"]`` (its state, with its reasons: for a refuted
    candidate, what the direct engine's start on the geodesic found) and its warnings, and the
    headline verdict again ("disagree" when refuted). ``referee``
    (the :class:`RefereeResult`) gets the state and extremal for the figure."""
    from compare.judging.verdicts import headline, verdict
    reasons, warnings = judge_referee(result["referee"], result["indirect"], tol, L_ref)
    referee.global_, referee.extremal = result["referee"]["global"], result["referee"]["extremal"]
    note = geodesic_start_note(result, tol) if reasons else None
    result["warnings"] = list(result.get("warnings") or []) + warnings
    if result.get("verdicts"):  # both engines ran: the referee's verdict beside theirs, and the headline again
        result["verdicts"]["referee"] = verdict(result["referee"]["global"], reasons + ([note] if note else []) + warnings)
        result["verdict"], result["reasons"] = headline(result["verdicts"])
    else:  # one engine: no comparison of engines, but a refuted candidate is a disagreement still
        result["verdicts"] = {"referee": verdict(result["referee"]["global"],
                                                 reasons + ([note] if note else []) + warnings)}
        result["reasons"] = list(result.get("reasons") or []) + reasons + ([note] if note else [])
        if reasons:
            result["verdict"] = "disagree"


def geodesic_start_note(result, tol):
    """For a refuted candidate: what the direct engine's start on the geodesic found (a line for
    the reasons), or None when it was not started on it."""
    st = (result.get("direct") or {}).get("referee_start")
    if not st:
        return None
    ref = result["referee"]
    if not st.get("success"):
        return f"the direct engine started on the referee's geodesic did not converge ({st.get('status')})"
    band = max(ref["error_estimate"], tol.J_rel) * abs(ref["J"])
    sols = result["direct"].get("solutions", [])
    J = sols[st["solution_index"]]["J"] if st.get("solution_index") is not None else st["J"]  # refined
    found = abs(J - ref["J"]) <= band
    return (f"the direct engine started on the referee's geodesic converged to J = {J:.10g}: "
            + ("it finds the cheaper minimum" if found else "not the referee's minimum"))
