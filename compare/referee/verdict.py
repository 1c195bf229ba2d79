"""The referee's verdict on the indirect engine's global candidate: "confirmed", "refuted", "tie",
"unresolved" or "unavailable" (:data:`GLOBAL_STATES`), from the ``referee`` section of
result.json (:class:`compare.referee.solve.RefereeResult`) and the indirect section's extremals.

With J the fine grid's value, its error bar b (relative: Roache's GCI, :mod:`compare.referee.gci`,
floored at :data:`BAR_FLOOR`), J_path the fine geodesic flown on the case's surface and J_c the
global candidate's J (the cheapest extremal without conjugate point):

- "refuted": J_path < J_c (1 - J_rel) (a path actually flown is cheaper: no grid study needed),
  or the grids are in the asymptotic range and J (1 + b) < J_c;
- "confirmed": the grids are in the asymptotic range, |J - J_c| <= b J and the geodesic follows
  the candidate (its path within ``match_path``);
- "tie": as confirmed, but another local minimum lies within b J of J_c;
- "unresolved": anything else the referee computed: the grids not in the asymptotic range, the
  candidate outside the bar above J, or the geodesic on another extremal; the warning gives the
  numbers and the fine grid that would bring the bar to :data:`TARGET_BAR` (and whether this
  machine's memory holds it);
- "unavailable": the referee did not run, or there is no global candidate.
"""
import numpy as np

from compare.judging.match import match_solutions, path_curve

from . import gci
from .solve import BYTES_PER_NODE, available_memory

GLOBAL_STATES = ("confirmed", "refuted", "tie", "unresolved", "unavailable")
BAR_FLOOR = 1e-10  # relative: the candidate's own J is good to ~1e-12 on the closed forms (the
#   study's truth checks) and the march's rounding is <= 2.1e-13; an exact grid study (a constant
#   metric) is judged at this level, not at zero
TARGET_BAR = 1e-6  # the bar needed_grid aims at: the engines' J agreement (tolerances J_rel = 1e-6),
#   below which the referee could tell the candidate from any extremal the engines tell apart


def _where(path, extremal_path):
    """(x, y) of the point of ``path`` farthest from ``extremal_path`` (both arc-length resampled)
    and that distance."""
    a, b = path_curve(path), path_curve(extremal_path)
    d = np.hypot(*(a - b).T)
    k = int(np.argmax(d))
    return a[k], float(d[k])


def _need(ref):
    """" (the fine grid that would bring the bar to TARGET_BAR: ...)" for an unresolved warning."""
    points = max(ref["grid"])
    need, p = gci.needed_grid(points, ref["J_grids"], TARGET_BAR)
    if need <= points:
        return ""
    nodes = float(need) ** 2 * min(ref["grid"]) / points
    have = available_memory()
    mem = nodes * BYTES_PER_NODE
    fits = "" if have is None else (", which this machine's memory holds" if mem <= have else
                                    f", more than the {have / 1e9:.3g} GB this machine has")
    return (f"; a bar of {TARGET_BAR:g} would need about {need} points per axis if the error fell at order "
            f"{p:.2g} (--referee-grid {need}: about {mem / 1e9:.3g} GB{fits})")


def judge_referee(ref, indirect, tol, L_ref):
    """Judge the ``referee`` section ``ref`` against the indirect section's extremals (module
    docstring): sets ``ref["global"]`` and ``ref["extremal"]`` (the extremal whose path is within
    ``tol.match_path * L_ref`` of the geodesic, compare.judging.match), returns (reasons, warnings)."""
    ref["extremal"] = None
    if not ref.get("success"):
        ref["global"] = "unavailable"
        return [], [f"referee unavailable: {ref.get('message')}"]
    ex = list(indirect.get("extremals", []))
    geo = {"success": True, "path": ref["path"], "J": ref["J"]}
    m = match_solutions([geo], ex, L_ref, tol.match_path)[0] if ex else None  # by path alone: J is
    # judged below against the referee's own error bar, not the engines' match_J_rel
    ref["extremal"] = m
    J, J_path, conv = ref["J"], ref["J_path"], ref["convergence"]
    cand = next((i for i, e in enumerate(ex) if e.get("local_min")), None)
    follows = "no extremal" if m is None else f"extremal {m} (J = {ex[m]['J']:.10g})"
    if cand is None:
        ref["global"] = "unavailable"
        return [], [f"referee: J = {J:.10g} (geodesic follows {follows}), but the indirect engine has no "
                    f"global candidate to compare"]
    Jc = ex[cand]["J"]
    band = None if conv["bar"] is None else max(conv["bar"], BAR_FLOOR) * abs(J)
    grids = ", ".join(f"{v:.10g}" for v in ref["J_grids"])
    if J_path < Jc * (1 - tol.J_rel) or (band is not None and J + band < Jc):
        ref["global"] = "refuted"
        (px, py), d = _where(ref["path"], ex[cand]["path"])
        bar = "no error bar: the grids are not in the asymptotic range" if band is None else f"+- {band:.2g}"
        return [f"referee: the global candidate, extremal {cand} (J = {Jc:.10g}), is not the global minimum: "
                f"the referee's geodesic costs J = {J:.10g} ({bar}; flown on the terrain: J_path = {J_path:.10g}), "
                f"following {follows}; it passes through (x, y) = ({px:.4g}, {py:.4g}), {d / L_ref:.3g} "
                f"diagonals from the candidate's path"], []
    if band is None:
        ref["global"] = "unresolved"
        return [], [f"referee: unresolved: {conv['reason']}; J on the grids {ref['grids']}: {grids} against the "
                    f"global candidate's J = {Jc:.10g} ({(J - Jc) / abs(Jc):+.2g} relative on the fine grid)"
                    + _need(ref)]
    if abs(J - Jc) <= band:
        ties = [j for j, e in enumerate(ex) if j != cand and e.get("local_min") and abs(e["J"] - Jc) <= band]
        if ties:
            ref["global"] = "tie"
            return [], [f"referee: tie: extremals {', '.join(map(str, [cand] + ties))} (J = "
                        + ", ".join(f"{ex[j]['J']:.10g}" for j in [cand] + ties)
                        + f") are within the referee's error bar ({band:.2g}) of each other; its geodesic "
                          f"follows {follows}"]
        if m == cand:
            ref["global"] = "confirmed"
            return [], []
        ref["global"] = "unresolved"
        return [], [f"referee: unresolved: J = {J:.10g} agrees with the global candidate, extremal {cand}, within "
                    f"its error bar {band:.2g}, but its geodesic follows {follows}"]
    ref["global"] = "unresolved"
    return [], [f"referee: unresolved: the global candidate's J = {Jc:.10g} lies {(Jc - J) / abs(J):.2g} (relative) "
                f"below the referee's J = {J:.10g}, beyond its error bar {conv['bar']:.2g} (J on the grids: {grids}; "
                "a path cannot cost less than the minimum: the grid does not resolve the problem, or the candidate "
                "leaves the grid)" + _need(ref)]


def seed_finding(ref, seeded, unseeded, L_ref, match_path):
    """With the referee's seed (``ref["seeded"]``): the extremals of the seeded search
    (``seeded``, the result's indirect section) whose paths no extremal of the search without
    the seed (``unseeded``, its section) follows within ``match_path``. Sets
    ``ref["seed_only_extremals"]`` and ``ref["candidate_needs_seed"]``; returns the reason
    lines (the finding: the unseeded search missed them)."""
    ex, plain = seeded.get("extremals", []), unseeded.get("extremals", [])
    m = match_solutions([dict(e, success=True) for e in ex], plain, L_ref, match_path) if plain else [None] * len(ex)
    only = [i for i, k in enumerate(m) if k is None]
    cand = next((i for i, e in enumerate(ex) if e.get("local_min")), None)
    ref["seed_only_extremals"], ref["candidate_needs_seed"] = only, cand in only
    if not only:
        return []
    return [f"referee seed: the indirect search found extremal{'s' if len(only) > 1 else ''} "
            + ", ".join(f"{i} (J = {ex[i]['J']:.10g})" for i in only)
            + " only with the referee's heading in its scan: without it the search misses "
            + ("them" if len(only) > 1 else "it")
            + ("; the global candidate is among them" if cand in only else "")]


def judge_into(result, referee, tol, L_ref, unseeded=None):
    """Judge ``result["referee"]`` against ``result["indirect"]`` (:func:`judge_referee`) and fold
    it into the result: ``verdicts["referee"]`` (its state, with its reasons: for a refuted
    candidate, what the direct engine's start on the geodesic found; its warnings), the seed's
    finding when the scan was seeded (``unseeded()``: the indirect section of the same search
    without the seed, :func:`seed_finding`: the search's miss, which also makes the set of
    minima incomplete) and the headline verdict again ("disagree" when refuted; with one engine
    run, the referee's own verdict beside no other). ``referee`` (the
    :class:`~compare.referee.solve.RefereeResult`) gets the state and extremal for the figure."""
    from compare.judging.verdicts import headline, verdict
    reasons, warnings = judge_referee(result["referee"], result["indirect"], tol, L_ref)
    referee.global_, referee.extremal = result["referee"]["global"], result["referee"]["extremal"]
    note = geodesic_start_note(result, tol) if reasons else None
    seed = []
    if result["referee"].get("seeded") and unseeded is not None:
        seed = seed_finding(result["referee"], result["indirect"], unseeded(), L_ref, tol.match_path)
    result["warnings"] = list(result.get("warnings") or []) + warnings
    own = verdict(result["referee"]["global"], reasons + ([note] if note else []) + seed + warnings)
    if result.get("verdicts"):  # both engines ran: the referee's verdict beside theirs, the headline again
        result["verdicts"]["referee"] = own
        m = result["verdicts"]["minima"]
        if seed and m["verdict"] in ("matched", "unresolved"):
            result["verdicts"]["minima"] = verdict("incomplete", seed + m["reasons"])
        elif seed:
            m["reasons"] += seed
        result["verdict"], result["reasons"] = headline(result["verdicts"])
    else:  # one engine: no comparison of engines, but a refuted candidate is a disagreement still
        result["verdicts"] = {"referee": own}
        result["reasons"] = list(result.get("reasons") or []) + reasons + ([note] if note else []) + seed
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
    band = max(ref["error_bar"] or 0.0, tol.J_rel) * abs(ref["J"])
    sols = result["direct"].get("solutions", [])
    J = sols[st["solution_index"]]["J"] if st.get("solution_index") is not None else st["J"]  # refined
    found = abs(J - ref["J"]) <= band
    return (f"the direct engine started on the referee's geodesic converged to J = {J:.10g}: "
            + ("it finds the cheaper minimum" if found else "not the referee's minimum"))
