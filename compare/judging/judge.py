"""The verdicts: do the two engines agree on a case, and on which minima?

Input: the indirect engine's JSON (``extremals`` sorted by J, each with ``local_min`` and
``conjugate``), the direct engine's JSON (``solutions`` from its multi-start, each with its own
``error_estimate`` from its mesh refinement, and ``warm_starts``: one solve started on each
indirect extremal), and :class:`~compare.tolerances.Tolerances`.

Every converged direct solution is matched to the indirect extremal it is (path within
``match_path`` and J within ``match_J_rel``: on a rough DEM distinct minima lie close together,
and a nearby path at another cost is another solution). A matched pair's differences (J, tf,
path, costates) are then classed, check by check: within tolerance; ``differs`` (beyond
tolerance, and the direct engine's own estimate of its error in that quantity is within the
tolerance, so the difference is resolved); ``unresolved`` (beyond tolerance, but the direct
engine's estimate is not within it either: its mesh cannot tell). The verdicts
(:mod:`compare.judging.verdicts`) follow: ``global`` from the pair of the global candidate (the
cheapest extremal without a conjugate point) and the direct engine's best solution, ``minima``
from every pair and every minimum without a counterpart. A direct minimum without one whose |H|
exceeds the tolerance (H = 0 along every extremal of the free-time problem, Eq. 22) is no evidence
of a missed extremal: it makes the minima ``unresolved`` (``incomplete`` is kept for a minimum
resolved as an extremal that the other engine lacks), and as the direct best the global verdict
``inconclusive``.

What may change the answer is a warning (the mesh cap reached, |H| over tolerance, IPOPT's
acceptable-level stops, a start that raised, an extremal the direct engine cannot hold, a reduced
Hessian that is not positive definite); what explains it is a note (extremals with conjugate
points, and what the direct engine does when started on them: the paper's extremals A and B).
"""
from compare.engines import ENGINE_CRASHED, ENGINE_RAISED, ENGINE_TIMED_OUT
from ocp.curves import resample_by_arclength

from .match import Curves, compare_pair, curve_distance, is_same_solution, match_solutions
from .verdicts import headline, verdict

PAIR_CHECKS = ("J_rel", "tf_rel", "path", "costate_rel")
ACCEPTABLE = "Solved_To_Acceptable_Level"  # IPOPT's stop at its looser "acceptable" tolerances


class Comparison(dict):
    """What :func:`judge` returns: a dict (``verdict``, ``reasons``, ``verdicts``, ``warnings``,
    ``notes``, ``flags``, ``pairs``, ``global_candidate``) with a repr of a few lines for a REPL."""

    def __repr__(self):
        gc = self.get("global_candidate") or {}
        v = self.get("verdicts") or {}
        return (f"Comparison(verdict={self.get('verdict')!r}, global={(v.get('global') or {}).get('verdict')!r}, "
                f"minima={(v.get('minima') or {}).get('verdict')!r}, reasons={len(self.get('reasons', []))}, "
                f"warnings={len(self.get('warnings', []))}, pairs={len(self.get('pairs', []))},\n"
                f"           global_candidate={gc.get('extremal')} (J={gc.get('J')}), "
                f"direct_best_J={gc.get('direct_best_J')}, direct_best_is_it={gc.get('direct_best_is_it')})")


def judge(indirect, direct, tol, L_ref, H_scale=1.0, curves=None, terrain_kind=None):
    """Compare the engines' JSON sections. Returns a :class:`Comparison`. ``L_ref`` is the length
    scale of path distances (the extent's diagonal); ``H_scale`` the size of (1-K) + K M that
    Hamiltonian residuals are relative to. ``curves``: a :class:`~compare.judging.match.Curves`
    of these sections' paths, some perhaps computed ahead (:func:`compare.run.run_case` fills
    the extremals' while the direct engine runs). ``terrain_kind`` (the case's terrain.kind) names
    the remedy of a terrain under-resolved for its spline."""
    curves = curves or Curves()
    extremals = list(indirect.get("extremals", []))
    sols = [s for s in direct.get("solutions", []) if s.get("success")]
    failures = engine_failures(indirect, direct)
    pairs = [_pair(k, s, m, extremals, tol, L_ref, H_scale, curves)
             for k, (s, m) in enumerate(zip(sols, match_solutions(sols, extremals, L_ref, tol.match_path,
                                                                   tol.match_J_rel, curves)))]
    holds = _holds(extremals, direct, tol, L_ref, curves)
    gc = _global_candidate(extremals, sols, pairs, tol)
    flags = _flags(pairs, holds, sols, direct, tol)
    verdicts = {"global": _global_verdict(failures, extremals, sols, pairs, gc, tol),
                "minima": _minima_verdict(failures, extremals, sols, pairs, holds)}
    v, reasons = headline(verdicts)
    warnings = list(direct.get("warnings") or []) + _warnings(flags, pairs, indirect, terrain_kind)
    return Comparison(verdict=v, reasons=reasons, verdicts=verdicts, warnings=warnings,
                      notes=_notes(flags, gc), flags=flags, pairs=pairs, global_candidate=gc)


# ---------------------------------------------------------------- what failed
def engine_failures(indirect, direct):
    """Reasons nothing can be compared: an engine that failed or found nothing, each naming the
    engine, its status or exception, and its message."""
    out = []
    for name, sec, found, what in (("indirect", indirect, bool(indirect.get("extremals")), "no extremal to the goal"),
                                   ("direct", direct, any(s.get("success") for s in direct.get("solutions", [])),
                                    "no converged solution")):
        if found:
            continue
        status, msg = sec.get("status"), sec.get("message") or "no message"
        if status == ENGINE_RAISED:
            out.append(f"the {name} engine raised {msg}")
        elif status in (ENGINE_CRASHED, ENGINE_TIMED_OUT):
            out.append(f"the {name} engine did not finish (status {status}: {msg})")
        else:
            out.append(f"the {name} engine found {what} (status {status}: {msg})")
    return out


# ---------------------------------------------------------------- pairs
def _pair(k, sol, m, extremals, tol, L_ref, H_scale, curves):
    """One converged direct solution: its match and, when matched, its differences, each check
    classed (see the module docstring) against the solution's own ``error_estimate``."""
    entry = {"index": k, "J": sol["J"], "extremal": m, "is_local_min": sol.get("is_local_min"),
             "error_estimate": sol.get("error_estimate"), "status": sol.get("status")}
    if m is None:  # no extremal to compare with: is it one at all? H = 0 along every extremal (Eq. 22)
        H = sol.get("hamiltonian_max_abs")
        if H is not None and not float(H) / H_scale <= tol.hamiltonian:
            entry["not_resolved"] = (f"max |H| = {float(H) / H_scale:.3g} > {tol.hamiltonian:.3g} (0 on an extremal) at "
                                     f"N = {sol.get('intervals')}"
                                     + ("" if sol.get("refine_converged", True) else ", its refinement stopped short"))
        return entry
    diff = compare_pair(sol, extremals[m], L_ref, curves)
    for h in ("hamiltonian_direct", "hamiltonian_indirect"):
        if diff.get(h) is not None:
            diff[h] = float(diff[h]) / H_scale
    est = sol.get("error_estimate") or {}
    differs, unresolved = [], []
    for c in PAIR_CHECKS:
        v, t = diff.get(c), getattr(tol, c)
        if v is None or v <= t:
            continue
        e = est.get(c)
        line = f"{c} = {v:.3g} > {t:.3g}"
        if e is not None and e <= t:
            differs.append(line)
        else:
            unresolved.append(line + (f", the direct engine's own estimate of its error is {e:.3g}" if e is not None
                                      else ", the direct engine has no estimate of its error (one mesh level)"))
    entry.update(differences=diff, differs=differs, unresolved=unresolved,
                 within_tolerance=not differs and not unresolved,
                 hamiltonian_over=[f"{h} = {diff[h]:.3g} > {tol.hamiltonian:.3g}"
                                   for h in ("hamiltonian_direct", "hamiltonian_indirect")
                                   if diff.get(h) is not None and not diff[h] <= tol.hamiltonian])
    return entry


def _holds(extremals, direct, tol, L_ref, curves):
    """For each extremal: whether the direct engine, started on it, stays on it (None: not
    started), and the J it converged to."""
    out = []
    by_ex = {w["extremal"]: _warm_solution(w, direct) for w in direct.get("warm_starts", [])}
    for i, ex in enumerate(extremals):
        sol = by_ex.get(i)
        held = None
        if sol is not None and sol.get("success"):
            d = curve_distance(curves(sol["path"]), curves(ex["path"])) / L_ref
            held = bool(is_same_solution(sol, ex, d, tol.match_path, tol.match_J_rel))
        elif sol is not None:
            held = False
        out.append({"extremal": i, "J": ex["J"], "held_by_direct": held, "conjugate": ex.get("conjugate"),
                    "direct_J": sol.get("J") if sol and sol.get("success") else None})
    return out


def _warm_solution(w, direct):
    """A warm start's solution, by its index into ``direct["solutions"]``."""
    i = w["solution_index"]
    if i is None or not w.get("success", True):
        return {"success": False, "status": w.get("status"), "J": w.get("J")}
    return direct["solutions"][i]


def _global_candidate(extremals, sols, pairs, tol):
    """The cheapest extremal without a conjugate point, and whether the direct engine's best
    solution is it (matched to it, J within J_rel)."""
    cand = next((i for i, ex in enumerate(extremals) if ex.get("local_min")), None)
    gc = {"extremal": cand, "J": extremals[cand]["J"] if cand is not None else None,
          "direct_best_is_it": False, "direct_best_J": None, "direct_best": None}
    if sols:
        best = min(range(len(sols)), key=lambda k: sols[k]["J"])
        gc.update(direct_best=best, direct_best_J=sols[best]["J"])
        gc["direct_best_is_it"] = bool(cand is not None and pairs[best]["extremal"] == cand
                                       and abs(sols[best]["J"] - gc["J"]) <= tol.J_rel * abs(gc["J"]))
    return gc


# ---------------------------------------------------------------- the verdicts
def _global_verdict(failures, extremals, sols, pairs, gc, tol):
    if failures:
        return verdict("inconclusive", failures)
    cand = gc["extremal"]
    if cand is None:
        return verdict("inconclusive", ["every extremal has a conjugate point: the indirect engine has no "
                                        "global candidate"])
    best = pairs[gc["direct_best"]]
    if best["extremal"] == cand:
        if best["differs"]:
            return verdict("disagree", [f"the global minimum, direct {best['index']} vs extremal {cand}: "
                                        + "; ".join(best["differs"])])
        if best["unresolved"]:
            return verdict("inconclusive", [f"the global minimum, direct {best['index']} vs extremal {cand}, "
                                            f"is unresolved: " + "; ".join(best["unresolved"])])
        return verdict("agree")
    Jb, Jc = gc["direct_best_J"], gc["J"]
    est = (best.get("error_estimate") or {}).get("J_rel")
    cand_pair = next((p for p in pairs if p["extremal"] == cand), None)
    if abs(Jb - Jc) <= max(tol.J_rel, est or 0.0) * abs(Jc):
        return verdict("inconclusive", [
            f"the direct engine's best solution (direct {best['index']}, J = {Jb:.10g}) and the global candidate, "
            f"extremal {cand} (J = {Jc:.10g}), are distinct minima whose costs differ by "
            f"{abs(Jb - Jc) / abs(Jc):.3g} (relative), within the resolution max(J_rel, the direct estimate) = "
            f"{max(tol.J_rel, est or 0.0):.3g}: the engines cannot tell which is global"])
    if best.get("not_resolved"):  # no evidence it is a solution of the continuous problem at all
        return verdict("inconclusive", [f"the direct engine's best solution (direct {best['index']}, J = {Jb:.10g}) has no "
                                        f"indirect counterpart and is not resolved as an extremal: {best['not_resolved']}"])
    where = (f"matched to extremal {best['extremal']}" if best["extremal"] is not None
             else "with no indirect counterpart")
    found = ("; the direct engine also has the candidate" if cand_pair is not None
             else "; the direct engine has no solution matching the candidate")
    return verdict("disagree", [f"the direct engine's best solution (direct {best['index']}, J = {Jb:.10g}, {where}) "
                                f"is not the global candidate, extremal {cand} (J = {Jc:.10g}){found}"])


def _minima_verdict(failures, extremals, sols, pairs, holds):
    if failures:
        return verdict("inconclusive", failures)
    differs = _pair_lines(pairs, "differs")
    if differs:
        return verdict("disagree", differs)
    missing = []
    J_min = min(ex["J"] for ex in extremals)
    not_extremals = []  # unmatched direct minima that are not resolved as extremals: no evidence either way
    for p in pairs:
        if p["extremal"] is None and p["is_local_min"] is not False:
            sol = sols[p["index"]]
            x, y = _midpoint(sol["path"])
            cheaper = " (cheaper than every extremal)" if sol["J"] < J_min else ""
            where = (f"direct {p['index']} (J = {sol['J']:.10g}{cheaper}, through (x, y) = ({x:.4g}, {y:.4g}) "
                     f"at half its length)")
            if p.get("not_resolved"):
                not_extremals.append(f"{where} has no indirect extremal but is not resolved as one: "
                                     f"{p['not_resolved']}")
            else:
                missing.append(f"{where} is a minimum with no indirect extremal")
    matched = {p["extremal"] for p in pairs if p["extremal"] is not None}
    for h in holds:
        ex = extremals[h["extremal"]]
        if ex.get("local_min") and h["extremal"] not in matched:
            went = ("was not started on it" if h["held_by_direct"] is None else
                    f"started on it, converged to J = {h['direct_J']:.10g}" if h["direct_J"] is not None
                    else "started on it, did not converge")
            missing.append(f"extremal {h['extremal']} (J = {ex['J']:.10g}, chi(0) = {ex['chi0']:.6g} rad) is a minimum "
                           f"with no direct counterpart: the direct engine {went}")
    if missing:
        return verdict("incomplete", missing)
    unresolved = _pair_lines(pairs, "unresolved") + not_extremals
    if unresolved:
        return verdict("unresolved", unresolved)
    return verdict("matched")


def _pair_lines(pairs, key):
    """One line per pair with failed checks under ``key`` ("differs", "unresolved")."""
    return [f"direct {p['index']} vs extremal {p['extremal']}: " + "; ".join(p[key]) for p in pairs if p.get(key)]


def _midpoint(path):
    """The point at half a path's polyline length."""
    x, y = resample_by_arclength(path["x"], path["y"], 3)[1]
    return float(x), float(y)


# ---------------------------------------------------------------- warnings and notes
def _flags(pairs, holds, sols, direct, tol):
    """The machine-readable findings behind the warnings and notes."""
    conj, cannot = [], []
    for h in holds:
        ex = h["conjugate"]
        info = {k: h[k] for k in ("extremal", "J", "held_by_direct", "direct_J")}
        if ex:
            info.update(time=ex["time"], x=ex["x"], y=ex["y"],
                        direct_leaves_for_cheaper=bool(h["held_by_direct"] is False and h["direct_J"] is not None
                                                       and h["direct_J"] < h["J"]))
            conj.append(info)
        elif h["held_by_direct"] is False:
            cannot.append(info)
    return {"conjugate_point": conj, "direct_cannot_hold": cannot,
            "unmatched_direct": [{"index": p["index"], "J": p["J"]} for p in pairs if p["extremal"] is None],
            "reduced_hessian_not_pd": [{"index": k, "min_eig": s["reduced_hessian_min_eig"]} for k, s in enumerate(sols)
                                       if s.get("reduced_hessian_min_eig") is not None
                                       and not s["reduced_hessian_min_eig"] > tol.reduced_hessian],
            "pair_disagreement": [{"index": p["index"], "extremal": p["extremal"], "failed": p["differs"]}
                                  for p in pairs if p.get("differs")],
            "pair_unresolved": [{"index": p["index"], "extremal": p["extremal"], "failed": p["unresolved"]}
                                for p in pairs if p.get("unresolved")],
            "hamiltonian_residual": [{"index": p["index"], "extremal": p["extremal"], "exceeded": p["hamiltonian_over"]}
                                     for p in pairs if p.get("hamiltonian_over")],
            "acceptable_level": [{"index": k, "intervals": s.get("intervals")} for k, s in enumerate(sols)
                                 if s.get("status") == ACCEPTABLE],
            "under_resolved": under_resolved(direct)}


GRID_KINDS = ("grid", "sample")  # terrain kinds read from a lattice (smoothed and thinned as such)


def _warnings(flags, pairs, indirect, terrain_kind=None):
    """What may change the answer, most severe first: the mesh cap, unresolved pairs, a scan
    that could neither separate nor exclude crossings at a turning point of its miss, |H| over
    tolerance, acceptable-level stops, extremals the direct engine cannot hold, reduced Hessians
    that are not positive definite."""
    out = []
    ur = flags["under_resolved"]
    if ur and ur.get("transcription") == "trapezoidal":  # the cap is the transcription's, not the terrain's
        out.append(f"{ur['capped']} of {ur['solutions']} direct solutions stopped at the mesh cap "
                   f"({ur['cap']}) before meeting their refinement targets: the trapezoidal transcription is "
                   f"order 2, so tight targets need more intervals than the cap on any terrain (hermite-simpson "
                   f"or collocation reach them on far coarser meshes)")
    elif ur:
        out.append(f"{ur['capped']} of {ur['solutions']} direct solutions stopped at the mesh cap "
                   f"({ur['cap']}) before meeting their refinement targets: the terrain is under-resolved for "
                   f"the spline (its curvature varies within a collocation interval). "
                   + ("Low-pass it (terrain.smooth) or thin it (terrain.stride), or raise the cap"
                      if terrain_kind in GRID_KINDS or terrain_kind is None else
                      "Use its closed form (terrain.exact = true) or a finer lattice (terrain.spacing), or raise "
                      "the cap"))
    for u in flags["pair_unresolved"]:
        out.append(f"direct {u['index']} vs extremal {u['extremal']} is unresolved: " + "; ".join(u["failed"]))
    turns = ((indirect.get("scan") or {}).get("unresolved_turns")) or []
    if turns:
        out.append(f"the indirect scan could neither separate nor exclude crossings of the goal at "
                   f"{len(turns)} turning point(s) of its miss near zero (chi(0) = "
                   + ", ".join(f"{t:.9g}" for t in turns) + " rad): an extremal may be missed there (a double root)")
    for h in flags["hamiltonian_residual"]:
        out.append(f"direct {h['index']} vs extremal {h['extremal']}: Hamiltonian residual " + "; ".join(h["exceeded"]))
    if flags["acceptable_level"]:
        ks = [a["index"] for a in flags["acceptable_level"]]
        Ns = sorted({a["intervals"] for a in flags["acceptable_level"]})
        out.append(f"direct {', '.join(map(str, ks))}: IPOPT stopped at its acceptable level ({ACCEPTABLE}), "
                   f"not at its tolerance, on the finest mesh (N = {', '.join(map(str, Ns))})")
    for c in flags["direct_cannot_hold"]:
        out.append(f"extremal {c['extremal']} has no conjugate point but the direct engine started on it "
                   f"does not stay on it")
    for r in flags["reduced_hessian_not_pd"]:
        out.append(f"direct {r['index']}: reduced Hessian not positive definite (min eigenvalue {r['min_eig']:.3g})")
    return out


def _notes(flags, gc):
    """What explains the answer: the extremals with a conjugate point (none of them is the global
    candidate, which has none by definition) and what the direct engine does started on each."""
    out = []
    for c in flags["conjugate_point"]:
        if c["held_by_direct"] is None:
            leaves = "the direct engine was not started on it"
        elif c["held_by_direct"]:
            leaves = "the direct engine, started on it, stays on it"
        elif c["direct_leaves_for_cheaper"]:
            leaves = f"the direct engine, started on it, leaves it for a cheaper path (J = {c['direct_J']:.10g})"
        else:
            leaves = "the direct engine, started on it, leaves it"
        out.append(f"extremal {c['extremal']} (J = {c['J']:.10g}) has a conjugate point at t = {c['time']:.6g}, "
                   f"(x, y) = ({c['x']:.6g}, {c['y']:.6g}); {leaves}")
    return out


def under_resolved(direct):
    """When most converged direct solutions stopped refining at the mesh cap (``max_intervals``
    or ``max_degree``) with every refined solve converged but their targets not met: ``{"capped",
    "solutions", "cap", "transcription"}``; else None."""
    sols = [s for s in direct.get("solutions", []) if s.get("success")]
    capped = [s for s in sols if s.get("refine_converged") is False
              and all(m.get("success") for m in s.get("mesh") or [])]
    if not sols or 2 * len(capped) <= len(sols):
        return None
    o = direct.get("options") or {}
    cap = (f"max_degree = {o.get('max_degree')}" if o.get("refine_by") == "degree"
           else f"max_intervals = {o.get('max_intervals')}")
    return {"capped": len(capped), "solutions": len(sols), "cap": cap, "transcription": o.get("transcription")}
