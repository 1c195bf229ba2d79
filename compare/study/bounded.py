"""``tfcheck study`` of a case with hard bounds ([constraints]): the direct transcriptions'
convergence when the solution has arcs on a bound, measured against the direct engine's own
solution on a much finer mesh.

The indirect engine takes a bound only as a penalty, so it has no extremal of the bounded
problem to compare against. The reference is therefore a direct solve,
:data:`REFERENCE_MESH` (Hermite-Simpson on N = 1600), at least
:data:`REFERENCE_FINER` times finer than any row. Its error bar is its own last refinement step:
the change of J (tf, each junction time) from the same transcription on half its intervals. The
reference cannot certify an error within :data:`compare.study.orders.FLOOR_MARGIN` times that
error bar. Such rows are *below the floor* and stay out of the fitted orders.

Every row is one :class:`ocp.direct.DirectProblem` solve (transcription, degree, N) from the best
minimum's path and costates (``start``; by default the cheapest minimum of
:func:`ocp.direct.solve_direct` on :data:`START_INTERVALS` intervals without refinement: on
two-hills-flight-path-bound the straight line ends in a zig-zag minimum, J = 3.73 at Legendre d = 3,
N = 50). A row whose
path is further than the judge's ``match_path`` from the reference's, as curves, is on another
minimum (``same_minimum`` false) and is not fitted. Errors:

    J_error = |J - J_ref| / J_ref,  tf_error = |tf - tf_ref| / tf_ref,
    junction error = |t_j - t_j,ref| / tf_ref  for each junction j of the reference's arcs.

A junction is an arc's end inside (0, tf) on the flight-path bound (:func:`flight_path_arcs`). A
control point is on the arc when its slack gamma_max - |gamma| is below the engine's
:data:`ocp.direct.bounds.ARC_SLACK`. The junction lies between the arc's last point and the first
point off it, where the off-arc slack, extrapolated linearly from that point and the next, reaches
0. gamma leaves the bound linearly there (chi is continuous, its rate jumps), so the extrapolation
adds O(h^2) to the discrete solution's own error at the junction, where the midpoint between the
points would add O(h) (:func:`ocp.direct.bounds.arcs` takes that midpoint; the study records the
engine's arcs as ``engine_arcs``). A row's arcs are matched to the reference's
(:func:`match_junctions`): by side and overlap, with the outer ends of the matched arcs as its
junctions.

Orders (:mod:`compare.study.orders`): the successive orders and the asymptotic-range order of
each error against N, beside theory. Theory assumes a smooth solution, and the junctions (where
chi's derivative jumps, at points no uniform mesh is aligned with) bound the orders. A second
order needs no reference. From the relative change of J between successive meshes,
D_k = |J_k+1 - J_k| / J_k+1, the successive orders of D_k against N_k are the method's order on a
geometric mesh sequence. The rounding floor applies, not the reference's.
"""
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ocp.errors import CaseError


@dataclass(frozen=True)
class ReferenceMesh:
    """The reference's method and mesh: a transcription, its degree (None without one), N."""
    transcription: str
    degree: object
    intervals: int


REFERENCE_MESH = ReferenceMesh("hermite-simpson", None, 1600)  # measured on two-hills-flight-path-bound
#   from the best minimum: Hermite-Simpson is solved to IPOPT's tolerance at N = 800 and 1600 (J
#   changes 4.3e-10 between them, 1.4 s at 1600). Legendre d = 3 and Radau d = 3 reach only IPOPT's
#   acceptable level above N = 400, with J rising by 5.6e-10, 9.1e-10, 1.7e-9 per doubling from 400 to
#   3200 (Legendre), so a finer mesh of theirs is no better reference. Its error bar is from N / 2.
REFERENCE_FINER = 4  # every row's N is at most the reference's N / this: at the order >= 2 that
#   Hermite-Simpson's successive differences show there (2.27, 2.90 from N = 50), the reference's own
#   error is then at most 1/16 of what it would be on the finest row's mesh
START_INTERVALS = 50  # the mesh on which the best minimum is searched (solve_direct, no refinement;
#   11 starts, each through the exterior penalty)
DEFAULT_MESHES = {"trapezoidal": (25, 50, 100, 200, 400)}  # order ~2: still 1e-6 at N = 400
DEFAULT_BOUNDED_MESHES = (12, 25, 50, 100, 200, 400)  # the others: on two-hills-flight-path-bound
#   their J errors reach the reference's floor (10 x 4.3e-10) by N = 200-400; the rows at the floor
#   are kept to show it

# ------------------------------------------------------------------------------ options


def default_intervals(transcription, degree):
    """The default meshes of a transcription and degree (:data:`DEFAULT_MESHES`)."""
    return DEFAULT_MESHES.get(transcription, DEFAULT_BOUNDED_MESHES)


def check_bounded_options(intervals, reference=REFERENCE_MESH):
    """What the bounded study refuses beyond :func:`compare.study.convergence.check_options`: a
    mesh not :data:`REFERENCE_FINER` times coarser than the reference's (CaseError naming
    --intervals)."""
    limit = reference.intervals // REFERENCE_FINER
    if intervals is not None and max(intervals) > limit:
        raise CaseError("--intervals", f"must be at most {limit} on a bounded case: the reference (the direct "
                                       f"engine's own, N = {reference.intervals}) must be at least "
                                       f"{REFERENCE_FINER}x finer than every row")


# ------------------------------------------------------------------------------ junctions
def _arc_slack():
    from ocp.direct.bounds import ARC_SLACK
    return ARC_SLACK


def flight_path_arcs(sol):
    """The arcs of a solution on its flight-path bound, by the engine's ARC_SLACK, each junction inside
    (0, tf) placed where the slack of the first two points off the arc, extrapolated linearly,
    reaches 0 (gamma leaves the bound linearly: chi is continuous at a junction, its rate jumps),
    kept between the arc's last point and the first point off it (``bracket``). [] without a
    flight-path bound."""
    from ocp.direct.bounds import ARC_SLACK, arcs
    b = sol.bounds or {}
    if "flight_path" not in b:
        return []
    t = np.asarray(b["flight_path"]["t"], float)
    gamma = np.asarray(b["flight_path"]["gamma"], float)
    slack = b["flight_path_max"] - np.abs(gamma)
    side = np.where(slack < ARC_SLACK, np.sign(gamma), 0).astype(int)
    out = []
    for a in arcs(t, side, sol.tf):
        on = np.flatnonzero((side == a["side"]) & (t >= a["t_start"]) & (t <= a["t_end"]))
        for end, first, step in (("start", on[0], -1), ("end", on[-1], 1)):
            off = [first + step, first + 2 * step]
            if a[f"t_{end}"] in (0.0, sol.tf):
                a[f"bracket_{end}"] = None
                continue
            a[f"bracket_{end}"] = sorted([float(t[first]), float(t[off[0]])])
            if 0 <= off[1] < t.size and slack[off[1]] != slack[off[0]]:
                tj = t[off[0]] - slack[off[0]] * (t[off[1]] - t[off[0]]) / (slack[off[1]] - slack[off[0]])
                a[f"t_{end}"] = float(np.clip(tj, *a[f"bracket_{end}"]))
        out.append({k: a[k] for k in ("side", "t_start", "t_end", "bracket_start", "bracket_end", "points")})
    return out


def junction_names(arcs, tf):
    """The junctions of a solution's arcs: [{"arc", "end" ("entry" or "exit"), "side", "t", "name"}]
    for every arc end inside (0, tf) (an end at 0 or tf is the problem's, not a junction)."""
    out = []
    for k, a in enumerate(arcs):
        for end, key in (("entry", "t_start"), ("exit", "t_end")):
            if 0.0 < a[key] < tf:
                out.append({"arc": k, "end": end, "side": a["side"], "t": a[key],
                            "name": f"{'climb' if a['side'] > 0 else 'descent'} {k + 1} {end}"})
    return out


def match_junctions(arcs, ref_arcs, ref_junctions):
    """The times of ``ref_junctions`` in a solution whose arcs are ``arcs``: each arc goes to the
    reference arc of its side that it overlaps most (else the nearest), and a reference arc's
    junctions are the outer ends of the arcs it got (their number: ``fragments``). One {"t",
    "fragments"} per reference junction, t None where no arc of the row matched its arc."""
    groups = [[] for _ in ref_arcs]
    for a in arcs:
        same = [k for k, r in enumerate(ref_arcs) if r["side"] == a["side"]]
        if not same:
            continue
        overlap = [min(a["t_end"], ref_arcs[k]["t_end"]) - max(a["t_start"], ref_arcs[k]["t_start"]) for k in same]
        centre = 0.5 * (a["t_start"] + a["t_end"])
        k = (same[int(np.argmax(overlap))] if max(overlap) > 0 else
             min(same, key=lambda j: abs(centre - 0.5 * (ref_arcs[j]["t_start"] + ref_arcs[j]["t_end"]))))
        groups[k].append(a)
    out = []
    for j in ref_junctions:
        g = groups[j["arc"]]
        t = None if not g else (min(a["t_start"] for a in g) if j["end"] == "entry" else max(a["t_end"] for a in g))
        out.append({"t": t, "fragments": len(g)})
    return out


# ------------------------------------------------------------------------------ the reference
def _curve(sol):
    from ocp.curves import path_curve
    return path_curve({k: np.asarray(sol.path[k]) for k in ("t", "x", "y")})


@dataclass
class Reference:
    """The bounded study's reference (module docstring): ``solution`` on ``mesh``, ``coarse`` on
    half its intervals, their J and tf, the junctions of the solution's arcs and every error bar."""
    solution: object
    coarse: object
    mesh: ReferenceMesh
    solve_time: float
    arcs: list = field(default_factory=list)
    junctions: list = field(default_factory=list)

    @property
    def J(self):
        return self.solution.J

    @property
    def tf(self):
        return self.solution.tf

    @property
    def solved(self):
        """Both levels solved to IPOPT's tolerance (not "acceptable")."""
        from .orders import ipopt_outcome
        return all(ipopt_outcome(s.status) == "solved" for s in (self.solution, self.coarse))

    @property
    def J_error_bar(self):
        """|J - J(N / 2)| / J: the reference's last refinement step."""
        return abs(self.solution.J - self.coarse.J) / abs(self.solution.J)

    @property
    def tf_error_bar(self):
        return abs(self.solution.tf - self.coarse.tf) / self.solution.tf

    def to_json(self):
        from .orders import ipopt_outcome
        m = self.mesh
        return {"source": "direct", "transcription": m.transcription, "degree": m.degree,
                "intervals": m.intervals, "coarse_intervals": self.coarse.intervals, "J": self.J, "tf": self.tf,
                "J_coarse": self.coarse.J, "tf_coarse": self.coarse.tf, "J_error_bar": self.J_error_bar,
                "tf_error_bar": self.tf_error_bar, "status": self.solution.status,
                "coarse_status": self.coarse.status, "ipopt": ipopt_outcome(self.solution.status),
                "solved": self.solved, "iterations": int(self.solution.iterations), "solve_time": self.solve_time,
                "arcs": self.arcs, "junctions": self.junctions,
                "max_violation_between_points": self.solution.bounds["max_violation_between_points"],
                "note": (f"The reference is the direct engine's own solution ({m.transcription}"
                         f"{'' if m.degree is None else f' d={m.degree}'}, N = {m.intervals}), on a mesh at "
                         f"least {REFERENCE_FINER}x finer than any row, not an independent truth: the indirect engine "
                         "takes a bound only as a penalty. Its error bar is its last refinement step (the change "
                         f"from N = {self.coarse.intervals}); a row whose error is within {_margin()}x of it is "
                         "below the floor and certifies nothing.")}


def _margin():
    from .orders import FLOOR_MARGIN
    return FLOOR_MARGIN


def solve_reference(case, start, mesh=REFERENCE_MESH):
    """The reference on ``mesh`` and on half its intervals, both from ``start`` (module docstring)."""
    from ocp.direct import DirectProblem
    t0 = time.perf_counter()
    fine = DirectProblem(case, transcription=mesh.transcription, degree=mesh.degree,
                         intervals=mesh.intervals).solve(guess=start)
    seconds = time.perf_counter() - t0
    coarse = DirectProblem(case, transcription=mesh.transcription, degree=mesh.degree,
                           intervals=mesh.intervals // 2).solve(guess=start)
    if not (fine.success and coarse.success):
        bad = fine if not fine.success else coarse
        raise CaseError("study", f"the reference ({mesh.transcription}, N = {bad.intervals}) did not converge from "
                                 f"the best minimum's path: {bad.status}")
    ref = Reference(fine, coarse, mesh, seconds, arcs=flight_path_arcs(fine))
    names = junction_names(ref.arcs, ref.tf)
    for j, c in zip(names, match_junctions(flight_path_arcs(coarse), ref.arcs, names)):
        bracket = ref.arcs[j["arc"]]["bracket_start" if j["end"] == "entry" else "bracket_end"]
        # its last refinement step; where the coarse level has no such arc, the point gap around it
        step = (bracket[1] - bracket[0]) / ref.tf if c["t"] is None else abs(j["t"] - c["t"]) / ref.tf
        j.update(t_coarse=c["t"], error_bar=step)
    ref.junctions = names
    return ref


def best_minimum(case, intervals=START_INTERVALS):
    """The cheapest minimum of the direct engine's multi-start on ``intervals`` (no refinement, no
    second-order check): the start of every row."""
    from ocp.direct import solve_direct
    res = solve_direct(case, intervals=intervals, refine=False, second_order=False)
    if not res.success:
        raise CaseError("study", f"the direct engine found no minimum to start the rows from: {res.message}")
    return res.solutions[0]


# ------------------------------------------------------------------------------ the rows
def bounded_row(case, start, ref, transcription, degree, N, match_path):
    """One row: the solve from ``start`` and its errors against ``ref`` (module docstring)."""
    from ocp.curves import curve_distance
    from ocp.direct import DirectProblem
    from .orders import ipopt_outcome
    prob = DirectProblem(case, transcription=transcription, degree=degree, intervals=N)
    sol = prob.solve(guess=start)
    row = {"transcription": transcription, "degree": degree, "intervals": N, "variables": int(prob.layout.n),
           "J": sol.J, "tf": sol.tf, "status": sol.status, "ipopt": ipopt_outcome(sol.status),
           "success": bool(sol.success), "iterations": int(sol.iterations), "solve_time": sol.solve_time,
           "build_time": prob.build_time}
    if not sol.success:
        return {**row, "same_minimum": False, "J_error": math.nan, "J_difference": math.nan, "tf_error": math.nan,
                "path_distance": math.nan, "arcs": [], "junctions": [], "engine_arcs": [],
                "max_violation_between_points": math.nan}
    distance = curve_distance(_curve(sol), _curve(ref.solution)) / case.diagonal
    arcs = flight_path_arcs(sol)
    junctions = [{"name": j["name"], "t": c["t"], "fragments": c["fragments"],
                  "error": math.nan if c["t"] is None else abs(c["t"] - j["t"]) / ref.tf}
                 for j, c in zip(ref.junctions, match_junctions(arcs, ref.arcs, ref.junctions))]
    return {**row, "same_minimum": bool(distance <= match_path), "path_distance": distance,
            "J_error": abs(sol.J - ref.J) / abs(ref.J), "J_difference": (sol.J - ref.J) / abs(ref.J),
            "tf_error": abs(sol.tf - ref.tf) / ref.tf, "arcs": arcs, "junctions": junctions,
            "engine_arcs": sol.bounds["arcs"], "max_violation_between_points": sol.bounds["max_violation_between_points"]}


# ------------------------------------------------------------------------------ orders
def floors(ref):
    """The floors of the bounded study's errors: the rounding floor (:data:`FLOORS`) or the
    reference's error bar, whichever is larger; a junction's its own error bar."""
    from .convergence import FLOORS
    return {"J_error": max(FLOORS["J_error"], ref.J_error_bar), "tf_error": max(FLOORS["J_error"], ref.tf_error_bar),
            "junctions": [j["error_bar"] for j in ref.junctions], "J_difference_rounding": FLOORS["J_error"]}


def successive_differences(N, J):
    """D_k = |J_k+1 - J_k| / |J_k+1| between successive meshes, as (N_k, D_k) lists (module docstring)."""
    return list(N[:-1]), [abs(b - a) / abs(b) for a, b in zip(J, J[1:])]


def effective_order(N, err, floor, usable):
    """The least-squares slope of -log(error) on log(N) over every usable row at least FLOOR_MARGIN
    x its floor, whether or not its successive orders agree (None with fewer than two such rows):
    a summary of an erratic sequence, not an asymptotic order."""
    from .orders import FLOOR_MARGIN
    pts = [(n, e) for n, e, u in zip(N, err, usable) if u and math.isfinite(e) and e >= FLOOR_MARGIN * floor]
    if len(pts) < 2:
        return None
    return float(-np.polyfit(np.log([n for n, _ in pts]), np.log([e for _, e in pts]), 1)[0])


def bounded_orders(rows, fl):
    """Per (transcription, degree): the fitted and successive orders of the J and tf errors and of
    each junction's error against the reference, the successive-difference order of J (no
    reference), and theory (:mod:`compare.study.orders`)."""
    from .orders import FLOOR_MARGIN, asymptotic_range, method_rows, successive_orders
    out = []
    for m in method_rows(rows):
        t, d, sel, N, ok, th = m.transcription, m.degree, m.rows, m.N, m.counted, m.theory
        entry = {"transcription": t, "degree": d, "J_theory": th["J"], "tf_theory": th["tf"],
                 "rows_excluded": ok.count(False), "successive": [{"N": [a, b]} for a, b in zip(N, N[1:])]}
        for q, floor in (("J", fl["J_error"]), ("tf", fl["tf_error"])):
            err = [r[q + "_error"] for r in sel]
            fit = asymptotic_range(N, err, floor, ok)
            entry.update({f"{q}_order": fit["order"], f"{q}_N_range": fit["N_range"], f"{q}_points": fit["points"],
                          f"{q}_order_reason": fit["reason"],
                          f"{q}_effective_order": effective_order(N, err, floor, ok),
                          f"{q}_below_floor": [n for n, e in zip(N, err) if e < FLOOR_MARGIN * floor]})
            for pair, p in zip(entry["successive"], successive_orders(N, err)):
                pair[q] = p
        entry["junctions"] = []
        for k, floor in enumerate(fl["junctions"]):
            err = [r["junctions"][k]["error"] if r["junctions"] else math.nan for r in sel]
            fit = asymptotic_range(N, err, floor, ok)
            entry["junctions"].append({"order": fit["order"], "N_range": fit["N_range"], "reason": fit["reason"],
                                       "effective_order": effective_order(N, err, floor, ok),
                                       "successive": successive_orders(N, err), "floor": floor})
        solved = [r for r, c in zip(sel, ok) if c]
        Nd, D = successive_differences([r["intervals"] for r in solved], [r["J"] for r in solved])
        fit = asymptotic_range(Nd, D, fl["J_difference_rounding"])
        entry["difference"] = {"N": Nd, "D": D, "successive": successive_orders(Nd, D), "order": fit["order"],
                               "N_range": fit["N_range"], "reason": fit["reason"]}
        out.append(entry)
    return out


# ------------------------------------------------------------------------------ the study
def run_bounded_study(case, transcriptions, degrees, intervals=None, start=None, reference=REFERENCE_MESH,
                      progress=None):
    """The bounded study of one case as a JSON-ready dict (module docstring), written by
    :func:`compare.study.convergence.write_study`. ``transcriptions``, ``degrees``, ``intervals``
    as :func:`compare.study.convergence.check_options` checks them (``intervals`` None:
    :func:`default_intervals`); ``start``: the rows' start (a DirectSolution or path; None:
    :func:`best_minimum`); ``reference``: its :class:`ReferenceMesh`."""
    from ocp.provenance import stamp
    from compare.tolerances import DEFAULT
    from .convergence import asymptotic_rule, check_options, formulation_record, study_methods
    if not case.formulation.has_bounds:
        raise CaseError("study", "the bounded study needs a case with [constraints]")
    transcriptions, degrees, intervals = check_options(list(transcriptions), list(degrees),
                                                       None if intervals is None else list(intervals))
    check_bounded_options(intervals, reference)
    say = (lambda m: progress.write(m + "\n")) if progress else (lambda m: None)
    t0 = time.perf_counter()
    if start is None:
        say(f"{case.name}: the best minimum (direct multi-start, N = {START_INTERVALS}) ...")
        start = best_minimum(case)
    say(f"  the reference ({reference.transcription}, N = {reference.intervals} and {reference.intervals // 2}) ...")
    ref = solve_reference(case, start, reference)
    rows, meshes = [], {}
    for t, d in study_methods(transcriptions, degrees):
        meshes[t if d is None else f"{t} d={d}"] = Ns = list(intervals or default_intervals(t, d))
        for N in Ns:
            say(f"  {t}{'' if d is None else f' d={d}'} N={N}")
            rows.append(bounded_row(case, start, ref, t, d, N, DEFAULT.match_path))
    fl = floors(ref)
    start_label = getattr(start, "guess", None) or (start.get("label") if isinstance(start, dict) else None)
    return stamp({"kind": "bounded", "case": case.to_dict(), "formulation": formulation_record(case),
                  "options": {"transcriptions": list(transcriptions), "degrees": list(degrees), "intervals": meshes,
                              "match_path": DEFAULT.match_path, "solver": "ipopt",
                              "start": {"label": start_label or "given path", "J": getattr(start, "J", None),
                                        "intervals": getattr(start, "intervals", None)},
                              "reference_finer": REFERENCE_FINER, "arc_slack": _arc_slack()},
                  "reference": ref.to_json(), "floors": fl, "rows": rows, "orders": bounded_orders(rows, fl),
                  "asymptotic_rule": asymptotic_rule(), "seconds": time.perf_counter() - t0})
