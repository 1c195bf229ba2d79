"""The search for every extremal to the goal: the scan of chi(0) over (-pi, pi], its brackets,
and their refinement by the root finders of :mod:`indirect.roots` (bisection as in the paper's
Fig. 2, Brent, a batched secant).

The boundary-condition error is the signed miss at the first closest approach to the goal
(:mod:`indirect.trajectory`): the component of (goal - r) across the path, in length units,
positive with the goal on the left of the direction of travel; it replaces the paper's
crossrange error e_y = y(t_f) - y_f of Eq. (29). Increasing chi(0) swings the path clockwise
(a positive chi turns toward -y, Eq. 12), leaving the goal further to its left: it raises the
miss (on flat terrain miss = d sin(chi0 - chi_goal)).

Every function here returns a result object; "no bracket", "not continuous", "did not converge"
are statuses with messages, never exceptions.
"""
import math
from dataclasses import dataclass, field

import numpy as np

from ocp.limits import GOAL_EDGE_FRACTION

from .roots import (MISS_TOL, BrentResult, miss_batch, approach_of, bisect_batch, brent, miss_function,
                    secant_batch)

GOAL_TOL = 1e-8  # length units: closest-approach point within this of the goal, else not a hit
DUPLICATE_CHI = 1e-12  # rad: two refined roots closer than this are the same extremal
# rad: a secant root is this bracket's only if it lies in the scan bracket widened by this much
# (else it may be a neighbour's root, and the bracketed Brent decides)
SECANT_MARGIN = 1e-4
DEFAULT_SCAN = 360  # headings in the scan over (-pi, pi]: a 1-degree grid
# A sign change whose adaptive refinement ends with |miss| above this (length units) is a jump
# of the first closest approach or of the domain, not a crossing of the goal.
JUMP_MISS = 1e-6
# A refined root whose |miss| stays between miss_tol and this (length units) converged to the
# integrator's noise floor (rough DEM terrain): kept as an extremal with miss_converged False.
NOISE_MISS = 1e-8
# rad: half-widths tried, in turn, for the refinement integrator's bracket about the scan integrator's
# root (on smooth terrain the fixed-step root is within ~1e-8 rad of the adaptive one at 100
# steps per T_ref; on the jacksboro DEM up to 2.5e-3 rad away)
_CONFIRM_STEPS = (1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 3e-2)
# Headings of a local rescan with the refinement integrator, made where that integrator refines a sign
# change of the scan onto an extremal already found (see find_extremals): its window is at most
# 2 * 3e-2 rad (_CONFIRM_STEPS), so 64 headings keep its spacing below 1e-3 rad.
RESCAN_MAX = 64
# A goal closer than this fraction of the extent's diagonal to the terrain's edge is named in a
# "no bracket" message: near the edge, paths passing the goal on the outer side stop at the edge
# before their closest approach (measured: a goal 1e-7 inside the edge of the unit square finds
# no bracket, one 1e-3 inside agrees with the direct engine). Case files warn about such goals.
EDGE_NOTE_FRACTION = GOAL_EDGE_FRACTION
DEFAULT_APPROACHES = 3  # closest approaches bracketed per heading (see find_extremals)
# SearchResult.status (and IndirectResult.status), as in scipy's solve_ivp: 0 success, failures
# negative. Each message starts with its status's text and goes on with the counts and reasons.
STATUS_MESSAGES = {0: "extremal(s) to the goal",
                   -1: "no bracket found",
                   -2: "no bracket reaches the goal",
                   -3: "the shot budget was exhausted"}
# Trajectories one search may integrate (scan, refinements, polishing, rescans), whatever the
# terrain does to the root finders: a search that would need more ends with status -3. The
# shipped cases take 785-2039 shots; this is a hundred times the largest.
MAX_SHOTS = 200_000
# Local refinement of the scan: a scan interval is subdivided where the miss changes by more
# than SCAN_JUMP_FRACTION of the extent's diagonal or an approach appears/disappears between its
# ends (a jump can hide a crossing next to it in the same interval: on two-hills a 1-degree scan
# alone misses one), together with the intervals on both sides of it, and on both sides of a
# turning point of the miss whose value is within one neighbouring difference of zero (a pair of
# crossings can hide between two scan headings). The first pass cuts each marked interval into
# SCAN_SPLIT parts, the SCAN_DEPTH - 1 later passes halve the intervals still marked: each jump
# is located to 1/24 of the scan spacing. Measured on every shipped case: the same extremals from
# scans of 90 to 1000 headings (16 densities); quarters in three passes (to 1/64) find the same
# with 48 % more shots on two-hills.
SCAN_JUMP_FRACTION = 0.05
SCAN_SPLIT = 3
SCAN_SPLIT_LATER = 2
SCAN_DEPTH = 4
# Halving passes after SCAN_DEPTH that follow only turning points of the miss near zero whose
# samples keep one sign (two crossings closer than the scan spacing, or a near miss): each pass
# halves the two intervals about each such point, so 16 passes resolve crossings down to
# 2^-16 / 24 of the scan spacing (about 1e-8 rad at 360 headings) at two shots a pass a point.
TURN_DEPTH = 16


# ---------------------------------------------------------------------------- every extremal
@dataclass
class Bracket:
    """A sign change of the scanned miss between headings ``lo`` and ``hi`` (rad, hi > lo; the
    wrap-around bracket has hi > pi) of the miss at the ``approach``-th closest approach (0: the
    first) and what became of it. ``integrator`` and ``steps``: the integrator whose miss changes
    sign over it (the scan's, or the refinement integrator's for a bracket of a local rescan)."""
    lo: float
    hi: float
    miss_lo: float
    miss_hi: float
    approach: int = 0
    accepted: bool = False
    reason: str = ""
    chi0: float = math.nan
    miss: float = math.nan
    nshots: int = 0
    integrator: str = "kutta-merson"
    steps: int = 100


@dataclass
class SearchResult:
    """All extremals from ``start`` to ``goal`` found by the scan.

    ``extremals``: list of :class:`Hit`, sorted by J ascending. ``brackets``: every sign change
    with its fate. ``scan``: the scanned headings and the ``misses`` dict of the shooter.
    ``status``: a key of :data:`STATUS_MESSAGES` (0 found at least one, -1 no bracket found,
    -2 brackets found but none reached the goal)."""
    success: bool
    status: int
    message: str
    extremals: list
    brackets: list
    scan: dict = field(default_factory=dict, repr=False)
    nshots: int = 0

    def __repr__(self):
        return (f"SearchResult(success={self.success}, status={self.status}, message={self.message!r},\n"
                f"             extremals={len(self.extremals)}, brackets={len(self.brackets)}, nshots={self.nshots})")


@dataclass
class Hit:
    """One extremal to the goal: chi(0) (rad), miss (length), J (Eq. 17) and tf at the goal,
    the refinement integrator's Trajectory ending at the goal, and which closest approach
    (``approach``, 0: the first) reaches it."""
    chi0: float
    miss: float
    J: float
    tf: float
    trajectory: object = field(repr=False)
    bracket: Bracket = field(repr=False)
    approach: int = 0
    miss_converged: bool = True  # |miss| < miss_tol; False: kept at the integrator's noise floor


def scan_headings(n):
    """n headings evenly over (-pi, pi]: -pi + 2 pi k / n, k = 1..n."""
    return -math.pi + 2 * math.pi * np.arange(1, n + 1) / n


def find_sign_changes(chis, miss, approach=0, cyclic=True):
    """Brackets [chis[i], chis[i+1]] (cyclically over a full turn, unless ``cyclic`` is False)
    over which the finite miss changes sign."""
    chis, miss = np.asarray(chis, float), np.asarray(miss, float)
    n = chis.size
    if n == 0:
        return []
    a, b = miss, np.roll(miss, -1)
    with np.errstate(invalid="ignore"):
        change = np.isfinite(a) & np.isfinite(b) & ((a == 0) | ((a < 0) != (b < 0)))
    if not cyclic:
        change[-1] = False
    out = []
    for i in np.nonzero(change)[0].tolist():
        j = (i + 1) % n
        hi = chis[j] if j > i else chis[j] + 2 * math.pi
        out.append(Bracket(float(chis[i]), float(hi), float(a[i]), float(b[i]), approach))
    return out


def wrap_heading(chi):
    """Heading in (-pi, pi]."""
    w = math.remainder(chi, 2 * math.pi)
    return math.pi if w == -math.pi else w


def _wrap_near(chis):
    """Headings within one turn of (-pi, pi] (in (-3 pi, 3 pi]) wrapped into it: bitwise as
    :func:`wrap_heading` (x -+ 2 pi is exact there, Sterbenz's lemma), without a Python loop."""
    w = np.array(chis, float)
    w[w > math.pi] -= 2 * math.pi
    w[w <= -math.pi] += 2 * math.pi
    return w


class _ShotsExhausted(Exception):
    """Raised by :class:`_ShotBudget` when a batch would exceed the search's budget."""


class _ShotBudget:
    """The search's view of its shooter: the same attributes and methods, each ``shoot``,
    ``fan`` and ``misses`` counted in headings and refused (:class:`_ShotsExhausted`) once the
    count would pass ``max_shots``."""

    def __init__(self, shooter, max_shots):
        self._shooter, self.max_shots, self.shots = shooter, int(max_shots), 0

    def __getattr__(self, name):
        return getattr(self._shooter, name)

    def _spend(self, n):
        if self.shots + n > self.max_shots:
            raise _ShotsExhausted
        self.shots += n

    def shoot(self, chi0, *args, **kwargs):
        self._spend(1)
        return self._shooter.shoot(chi0, *args, **kwargs)

    def fan(self, chi0s, *args, **kwargs):
        self._spend(np.size(chi0s))
        return self._shooter.fan(chi0s, *args, **kwargs)

    def misses(self, chi0s, *args, **kwargs):
        self._spend(np.size(chi0s))
        return self._shooter.misses(chi0s, *args, **kwargs)


def find_extremals(shooter, n_scan=DEFAULT_SCAN, scan_integrator="kutta-merson", scan_steps=100,
                   integrator="adaptive", steps=100, t_max=None, miss_tol=MISS_TOL,
                   approaches=DEFAULT_APPROACHES, extra_headings=(), max_shots=MAX_SHOTS):
    """Every extremal from the case's start to its goal reached within ``t_max``.

    1. Scan ``n_scan`` headings over (-pi, pi] and the ``extra_headings`` (e.g. about the global
       referee's geodesic, :mod:`compare.referee.solve`) with the batched ``misses`` (``scan_integrator``);
       with ``approaches`` = k > 1, the scan runs on past the first closest approach and also
       brackets the 2nd ... k-th ones (extremals that pass by the goal before reaching it, and
       extremals that come back to it, e.g. after a full great circle on the sphere). Scan
       intervals with a jump of the miss, or where an approach appears, are subdivided with
       their neighbours (:data:`SCAN_SPLIT`, :data:`SCAN_SPLIT_LATER`, :data:`SCAN_DEPTH`).
    2. Bracket every sign change of the miss between finite neighbours (per approach index).
    3. Refine all brackets at once on the scan integrator (:func:`bisect_batch`: regula falsi, then
       bisection). A sign change at which the approach jumps branch (or the path starts leaving
       the domain) ends there with |miss| > :data:`JUMP_MISS` and is rejected as "not a
       crossing", with the jump size.
    4. Polish each root for ``integrator`` (normally adaptive) to |miss| < ``miss_tol``: a secant
       from the scan root, all roots at once (:func:`secant_batch`), else a tight bracket about
       it and Brent; keep it only if the closest approach lies within :data:`GOAL_TOL` of the
       goal and it is not one already found.
    5. Where step 4 lands on an extremal already found, the two integrators disagree about the
       roots there: ``integrator`` rescans the window that held its root (:data:`RESCAN_MAX`
       headings) and polishes every new sign change of its own.
    At most ``max_shots`` trajectories are integrated: a search that needs more ends with
    status -3 and no extremals.
    Returns a :class:`SearchResult` (extremals sorted by J; each Hit's trajectory ends at the goal).
    """
    if int(max_shots) < 1:
        raise ValueError(f"max_shots must be >= 1, got {max_shots}")
    budget = _ShotBudget(shooter, max_shots)
    try:
        return _search(budget, n_scan, scan_integrator, scan_steps, integrator, steps, t_max, miss_tol, approaches,
                       extra_headings)
    except _ShotsExhausted:
        return SearchResult(False, -3, f"{STATUS_MESSAGES[-3]}: {budget.shots} trajectories integrated, the "
                                      f"next batch would pass max_shots = {budget.max_shots}", [], [], {},
                            budget.shots)


def _search(shooter, n_scan, scan_integrator, scan_steps, integrator, steps, t_max, miss_tol, approaches, extra_headings):
    """The body of :func:`find_extremals`, on the budgeted shooter: its steps 1-5, one function
    each, the shots they integrate summed."""
    if int(approaches) < 1:
        raise ValueError(f"approaches must be >= 1, got {approaches}")
    scan, grid, Mg, total = _scan(shooter, n_scan, scan_integrator, scan_steps, t_max, approaches, extra_headings)
    brackets = _scan_brackets(grid, Mg, approaches, scan_integrator, scan_steps)
    if not brackets:
        return _outcome(shooter, [], [], scan, n_scan, total)
    seeds = _narrow(shooter, brackets, scan_integrator, scan_steps, t_max)
    total += sum(br.nshots for br in brackets)
    secants = _secants(shooter, brackets, seeds, integrator, steps, miss_tol, t_max)
    hits, extra, shots = _polish(shooter, brackets, seeds, secants, integrator, steps, miss_tol, t_max, scan_integrator)
    return _outcome(shooter, hits, brackets + extra, scan, n_scan, total + shots)


def _scan(shooter, n_scan, scan_integrator, scan_steps, t_max, approaches, extra_headings):
    """Step 1: the misses of ``n_scan`` headings and the ``extra_headings`` on the scan integrator
    (every approach up to ``approaches``), the grid refined about jumps and turning points
    (:func:`refine_scan`). Returns (the scan's record, the refined grid, its miss matrix
    (approaches, headings), the shots)."""
    jump = SCAN_JUMP_FRACTION * shooter.case.diagonal

    def evaluate(c):
        """Miss matrix (approaches, len(c)) and the first-approach ``misses`` dict."""
        if approaches == 1:
            first = shooter.misses(c, integrator=scan_integrator, steps=scan_steps, t_max=t_max)
            return first["miss"][None, :].copy(), first
        # runs end at their last wanted approach (not at the terrain's edge): the same misses, cheaper
        first = shooter.misses(c, integrator=scan_integrator, steps=scan_steps, t_max=t_max, stop_at_closest=False,
                               approaches=approaches, stop_after=approaches)
        return np.asarray(first["approach_miss"], float).T.copy(), first

    chis = scan_headings(n_scan)
    if len(extra_headings):
        chis = np.unique(np.concatenate([chis, _wrap_near(np.asarray(extra_headings, float))]))
    M, first = evaluate(chis)
    scan = {"chi0": chis, **first}
    per_heading = 2 if approaches > 1 else 1
    grid, Mg, refined, unresolved = refine_scan(chis, M, lambda c: evaluate(c)[0], jump)
    scan.update(refined_chi0=grid, refined_miss=Mg, unresolved_turns=unresolved)
    return scan, grid, Mg, (len(chis) + refined) * per_heading


def _scan_brackets(grid, Mg, approaches, scan_integrator, scan_steps):
    """Step 2: every sign change of the refined scan's miss, approach by approach, as a
    :class:`Bracket` of the scan integrator."""
    brackets = []
    for k in range(approaches):
        brackets += find_sign_changes(grid, Mg[k], k)
    for br in brackets:
        br.integrator, br.steps = scan_integrator, scan_steps
    return brackets


def _narrow(shooter, brackets, scan_integrator, scan_steps, t_max):
    """Step 3: every bracket narrowed at once on the scan integrator (:func:`bisect_batch`):
    {id(bracket): its root}; the shots are counted in each bracket's ``nshots``."""
    seeds = {}
    for br, r in zip(brackets, bisect_batch(shooter, brackets, scan_integrator, scan_steps, t_max)):
        seeds[id(br)] = r
        br.nshots += r.nshots
    return seeds


def _secants(shooter, brackets, seeds, integrator, steps, miss_tol, t_max):
    """Step 4's first part: a secant from the scan integrator's root along its slope, for every
    crossing at once (two to four shots each on two-hills): {id(bracket): its result}. A bracket
    whose narrowing ended on a jump (a finite |miss| > :data:`JUMP_MISS`, or NaN) has none."""
    crossings = [br for br in brackets if abs(seeds[id(br)].miss) <= JUMP_MISS]  # NaN compares False
    return dict(zip(map(id, crossings), secant_batch(
        shooter, [seeds[id(b)].chi0 for b in crossings], [seeds[id(b)].slope for b in crossings],
        [b.approach for b in crossings], integrator=integrator, steps=steps, miss_tol=miss_tol,
        t_max=t_max) if crossings else []))


def _polish(shooter, brackets, seeds, secants, integrator, steps, miss_tol, t_max, scan_integrator):
    """Steps 4 and 5, bracket by bracket in order: each one's root on the refinement integrator
    (:func:`_root`), accepted as an extremal or not (:func:`_accept`); where it lands on one
    already found, the refinement integrator's rescan (:func:`_rescan_duplicate`), once per
    window. Returns (the hits, the brackets the rescans found, the shots not yet counted)."""
    hits, extra, rescanned, shots = [], [], [], 0
    for br in brackets:
        k = br.approach
        n0 = br.nshots
        res, window = _root(shooter, br, seeds[id(br)], secants.get(id(br)), hits, integrator, steps, miss_tol,
                            t_max, scan_integrator)
        shots += br.nshots - n0
        if res is None:
            continue
        hit = _accept(shooter, br, res, hits, k, integrator, miss_tol)
        if hit is not None or not br.reason.startswith("duplicate") or window is None:
            continue
        if any(w[0] <= window[0] and window[1] <= w[1] and wk == k for w, wk in rescanned):
            continue
        rescanned.append((window, k))
        subs, n = _rescan_duplicate(shooter, br, window, hits, integrator, steps, miss_tol, t_max)
        extra += subs
        shots += n
    return hits, extra, shots


def _root(shooter, br, seed, secant, hits, integrator, steps, miss_tol, t_max, scan_integrator):
    """One bracket's root on the refinement integrator: the secant's (``secant``) with its path,
    unless it failed, left its bracket, or landed on an extremal already found; then the
    bracketed method's (:func:`_bracketed`). Returns (a :class:`~indirect.roots.BrentResult` or
    None, the window the bracketed method searched or None); None with ``br.reason`` set for a
    bracket without a crossing (``secant`` None) or without a bracket. The shots are counted in
    ``br.nshots``."""
    k = br.approach
    if secant is None:
        br.chi0, br.miss = seed.chi0, seed.miss
        br.reason = (f"not a crossing: the miss jumps by {abs(seed.miss):.3g} at chi0 = {seed.chi0:.12g} "
                     f"({scan_integrator})" if math.isfinite(seed.miss) else
                     f"not a crossing: approach {k + 1} appears or vanishes inside the bracket "
                     f"({seed.message}, {scan_integrator})")
        return None, None
    f = miss_function(shooter, integrator, steps, t_max, k)
    br.nshots += secant.nshots
    dup = secant.success and _known(hits, secant.chi0, k)
    if not secant.success or dup or not br.lo - SECANT_MARGIN <= secant.chi0 <= br.hi + SECANT_MARGIN:
        return _bracketed(shooter, br, seed, f, integrator, steps, miss_tol, t_max, k, scan_integrator)
    m, tr = f(secant.chi0)  # the converged heading's path (the batch kept none): one more shot
    br.nshots += 1
    return BrentResult(abs(m) < miss_tol, secant.message, secant.chi0, m, secant.nshots + 1, tr), None


def _rescan_duplicate(shooter, br, window, hits, integrator, steps, miss_tol, t_max):
    """Step 5 for one bracket whose refined root is an extremal already found: the two
    integrators disagree there (on rough DEM terrain the fixed-step roots sit ~3e-3 rad from the
    adaptive ones, and three roots lie within 0.01 rad on jacksboro), so the refinement
    integrator's own sign changes over ``window``, the window that held its root, decide
    (:func:`_rescan`), each polished by Brent. Returns (the new brackets, the shots), the fates
    in the brackets' reasons."""
    k = br.approach
    n1 = br.nshots
    subs = _rescan(shooter, br, window, integrator, steps, t_max, k)
    shots = br.nshots - n1  # the rescan's headings
    found, kept = 0, []
    for sub in subs:
        if _known(hits, 0.5 * (sub.lo + sub.hi), k, sub.hi - sub.lo):
            continue  # holds a root already found (a bracket is narrower than root spacing here)
        res = brent(shooter, sub.lo, sub.hi, integrator=integrator, steps=steps, miss_tol=miss_tol, t_max=t_max,
                    approach=k)
        sub.nshots += res.nshots
        shots += res.nshots
        hit = _accept(shooter, sub, res, hits, k, integrator, miss_tol)
        kept.append(sub)
        if hit is not None:
            found += 1
            sub.reason += (f" (from the {integrator} integrator's rescan of [{window[0]:.9g}, {window[1]:.9g}] "
                           f"around the bracket [{br.lo:.9g}, {br.hi:.9g}])")
    br.reason += (f"; the {integrator} integrator's rescan of [{window[0]:.9g}, {window[1]:.9g}] "
                  f"({len(subs)} sign changes) found {found} more")
    return kept, shots


def _outcome(shooter, hits, brackets, scan, n_scan, total):
    """The :class:`SearchResult`: the hits sorted by J (status 0), else status -1 (no bracket)
    or -2 (brackets, none reaching the goal: each one's reason)."""
    if not brackets:
        n_fin = int(np.isfinite(scan["miss"]).sum())
        return SearchResult(False, -1, f"{STATUS_MESSAGES[-1]}: the miss never changes sign over {n_scan} headings "
                                      f"({n_fin} reach a closest approach)" + _edge_note(shooter),
                            [], [], scan, total)
    hits.sort(key=lambda h: h.J)
    if hits:
        return SearchResult(True, 0, f"{len(hits)} {STATUS_MESSAGES[0]}", hits, brackets, scan, total)
    return SearchResult(False, -2, f"{STATUS_MESSAGES[-2]} ({len(brackets)} bracket(s)): "
                                  + "; ".join(b.reason for b in brackets) + _edge_note(shooter),
                        [], brackets, scan, total)


def _scan_marks(grid, Mg, jump, level):
    """The scan intervals to subdivide at refinement pass ``level`` (indices into the cyclic
    grid) and the near-zero turning points found (headings). Passes below SCAN_DEPTH mark jumps
    (with their neighbours) and turning points of the miss within one neighbouring difference
    of zero; the later passes mark only turning points whose three samples share one sign: two
    crossings not yet separated, or a near miss not yet excluded."""
    ext = np.append(grid, grid[0] + 2 * math.pi)
    Me = np.hstack([Mg, Mg[:, :1]])
    dM = Me[:, 1:] - Me[:, :-1]
    with np.errstate(invalid="ignore"):
        turn = (dM[:, :-1] * dM[:, 1:] < 0) & (np.abs(Me[:, 1:-1]) < np.maximum(np.abs(dM[:, :-1]), np.abs(dM[:, 1:])))
        if level >= SCAN_DEPTH:  # one sign over the three samples, and no jump beside them
            turn &= (np.sign(Me[:, :-2]) == np.sign(Me[:, 1:-1])) & (np.sign(Me[:, 2:]) == np.sign(Me[:, 1:-1]))
            turn &= np.maximum(np.abs(dM[:, :-1]), np.abs(dM[:, 1:])) <= jump
    t_any = np.any(turn, axis=0)  # at interior node i+1, between intervals i and i+1
    if level < SCAN_DEPTH:
        fa, fb = np.isfinite(Me[:, :-1]), np.isfinite(Me[:, 1:])
        with np.errstate(invalid="ignore"):
            big = np.abs(dM) > jump
        jumpy = np.any((fa != fb) | (fa & fb & big), axis=0)
        # features cluster at a jump (an approach that appears or vanishes bends its neighbours'
        # misses sharply: on two-hills-threat a pair of crossings sits one interval away from
        # one), so the intervals next to a jump are subdivided too
        bad = jumpy | np.roll(jumpy, 1) | np.roll(jumpy, -1)
    else:
        bad = np.zeros(grid.size, bool)
    bad[:-1] |= t_any
    bad[1:] |= t_any
    return np.nonzero(bad)[0], ext[1:-1][t_any]


def refine_scan(chis, M, evaluate, jump):
    """Local refinement of the heading scan: ``chis`` the scanned headings (sorted, over
    (-pi, pi]), ``M`` their misses (approaches x headings), ``evaluate(c)`` the misses of more
    headings, ``jump`` (length units) the change of the miss that marks a jump. The first
    SCAN_DEPTH passes subdivide where a jump may hide a crossing (:data:`SCAN_JUMP_FRACTION`)
    and about turning points near zero (the first pass into SCAN_SPLIT parts, the later ones
    in halves); then up to TURN_DEPTH more halving passes follow only the turning points whose
    samples keep one sign, until each is separated into two crossings (a sign change appears)
    or excluded (the sample at the turning point moves away from zero faster than the
    neighbouring differences shrink: on a smooth miss they fall as the spacing, while the
    value tends to the miss's extremum). Returns (grid, misses, headings evaluated, the
    turning points still neither separated nor excluded: headings, rad)."""
    grid, Mg, shots, level = chis.copy(), M.copy(), 0, 0
    while level < SCAN_DEPTH + TURN_DEPTH:
        marked, _ = _scan_marks(grid, Mg, jump, level)
        if marked.size == 0:
            if level < SCAN_DEPTH:  # nothing left for the first passes: on to the turning points alone
                level = SCAN_DEPTH
                continue
            return grid, Mg, shots, []
        ext = np.append(grid, grid[0] + 2 * math.pi)
        sp = SCAN_SPLIT if level == 0 else SCAN_SPLIT_LATER
        new = (ext[marked, None] + (ext[marked + 1] - ext[marked])[:, None] * np.arange(1, sp) / sp).ravel()
        new = _wrap_near(new)
        Mn = evaluate(new)
        shots += new.size
        grid = np.concatenate([grid, new])
        Mg = np.hstack([Mg, Mn])
        order = np.argsort(grid, kind="stable")
        grid, Mg = grid[order], Mg[:, order]
        level += 1
    return grid, Mg, shots, [float(t) for t in _scan_marks(grid, Mg, jump, SCAN_DEPTH)[1]]


def _edge_note(shooter):
    """For a search that found no extremal: how far the goal is from the terrain's edge, when it
    is closer than EDGE_NOTE_FRACTION of the diagonal (else "")."""
    (x0, x1), (y0, y1) = shooter.case.extent
    gx, gy = shooter.goal
    edge = min(gx - x0, x1 - gx, gy - y0, y1 - gy)
    if edge >= EDGE_NOTE_FRACTION * shooter.case.diagonal:
        return ""
    return (f"; the goal is {edge:.3g} from the terrain's edge: paths passing it on the outer side "
            f"leave the terrain before their closest approach, so the miss is undefined there")


def _bracketed(shooter, br, r, f, integrator, steps, miss_tol, t_max, k, scan_integrator):
    """... else a bracket for the refinement integrator about the scan integrator's root ``r`` (not
    clipped to the scan bracket: the refinement integrator's root may lie just outside it), then
    Brent. None (with ``br.reason`` set) when no bracket is found."""
    found = False
    windows = [(r.chi0 - d, r.chi0 + d) for d in _CONFIRM_STEPS]
    windows.insert(_CONFIRM_STEPS.index(1e-4) + 1, (br.lo, br.hi))  # the scan bracket itself
    for lo, hi in windows:
        a, b = f(lo)[0], f(hi)[0]
        br.nshots += 2
        if np.isfinite(a) and np.isfinite(b) and (a == 0 or b == 0 or (a < 0) != (b < 0)):
            found = True
            break
    if not found:
        br.reason = (f"the {integrator} integrator does not confirm the sign change within "
                     f"{_CONFIRM_STEPS[-1]:g} rad of the {scan_integrator} root {r.chi0:.12g}")
        return None, None
    res = brent(shooter, lo, hi, integrator=integrator, steps=steps, miss_tol=miss_tol, t_max=t_max, approach=k)
    br.nshots += res.nshots
    return res, (lo, hi)


def _known(hits, chi0, k, width=0.0):
    """Whether an extremal of approach ``k`` already found lies within ``DUPLICATE_CHI`` (or
    within ``width`` / 2 when given: a bracket's half-width) of heading ``chi0``."""
    tol = max(DUPLICATE_CHI, 0.5 * width)
    return any(h.approach == k and abs(wrap_heading(h.chi0 - chi0)) <= tol for h in hits)


def _accept(shooter, br, res, hits, k, integrator, miss_tol):
    """The checks a refined root ``res`` must pass to be an extremal to the goal: converged (or at
    the integrator's noise floor, flagged), its closest approach within GOAL_TOL of the goal, and not
    one already found. Sets the bracket's fate; appends and returns the Hit (else None)."""
    br.chi0, br.miss = wrap_heading(res.chi0) if math.isfinite(res.chi0) else res.chi0, res.miss
    noisy = False
    if not res.success:
        if res.trajectory is not None and abs(res.miss) < NOISE_MISS:
            noisy = True  # converged to the integrator's noise floor above miss_tol: kept, flagged
        else:
            br.reason = res.message if not math.isfinite(res.miss) else \
                f"not a crossing: the miss jumps ({res.message})"
            return None
    tr = res.trajectory
    a = approach_of(tr, k)
    dist = math.hypot(a.x - shooter.goal[0], a.y - shooter.goal[1])
    if dist > GOAL_TOL:
        br.reason = f"closest approach {dist:.3g} from the goal"
        return None
    if _known(hits, br.chi0, k):
        br.reason = "duplicate of an extremal already found"
        return None
    br.accepted = True  # the run ended at approach k (miss_function): its path is the path to the goal
    br.reason = "extremal to the goal" + (
        f" (|miss| = {abs(a.miss):.2g} above the {miss_tol:g} target: the {integrator} integrator's noise)"
        if noisy else "")
    hit = Hit(br.chi0, a.miss, a.J, a.t, tr, br, k, not noisy)
    hits.append(hit)
    return hit


def _rescan(shooter, br, window, integrator, steps, t_max, k):
    """The sign changes of the refinement ``integrator``'s miss (approach ``k``) over ``window``
    (rad), on a grid as fine as the scan bracket ``br`` (at most :data:`RESCAN_MAX` headings,
    one batched call): a list of :class:`Bracket`."""
    lo, hi = window
    n = int(min(RESCAN_MAX, max(3, math.ceil((hi - lo) / (br.hi - br.lo)) + 1)))
    chis = np.linspace(lo, hi, n)
    miss = miss_batch(shooter, chis, integrator, steps, t_max, k)
    br.nshots += n
    subs = find_sign_changes(chis, miss, k, cyclic=False)
    for sub in subs:
        sub.integrator, sub.steps = integrator, steps
    return subs
