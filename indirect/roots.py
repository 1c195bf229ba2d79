"""Root finders on chi(0) for one extremal: bisection as in the paper's Fig. 2, a bracketed
Brent refinement, a batched secant from many roots at once, and the batched regula falsi /
bisection of many brackets at once (the scan's refinement). :mod:`indirect.search` uses them to
find every extremal to the goal.

The function whose root is sought is the signed miss at a closest approach to the goal
(:mod:`indirect.trajectory`, :mod:`indirect.search`), in length units. Every function here
returns a result object; "no bracket", "did not converge" are statuses with messages, never
exceptions.
"""
import math
from dataclasses import dataclass, field

import numpy as np
from ocp.brent import brentq

from ocp import paper

from .trajectory import DEFAULT_RTOL

MISS_TOL = 1e-10  # length units: |miss| below which chi(0) hits the goal (the polish's target)
CHI_XTOL = 1e-15  # rad: Brent's bracket-width tolerance (below it the miss is rounding noise)
# rad: bracket width at which the scan integrator's Brent stops; its root only seeds the refinement
# integrator's bracket (the fixed-step and adaptive roots differ by ~1e-8 rad at 100 steps per T_ref),
# and a jump is recognised by a miss that stays large at this width
SCAN_XTOL = 1e-11
# The batched refinement of the scan's brackets tries this many Illinois regula-falsi steps
# first (superlinear: a crossing reaches FALSI_MISS in about six), ending a bracket once its
# |miss| < FALSI_MISS (length units, far below JUMP_MISS); brackets still open are jumps, and
# bisect on to SCAN_XTOL
FALSI_ITERATIONS = 10
FALSI_MISS = 1e-13
# Brent stops early once |miss| < BRENT_EARLY * miss_tol (the remaining bracket is then noise)
BRENT_EARLY = 0.1
SECANT_MAX_ITER = 4  # secant steps tried before falling back to a bracket and Brent
BISECTION_MAX_ITER = 200  # Fig. 2's loop is bounded; 2 pi / 2^60 is already below rounding
BRENT_MAX_ITER = 200  # Brent iteration cap (it needs ~50 at most on a 2 pi bracket)


class _NoApproach(Exception):
    """Internal: a heading inside a bracket has no closest approach (miss undefined)."""


class _Converged(Exception):
    """Internal: Brent reached |miss| < BRENT_EARLY * miss_tol at heading args[0]."""


def approach_of(traj, approach=0):
    """The ``approach``-th closest approach (0: the first) of a Trajectory, or None."""
    return traj.approaches[approach] if len(traj.approaches) > approach else None


def miss_function(shooter, integrator, steps, t_max=None, approach=0, rtol=DEFAULT_RTOL):
    """chi0 -> (miss, Trajectory) at the ``approach``-th closest approach (0: the first), where
    the run stops (so the Trajectory ends there); NaN miss if the run has no such approach.
    ``rtol``: the adaptive integrator's relative tolerance (its absolute one is the shooters')."""
    def f(chi0):
        tr = shooter.shoot(float(chi0), integrator=integrator, steps=steps, stop_after=approach + 1, t_max=t_max,
                           rtol=rtol)
        a = approach_of(tr, approach)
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
    errors: list = field(repr=False)
    eq29_iterations: float
    nshots: int


def bisect(shooter, lo, hi, integrator="adaptive", steps=100, miss_tol=MISS_TOL,
           max_iter=BISECTION_MAX_ITER, t_max=None, approach=0):
    """The method of bisections on chi(0) in [lo, hi] (rad), as in the paper's Fig. 2: halve the
    bracket keeping the sign change of the miss until |miss| < ``miss_tol`` (length units)."""
    f = miss_function(shooter, integrator, steps, t_max, approach)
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
    """Brent's method on chi(0) (:func:`ocp.brent.brentq`, scipy's algorithm) in a bracket."""
    success: bool
    message: str
    chi0: float
    miss: float
    nshots: int
    trajectory: object = field(default=None, repr=False)
    slope: float = math.nan  # d miss / d chi0 (length units per rad) where known


def secant_batch(shooter, chi0s, slopes, approaches, integrator="adaptive", steps=100, miss_tol=MISS_TOL,
                 t_max=None, max_iter=SECANT_MAX_ITER):
    """Secant iterations on the miss from each heading of ``chi0s`` (rad) at once, the first
    step of each taken along its known slope (``slopes``, d miss/d chi0 in length units per rad,
    e.g. from the scan integrator's final bracket, which differs from the refinement integrator's by the
    integrators' error only): two to four shots each to |miss| < miss_tol on two-hills, where the
    Kutta-Merson roots miss by up to 3e-3 under the adaptive integrator. Heading i follows its own
    ``approaches[i]``-th closest approach; every iteration is one batched ``misses`` call (no
    paths) for the iterations still running. Unbracketed, so an answer is only accepted when it
    converges (else use :func:`brent`). Returns a list of :class:`BrentResult` without
    trajectories (``chi0`` the last heading tried, ``miss`` its miss)."""
    x0 = np.array(chi0s, float)
    k = np.asarray(approaches, np.int64)
    s = np.array(slopes, float)
    m0 = miss_batch(shooter, x0, integrator, steps, t_max, k)
    n = np.ones(x0.size, int)
    state = np.where(np.abs(m0) < miss_tol, 1, 0)  # 0 running, 1 converged, -1 failed
    state[~(np.isfinite(m0) & np.isfinite(s) & (s != 0)) & (state == 0)] = -2  # -2: no usable start
    for _ in range(max_iter):
        idx = np.nonzero(state == 0)[0]
        if idx.size == 0:
            break
        x1 = x0[idx] - m0[idx] / s[idx]
        m1 = miss_batch(shooter, x1, integrator, steps, t_max, k[idx])
        n[idx] += 1
        bad = ~np.isfinite(m1)
        conv = ~bad & (np.abs(m1) < miss_tol)
        stuck = ~bad & ~conv & ((x1 == x0[idx]) | (m1 == m0[idx]))
        with np.errstate(all="ignore"):
            s_new = (m1 - m0[idx]) / (x1 - x0[idx])
        go = ~bad & ~stuck  # a failed iteration ends on its previous heading
        s[idx[go]] = s_new[go]
        x0[idx[go]], m0[idx[go]] = x1[go], m1[go]
        state[idx[conv]] = 1
        state[idx[bad | stuck]] = -1
    state[state == 0] = -1
    msg = {1: "converged", -1: "secant did not converge", -2: "no usable start"}
    return [BrentResult(bool(st == 1), msg[int(st)], float(x) if st != -2 else math.nan, float(m), int(c))
            for st, x, m, c in zip(state, x0, m0, n)]


def brent(shooter, lo, hi, integrator="adaptive", steps=100, miss_tol=MISS_TOL, t_max=None, approach=0,
          xtol=CHI_XTOL, rtol=DEFAULT_RTOL):
    """Brent's method on the miss in [lo, hi] (rad) to |miss| < ``miss_tol`` (length units),
    stopping early below ``BRENT_EARLY * miss_tol`` or at a bracket width ``xtol`` (rad);
    ``rtol`` is the adaptive integrator's relative tolerance."""
    f = miss_function(shooter, integrator, steps, t_max, approach, rtol)
    count = [0]
    last = {}

    def g(c):
        count[0] += 1
        m, tr = f(c)
        if not np.isfinite(m):
            raise _NoApproach(c)
        last[c] = tr
        if abs(m) < BRENT_EARLY * miss_tol:
            raise _Converged(c)
        return m
    try:
        ga, gb = g(lo), g(hi)
        if ga * gb > 0:
            return BrentResult(False, f"no sign change on [{lo:.17g}, {hi:.17g}]", math.nan, math.nan, count[0])
        root = lo if ga == 0 else hi if gb == 0 else brentq(
            g, lo, hi, xtol=xtol, rtol=4 * np.finfo(float).eps, maxiter=BRENT_MAX_ITER)
    except _Converged as exc:
        root = exc.args[0]
    except _NoApproach as exc:
        return BrentResult(False, f"no closest approach at chi0 = {exc.args[0]:.17g} inside the bracket",
                           math.nan, math.nan, count[0])
    except RuntimeError as exc:  # brentq's non-convergence
        return BrentResult(False, f"Brent did not converge: {exc}", math.nan, math.nan, count[0])
    tr = last.get(root) or f(root)[1]
    m = approach_of(tr, approach).miss
    ok = abs(m) < miss_tol
    msg = "converged" if ok else f"|miss| = {abs(m):.3g} at the end of the bracket (a jump, not a crossing)"
    return BrentResult(ok, msg, float(root), float(m), count[0], tr)


def miss_batch(shooter, chis, integrator, steps, t_max, approach):
    """Misses at the ``approach``-th closest approach for headings ``chis`` (one batched call);
    ``approach`` is one index for all, or one per heading (each run then ends at its own)."""
    k = np.broadcast_to(np.asarray(approach, np.int64), np.shape(chis))
    if not np.any(k):
        return np.asarray(shooter.misses(chis, integrator=integrator, steps=steps, t_max=t_max)["miss"], float)
    m = shooter.misses(chis, integrator=integrator, steps=steps, t_max=t_max, stop_at_closest=False,
                       approaches=int(k.max()) + 1, stop_after=k + 1)
    return np.asarray(m["approach_miss"], float)[np.arange(k.size), k]


def bisect_batch(shooter, brackets, integrator, steps, t_max, xtol=SCAN_XTOL):
    """Refine many brackets at once, each on its own ``approach`` (each iteration one batched
    ``misses`` call for all of them): first up to
    :data:`FALSI_ITERATIONS` Illinois regula-falsi steps, which end a crossing once
    |miss| < :data:`FALSI_MISS`; then bisection (the paper's Fig. 2) to width ``xtol`` (rad) for
    the brackets still open -- those are jumps, whose miss stays large. Returns a list of
    :class:`BrentResult` (``chi0`` the last trial heading, ``miss`` its miss: ~0 at a crossing,
    the jump's size at a discontinuity, NaN if a trial heading has no such approach)."""
    lo = np.array([b.lo for b in brackets], float)
    hi = np.array([b.hi for b in brackets], float)
    approach = np.array([b.approach for b in brackets], np.int64)
    flo = np.array([b.miss_lo for b in brackets], float)
    fhi = np.array([b.miss_hi for b in brackets], float)
    ylo, yhi = flo.copy(), fhi.copy()  # the ends' misses (flo, fhi: Illinois-weighted)
    alive = np.ones(lo.size, bool)
    mid = 0.5 * (lo + hi)
    fm = np.full(lo.size, np.nan)
    iters = np.zeros(lo.size, int)
    kept = np.zeros(lo.size, int)  # +1: lo kept last step, -1: hi kept (Illinois halves a twice-kept end)
    n_bisect = int(math.ceil(math.log2(max((hi - lo).max(), xtol) / xtol)))
    for it in range(FALSI_ITERATIONS + n_bisect):
        idx = np.nonzero(alive & (hi - lo > xtol))[0]
        if idx.size == 0:
            break
        falsi = it < FALSI_ITERATIONS
        with np.errstate(all="ignore"):
            x = hi[idx] - fhi[idx] * (hi[idx] - lo[idx]) / (fhi[idx] - flo[idx]) if falsi else None
        m = 0.5 * (lo[idx] + hi[idx])
        if falsi:
            inside = np.isfinite(x) & (x > lo[idx]) & (x < hi[idx])
            m = np.where(inside, x, m)
        mid[idx] = m
        fm[idx] = miss_batch(shooter, m, integrator, steps, t_max, approach[idx])
        iters[idx] += 1
        bad = ~np.isfinite(fm[idx])
        alive[idx[bad]] = False
        ok = idx[~bad]
        same = (fm[ok] < 0) == (flo[ok] < 0)  # the trial replaces lo
        if falsi:  # Illinois: an end kept twice in a row has its value halved
            fhi[ok] = np.where(same & (kept[ok] == -1), 0.5 * fhi[ok], fhi[ok])
            flo[ok] = np.where(~same & (kept[ok] == 1), 0.5 * flo[ok], flo[ok])
        kept[ok] = np.where(same, -1, 1)
        lo[ok] = np.where(same, mid[ok], lo[ok])
        flo[ok] = np.where(same, fm[ok], flo[ok])
        fhi[ok] = np.where(same, fhi[ok], fm[ok])
        ylo[ok] = np.where(same, fm[ok], ylo[ok])
        yhi[ok] = np.where(same, yhi[ok], fm[ok])
        hi[ok] = np.where(same, hi[ok], mid[ok])
        done = fm[ok] == 0
        if falsi:
            done |= np.abs(fm[ok]) < FALSI_MISS
        alive[ok[done]] = False
    out = []
    for i in range(lo.size):
        msg = "converged" if np.isfinite(fm[i]) else f"no closest approach at chi0 = {mid[i]:.17g} inside the bracket"
        # the final bracket's chord, of the misses themselves (Illinois' halved end values
        # would bend it: on two-hills that cost the secant polish one more batch)
        slope = (yhi[i] - ylo[i]) / (hi[i] - lo[i]) if hi[i] > lo[i] else math.nan
        out.append(BrentResult(bool(np.isfinite(fm[i])), msg, float(mid[i]), float(fm[i]), int(iters[i]), slope=slope))
    return out
