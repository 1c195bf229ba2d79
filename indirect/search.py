"""The one-dimensional search on chi(0): bisection as in the paper's Fig. 2, a bracketed Brent
refinement, and the scan for every extremal to the goal.

The boundary-condition error is the signed miss at the first closest approach to the goal
(:mod:`indirect.trajectory`): the component of (goal - r) across the path, in length units,
positive with the goal on the left of the direction of travel; it replaces the paper's
crossrange error e_y = y(t_f) - y_f of Eq. (29). Increasing chi(0) swings the path clockwise
(a positive chi turns toward -y, Eq. 12) and so lowers the miss.

Every function here returns a result object; "no bracket", "not continuous", "did not converge"
are statuses with messages, never exceptions.
"""
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from ocp import paper

MISS_TOL = 1e-10  # length units: |miss| below which chi(0) hits the goal (the target)
GOAL_TOL = 1e-8  # length units: closest-approach point within this of the goal, else not a hit
CHI_XTOL = 1e-15  # rad: Brent's bracket-width tolerance (below it the miss is rounding noise)
BISECTION_MAX_ITER = 200  # Fig. 2's loop is bounded; 2 pi / 2^60 is already below rounding
BRENT_MAX_ITER = 200
DEFAULT_SCAN = 360  # headings in the scan over (-pi, pi]: a 1-degree grid
# A sign change whose adaptive refinement ends with |miss| above this (length units) is a jump
# of the first closest approach or of the domain, not a crossing of the goal.
JUMP_MISS = 1e-6
# rad: half-widths tried, in turn, for the refinement scheme's bracket about the scan scheme's
# root (the fixed-step root is within ~1e-8 rad of the adaptive one at 100 steps per T_ref)
_CONFIRM_STEPS = (1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2)


class _NoApproach(Exception):
    """Internal: a heading inside a bracket has no closest approach (miss undefined)."""


def miss_function(shooter, scheme, steps, t_max=None):
    """chi0 -> (miss, Trajectory) at the first closest approach; NaN miss if there is none."""
    def f(chi0):
        tr = shooter.shoot(float(chi0), scheme=scheme, steps=steps, stop_at_closest=True, t_max=t_max)
        a = tr.first_approach
        return (a.miss if a is not None else math.nan), tr
    return f


@dataclass
class BisectionResult:
    """Bisection on chi(0) (Fig. 2). ``errors`` are the |miss| at each iteration's midpoint;
    ``eq29_iterations`` is N = ln(e_1 / e_N) / ln 2 of Eq. (29) from the first and last of them,
    beside the measured ``iterations``."""
    success: bool
    message: str
    chi0: float
    miss: float
    iterations: int
    errors: list
    eq29_iterations: float
    nshots: int


def bisect(shooter, lo, hi, scheme="adaptive", steps=100, miss_tol=MISS_TOL,
           max_iter=BISECTION_MAX_ITER, t_max=None):
    """The method of bisections on chi(0) in [lo, hi] (rad), as in the paper's Fig. 2: halve the
    bracket keeping the sign change of the miss until |miss| < ``miss_tol`` (length units)."""
    f = miss_function(shooter, scheme, steps, t_max)
    fa, fb = f(lo)[0], f(hi)[0]
    nshots = 2
    if not (np.isfinite(fa) and np.isfinite(fb)) or fa * fb > 0:
        return BisectionResult(False, f"no sign change on [{lo:.17g}, {hi:.17g}] (miss {fa:.3g}, {fb:.3g})",
                               math.nan, math.nan, 0, [], math.nan, nshots)
    errors = []
    mid, fm = lo, fa
    for it in range(1, max_iter + 1):
        mid = 0.5 * (lo + hi)
        fm = f(mid)[0]
        nshots += 1
        if not np.isfinite(fm):
            return BisectionResult(False, f"no closest approach at chi0 = {mid:.17g} inside the bracket",
                                   mid, fm, it, errors, math.nan, nshots)
        errors.append(abs(fm))
        if abs(fm) < miss_tol:
            n29 = paper.bisection_iterations(errors[0], errors[-1]) if errors[-1] > 0 else math.inf  # Eq. (29)
            return BisectionResult(True, "converged", mid, fm, it, errors, n29, nshots)
        if (fm < 0) == (fa < 0):
            lo, fa = mid, fm
        else:
            hi = mid
        if hi - lo < CHI_XTOL:
            break
    n29 = paper.bisection_iterations(errors[0], errors[-1]) if errors and errors[-1] > 0 else math.nan
    return BisectionResult(False, f"bracket collapsed with |miss| = {abs(fm):.3g} >= {miss_tol:g}",
                           mid, fm, len(errors), errors, n29, nshots)


@dataclass
class BrentResult:
    """Brent's method on chi(0) (scipy.optimize.brentq) in a bracket."""
    success: bool
    message: str
    chi0: float
    miss: float
    nshots: int
    trajectory: object = None


def brent(shooter, lo, hi, scheme="adaptive", steps=100, miss_tol=MISS_TOL, t_max=None):
    """Brent's method on the miss in [lo, hi] (rad) to |miss| < ``miss_tol`` (length units)."""
    f = miss_function(shooter, scheme, steps, t_max)
    count = [0]
    last = {}

    def g(c):
        count[0] += 1
        m, tr = f(c)
        if not np.isfinite(m):
            raise _NoApproach(c)
        last[c] = tr
        return m
    try:
        ga, gb = g(lo), g(hi)
        if ga * gb > 0:
            return BrentResult(False, f"no sign change on [{lo:.17g}, {hi:.17g}]", math.nan, math.nan, count[0])
        root = lo if ga == 0 else hi if gb == 0 else brentq(
            g, lo, hi, xtol=CHI_XTOL, rtol=4 * np.finfo(float).eps, maxiter=BRENT_MAX_ITER)
    except _NoApproach as exc:
        return BrentResult(False, f"no closest approach at chi0 = {exc.args[0]:.17g} inside the bracket",
                           math.nan, math.nan, count[0])
    except RuntimeError as exc:  # brentq's non-convergence
        return BrentResult(False, f"Brent did not converge: {exc}", math.nan, math.nan, count[0])
    tr = last.get(root) or f(root)[1]
    m = tr.first_approach.miss
    ok = abs(m) < miss_tol
    msg = "converged" if ok else f"|miss| = {abs(m):.3g} at the end of the bracket (a jump, not a crossing)"
    return BrentResult(ok, msg, float(root), float(m), count[0], tr)


# ---------------------------------------------------------------------------- every extremal
@dataclass
class Bracket:
    """A sign change of the scanned miss between headings ``lo`` and ``hi`` (rad, hi > lo; the
    wrap-around bracket has hi > pi) and what became of it."""
    lo: float
    hi: float
    miss_lo: float
    miss_hi: float
    accepted: bool = False
    reason: str = ""
    chi0: float = math.nan
    miss: float = math.nan
    nshots: int = 0


@dataclass
class SearchResult:
    """All extremals from ``start`` to ``goal`` found by the scan.

    ``extremals``: list of :class:`Hit`, sorted by J ascending. ``brackets``: every sign change
    with its fate. ``scan``: the scanned headings and the ``misses`` dict of the shooter.
    ``status``: 0 found at least one, 1 no bracket found, 2 brackets found but none reached
    the goal."""
    success: bool
    status: int
    message: str
    extremals: list
    brackets: list
    scan: dict = field(default_factory=dict)
    nshots: int = 0


@dataclass
class Hit:
    """One extremal to the goal: chi(0) (rad), miss (length), J (Eq. 17) and tf at the goal,
    and the adaptive Trajectory ending at the goal."""
    chi0: float
    miss: float
    J: float
    tf: float
    trajectory: object
    bracket: Bracket


def scan_headings(n):
    """n headings evenly over (-pi, pi]: -pi + 2 pi k / n, k = 1..n."""
    return -math.pi + 2 * math.pi * np.arange(1, n + 1) / n


def find_sign_changes(chis, miss):
    """Brackets [chis[i], chis[i+1]] (cyclically) over which the finite miss changes sign."""
    out = []
    n = len(chis)
    for i in range(n):
        j = (i + 1) % n
        a, b = miss[i], miss[j]
        if not (np.isfinite(a) and np.isfinite(b)):
            continue
        if a == 0 or (a < 0) != (b < 0):
            hi = chis[j] if j > i else chis[j] + 2 * math.pi
            out.append(Bracket(float(chis[i]), float(hi), float(a), float(b)))
    return out


def _wrap(chi):
    """Heading in (-pi, pi]."""
    w = math.remainder(chi, 2 * math.pi)
    return math.pi if w == -math.pi else w


def find_extremals(shooter, n_scan=DEFAULT_SCAN, scan_scheme="kutta-merson", scan_steps=100,
                   scheme="adaptive", steps=100, t_max=None, miss_tol=MISS_TOL):
    """Every extremal from the case's start to its goal reached within ``t_max``.

    1. Scan ``n_scan`` headings over (-pi, pi] with the batched ``misses`` (``scan_scheme``).
    2. Bracket every sign change of the first-closest-approach miss between finite neighbours.
    3. Refine each by Brent on the scan scheme. A sign change at which the first approach jumps
       branch (or the path starts leaving the domain) ends there with |miss| > :data:`JUMP_MISS`
       and is rejected as "not a crossing", with the jump size.
    4. Bracket the root tightly for ``scheme`` (normally adaptive) and polish by Brent to
       |miss| < ``miss_tol``; keep it only if the closest approach lies within
       :data:`GOAL_TOL` of the goal.
    Returns a :class:`SearchResult` (extremals sorted by J).
    """
    chis = scan_headings(n_scan)
    scan = shooter.misses(chis, scheme=scan_scheme, steps=scan_steps)
    brackets = find_sign_changes(chis, scan["miss"])
    total = len(chis)
    hits = []
    if not brackets:
        n_fin = int(np.isfinite(scan["miss"]).sum())
        return SearchResult(False, 1, f"no bracket found: the miss never changes sign over {n_scan} headings "
                                      f"({n_fin} reach a closest approach)", [], [],
                            {"chi0": chis, **scan}, total)
    f = miss_function(shooter, scheme, steps, t_max)
    for br in brackets:
        # refine on the (cheap) scan scheme first: a jump ends with a finite |miss| there
        r = brent(shooter, br.lo, br.hi, scheme=scan_scheme, steps=scan_steps, miss_tol=math.inf, t_max=t_max)
        br.nshots += r.nshots
        if not r.success or abs(r.miss) > JUMP_MISS:
            br.chi0, br.miss = r.chi0, r.miss
            br.reason = (f"not a crossing: the miss jumps by {abs(r.miss):.3g} at chi0 = {r.chi0:.12g} "
                         f"({scan_scheme})" if r.success else r.message)
            total += br.nshots
            continue
        # a tight bracket for the refinement scheme around the scan scheme's root
        found = False
        for d in _CONFIRM_STEPS:
            lo, hi = max(br.lo, r.chi0 - d), min(br.hi, r.chi0 + d)
            a, b = f(lo)[0], f(hi)[0]
            br.nshots += 2
            if np.isfinite(a) and np.isfinite(b) and (a == 0 or b == 0 or (a < 0) != (b < 0)):
                found = True
                break
        if not found:
            br.reason = f"the {scheme} scheme does not confirm the sign change"
            total += br.nshots
            continue
        res = brent(shooter, lo, hi, scheme=scheme, steps=steps, miss_tol=miss_tol, t_max=t_max)
        br.nshots += res.nshots
        total += br.nshots
        br.chi0, br.miss = _wrap(res.chi0) if math.isfinite(res.chi0) else res.chi0, res.miss
        if not res.success:
            br.reason = res.message if abs(res.miss) < JUMP_MISS or not math.isfinite(res.miss) else \
                f"not a crossing: the miss jumps ({res.message})"
            continue
        a = res.trajectory.first_approach
        dist = math.hypot(a.x - shooter.goal[0], a.y - shooter.goal[1])
        if dist > GOAL_TOL:
            br.reason = f"closest approach {dist:.3g} from the goal"
            continue
        if any(abs(_wrap(h.chi0 - br.chi0)) < 1e3 * CHI_XTOL for h in hits):
            br.reason = "duplicate of an extremal already found"
            continue
        br.accepted, br.reason = True, "extremal to the goal"
        hits.append(Hit(br.chi0, a.miss, a.J, a.t, res.trajectory, br))
    hits.sort(key=lambda h: h.J)
    if hits:
        return SearchResult(True, 0, f"{len(hits)} extremal(s) to the goal", hits, brackets,
                            {"chi0": chis, **scan}, total)
    return SearchResult(False, 2, f"{len(brackets)} bracket(s), none reaches the goal: "
                                  + "; ".join(b.reason for b in brackets), [], brackets,
                        {"chi0": chis, **scan}, total)
