"""The verdicts on a bounded case: the indirect engine's penalty continuation
(:mod:`indirect.continuation`) against the direct engine's hard bound |gamma| <= gamma_max.

The continuation gives, for each followed extremal (family), J(w) at growing weights and its
Richardson extrapolation J_con +- e_con (:mod:`compare.judging.extrapolation`); the direct engine
gives each bounded minimum's J +- e_d (e_d = its ``error_estimate["J_rel"]`` |J|), its arcs on the
bound and the bound's multiplier density. What is judged is what was shown:

* ``global``: the direct best against the best family (the cheapest extremal without a conjugate
  point at the largest weight). ``agree`` when the direct best is that family's path (matched as
  the judge matches, :func:`~compare.judging.match.match_solutions`) and
  |J_d - J_con| <= J_rel |J_con| + e_con + e_d; ``disagree`` beyond that, or when the direct best
  is another minimum whose J differs from J_con by more, or when the direct J falls below the
  penalty J at the largest weight by more than its bars (J(w) <= J_con is a lower bound);
  ``inconclusive`` when an engine failed, the case is not comparable (heading bounds), the
  extrapolation is unresolved or either error bar exceeds J_rel |J_con| (the difference cannot
  be resolved then, whichever way it falls: the reason begins "unresolved").
* ``minima``: each family at the largest weight without a conjugate point against the direct
  minima, by path; each pair's J as above (``disagree``, ``unresolved``), a minimum on one side
  only ``incomplete``.

Reported beside them (``bounded`` in the comparison), not judged: for each matched pair the
distance between the direct arcs' junction times and the penalty solutions' exceedance arcs at
each weight (it should fall as the weight grows), and the gaps between the penalty solution's
costates and multiplier density 2 w max(0, |gamma| - gamma_max) and the direct costates and
multipliers, away from the junctions (:data:`JUNCTION_MARGIN`).
"""
import numpy as np

from ocp.curves import costate_gap

from .judge import Comparison, engine_failures
from .match import Curves, match_solutions
from .verdicts import headline, verdict

NOT_COMPARABLE = -4  # indirect.continuation.NOT_COMPARABLE: the case has heading bounds
JUNCTION_MARGIN = 0.02  # fraction of tf on either side of a junction left out of the costate and
#   multiplier gaps: there the penalty solution's arc ends differ from the bound's by O(1/w) in time
#   (measured on two-hills: 2e-5 tf at w = 1e4) and the multiplier density jumps, so a pointwise gap
#   measures the junction's place, not the costates'; 0.02 tf is a thousand times that shift


def _J_class(ex, J_d, e_d_rel, J_rel):
    """("agree" | "differs" | "unresolved", line) of J_con (``ex``, an extrapolation's JSON)
    against a direct J with relative error estimate ``e_d_rel`` (None: none)."""
    if ex is None or not ex.get("resolved"):
        why = "no extrapolation (fewer weights than it needs)" if ex is None else ex.get("reason")
        return "unresolved", f"J_con is not extrapolated: {why}"
    J_con, e_con = ex["estimate"], ex["error"]
    tol_abs = J_rel * abs(J_con)
    if e_con > tol_abs:
        return "unresolved", (f"the extrapolation's error bar {e_con:.3g} exceeds the tolerance J_rel |J_con| = "
                              f"{tol_abs:.3g}")
    if e_d_rel is None:
        return "unresolved", "the direct engine has no estimate of its J error (one mesh level)"
    e_d = e_d_rel * abs(J_d)
    if e_d > tol_abs:
        return "unresolved", f"the direct engine's own J error {e_d:.3g} exceeds the tolerance {tol_abs:.3g}"
    gap, allowed = abs(J_d - J_con), tol_abs + e_con + e_d
    line = (f"J_direct = {J_d:.12g} +- {e_d:.2g}, J_con = {J_con:.12g} +- {e_con:.2g}: |gap| = {gap:.3g} "
            f"{'<=' if gap <= allowed else '>'} {allowed:.3g} (J_rel |J_con| + both bars)")
    return ("agree" if gap <= allowed else "differs"), line


def _lower_bound(J_pen, J_d, e_d_rel, J_rel):
    """A line when the direct bounded J is below the penalty J at the largest weight by more than
    the direct bar and J_rel (J(w) <= J_con for every w: a violated lower bound), else None."""
    e_d = (e_d_rel or 0.0) * abs(J_d)
    if J_d < J_pen - e_d - J_rel * abs(J_pen):
        return (f"J_direct = {J_d:.12g} is below the penalty problem's J = {J_pen:.12g} at the largest weight, "
                f"a lower bound of the bounded cost")
    return None


def junction_distances(direct_arcs, family):
    """For each weight of ``family`` (JSON): the largest distance in t from each end of each of its
    exceedance arcs to the nearest direct junction of the same side and kind (start to start, end to
    end), {weight, distance, arcs} (distance None when a side has no direct arc); [] when the direct
    solution has no arc. Nearest, not paired: a direct arc broken into pieces near its ends (points
    whose slack exceeds the active tolerance while the multiplier is still positive) leaves pieces
    that no penalty arc matches, and ``arcs`` beside the direct count shows it."""
    if not direct_arcs:
        return []
    out = []
    for m in family["members"]:
        worst = 0.0
        for b in m["arcs"]:
            same = [a for a in direct_arcs if a["side"] == b["side"]]
            if not same:
                worst = None
                break
            worst = max(worst, min(abs(a["t_start"] - b["t_start"]) for a in same),
                        min(abs(a["t_end"] - b["t_end"]) for a in same))
        out.append({"weight": m["weight"], "distance": worst, "arcs": len(m["arcs"])})
    return out


def junction_note(pair):
    """A note when the junction times at the largest weight differ by more than the direct arcs'
    error bars plus the penalty arcs' last change (their own error): what was shown, not a verdict."""
    js = [j for j in pair["junctions"] if j["distance"] is not None]
    if not js or not pair["direct_arcs"]:
        return None
    bar = max(max(a["t_start_err"], a["t_end_err"]) for a in pair["direct_arcs"])
    last, moved = js[-1]["distance"], pair.get("penalty_arc_change") or 0.0
    if last <= bar + moved:
        return None
    return (f"direct {pair['index']} vs family {pair['family']}: the junction times lie up to {last:.3g} from the "
            f"penalty arcs' at w = {js[-1]['weight']:g}, beyond the direct error bars ({bar:.2g}) and the penalty "
            f"arcs' last change ({moved:.2g}); {len(pair['direct_arcs'])} direct arc(s) against {js[-1]['arcs']}")


def arc_change(family):
    """The largest move of an exceedance arc's end between the family's last two weights (None when
    fewer than two weights or the arc counts differ): the penalty junctions' own error estimate."""
    if len(family["members"]) < 2:
        return None
    a, b = family["members"][-2]["arcs"], family["members"][-1]["arcs"]
    if len(a) != len(b):
        return None
    return max((max(abs(x["t_start"] - y["t_start"]), abs(x["t_end"] - y["t_end"])) for x, y in zip(a, b)), default=0.0)


def _away(s, junctions, tf):
    """Mask of the normalised times ``s`` farther than :data:`JUNCTION_MARGIN` from every junction."""
    keep = np.ones(s.size, bool)
    for tj in junctions:
        keep &= np.abs(s - tj / tf) > JUNCTION_MARGIN
    return keep


def costate_and_multiplier_gaps(sol, extremal):
    """(costate gap, multiplier gap) away from the direct arcs' junctions at the direct points'
    t / tf, the penalty solution's series interpolated there: max |difference| over max |penalty
    costate| (:func:`ocp.curves.costate_gap`) and over max |direct multiplier| (None where a side
    lacks the series)."""
    b = sol.get("bounds") or {}
    tf = float(sol["tf"])
    junctions = [t for a in b.get("arcs", []) for t in (a["t_start"], a["t_end"])]
    cs, ci = sol.get("costates") or {}, extremal.get("costates") or {}
    lam_gap = mu_gap = None
    if cs.get("t") and ci.get("t"):
        s = np.asarray(cs["t"], float) / tf
        keep = _away(s, junctions, tf)
        ti = np.asarray(ci["t"], float)
        if keep.any():
            lam_gap = costate_gap(s[keep], tuple(np.asarray(cs[k], float)[keep] for k in ("lambda_x", "lambda_y")),
                                  ti / ti[-1], (ci["lambda_x"], ci["lambda_y"]))
    mult, pen = b.get("multipliers") or {}, extremal.get("penalty") or {}
    if mult.get("t") and pen.get("t"):
        s = np.asarray(mult["t"], float) / tf
        keep = _away(s, junctions, tf)
        tp = np.asarray(pen["t"], float)
        nu = np.asarray(mult["gamma"], float)[keep]
        if keep.any() and np.max(np.abs(nu)) > 0:
            mu = np.interp(s[keep], tp / tp[-1], np.asarray(pen["multiplier"], float))
            mu_gap = float(np.max(np.abs(mu - nu)) / np.max(np.abs(nu)))
    return lam_gap, mu_gap


def judge_bounded(indirect, direct, tol, L_ref, H_scale=1.0, curves=None):
    """Compare the continuation's section with the direct engine's bounded one. Returns a
    :class:`~compare.judging.judge.Comparison` (its usual keys, plus ``bounded``: per pair the
    J comparison, the junction distances per weight and the costate and multiplier gaps)."""
    curves = curves or Curves()
    cont = indirect.get("continuation") or {}
    families = {f["index"]: f for f in cont.get("families", [])}
    extremals = list(indirect.get("extremals", []))
    sols = [s for s in direct.get("solutions", []) if s.get("success")]
    failures = engine_failures(indirect, direct)
    if indirect.get("status") == NOT_COMPARABLE:
        failures = [indirect.get("message", "not comparable")] + [f for f in failures if "indirect" not in f]
    matches = match_solutions(sols, extremals, L_ref, tol.match_path, tol.match_J_rel, curves) if not failures else []
    pairs = [_pair(k, s, m, extremals, families, tol, H_scale) for k, (s, m) in enumerate(zip(sols, matches))]
    best_f = cont.get("best_family")
    cand = next((i for i, e in enumerate(extremals) if e.get("family") == best_f), None) if best_f is not None else None
    ex_best = (families.get(best_f) or {}).get("extrapolation")
    gc = {"extremal": cand, "J": ex_best.get("estimate") if ex_best else None,
          "J_error": ex_best.get("error") if ex_best else None, "family": best_f,
          "direct_best": None, "direct_best_J": None, "direct_best_is_it": False}
    if sols:
        k = min(range(len(sols)), key=lambda i: sols[i]["J"])
        gc.update(direct_best=k, direct_best_J=sols[k]["J"])
    verdicts = {"global": _global(failures, pairs, gc, ex_best, sols, tol),
                "minima": _minima(failures, pairs, extremals, sols, families)}
    if pairs and gc["direct_best"] is not None:
        gc["direct_best_is_it"] = bool(pairs[gc["direct_best"]]["extremal"] == cand
                                       and verdicts["global"]["verdict"] == "agree")
    v, reasons = headline(verdicts)
    bounded = {"flight_path_max": cont.get("flight_path_max"), "weights": cont.get("weights"),
               "extrapolation": ex_best, "pairs": [p["bounded"] for p in pairs if p.get("bounded")]}
    notes = [n for n in (junction_note(p) for p in bounded["pairs"]) if n]
    return Comparison(verdict=v, reasons=reasons, verdicts=verdicts, warnings=list(direct.get("warnings") or []),
                      notes=notes, flags={}, pairs=pairs, global_candidate=gc, bounded=bounded)


def _pair(k, sol, m, extremals, families, tol, H_scale):
    """One converged direct solution, its matched family (``m``: the extremal's index at the
    largest weight, or None) and, when matched, the J class and the junction and costate reports."""
    entry = {"index": k, "J": sol["J"], "extremal": m, "is_local_min": sol.get("is_local_min"),
             "error_estimate": sol.get("error_estimate"), "status": sol.get("status")}
    if m is None:
        H = sol.get("hamiltonian_max_abs")
        if H is not None and not float(H) / H_scale <= tol.hamiltonian:
            entry["not_resolved"] = f"max |H| = {float(H) / H_scale:.3g} > {tol.hamiltonian:.3g} (0 on an extremal)"
        return entry
    fam = families.get(extremals[m].get("family")) or {"members": [], "extrapolation": None}
    e_d = (sol.get("error_estimate") or {}).get("J_rel")
    cls, line = _J_class(fam.get("extrapolation"), float(sol["J"]), e_d, tol.J_rel)
    low = _lower_bound(float(extremals[m]["J"]), float(sol["J"]), e_d, tol.J_rel)
    if low:
        cls, line = "differs", line + "; " + low
    arcs = (sol.get("bounds") or {}).get("arcs", [])
    lam_gap, mu_gap = costate_and_multiplier_gaps(sol, extremals[m])
    entry.update(family=extremals[m].get("family"), J_class=cls, J_line=line,
                 bounded={"index": k, "family": extremals[m].get("family"), "J_class": cls, "J_line": line,
                          "direct_arcs": arcs, "junctions": junction_distances(arcs, fam),
                          "penalty_arc_change": arc_change(fam),
                          "costate_gap_away_from_junctions": lam_gap, "multiplier_gap_away_from_junctions": mu_gap,
                          "tf_direct": sol["tf"], "tf_penalty": extremals[m]["tf"],
                          "max_violation_between_points": (sol.get("bounds") or {}).get("max_violation_between_points")})
    return entry


def _global(failures, pairs, gc, ex_best, sols, tol):
    if failures:
        return verdict("inconclusive", failures)
    if gc["extremal"] is None:
        return verdict("inconclusive", ["no followed extremal without a conjugate point at the largest weight: the "
                                        "continuation has no global candidate"])
    best = pairs[gc["direct_best"]]
    if best["extremal"] == gc["extremal"]:
        cls, line = best["J_class"], best["J_line"]
        if cls == "agree":
            return verdict("agree", [])
        if cls == "differs":
            return verdict("disagree", [f"the global minimum, direct {best['index']} vs family {gc['family']}: {line}"])
        return verdict("inconclusive", [f"unresolved: the global minimum, direct {best['index']} vs family "
                                        f"{gc['family']}: {line}"])
    J_d = float(sols[gc["direct_best"]]["J"])
    e_rel = (best.get("error_estimate") or {}).get("J_rel")
    cls, line = _J_class(ex_best, J_d, e_rel, tol.J_rel)
    where = (f"matched to family {best.get('family')}" if best["extremal"] is not None else "with no followed extremal")
    if cls == "unresolved":
        return verdict("inconclusive", [f"unresolved: the direct best (direct {best['index']}, {where}) against the "
                                        f"best family {gc['family']}: {line}"])
    if cls == "agree":
        return verdict("inconclusive", [f"the direct best (direct {best['index']}, {where}) and the best family "
                                        f"{gc['family']} are distinct minima whose costs agree within the bars: {line}"])
    if best.get("not_resolved"):
        return verdict("inconclusive", [f"the direct best (direct {best['index']}) has no followed extremal and is not "
                                        f"resolved as one: {best['not_resolved']}"])
    return verdict("disagree", [f"the direct best (direct {best['index']}, {where}) is not the best family "
                                f"{gc['family']}: {line}"])


def _minima(failures, pairs, extremals, sols, families):
    if failures:
        return verdict("inconclusive", failures)
    differs = [f"direct {p['index']} vs family {p['family']}: {p['J_line']}" for p in pairs if p.get("J_class") == "differs"]
    if differs:
        return verdict("disagree", differs)
    matched = {p["extremal"] for p in pairs if p["extremal"] is not None}
    lost = {i: (families.get(e.get("family")) or {}).get("lost") for i, e in enumerate(extremals)}
    missing = [f"family {e.get('family')} (J(w) = {e['J']:.10g} at the largest weight, chi(0) = {e['chi0']:.6g} rad) is a "
               f"minimum with no direct counterpart" for i, e in enumerate(extremals)
               if e.get("local_min") and i not in matched and lost[i] is None]
    # a family lost on the way is no evidence of a bounded minimum: its J(w) stops short of the bound
    unresolved = [f"family {e.get('family')} was lost at w = {lost[i]:g} (its last J(w) = {e['J']:.10g}): it shows "
                  f"no minimum of the bounded problem" for i, e in enumerate(extremals)
                  if e.get("local_min") and i not in matched and lost[i] is not None]
    for p in pairs:
        if p["extremal"] is None and p["is_local_min"] is not False:
            line = f"direct {p['index']} (J = {p['J']:.10g}) has no followed extremal"
            (unresolved if p.get("not_resolved") else missing).append(
                line + (f" but is not resolved as one: {p['not_resolved']}" if p.get("not_resolved") else ""))
    if missing:
        return verdict("incomplete", missing)
    unresolved += [f"direct {p['index']} vs family {p['family']}: {p['J_line']}" for p in pairs
                   if p.get("J_class") == "unresolved"]
    if unresolved:
        return verdict("unresolved", unresolved)
    return verdict("matched")
