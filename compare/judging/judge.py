"""The verdict: do the two engines agree on a case?

Input: the indirect engine's JSON (``extremals`` sorted by J, each with ``local_min`` and
``conjugate``), the direct engine's JSON (``solutions`` from its multi-start, and ``warm_starts``:
one solve started on each indirect extremal), and :class:`~compare.tolerances.Tolerances`.

"disagree" when (a) the direct engine's best solution is not the global candidate (the cheapest
extremal without a conjugate point) within tolerance, (b) a converged direct minimum has no
indirect counterpart (no extremal whose path is within ``match_path`` and whose J is within
``match_J_rel``: on a rough DEM distinct minima lie close together, and a nearby path at another
cost is another solution), or (c) a matched pair differs beyond tolerance. When most direct
solutions stopped at the mesh cap without meeting refine_tol, a warning says the terrain is
under-resolved for the spline. The other flags are
warnings: extremals with conjugate points (and whether the direct engine, started on them,
leaves them for a cheaper path -- the paper's extremals A and B), extremals without conjugate
point that the direct engine cannot hold, reduced Hessians that are not positive definite,
Hamiltonian residuals above tolerance (one engine not fully converged).
"""

from .match import Curves, compare_pair, curve_distance, is_same_solution, match_solutions

PAIR_CHECKS = ("J_rel", "tf_rel", "path", "costate_rel")


def _converged(sols):
    return [s for s in sols if s.get("success")]


def _pair_failures(diff, tol):
    bad = []
    for k in PAIR_CHECKS:
        v = diff.get(k)
        if v is not None and not v <= getattr(tol, k):
            bad.append(f"{k} = {v:.3g} > {getattr(tol, k):.3g}")
    return bad


def _hamiltonian_warnings(diff, tol):
    """|H| residuals above tolerance: a sign that one engine is not fully converged. Reported as
    warnings -- the verdict is about the engines' *differences* (J, tf, path, costates)."""
    return [f"{k} = {diff[k]:.3g} > {tol.hamiltonian:.3g}" for k in ("hamiltonian_direct", "hamiltonian_indirect")
            if diff.get(k) is not None and not diff[k] <= tol.hamiltonian]


class Comparison(dict):
    """What :func:`judge` returns: a dict (``verdict``, ``reasons``, ``warnings``, ``flags``,
    ``pairs``, ``global_candidate``) with a repr of a few lines for a REPL."""

    def __repr__(self):
        gc = self.get("global_candidate") or {}
        return (f"Comparison(verdict={self.get('verdict')!r}, reasons={len(self.get('reasons', []))}, "
                f"warnings={len(self.get('warnings', []))}, pairs={len(self.get('pairs', []))},\n"
                f"           global_candidate={gc.get('extremal')} (J={gc.get('J')}), "
                f"direct_best_J={gc.get('direct_best_J')}, direct_best_is_it={gc.get('direct_best_is_it')})")


def judge(indirect, direct, tol, L_ref, H_scale=1.0, curves=None):
    """Compare the engines' JSON sections. Returns ``{"verdict", "reasons", "warnings", "flags",
    "pairs", "global_candidate"}``. ``L_ref`` is the length scale of path distances (the extent's
    diagonal); ``H_scale`` the size of (1-K) + K M that Hamiltonian residuals are relative to.
    ``curves``: a :class:`~compare.judging.match.Curves` of these sections' paths, some perhaps computed
    ahead (:func:`compare.run.run_case` fills the extremals' while the direct engine runs)."""
    curves = curves or Curves()
    extremals = list(indirect.get("extremals", []))
    direct_sols = _converged(direct.get("solutions", []))
    warm = [dict(w, solution=_warm_solution(w, direct)) for w in direct.get("warm_starts", [])]
    reasons, warnings = [], []
    flags = {"conjugate_point": [], "direct_cannot_hold": [], "unmatched_direct": [],
             "reduced_hessian_not_pd": [], "pair_disagreement": [], "hamiltonian_residual": [],
             "under_resolved": under_resolved(direct)}

    # Hamiltonian residuals relative to the integrand's size
    def scaled(d):
        for k in ("hamiltonian_direct", "hamiltonian_indirect"):
            if d.get(k) is not None:
                d[k] = float(d[k]) / H_scale
        return d

    # every converged direct solution (the warm starts' solutions are among them, by index)
    pool = list(enumerate(direct_sols))
    matches = match_solutions(direct_sols, extremals, L_ref, tol.match_path, tol.match_J_rel, curves)
    pairs = []
    for (idx, sol), m in zip(pool, matches):
        entry = {"index": idx, "J": sol["J"], "extremal": m}
        if m is None:
            flags["unmatched_direct"].append({"index": idx, "J": sol["J"]})
        else:
            diff = scaled(compare_pair(sol, extremals[m], L_ref, curves))
            entry["differences"] = diff
            bad = _pair_failures(diff, tol)
            # a pair on an extremal with a conjugate point is only a stationary value: still compared
            entry["within_tolerance"] = not bad
            if bad:
                flags["pair_disagreement"].append({"index": idx, "extremal": m, "failed": bad})
            hw = _hamiltonian_warnings(diff, tol)
            if hw:
                flags["hamiltonian_residual"].append({"index": idx, "extremal": m, "exceeded": hw})
        eig = sol.get("reduced_hessian_min_eig")
        if eig is not None and not eig > tol.reduced_hessian:
            flags["reduced_hessian_not_pd"].append({"index": idx, "min_eig": eig})
        pairs.append(entry)

    # warm starts: does the direct engine hold each extremal?
    warm_by_ex = {w["extremal"]: w["solution"] for w in warm}
    for i, ex in enumerate(extremals):
        sol = warm_by_ex.get(i)
        held = None
        if sol is not None and sol.get("success"):
            held = bool(is_same_solution(sol, ex, curve_distance(curves(sol["path"]), curves(ex["path"])) / L_ref,
                                         tol.match_path, tol.match_J_rel))
        elif sol is not None:
            held = False
        info = {"extremal": i, "J": ex["J"], "held_by_direct": held,
                "direct_J": sol.get("J") if sol and sol.get("success") else None}
        if ex.get("conjugate"):
            c = ex["conjugate"]
            info.update(time=c["time"], x=c["x"], y=c["y"],
                        direct_leaves_for_cheaper=bool(held is False and info["direct_J"] is not None
                                                       and info["direct_J"] < ex["J"]))
            flags["conjugate_point"].append(info)
        elif held is False:
            flags["direct_cannot_hold"].append(info)

    # the global candidate: cheapest extremal without a conjugate point
    cand = next((i for i, ex in enumerate(extremals) if ex.get("local_min")), None)
    gc = {"extremal": cand, "J": extremals[cand]["J"] if cand is not None else None,
          "direct_best_is_it": False, "direct_best_J": None}
    if direct_sols:
        best_k = min(range(len(pool)), key=lambda k: pool[k][1]["J"])
        gc["direct_best_J"] = pool[best_k][1]["J"]
        gc["direct_best_is_it"] = bool(cand is not None and matches[best_k] == cand
                                   and abs(pool[best_k][1]["J"] - extremals[cand]["J"])
                                   <= tol.J_rel * abs(extremals[cand]["J"]))

    if not extremals:
        why = indirect.get("message")
        reasons.append("the indirect engine found no extremal to the goal" + (f" ({why})" if why else ""))
    elif cand is None:
        reasons.append("every extremal has a conjugate point: no global candidate")
    if not direct_sols:
        reasons.append("the direct engine found no converged solution")
    if extremals and cand is not None and direct_sols and not gc["direct_best_is_it"]:
        reasons.append(f"the direct engine's best solution (J = {gc['direct_best_J']:.10g}) is not the global "
                       f"candidate, extremal {cand} (J = {gc['J']:.10g})")
    J_min = min((ex["J"] for ex in extremals), default=None)
    for u in flags["unmatched_direct"]:
        cheaper = " (cheaper than every extremal)" if J_min is not None and u["J"] < J_min else ""
        reasons.append(f"direct minimum (direct {u['index']}, J = {u['J']:.10g}){cheaper} has no indirect "
                       f"counterpart")
    for p in flags["pair_disagreement"]:
        reasons.append(f"direct {p['index']} vs extremal {p['extremal']}: " + "; ".join(p["failed"]))
    for c in flags["conjugate_point"]:
        if c["held_by_direct"] is None:
            leaves = "the direct engine was not started on it"
        elif c["held_by_direct"]:
            leaves = "the direct engine, started on it, stays on it"
        elif c["direct_leaves_for_cheaper"]:
            leaves = f"the direct engine, started on it, leaves it for a cheaper path (J = {c['direct_J']:.10g})"
        else:
            leaves = "the direct engine, started on it, leaves it"
        warnings.append(f"extremal {c['extremal']} (J = {c['J']:.10g}) has a conjugate point at t = {c['time']:.6g}, "
                        f"(x, y) = ({c['x']:.6g}, {c['y']:.6g}); {leaves}")
    for c in flags["direct_cannot_hold"]:
        warnings.append(f"extremal {c['extremal']} has no conjugate point but the direct engine started on it "
                        f"does not stay on it")
    for h in flags["hamiltonian_residual"]:
        warnings.append(f"direct {h['index']} vs extremal {h['extremal']}: Hamiltonian residual "
                        + "; ".join(h["exceeded"]))
    ur = flags["under_resolved"]
    if ur and ur.get("transcription") == "trapezoidal":  # the cap is the transcription's, not the terrain's
        warnings.append(f"{ur['capped']} of {ur['solutions']} direct solutions stopped at the mesh cap "
                        f"({ur['cap']}) without meeting refine_tol: the trapezoidal transcription is order 2, "
                        f"so a tight refine_tol needs more intervals than the cap on any terrain (hermite-simpson "
                        f"or collocation reach it on far coarser meshes)")
    elif ur:
        warnings.append(f"{ur['capped']} of {ur['solutions']} direct solutions stopped at the mesh cap "
                        f"({ur['cap']}) without meeting refine_tol: the terrain is under-resolved for the spline "
                        f"(its curvature varies within a collocation interval). Low-pass it (terrain.smooth) or "
                        f"thin it (terrain.stride): on the Jacksboro DEM's full lattice, smooth = 0.15 km turned "
                        f"\"disagree\" into \"agree\" (the shipped case jacksboro-smooth)")
    for r in flags["reduced_hessian_not_pd"]:
        warnings.append(f"direct {r['index']}: reduced Hessian not positive definite "
                        f"(min eigenvalue {r['min_eig']:.3g})")
    return Comparison(verdict="disagree" if reasons else "agree", reasons=reasons, warnings=warnings,
                      flags=flags, pairs=pairs, global_candidate=gc)


def under_resolved(direct):
    """When most converged direct solutions stopped refining at the mesh cap (``max_intervals``
    or ``max_degree``) with every refined solve converged but refine_tol not met: ``{"capped",
    "solutions", "cap", "transcription"}``; else None."""
    sols = _converged(direct.get("solutions", []))
    capped = [s for s in sols if s.get("refine_converged") is False
              and all(m.get("success") for m in s.get("mesh") or [])]
    if not sols or 2 * len(capped) <= len(sols):
        return None
    o = direct.get("options") or {}
    cap = (f"max_degree = {o.get('max_degree')}" if o.get("refine_by") == "degree"
           else f"max_intervals = {o.get('max_intervals')}")
    return {"capped": len(capped), "solutions": len(sols), "cap": cap, "transcription": o.get("transcription")}


def _warm_solution(w, direct):
    """A warm start's solution, by its index into ``direct["solutions"]``."""
    i = w["solution_index"]
    if i is None or not w.get("success", True):
        return {"success": False, "status": w.get("status"), "J": w.get("J")}
    return direct["solutions"][i]
