"""The indirect engine on a bounded case: the exterior penalty at growing weights, each extremal
followed from weight to weight (:func:`solve_continuation` -> :class:`ContinuationResult`).

The paper proposes "quadratic penalties in the integrand of Eq. (17)" for flight-path
constraints. The bound |gamma| <= gamma_max (gamma the flight-path angle of Eq. 14) is replaced
by w max(0, |gamma| - gamma_max)^2 (:meth:`ocp.variants.Formulation.penalty_form`), which
:func:`indirect.engine.solve_indirect` solves with the costates of Eqs. (23)-(24) gaining L_chi.
Its minimum J(w) rises toward the bounded J_con from below (a path keeping the bound pays no
penalty) and the path's largest violation falls as 1/w. At each weight every extremal to the goal
is found, its scan seeded with the previous weight's chi(0) (``seed_headings``), and matched to
the family it continues (chi(0) within :data:`FOLLOW_CHI0`, path within :data:`FOLLOW_PATH`);
a family with no successor is lost, an extremal with no predecessor starts a new one. The
sequence stops when the extrapolation of the best family's J(w) (the cheapest without a
conjugate point at the largest weight) meets ``tol``: the rule is the ``extrapolate`` callable the
caller passes (the harness's Richardson, :func:`compare.judging.extrapolation.richardson`; this
package does not import the harness), or the weights run out (status :data:`UNRESOLVED`).

The heading bounds chi in [lo, hi] have no penalty form here: a case with them is
:data:`NOT_COMPARABLE`, solved at no weight. Units: the case's; angles in rad; weights in cost
units per time unit per rad^2.
"""
import math
import time
from dataclasses import asdict, dataclass, field, replace

import casadi as ca
import numpy as np

from ocp import model
from ocp.curves import curve_distance, path_curve
from ocp.options import check_options

from .engine import checked_options as checked_indirect_options
from .engine import solve_indirect
from .search import wrap_heading

DEFAULT_WEIGHTS = (10.0, 100.0, 1e3, 1e4, 1e5)  # a decade apart: Richardson's ratio 10 keeps the
#   table's gain on the values' error near 1 (1.2 over four weights). Not beyond 1e5: at 1e6 the
#   penalty's band is so stiff that the shots miss their 1e-10 target on some families (two-hills
#   K = 0: two of four lost) and J(1e6) leaves the 1/w sequence by 5e-10 relative (K = 0.99)
DEFAULT_TOL = 1e-7  # relative error bar of the extrapolated J_con at which the sequence stops: a tenth
#   of the judge's J_rel (1e-6), so that the bar takes at most a tenth of the verdict's tolerance
FOLLOW_PATH = 2e-2  # path distance / extent diagonal within which an extremal continues a family: the
#   judge's match_path (distinct extremals to one goal lie far further apart); measured on two-hills
#   the best extremal moves 2e-3 of the diagonal from w = 10 to 100, 1e-4 a decade later
FOLLOW_CHI0 = 0.1  # rad: |chi(0) change| within which it may; measured 3e-3 rad from w = 10 to 100 on
#   two-hills, 4e-4 from 100 to 1000: 0.1 allows thirty times the largest step
J_NOISE_REL = 1e-10  # relative error of one J(w) the extrapolation carries: the engine meets closed
#   forms to 1e-12 (README); the kink's pieces and the goal tolerance (|miss| < 1e-10) allow 100x that
EDGE_TOL = 1e-12  # rad: |gamma| - gamma_max within this is on the band's edge (the adaptive integrator
#   ends its steps there: measured 1e-14 at those nodes), neither inside nor beyond
SEED_OFFSETS = (-1e-2, -3e-3, 3e-3, 1e-2)  # rad: headings either side of each family's chi(0) join the next
#   weight's scan, so that the moved root is bracketed (measured steps of chi(0): 3e-3 rad a decade
#   at most on two-hills; the scan's own headings are 1 degree, 1.7e-2 rad, apart)
RETRY_OFFSETS = (-1e-3, 1e-3)  # rad: a family without a successor is sought once more with these about
#   its chi(0) among the seeds: at w >= 1e4 the shots' miss nears its noise floor and whether the search
#   accepts a bracket depends on where the scan puts its ends (two-hills K = 0, w = 1e4: the extremal
#   at J = 1.29917 found or not as the seeds move by 1e-10 rad; a bracket 2e-3 wide around it holds)
FLIGHT_PATH_SAMPLES = 201  # times a member's gamma(t) is kept at (for the figures: 1/200 of tf apart,
#   finer than a figure's line can show; 201 x 8 bytes a member)
MIN_WEIGHTS = 3  # the extrapolation's order check needs three values
# What the continuation runs at every weight unless the caller says otherwise: neither the fan nor
# Fig. 2's bisection count nor Eq. (32) bears on the continuation
QUIET = {"fan": False, "bisection": False, "paper_delta": False}
OPTIONS = {"weights": DEFAULT_WEIGHTS, "tol": DEFAULT_TOL, "max_weights": None}  # its own options

RESOLVED, NO_EXTREMAL, LOST_ALL, UNRESOLVED, NOT_COMPARABLE = 0, -1, -2, -3, -4
STATUS_MESSAGES = {
    RESOLVED: "the extrapolation of the best family's J(w) met its tolerance",
    NO_EXTREMAL: "the first weight has no extremal to the goal",
    LOST_ALL: "every extremal was lost between two weights",
    UNRESOLVED: "the weights ran out before the extrapolation met its tolerance",
    NOT_COMPARABLE: "not comparable: the case has heading bounds, which have no penalty form in the indirect engine",
}


@dataclass
class Member:
    """One family's extremal at one weight: ``J`` (Eq. 17 with the penalty), ``tf``, ``chi0``
    (rad), ``local_min`` (no conjugate point), ``max_violation`` (rad: max over the path of
    |gamma| - gamma_max, negative when it keeps the bound), ``arcs`` (where |gamma| > gamma_max:
    dicts {side: +1 or -1, t_start, t_end}), ``moved`` (path distance / diagonal from the family's
    previous member; None for the first), ``extremal`` (its index in that weight's result) and
    ``flight_path`` {t, gamma}: gamma (rad, signed) at :data:`FLIGHT_PATH_SAMPLES` times evenly
    spaced over [0, tf], interpolated between the path's nodes (for the figures)."""
    weight: float
    J: float
    tf: float
    chi0: float
    local_min: bool | None
    max_violation: float
    arcs: list
    moved: float | None
    extremal: int
    flight_path: dict = field(default=None, repr=False)  # {t, gamma}: gamma (rad) along the path, for figures


@dataclass
class Family:
    """An extremal followed over consecutive weights: ``members`` in weight order, ``born`` (the
    first weight), ``lost`` (the weight at which it had no successor, None if it reached the
    last), ``extrapolation`` (of its J(w), when it spans enough weights and a rule was given)."""
    index: int
    members: list = field(default_factory=list)
    born: float = 0.0
    lost: float | None = None
    extrapolation: object = None
    path: dict = field(default=None, repr=False)  # the newest member's path {t, x, y, chi}, to follow it further

    @property
    def last(self):
        return self.members[-1]

    def to_json(self):
        ex = self.extrapolation
        return {"index": self.index, "born": self.born, "lost": self.lost,
                "members": [asdict(m) for m in self.members],
                "extrapolation": None if ex is None else ex.to_json()}


@dataclass
class WeightSolve:
    """One weight's solve: its status and message (:func:`solve_indirect`'s), the extremals found,
    the families continued, started and lost there, its seconds, and the families without a
    successor at the first try, for which the weight was solved again (:data:`RETRY_OFFSETS`)."""
    weight: float
    status: int
    message: str
    extremals: int
    continued: list
    started: list
    lost: list
    seconds: float
    retried: list = field(default_factory=list)


@dataclass
class ContinuationResult:
    """Result of :func:`solve_continuation`: ``success``, ``status`` (a key of
    :data:`STATUS_MESSAGES`: 0 resolved, negative otherwise), ``message``, ``flight_path_max``
    (rad), ``weights`` (solved, in order), ``steps`` (a :class:`WeightSolve` each), ``families``
    (:class:`Family`), ``best_family`` (index or None), ``extrapolation`` (the best family's, or
    None), ``final`` (the :class:`~indirect.engine.IndirectResult` at the largest weight solved),
    ``tol`` (relative), ``options`` and ``timings`` (seconds)."""
    success: bool
    status: int
    message: str
    flight_path_max: float | None
    weights: list
    steps: list
    families: list
    best_family: int | None
    extrapolation: object
    final: object
    tol: float
    options: dict
    timings: dict
    final_case: object = field(default=None, repr=False)  # the case at the largest weight (its penalty form)

    def __repr__(self):
        ex = self.extrapolation
        head = "no extrapolation" if ex is None else repr(ex)
        return (f"ContinuationResult(success={self.success}, status={self.status}, message={self.message!r},\n"
                f"                   weights={[f'{w:g}' for w in self.weights]}, families={len(self.families)}, "
                f"best_family={self.best_family}, {head})")

    def to_json(self):
        """The indirect engine's section of ``result.json`` for a bounded case: the largest
        weight's own section (its extremals, each with its ``family`` and ``penalty`` {t, excess,
        multiplier}), the continuation's outcome over it, and ``continuation``."""
        out = self.final.to_json() if self.final is not None else {"extremals": []}
        if self.final is not None:
            fam_of = {m.extremal: f.index for f in self.families for m in f.members[-1:]
                      if m.weight == self.weights[-1]}
            w = self.weights[-1]
            for i, (e, raw) in enumerate(zip(out["extremals"], self.final.extremals)):
                e["family"] = fam_of.get(i)
                e["penalty"] = penalty_series(self.final_case, raw.path, w)
        ex = self.extrapolation
        out.update(kind="continuation", success=self.success, status=self.status, message=self.message,
                   continuation={"flight_path_max": self.flight_path_max, "weights": list(self.weights), "tol": self.tol,
                                 "best_family": self.best_family, "families": [f.to_json() for f in self.families],
                                 "steps": [asdict(s) for s in self.steps],
                                 "extrapolation": None if ex is None else ex.to_json(),
                                 "options": self.options, "timings": self.timings,
                                 "tolerances": {"tol": self.tol, "follow_path": FOLLOW_PATH, "follow_chi0": FOLLOW_CHI0,
                                                "J_noise_rel": J_NOISE_REL, "edge_tol": EDGE_TOL}})
        return out


def excess(case, path, gamma_max):
    """(|gamma| - gamma_max, sign of gamma) at a path's nodes: gamma of Eq. (14) from the terrain's
    gradient (:func:`ocp.model.sin_flight_path`, the still-air velocity's flight-path angle)."""
    jet = case.F.jet(np.asarray(path["x"], float), np.asarray(path["y"], float))
    s, _ = model.sin_flight_path(ca.DM(jet[:, 1]), ca.DM(jet[:, 2]), ca.DM(np.asarray(path["chi"], float)))
    s = np.asarray(s, float).ravel()
    return np.arcsin(np.minimum(np.abs(s), 1.0)) - gamma_max, np.sign(s)


def exceedance_arcs(t, e, side):
    """The time intervals where ``e`` (|gamma| - gamma_max at the nodes ``t``) > :data:`EDGE_TOL`:
    dicts {side, t_start, t_end}, each end where e crosses 0 between two nodes (linear; the
    adaptive integrator puts a node on the edge itself, where e ~ 1e-14), a path's end otherwise."""
    t, e = np.asarray(t, float), np.asarray(e, float)
    out_ = e > EDGE_TOL
    arcs, k, n = [], 0, t.size
    while k < n:
        if not out_[k]:
            k += 1
            continue
        j = k
        while j + 1 < n and out_[j + 1]:
            j += 1

        def cross(a, b):  # where e crosses 0 between nodes a and b
            return float(t[a] + (t[b] - t[a]) * e[a] / (e[a] - e[b])) if e[a] != e[b] else float(t[a])
        t0 = cross(k - 1, k) if k > 0 else float(t[0])
        t1 = cross(j, j + 1) if j + 1 < n else float(t[-1])
        arcs.append({"side": int(side[int(np.argmax(np.where(out_[k:j + 1], e[k:j + 1], -np.inf))) + k]),
                     "t_start": t0, "t_end": t1})
        k = j + 1
    return arcs


def penalty_series(case, path, weight):
    """{t, excess, multiplier} along a penalty solution: |gamma| - gamma_max and the penalty's
    multiplier density per unit gamma, d/d|gamma| of w max(0, |gamma| - gamma_max)^2 =
    2 w max(0, |gamma| - gamma_max), what a hard bound's multiplier is the limit of."""
    gmax = case.formulation.excess_max
    e, _ = excess(case, path, gmax)
    return {"t": np.asarray(path["t"], float).tolist(), "excess": e.tolist(),
            "multiplier": (2.0 * weight * np.maximum(e, 0.0)).tolist()}


def checked_options(options):
    """``options`` of :func:`solve_continuation`: its own (:data:`OPTIONS`) checked, the rest by
    :func:`indirect.engine.checked_options`; returns (own, the indirect engine's). ValueError
    naming the option."""
    own = {k: v for k, v in options.items() if k in OPTIONS}
    rest = {k: v for k, v in options.items() if k not in OPTIONS}
    check_options(rest, [*OPTIONS, *checked_indirect_options({})], "solve_continuation")
    checked_indirect_options(rest)
    o = {**OPTIONS, **own}
    w = o["weights"]
    if isinstance(w, (str, bytes)) or not hasattr(w, "__len__") or len(w) < 1:
        raise ValueError(f"solve_continuation: weights must be a list of numbers, got {w!r}")
    w = [float(x) for x in w]
    if not all(x > 0 and math.isfinite(x) for x in w) or any(b <= a for a, b in zip(w, w[1:])):
        raise ValueError(f"solve_continuation: weights must be positive, finite and increasing, got {w}")
    if not (isinstance(o["tol"], (int, float)) and o["tol"] > 0):
        raise ValueError(f"solve_continuation: tol must be a number > 0, got {o['tol']!r}")
    m = o["max_weights"]
    if m is not None and (isinstance(m, bool) or not isinstance(m, int) or m < 1):
        raise ValueError(f"solve_continuation: max_weights must be an int >= 1, got {m!r}")
    o["weights"] = w[:m] if m is not None else w
    return o, rest


def _match(families, alive, members, curves, diag):
    """Which of this weight's ``members`` (:class:`Member`, with ``curves`` their paths resampled)
    continue which ``alive`` families: chi(0) within :data:`FOLLOW_CHI0` and path within
    :data:`FOLLOW_PATH`, one to one, nearest first. Returns ({member: (family, path distance /
    diagonal)}, the families without a successor)."""
    cands = []
    for fi in alive:
        last, prev = families[fi].last, path_curve(families[fi].path)
        for i, m in enumerate(members):
            if abs(wrap_heading(m.chi0 - last.chi0)) <= FOLLOW_CHI0:
                d = curve_distance(prev, curves[i]) / diag
                if d <= FOLLOW_PATH:
                    cands.append((d, fi, i))
    taken_f, taken_m = set(), {}
    for d, fi, i in sorted(cands):
        if fi not in taken_f and i not in taken_m:
            taken_f.add(fi)
            taken_m[i] = (fi, d)
    return taken_m, [fi for fi in alive if fi not in taken_f]


def _apply(families, members, taken, lost, weight):
    """Append each member to the family it continues (setting its ``moved``) or to a new one, mark
    the ``lost`` families; returns (continued, started)."""
    started = []
    for i, m in enumerate(members):
        if i in taken:
            fi, m.moved = taken[i]
        else:
            fi = len(families)
            families.append(Family(fi, born=weight))
            started.append(fi)
        families[fi].members.append(m)
    for fi in lost:
        families[fi].lost = weight
    return sorted(fi for fi, _ in taken.values()), started


def _members(cw, r, weight, gamma_max):
    """(the :class:`Member` of each extremal of ``r``, their paths resampled for matching)."""
    members = []
    for i, e in enumerate(r.extremals):
        exc, side = excess(cw, e.path, gamma_max)
        t = np.asarray(e.path["t"], float)
        ts = np.linspace(t[0], t[-1], FLIGHT_PATH_SAMPLES)
        members.append(Member(weight, float(e.J), float(e.tf), float(e.chi0), e.local_min, float(np.max(exc)),
                              exceedance_arcs(e.path["t"], exc, side), None, i,
                              {"t": ts.tolist(), "gamma": np.interp(ts, t, side * (exc + gamma_max)).tolist()}))
    return members, [path_curve(e.path) for e in r.extremals]


def _best(families, weight):
    """The family whose member at ``weight`` is the cheapest without a conjugate point (None)."""
    here = [f for f in families if f.last.weight == weight and f.last.local_min]
    return min(here, key=lambda f: f.last.J).index if here else None


def solve_continuation(case, weights=DEFAULT_WEIGHTS, tol=DEFAULT_TOL, max_weights=None, extrapolate=None,
                       **indirect_options):
    """The bounded ``case`` (``[constraints] flight_path_max``) solved by the exterior penalty at
    ``weights`` in turn (increasing; at most ``max_weights`` of them), each by
    :func:`solve_indirect` with ``indirect_options`` (:data:`QUIET` unless given), every extremal
    followed from weight to weight (see the module docstring).

    ``extrapolate(weights, values, noise=...)``: the stop rule, returning an object with
    ``resolved``, ``estimate``, ``error`` (absolute), ``reason`` and ``to_json()``, applied to
    the best family's J(w) after each weight from the third (noise: :data:`J_NOISE_REL` |J|); the
    sequence stops when it is resolved with ``error <= tol |estimate|``. None: every weight is
    solved, nothing extrapolated.

    A case with heading bounds is :data:`NOT_COMPARABLE` (no weight solved); one without a
    flight-path bound is a ValueError (nothing to continue), as is an unknown option."""
    own, rest = checked_options({"weights": weights, "tol": tol, "max_weights": max_weights, **indirect_options})
    form = case.formulation
    if form.flight_path_max is None:
        raise ValueError("solve_continuation: the case has no flight-path bound ([constraints] flight_path_max) "
                         "to replace by a penalty")
    opts = {**QUIET, **rest}
    record = {"weights": own["weights"], "tol": own["tol"], "max_weights": max_weights, "indirect": dict(opts)}
    record["indirect"]["seed_headings"] = [float(c) for c in record["indirect"].get("seed_headings", ())]

    def result(status, weights_done, steps, families, best, ex, final, final_case, timings, detail=""):
        msg = STATUS_MESSAGES[status] + (f": {detail}" if detail else "")
        return ContinuationResult(status == RESOLVED, status, msg, form.flight_path_max, weights_done, steps,
                                  families, best, ex, final, own["tol"], record, timings, final_case)
    if form.heading_bounds is not None:
        lo, hi = form.heading_bounds
        return result(NOT_COMPARABLE, [], [], [], None, None, None, None, {},
                      f"chi in [{lo:g}, {hi:g}] rad; the direct engine's answer has no indirect counterpart")
    diag = case.diagonal
    families, steps, done, timings = [], [], [], {}
    final = final_case = None
    best = ex = None
    user_seeds = tuple(opts.pop("seed_headings", ()))
    t_all = time.perf_counter()
    for weight in own["weights"]:
        t0 = time.perf_counter()
        alive = [f.index for f in families if f.lost is None]
        seeds = user_seeds + tuple(families[fi].last.chi0 + d for fi in alive for d in SEED_OFFSETS)
        cw = replace(case, formulation=form.penalty_form(weight))
        r = solve_indirect(cw, seed_headings=seeds, **opts)
        if not r.success:
            steps.append(WeightSolve(weight, r.status, r.message, 0, [], [], alive, time.perf_counter() - t0, []))
            for fi in alive:
                families[fi].lost = weight
            status = NO_EXTREMAL if not done else LOST_ALL
            timings["total"] = time.perf_counter() - t_all
            return result(status, done, steps, families, best, ex, final, final_case, timings, f"at w = {weight:g}: {r.message}")
        members, curves = _members(cw, r, weight, form.flight_path_max)
        taken, lost = _match(families, alive, members, curves, diag)
        retried = list(lost)
        if lost:  # once more, the lost families' chi(0) closely seeded: the search near the miss's noise floor
            retry = solve_indirect(cw, seed_headings=seeds + tuple(families[fi].last.chi0 + d for fi in lost
                                                                   for d in RETRY_OFFSETS), **opts)
            if retry.success:
                m2, c2 = _members(cw, retry, weight, form.flight_path_max)
                t2, l2 = _match(families, alive, m2, c2, diag)
                if len(l2) < len(lost):
                    r, members, taken, lost = retry, m2, t2, l2
        continued, started = _apply(families, members, taken, lost, weight)
        for f in families:  # each family keeps its newest path, to follow it further
            if f.last.weight == weight:
                f.path = r.extremals[f.last.extremal].path
        done.append(weight)
        final, final_case = r, cw
        steps.append(WeightSolve(weight, r.status, r.message, len(r.extremals), continued, started, lost,
                                 time.perf_counter() - t0, retried))
        best = _best(families, weight)
        if extrapolate is None or best is None:
            continue
        fam = families[best]
        if len(fam.members) >= MIN_WEIGHTS:
            Js = [m.J for m in fam.members]
            ex = fam.extrapolation = extrapolate([m.weight for m in fam.members], Js, noise=J_NOISE_REL * abs(Js[-1]))
            if ex.resolved and ex.error <= own["tol"] * abs(ex.estimate):
                break
    timings["total"] = time.perf_counter() - t_all
    for f in families:  # every family's own extrapolation, the best's already made
        if extrapolate is not None and f.extrapolation is None and f.lost is None and len(f.members) >= MIN_WEIGHTS:
            f.extrapolation = extrapolate([m.weight for m in f.members], [m.J for m in f.members],
                                          noise=J_NOISE_REL * abs(f.last.J))
    if extrapolate is None:
        status, detail = RESOLVED, "no extrapolation asked: every weight solved"
    elif best is None:
        status, detail = UNRESOLVED, f"no extremal without a conjugate point at w = {done[-1]:g}"
    elif ex is None:
        status, detail = UNRESOLVED, (f"the best family spans {len(families[best].members)} weight(s), the "
                                      f"extrapolation needs {MIN_WEIGHTS}")
    elif not ex.resolved:
        status, detail = UNRESOLVED, ex.reason
    elif ex.error > own["tol"] * abs(ex.estimate):
        status, detail = UNRESOLVED, (f"its error bar {ex.relative_error:.3g} (relative) exceeds tol = {own['tol']:.3g} "
                                      f"at w = {done[-1]:g}")
    else:
        status, detail = RESOLVED, f"J_con = {ex.estimate:.12g} +- {ex.error:.3g} after w = {done[-1]:g}"
    return result(status, done, steps, families, best, ex, final, final_case, timings, detail)
