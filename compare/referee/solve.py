"""The global referee: the value function of the whole problem by anisotropic fast marching.

Both engines are local: the indirect engine finds stationary paths by shooting, the direct engine
local minima from its starts. The referee searches for no extremal: it solves the eikonal
equation of the problem's length metric (:mod:`compare.referee.metric`: the Riemannian metric
G = (w/V)^2 (I + grad F grad F^T) of Eqs. 4, 11-12 and 17 without wind, the Randers metric of
Zermelo's problem scaled by w with winds, Eq. 15) from the start over the whole extent, reads the
value at the goal and backtracks the geodesic to it. Solver: agd's ``Eikonal.dictIn`` on the
HamiltonFastMarching CPU library (``hfmpy``), model ``Rander2`` (semi-Lagrangian; a Randers
metric with zero drift is the Riemannian one), second order with source factoring over the
whole domain, on three grids whose steps differ by exactly 2.

:func:`solve_referee` -> :class:`RefereeResult` (``to_json`` is the ``referee`` section of
``result.json``; ``success``, ``status`` (< 0 on failure, :data:`STATUS_MESSAGES`) and
``message`` as the engines' results): ``J`` the fine grid's value at the goal, ``J_grids`` the
three grids' values, and their grid convergence study (:mod:`compare.referee.gci`: the observed
order, Roache's grid convergence index ``error_bar`` on ``J`` when the order is in its asymptotic
range, the extrapolated value); ``J_path`` the cost of the fine grid's backtracked geodesic
integrated on the case's own surface (a real path: an upper bound on the minimum; the value at the
goal is not a bound) and ``J_path_grids`` the same on each grid (converging too), the geodesic
``path``. :mod:`compare.referee.verdict` judges it against the indirect engine's extremals.

agd and hfmpy are optional (``pip install ".[referee]"``; hfmpy is GPL-3.0-or-later with wheels
for CPython >= 3.12 only) and imported only when the referee runs.
"""
import math
import os
import time
from dataclasses import dataclass, field

import numpy as np

from ocp.errors import CaseError

from . import gci, metric as rm
from .options import DEFAULT_GRID, check_points

INSTALL_HINT = ('needs the optional packages agd and hfmpy (CPython >= 3.12): '
                'pip install "tfcheck[referee]" (from a clone: pip install ".[referee]")')
SCHEME_ORDER = gci.FORMAL_ORDER  # HFM's second-order scheme ('order': 2): measured order 2.0-2.2 on the
# two-hill cases with factoring over the whole domain (tests/test_referee.py); without factoring first order
FACTORING_RADIUS = -1  # source factoring over the whole domain: a radius of 20 pixels left a fixed
# offset (1.6e-5 on two-hills at 801^2), which a grid study cannot see
GRID_LEVELS = 3  # grids of the study, each step half the one before (metric.aligned_grids)
BYTES_PER_NODE = 800  # peak memory per fine-grid node, both solves and the geodesic included
# (measured 400-424 bytes on the two-hill cases at 401^2 and 801^2, Rander2; doubled for margin)
GEODESIC_SOLVER = "ODE"  # HFM's ODE backtracking: on two-hills at 801^2 the geodesic's own cost is
# 1.0e-7 above the global candidate's J; the default "Discrete" zigzags, 3.1e-4 above
GEODESIC_START_ARC = 0.02  # the heading offered to the scan: the geodesic's direction from the
# start to its point 2% of the diagonal along (the first pixels of a backtracked geodesic zigzag)
SEED_SPREAD = (-2e-2, -1e-2, 0.0, 1e-2, 2e-2)  # rad about that heading: the scan's extra headings
STATUS_MESSAGES = {0: "solved on three grids", -1: "the referee's packages are missing",
                   -2: "no metric: the wind is too strong for the vehicle somewhere", -3: "the eikonal solver failed",
                   -4: "the goal was not reached",
                   -5: "unavailable, heading-dependent cost", -6: "unavailable, hard bounds"}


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


def available_memory():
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
    --referee-grid: below :data:`compare.referee.options.MIN_GRID` (:func:`~compare.referee.options.check_points`), or more
    nodes than memory can hold."""
    points = check_points(points)
    nodes = float(points) ** 2
    if case is not None:
        (x0, x1), (y0, y1) = case.extent
        nodes *= min(x1 - x0, y1 - y0) / max(x1 - x0, y1 - y0)
    need, have = nodes * BYTES_PER_NODE, available_memory()
    if have is not None and need > have:
        raise CaseError("--referee-grid", f"{points} points per axis needs about {need / 1e9:.3g} GB of "
                                          f"memory, more than the {have / 1e9:.3g} GB available")
    return int(points)


@dataclass
class RefereeResult:
    """``success``, ``status`` (:data:`STATUS_MESSAGES`), ``message``; ``J`` (the fine grid's value
    at the goal), ``J_grids`` (the three grids' values, coarsest first), ``convergence`` (the grid
    study of ``J_grids``: :func:`compare.referee.gci.grid_convergence`), ``error_bar`` (its
    relative GCI on J, None outside the asymptotic range), ``J_path`` and ``J_path_grids`` (the
    geodesics flown), ``grid`` ([nx, ny] of the fine grid) and ``grids`` (all three), ``path``
    {x, y} (start to goal), ``timings`` (s); ``global_``, ``extremal`` and ``seeded`` are set by
    :mod:`compare.referee.verdict` and :func:`compare.run.run_case`. Not in JSON: ``tf_path``,
    ``values`` and ``fine`` (the fine grid's value function and its
    :class:`~compare.referee.metric.Grid`, for the figure), ``guess`` (the geodesic as a direct
    start {t, x, y, chi}), ``heading`` (chi at the start, rad)."""
    success: bool
    status: int
    message: str
    J: float | None = None
    J_grids: list | None = None
    convergence: dict | None = None
    J_path: float | None = None
    J_path_grids: list | None = None
    grid: list | None = None
    grids: list | None = None
    path: dict | None = None
    timings: dict = field(default_factory=dict)
    global_: str = "unavailable"
    extremal: int | None = None
    seeded: bool = False
    tf_path: float | None = None
    values: np.ndarray | None = field(default=None, repr=False)
    fine: object = field(default=None, repr=False)
    guess: dict | None = field(default=None, repr=False)
    heading: float | None = None

    @property
    def error_bar(self):
        return None if self.convergence is None else self.convergence["bar"]

    def to_json(self):
        return {"success": self.success, "status": self.status, "message": self.message, "J": self.J,
                "J_grids": self.J_grids, "convergence": self.convergence, "error_bar": self.error_bar,
                "J_path": self.J_path, "J_path_grids": self.J_path_grids, "grid": self.grid, "grids": self.grids,
                "global": self.global_, "extremal": self.extremal, "seeded": self.seeded, "path": self.path,
                "timings": self.timings}

    def seed_headings(self):
        """The headings offered to the indirect engine's scan (rad): :data:`SEED_SPREAD` about
        :attr:`heading`; empty when the referee did not run."""
        return [] if self.heading is None else [self.heading + d for d in SEED_SPREAD]


def _failed(status, detail, **kw):
    return RefereeResult(False, status, f"{STATUS_MESSAGES[status]}: {detail}", **kw)


def run_hfm(model, metric, grid, tip=None):
    """One HFM solve in grid coordinates (seed = the start at (0, 0)); returns its output (HFM's
    dict: the values, geodesics to ``tip``, its own CPU times)."""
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
    """The referee on ``case`` with ``grid`` points on the fine grid's longer axis (and grids of
    half and a quarter of its steps). Bad ``grid`` raises CaseError; a missing agd/hfmpy, a wind
    the vehicle cannot beat on a slope (W^T A W >= V^2) or a solver failure is ``success=False``
    with a status < 0 and the message."""
    grid = check_grid(grid, case)
    if case.formulation.has_penalty:
        return _failed(-5, f"the running cost depends on the heading ({', '.join(case.formulation.names())} "
                           f"penalty): no isotropic metric on the surface, which the eikonal solver needs")
    if case.formulation.has_bounds:
        return _failed(-6, f"the case has hard bounds ({', '.join(case.formulation.names())}): the eikonal solver's "
                           f"paths may take any heading, so its value is no bound on the bounded problem's")
    ok, why = referee_available()
    if not ok:
        return _failed(-1, why)
    t_all = time.perf_counter()
    timings = {}
    grids = rm.aligned_grids(case, grid, GRID_LEVELS)
    J_grid, J_path_grid, out = [], [], None
    for level, g in enumerate(grids):
        name = ("coarse", "medium", "fine")[level]
        t0 = time.perf_counter()
        gm = rm.sample(case, g)
        q, where = gm.controllability()
        if q >= 1.0:
            return _failed(-2, f"the wind reaches W^T (I + grad F grad F^T) W = {q:.4g} V^2 at (x, y) = "
                               f"({where[0]:.6g}, {where[1]:.6g}): the vehicle cannot make way against it up the "
                               f"slope there (Eq. 15)", grid=g.dims, timings=timings)
        model, metric = rm.hfm_metric(gm)
        timings[f"sample_{name}"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        try:
            out = run_hfm(model, metric, g, g.to_grid(*case.goal))
        except Exception as exc:  # noqa: BLE001 -- a solver failure is a result
            return _failed(-3, f"on the {name} grid: {type(exc).__name__}: {exc}", grid=g.dims, timings=timings)
        timings[f"solve_{name}"] = time.perf_counter() - t0
        J_grid.append(float(out["values"][g.goal_index]))
        if not math.isfinite(J_grid[-1]):
            return _failed(-4, f"value {J_grid[-1]} at the goal on the {name} grid", grid=g.dims, timings=timings)
        t0 = time.perf_counter()
        x, y = _geodesic_xy(case, g, out["geodesics"][0])
        J_path_grid.append(rm.path_cost(case, x, y)[0])
        timings[f"path_{name}"] = time.perf_counter() - t0
    fine = grids[-1]
    cost, dt = rm.segment_costs(case, x, y)
    J_path, tf_path = float(np.sum(cost)), float(np.sum(dt))  # an upper bound on the minimum
    t = np.concatenate([[0.0], np.cumsum(dt)])
    chi = rm.headings(case, x, y)
    # the direct engine's start takes strictly increasing t: a segment too short for its time to
    # add to the sum (a backtracked point within rounding of the next) is dropped from the guess
    step = np.concatenate([[True], np.diff(t) > 0])
    timings["total"] = time.perf_counter() - t_all
    points = max(fine.dims)
    conv = gci.grid_convergence(J_grid, points=points)
    conv["path"] = gci.grid_convergence(J_path_grid, points=points)  # the geodesics flown converge too
    dims = " / ".join(f"{g.dims[0]} x {g.dims[1]}" for g in grids)
    order = "exact to rounding" if conv["exact"] else (
        "oscillatory" if conv["order"] is None else f"observed order {conv['order']:.3g}")
    msg = (f"J = {J_grid[-1]:.12g} on {fine.dims[0]} x {fine.dims[1]} ({', '.join(f'{v:.12g}' for v in J_grid)} on "
           f"{dims}); {order}" + ("" if conv["bar"] is None else f", error bar {conv['bar']:.2g} (GCI)")
           + f"; model {model}")
    return RefereeResult(True, 0, msg, J_grid[-1], J_grid, conv, J_path, J_path_grid, fine.dims,
                         [g.dims for g in grids], {"x": x.tolist(), "y": y.tolist()}, timings,
                         tf_path=tf_path, values=out["values"], fine=fine,
                         guess={"t": t[step], "x": x[step], "y": y[step], "chi": np.asarray(chi)[step],
                                "label": "referee geodesic"},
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


