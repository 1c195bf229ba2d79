"""The indirect engine's public API: :func:`solve_indirect` -> :class:`IndirectResult`.

The paper's method (adjoint-control transformation, one-dimensional search on chi(0)): scan and
refine every extremal from the case's start to its goal (:mod:`indirect.search`), test each for
conjugate points (:mod:`indirect.conjugate`), and check the necessary conditions along it:
H = 0 (Eq. 22) and H_chi = 0 (Eq. 21) with the costates of Eqs. (23)-(24), the Euler-Lagrange
equations (Eq. 20), Legendre-Clebsch H_chichi > 0 (Eqs. 30-31) and the switching function S
(Eq. 27) against Eq. (26) and the printed Eq. (28) (:mod:`indirect.conditions`).

Units: the case's length, time and altitude units; angles in radians, chi = 0 toward +x, a
positive chi turns toward -y (Eq. 12). Failures (no bracket, no extremal reaching the goal) are
``success=False`` with a ``status`` and ``message``, never exceptions.
"""
import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from ocp.options import check_choice, check_options

from . import conjugate as cj
from . import roots, search
from .options import DEFAULT_HEADING_RATE, renamed
from .trajectory import DEFAULT_ATOL, DEFAULT_RTOL, DEFAULT_STEPS, HEADING_RATES, INTEGRATORS, compute_conditions

SHOOTERS = ("auto", "kernel", "reference")
EQ32_EPS = 1e-4  # rad: the chi(0) perturbation of the paper's Eq. (32) reported beside D(t)
EQ32_STEPS = 400  # Kutta-Merson steps per T_ref for the Eq. (32) runs (common time grid)
# What result.json keeps of each fan path's necessary conditions (Trajectory.conditions() has
# them all, costates included, node by node)
FAN_CONDITIONS = ("H_max_abs", "H_chi_max_abs", "euler_lagrange_max_abs", "H_chichi_min", "S_max")
# solve_indirect's options and their defaults, the one table they are checked against
OPTIONS = {"heading_rate": DEFAULT_HEADING_RATE, "integrator": "adaptive", "steps": DEFAULT_STEPS, "n_scan": search.DEFAULT_SCAN,
           "scan_integrator": "kutta-merson", "scan_steps": DEFAULT_STEPS, "shooter": "auto", "t_max": None,
           "fan": True, "bisection": True, "conjugate": True, "paper_delta": True,
           "approaches": search.DEFAULT_APPROACHES, "seed_headings": (),
           "miss_tol": roots.MISS_TOL}


@dataclass(frozen=True)
class IndirectTolerances:
    """The indirect engine's tolerances as one :func:`solve_indirect` call used them
    (``IndirectResult.tolerances``; ``result.json`` and the report print them): ``miss_tol``
    (length units: |miss| at which chi(0) hits the goal; the caller's option), ``goal_tol`` (length
    units: a closest approach this near the goal is a hit), ``adaptive_rtol``/``adaptive_atol``
    (the adaptive integrator's local error per step on (x, y, chi, J)) and ``variational_rtol``/
    ``variational_atol`` (the same for the runs of D(t), Eq. 32's rigorous replacement)."""
    miss_tol: float = roots.MISS_TOL
    goal_tol: float = search.GOAL_TOL
    adaptive_rtol: float = DEFAULT_RTOL
    adaptive_atol: float = DEFAULT_ATOL
    variational_rtol: float = cj.VARIATIONAL_RTOL
    variational_atol: float = cj.VARIATIONAL_ATOL

    def to_dict(self):
        return asdict(self)


def make_shooter(case, heading_rate=DEFAULT_HEADING_RATE, shooter="auto"):
    """(shooter object, name, note): the compiled :class:`indirect.kernel.EulerKernel` when it
    imports and builds (``"auto"``, ``"kernel"``), else :class:`ReferenceShooter` (imported only
    then: it brings scipy.integrate and scipy.interpolate, which the kernel's runs do not need)."""
    check_choice(shooter, SHOOTERS, "shooter")
    check_case_options(case, heading_rate)
    if shooter in ("auto", "kernel"):
        try:
            from .kernel import EulerKernel
            return EulerKernel(case, heading_rate=heading_rate), "kernel", ""
        except Exception as exc:  # noqa: BLE001 -- a missing compiler falls back, recorded
            if shooter == "kernel":
                raise
            note = f"kernel unavailable ({type(exc).__name__}: {exc}); used the reference shooter"
            from .reference import ReferenceShooter
            return ReferenceShooter(case, heading_rate), "reference", note
    from .reference import ReferenceShooter
    return ReferenceShooter(case, heading_rate), "reference", ""


@dataclass
class Extremal:
    """One extremal to the goal. ``chi0`` (rad), ``J`` (Eq. 17), ``tf``, ``miss`` (signed, length
    units), ``local_min`` (no conjugate point in (0, tf)), ``conjugate`` (the first
    :class:`~indirect.conjugate.ConjugatePoint` or None), ``path`` {t, x, y, chi} (arrays of
    shape (n,), as :class:`~ocp.direct.DirectSolution`'s; lists in :meth:`to_json`),
    ``costates`` {t, lambda_x, lambda_y} (arrays, as the direct solutions'), ``checks`` (see
    :func:`indirect.conditions.path_checks`,
    plus the bisection count against Eq. 29, D(t) and the paper's Eq. 32), and the raw objects."""
    chi0: float
    J: float
    tf: float
    miss: float
    local_min: bool
    conjugate: object
    path: dict
    costates: dict
    checks: dict
    trajectory: object = None
    conjugate_test: object = None
    bisection: object = None

    def __repr__(self):
        c = self.conjugate
        conj = "None" if c is None else f"t={c.time:.6g} at ({c.x:.6g}, {c.y:.6g})"
        return (f"Extremal(J={self.J:.10g}, tf={self.tf:.10g}, chi0={self.chi0:.10g}, miss={self.miss:.3g},\n"
                f"         local_min={self.local_min}, conjugate={conj}, path: {len(self.path['t'])} nodes)")

    def to_json(self):
        c = self.conjugate
        return {"chi0": self.chi0, "J": self.J, "tf": self.tf, "miss": self.miss, "local_min": self.local_min,
                "conjugate": None if c is None else {"time": c.time, "x": c.x, "y": c.y},
                "path": {k: np.asarray(v).tolist() for k, v in self.path.items()},
                "costates": {k: np.asarray(v).tolist() for k, v in self.costates.items()},
                "checks": {k: v for k, v in self.checks.items() if k != "costates"}}  # costates: once, above


@dataclass
class IndirectResult:
    """Result of :func:`solve_indirect`, after scipy's ``OdeResult``: ``success``, ``status``
    (a key of :data:`indirect.search.STATUS_MESSAGES`: 0 extremals found, -1 no bracket found,
    -2 brackets but none reaches the goal; failures negative), ``message``,
    ``extremals`` (sorted by J), ``fan`` (list of {chi0, t, x, y, chi, status, J, tf} and the
    residuals named in :data:`FAN_CONDITIONS`, or []),
    ``search`` (the :class:`~indirect.search.SearchResult`, with the scan), ``shooter`` (which
    integrator ran), ``options`` and ``tolerances`` (:class:`IndirectTolerances`) in effect,
    ``counts`` and ``timings`` (seconds)."""
    success: bool
    status: int
    message: str
    heading_rate: str
    integrator: str
    shooter: str
    extremals: list
    fan: list
    search: object
    options: dict
    tolerances: IndirectTolerances = field(default_factory=IndirectTolerances)
    counts: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)

    def __repr__(self):
        best = (f"best J={self.extremals[0].J:.10g} (chi0={self.extremals[0].chi0:.6g}, "
                f"local_min={self.extremals[0].local_min})" if self.extremals else "none")
        return (f"IndirectResult(success={self.success}, status={self.status}, message={self.message!r},\n"
                f"               extremals={len(self.extremals)}, {best},\n"
                f"               fan={len(self.fan)} paths, shots={self.counts.get('shots_search')}, "
                f"shooter={self.shooter!r}, heading_rate={self.heading_rate!r})")

    def to_json(self):
        """The ``indirect`` section of ``result.json`` (the engine's fields, plus provenance of the run)."""
        return {"heading_rate": self.heading_rate,
                "extremals": [e.to_json() for e in self.extremals],
                "success": self.success, "status": self.status, "message": self.message,
                "integrator": self.integrator, "shooter": self.shooter, "options": self.options,
                "tolerances": self.tolerances.to_dict(),
                "fan": self.fan, "counts": self.counts, "timings": self.timings,
                "brackets": [{"lo": b.lo, "hi": b.hi, "approach": b.approach, "accepted": b.accepted,
                              "reason": b.reason, "chi0": b.chi0, "miss": b.miss, "integrator": b.integrator}
                             for b in self.search.brackets],
                "scan": {"chi0": np.asarray(self.search.scan["chi0"]).tolist(),
                         "miss": [m if math.isfinite(m) else None for m in np.asarray(self.search.scan["miss"]).tolist()],
                         "unresolved_turns": list(self.search.scan.get("unresolved_turns", []))}}


def paper_law_note(case, heading_rate):
    """What the printed Eq. (25) leaves out of this case, as a message suffix ("" if nothing):
    it has no wind terms, and it is written on F alone (the paper's masking is M = F)."""
    if heading_rate != "paper":
        return ""
    missing = (["winds (they move the vehicle)"] if case.has_wind else []) + (
        ["separate masking M (it is in the cost)"] if case.M is not case.F else [])
    if not missing:
        return ""
    return (f"; the printed Eq. (25) has no terms for this case's {' or '.join(missing)}: chi_dot "
            f"ignores them, so these paths are not this case's extremals")


def check_case_options(case, heading_rate):
    """ValueError when ``heading_rate`` cannot solve ``case``: the printed Eq. (25) is the base
    problem's law (V = vmax, L = (1-K) + K F), with no terms for Eq. (16) or a penalty."""
    check_choice(heading_rate, HEADING_RATES, "heading rate")
    if case.formulation.has_bounds:
        raise ValueError(f"the indirect engine takes a bound only as a penalty: this case has hard bounds "
                         f"({' and '.join(n for n in case.formulation.names() if n in ('flight_path_max', 'heading_bounds'))}); "
                         f"solve their exterior penalty at growing weights (Formulation.penalty_form)")
    if heading_rate == "paper" and not case.formulation.is_base:
        raise ValueError(f"heading_rate 'paper' (Eq. 25 as printed) has no terms for this case's "
                         f"{' and '.join(case.formulation.names())}: use 'exact'")


def checked_options(options):
    """:func:`solve_indirect`'s ``options`` completed from :data:`OPTIONS` and checked (ValueError
    naming the option), without solving: the harness checks them before any engine starts. An old
    name of :data:`indirect.options.RENAMED` is taken as its new one, with a warning."""
    options = renamed(options, "solve_indirect")
    check_options(options, OPTIONS, "solve_indirect")
    o = {**OPTIONS, **options}
    check_choice(o["heading_rate"], HEADING_RATES, "heading_rate")
    check_choice(o["integrator"], INTEGRATORS, "integrator")
    check_choice(o["scan_integrator"], INTEGRATORS, "scan integrator")
    return o


def solve_indirect(case, **options):
    """Every extremal of ``case`` from start to goal, tested and checked.

    Options (:data:`OPTIONS`, with their defaults; an unknown name raises ValueError listing them):

    ``heading_rate``: "exact" or "paper" (Eq. 25 as printed). ``integrator``/``steps``: the integrator
    refining and polishing each extremal ("adaptive", or "kutta-merson" with ``steps`` per T_ref).
    ``n_scan``, ``scan_integrator``, ``scan_steps``: the heading scan over (-pi, pi]; on a case with
    the exterior penalty (a running cost only C^1 in the heading, stiff beside its band) the scan
    is "adaptive" unless ``scan_integrator`` is given: the fixed step of :data:`OPTIONS` stepped
    across its fast turns into paths that failed or jumped (two-hills, w = 100: 10 of 31
    headings; 400 steps per T_ref, four times the work, resolved them, as does the adaptive
    integrator at the same cost).
    ``shooter``: "auto" (compiled kernel if available), "kernel" or "reference". ``t_max``:
    time limit (default ``case.tf_max``). ``fan``: also integrate the case's [fan] headings
    to the terrain boundary. ``bisection``: also run Fig. 2's bisection on each bracket and
    report its count beside Eq. (29). ``conjugate``/``paper_delta``: D(t) and Eq. (32).
    ``approaches``: also bracket the 2nd ... k-th closest approaches (see
    :func:`indirect.search.find_extremals`); 1 searches the first approach only.
    ``seed_headings``: chi(0) values (rad) scanned besides the ``n_scan`` (the global referee's,
    :meth:`compare.referee.solve.RefereeResult.seed_headings`). ``miss_tol`` (length units, default
    :data:`indirect.roots.MISS_TOL`): |miss| at which chi(0) hits the goal.
    """
    o = checked_options(options)
    heading_rate, integrator, steps, n_scan = o["heading_rate"], o["integrator"], o["steps"], o["n_scan"]
    scan_integrator, scan_steps, shooter, t_max = o["scan_integrator"], o["scan_steps"], o["shooter"], o["t_max"]
    if "scan_integrator" not in options and "scan_scheme" not in options and case.formulation.has_kink:
        scan_integrator = "adaptive"
    fan, bisection, conjugate, paper_delta = o["fan"], o["bisection"], o["conjugate"], o["paper_delta"]
    approaches, seed_headings = o["approaches"], o["seed_headings"]
    tolerances = IndirectTolerances(miss_tol=float(o["miss_tol"]))
    timings = {}
    t0 = time.perf_counter()
    sh, sh_name, note = make_shooter(case, heading_rate, shooter)
    timings["build"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    sr = search.find_extremals(sh, n_scan=n_scan, scan_integrator=scan_integrator, scan_steps=scan_steps,
                               integrator=integrator, steps=steps, t_max=t_max, miss_tol=tolerances.miss_tol,
                               approaches=approaches, extra_headings=seed_headings)
    timings["search"] = time.perf_counter() - t0
    extremals = []
    t_conj = t_bis = 0.0
    t1 = time.perf_counter()
    compute_conditions([hit.trajectory for hit in sr.extremals])
    t_checks = time.perf_counter() - t1
    for hit in sr.extremals:
        tr = hit.trajectory
        t1 = time.perf_counter()
        checks = dict(tr.conditions())
        checks["miss_converged"] = hit.miss_converged  # |miss| < miss_tol
        checks["approach"] = hit.approach  # which closest approach reaches the goal (0: the first)
        t_checks += time.perf_counter() - t1
        bis = None
        if bisection:
            t1 = time.perf_counter()
            br = hit.bracket
            # Fig. 2's bisection on the hit's bracket, with the integrator whose sign change it is
            # (the paper's, i.e. the scan integrator, unless a local rescan of the refinement integrator
            # found it)
            bis = roots.bisect(sh, br.lo, br.hi, integrator=br.integrator, steps=br.steps,
                               miss_tol=tolerances.miss_tol, t_max=t_max, approach=hit.approach)
            t_bis += time.perf_counter() - t1
            checks["bisection"] = {"success": bis.success, "iterations": bis.iterations,
                                   "eq29_iterations": bis.eq29_iterations,
                                   "e_first": bis.errors[0] if bis.errors else None,
                                   "e_last": bis.errors[-1] if bis.errors else None,
                                   "bracket": [br.lo, br.hi], "integrator": br.integrator, "message": bis.message}
        ct = None
        local_min, conj = None, None
        if conjugate:
            t1 = time.perf_counter()
            ct = cj.conjugate_test(sh, tr.chi0, hit.tf, integrator=integrator, steps=steps)
            local_min = ct.local_min if ct.success else None
            conj = ct.first
            checks["D"] = {"t": ct.t.tolist(), "D": ct.D.tolist()}
            checks["conjugate_message"] = ct.message
            if paper_delta:
                pdl = cj.paper_delta(sh, tr.chi0, hit.tf, EQ32_EPS, steps=EQ32_STEPS)
                checks["eq32"] = {"mode": "heading", "eps": EQ32_EPS, "zeros": pdl.zeros,
                                  "note": "Delta = O(eps^3): zeros of det[r_chi0, r_chi0chi0], not of D"}
            t_conj += time.perf_counter() - t1
        path = {"t": tr.t.copy(), "x": tr.x.copy(), "y": tr.y.copy(), "chi": tr.chi.copy()}
        extremals.append(Extremal(search.wrap_heading(hit.chi0), hit.J, hit.tf, hit.miss, local_min, conj, path,
                                  {k: np.asarray(v, float) for k, v in checks["costates"].items()},
                                  checks, tr, ct, bis))
    timings.update(checks=t_checks, bisection=t_bis, conjugate=t_conj)
    fan_out = []
    if fan and case.fan_headings:
        t1 = time.perf_counter()
        chis = search.scan_headings(case.fan_headings)
        paths = sh.fan(chis, integrator=scan_integrator, steps=scan_steps, stop_at_closest=False, t_max=t_max)
        compute_conditions([tr for tr in paths if tr.t.size > 1])  # a failed start has no path to check
        for tr in paths:
            c = tr.conditions() if tr.t.size > 1 else None
            fan_out.append({"chi0": tr.chi0, "t": tr.t.tolist(), "x": tr.x.tolist(), "y": tr.y.tolist(),
                            "chi": tr.chi.tolist(), "status": tr.status, "J": tr.J_final, "tf": tr.tf,
                            **({k: c[k] for k in FAN_CONDITIONS} if c else {})})
        timings["fan"] = time.perf_counter() - t1
    msg = sr.message + (f"; {note}" if note else "") + paper_law_note(case, heading_rate)
    options = {"integrator": integrator, "steps": steps, "n_scan": n_scan, "scan_integrator": scan_integrator,
               "scan_steps": scan_steps, "t_max": case.tf_max if t_max is None else t_max,
               "approaches": approaches, "seed_headings": [float(c) for c in seed_headings]}
    counts = {"brackets": len(sr.brackets), "extremals": len(extremals), "shots_search": sr.nshots,
              "scan_headings": n_scan}
    return IndirectResult(sr.success, sr.status, msg, heading_rate, integrator, sh_name, extremals, fan_out,
                          sr, options, tolerances, counts, timings)
