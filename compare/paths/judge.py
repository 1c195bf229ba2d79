"""``tfcheck judge``: is anyone's path for a case its optimum, a local minimum, or neither?

:func:`judge_path` takes a case and a path (:mod:`compare.paths.read`), checks that it can
be flown and costs it two ways (:mod:`compare.paths.cost`), and measures it against what
both engines found on the case (a fresh :func:`compare.run.run_case`, or a stored run: then
nothing is solved):

* the **global optimum**: the indirect engine's global candidate (the cheapest extremal without
  a conjugate point), its J's error bar the difference to the direct engine's minimum on the same
  path (two independent methods) or, without one, the harness's ``J_rel``; and the global
  referee's value with its error estimate when the run has one;
* the **nearest extremal** by the judge's path distance (:mod:`compare.judging.match`), and the
  minimum the direct engine **falls into** when started on the path (solved; with a stored run,
  the stored minimum nearest to the path, said so).

The verdict, with ``allowed = tol |J*| + J_error + J*_error`` (the judge's own errors never
turn an optimum into something else):

* ``infeasible``: it misses the start or the goal (:data:`~compare.paths.cost.ENDPOINT_TOL`),
  leaves the terrain's extent, or its given times imply a speed outside [vmin, vmax];
* ``optimal``: J - J* <= allowed;
* ``local``: it is a local minimum that is not the global one: its J within the same allowance
  of that minimum's J *and* its path within ``match_path`` of that minimum's (the harness's
  matching rule, :func:`compare.judging.match.is_same_solution`); the minimum is named with its
  gap to the global optimum;
* ``suboptimal``: feasible and near no minimum;
* ``unresolved``: it would be optimal or local within the allowance, but its own cost error
  ``J_error`` (from its points' interpolation and quadrature) exceeds ``tol |J*|``: a path too
  sparse for its curvature cannot be called optimal (exit 5, as inconclusive).

``tol`` defaults to :data:`DEFAULT_TOL`. Exit codes of ``tfcheck judge``: :data:`EXIT_CODES`.
"""
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ocp.errors import CaseError

from compare.judging.match import Curves, curve_distance, match_solutions
from .cost import feasibility, given_times_cost, retimed_cost
from .read import GivenPath, read_path
from .runs import RunSections, read_run_folder, run_sections, run_tolerances
from compare.tolerances import DEFAULT

DEFAULT_TOL = DEFAULT.match_J_rel  # 1e-4: the relative J gap within which a path has a minimum's
# value. It is the harness's own rule for "the same solution" (compare.tolerances: one solution
# found two ways differs by <= 2.5e-8, distinct minima 1.7 % of the diagonal apart by 3.4e-3 on
# the raw Jacksboro lattice, so 1e-4 separates the two by over 30x each way); a path that follows
# a minimum within 1 % of the diagonal differs from it in J by about (1e-2)^2 = 1e-4 at most
# (J is stationary there)
VERDICTS = ("optimal", "local", "suboptimal", "infeasible")
EXIT_CODES = {"optimal": 0, "local": 6, "suboptimal": 7, "infeasible": 8, "unresolved": 5, None: 5}  # None: no
# verdict (the engines found no global candidate); unresolved: the path's own cost error exceeds the tolerance
# (both inconclusive, 5 as for tfcheck run); 1, 2 and 130 as for every command
GUESS_POINTS = 101  # points of the direct engine's start on the path (its own first mesh is 50 intervals)


def check_tol(tol):
    """``tol`` as a float, finite and >= 0; else CaseError naming ``--tol``."""
    try:
        v = float(tol)
    except (TypeError, ValueError):
        raise CaseError("--tol", f"must be a relative gap (a number >= 0), got {tol!r}") from None
    if not (math.isfinite(v) and v >= 0):
        raise CaseError("--tol", f"must be a finite number >= 0, got {tol!r}")
    return v


@dataclass
class Judgement:
    """What :func:`judge_path` returns: ``verdict`` (one of :data:`VERDICTS`, or None), ``J`` (re-timed
    at vmax) with ``J_error``, ``J_given_times``, ``gap`` {absolute, relative, allowed},
    ``global_optimum``, ``referee``, ``nearest_extremal``, ``falls_into``, ``local_minimum``,
    ``reasons``, ``warnings``, ``feasibility``; ``line()`` the one-line summary, ``exit_code``,
    ``to_json()`` the ``result.json`` of ``tfcheck judge``. ``paths`` (not in JSON) holds the
    path flown at vmax, the global optimum's and the falls-into minimum's path dicts (t, x, y),
    for the figure."""
    case: dict
    source: str
    tol: float
    verdict: str | None
    J: float | None
    J_error: float | None
    retimed: dict | None
    J_given_times: dict | None
    gap: dict | None
    global_optimum: dict | None
    referee: dict | None
    nearest_extremal: dict | None
    falls_into: dict | None
    local_minimum: dict | None
    reasons: list
    warnings: list
    feasibility: dict
    run: dict
    timings: dict
    paths: dict = field(default_factory=dict, repr=False)

    @property
    def exit_code(self):
        return EXIT_CODES[self.verdict]

    def line(self):
        """The verdict in one line (what ``tfcheck judge`` prints and the pytest helper fails with)."""
        name = self.case.get("name")
        if self.verdict in (None, "infeasible"):
            return f"{name}: {'NO VERDICT' if self.verdict is None else 'INFEASIBLE'}: " + "; ".join(self.reasons)
        g, go = self.gap, self.global_optimum
        head = (f"{name}: {self.verdict.upper()}: J = {self.J:.10g} +- {self.J_error:.2g} (re-timed at vmax), "
                f"{g['relative']:.3g} relative above the global optimum {go['J']:.10g} (extremal {go['extremal']}"
                + (f"; referee {self.referee['J']:.10g} +- {self.referee['J_error']:.2g})" if self.referee else ")"))
        if self.verdict == "optimal":
            return head + f", within tol {self.tol:g}"
        if self.verdict == "local":
            m = self.local_minimum
            return head + f": local minimum {m['name']} (J = {m['J']:.10g}, {m['gap']['relative']:.3g} above the global)"
        ne, fi = self.nearest_extremal, self.falls_into
        near = f"nearest extremal {ne['extremal']} at {ne['distance']:.3g} diagonals" if ne else "no extremal"
        return head + f", at no minimum's cost ({near}; {_falls_text(fi)})"

    def to_json(self):
        from ocp.provenance import stamp
        return stamp({"command": "judge",
                      "case": self.case, "path": {"source": self.source}, "tolerance": self.tol,
                      "verdict": self.verdict, "line": self.line(), "J": self.J, "J_error": self.J_error,
                      "retimed": self.retimed, "J_given_times": self.J_given_times, "gap": self.gap,
                      "global_optimum": self.global_optimum, "referee": self.referee,
                      "nearest_extremal": self.nearest_extremal, "falls_into": self.falls_into,
                      "local_minimum": self.local_minimum, "reasons": self.reasons, "warnings": self.warnings,
                      "feasibility": self.feasibility, "run": self.run, "timings": self.timings})

    def __repr__(self):
        return f"Judgement({self.line()!r})"


def _falls_text(fi):
    if not fi:
        return "the direct engine was not started on it"
    if not fi.get("success"):
        return f"the direct engine started on it did not converge ({fi.get('message')})"
    what = f"extremal {fi['extremal']}" if fi.get("extremal") is not None else "a direct minimum with no extremal"
    if fi["method"] == "solved":
        return f"the direct engine started on it falls into {what} (J = {fi['J']:.10g})"
    return f"the stored minimum nearest to it is {what} (J = {fi['J']:.10g}; nothing solved)"


def _global(run, tol):
    """The global optimum of the run: the global candidate, J and its error bar (see module
    docstring); None without one."""
    exs = run.indirect.get("extremals", [])
    gc = (run.comparison or {}).get("global_candidate") or {}
    k = gc.get("extremal") if run.comparison else next((i for i, e in enumerate(exs) if e.get("local_min")), None)
    if k is None:
        return None
    ex = exs[k]
    return {"extremal": k, "J": ex["J"], "tf": ex["tf"], **_J_error(run, k, tol)}


def _J_error(run, k, tol):
    """The error bar of extremal k's J: the difference to its direct counterpart, else J_rel J."""
    ex = run.indirect["extremals"][k]
    for p in (run.comparison or {}).get("pairs", []):
        if p.get("extremal") == k and p.get("differences"):
            return {"J_error": abs(p["J"] - ex["J"]), "J_error_source": f"|J - J of direct {p['index']}| "
                                                                        "(two independent methods)"}
    return {"J_error": tol.J_rel * abs(ex["J"]), "J_error_source": "J_rel |J| (no direct counterpart)"}


def _referee(run, J_star):
    """The global referee's value and error bar (error_estimate |J|) from the run, with the global
    candidate's gap to it; None when the run has no referee or it did not run."""
    ref = run.referee
    if not ref or not ref.get("available") or ref.get("J") is None:
        return None
    J = ref["J"]
    out = {"J": J, "J_error": (ref.get("error_estimate") or 0.0) * abs(J), "J_path": ref.get("J_path"),
           "global": ref.get("global")}
    if J_star is not None:
        out["gap_to_candidate"] = {"absolute": J_star - J, "relative": (J_star - J) / abs(J)}
    return out


def _guess(case, flight):
    """The direct engine's start on the path: GUESS_POINTS of the flight at vmax, headings from
    the ground direction (:func:`compare.referee.metric.headings`)."""
    from compare.referee import metric as rm
    idx = np.unique(np.linspace(0, flight["t"].size - 1, GUESS_POINTS).round().astype(int))
    x, y, t = flight["x"][idx], flight["y"][idx], flight["t"][idx]
    return {"t": t, "x": x, "y": y, "chi": np.unwrap(rm.headings(case, x, y)), "label": "judged path"}


def _solved_minimum(case, flight, exs, tol, curves):
    """The direct engine started on the path (one start, refined as in a run): where it converges."""
    from ocp.direct import solve_direct
    res = solve_direct(case, guesses=[_guess(case, flight)])
    if not res.success:
        return {"method": "solved", "success": False, "status": res.status, "message": res.message}, None
    sol = res.solutions[0].to_json()
    k = match_solutions([sol], exs, case.diagonal, tol.match_path, tol.match_J_rel, curves)[0]
    return ({"method": "solved", "success": True, "status": res.status, "message": res.message, "J": sol["J"],
             "tf": sol["tf"], "extremal": k, "is_local_min": sol.get("is_local_min")}, sol["path"])


def _stored_minimum(run, flight_curve, curves, diag):
    """With a stored run nothing is solved: the stored direct minimum nearest to the path (else
    the nearest extremal without a conjugate point)."""
    pairs = {p["index"]: p.get("extremal") for p in (run.comparison or {}).get("pairs", [])}
    sols = [(j, s) for j, s in enumerate(run.direct.get("solutions", [])) if s.get("success") and s.get("path")]
    items = [(s["path"], s["J"], s["tf"], pairs.get(j), j) for j, s in sols]
    if not items:
        items = [(e["path"], e["J"], e["tf"], i, None) for i, e in enumerate(run.indirect.get("extremals", []))
                 if e.get("local_min")]
    if not items:
        return None, None
    d = [curve_distance(flight_curve, curves(p)) for p, *_ in items]
    p, J, tf, k, j = items[int(np.argmin(d))]
    return ({"method": "nearest stored minimum (nothing solved)", "success": True, "J": J, "tf": tf, "extremal": k,
             "direct_solution": j}, p)


def _resolve_run(case, run, referee, progress):
    """(RunSections, how it was obtained) from ``run`` (None: solved now)."""
    if isinstance(run, RunSections):
        return run, run.source or "given"
    if isinstance(run, (str, Path)):
        return read_run_folder(run, case), str(run)
    if run is not None:
        return run_sections(run), "given"
    from compare.run import run_case
    return run_sections(run_case(case, report_options=None, referee_options={} if referee else None,
                                     progress=progress)), "solved"


def judge_path(case, path, run=None, tol=DEFAULT_TOL, referee=False, progress=None):
    """Judge ``path`` on ``case`` (module docstring). ``case``: a :class:`~ocp.case.Case` or a case
    reference for :func:`ocp.case.load_case`; ``path``: a file name, a dict of arrays, a run's
    result or a :class:`~compare.paths.read.GivenPath`. ``run``: the engines' results to
    judge against -- None (run both engines now, :func:`compare.run.run_case` without a report,
    with the global referee if ``referee``), a ``tfcheck run`` folder, or a run's result; a
    given or stored run is not solved again, and then the falls-into minimum is the stored one
    nearest to the path. ``tol``: the relative gap accepted (:data:`DEFAULT_TOL`). Bad input
    (the path, ``tol``, the folder) raises CaseError before anything runs. Returns a
    :class:`Judgement`."""
    from ocp.case import load_case
    t_start = time.perf_counter()
    case = case if hasattr(case, "diagonal") else load_case(case)
    if not case.formulation.is_base:  # the path's cost (compare.paths.cost) is the base problem's
        raise CaseError("case", f"tfcheck judge prices a path at vmax with the cost rate (1-K) + K M; this case's "
                                f"{' and '.join(case.formulation.names())} variant is not priced (run it with tfcheck run)")
    given = path if isinstance(path, GivenPath) else read_path(path)
    tol_rel = check_tol(tol)
    timings = {}
    feas = feasibility(case, given.x, given.y)
    reasons = list(feas["reasons"])
    t0 = time.perf_counter()
    retimed = retimed_cost(case, given.x, given.y) if feas["on_extent"] else None
    timed = given_times_cost(case, retimed, given.x, given.y, given.t) if retimed and given.t is not None else None
    if timed:
        reasons += timed["reasons"]
    timings["cost"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    run, run_how = _resolve_run(case, run, referee, progress)
    timings["engines" if run_how == "solved" else "read_run"] = time.perf_counter() - t0
    htol = run_tolerances(run)  # the harness's tolerances the run was judged with
    exs = run.indirect.get("extremals", [])
    glob = _global(run, htol)
    ref = _referee(run, glob["J"] if glob else None)
    warnings = []
    if run.verdict == "disagree":
        warnings.append("the engines disagree on this case, so its global optimum is uncertain: "
                        + "; ".join(run.reasons))
    if ref and ref.get("global") == "refuted":
        warnings.append(f"the global referee refutes the global candidate (referee J = {ref['J']:.10g})")
    J = retimed.J if retimed else None
    J_err = retimed.J_error if retimed else None
    if ref and J is not None:
        ref["gap"] = _gap(J, ref["J"])  # the path's gap to the referee's value (its error: ref["J_error"])
    out = dict(case=case.to_dict(), source=given.source, tol=tol_rel, J=J, J_error=J_err,
               retimed=retimed.to_json() if retimed else None, J_given_times=timed, global_optimum=glob,
               referee=ref, feasibility=feas, warnings=warnings, gap=None, nearest_extremal=None,
               falls_into=None, local_minimum=None,
               run={"source": run_how, "verdict": run.verdict, "status": run.status})
    paths = {}
    if retimed is not None:
        flight = {"t": retimed.t, "x": retimed.x, "y": retimed.y}
        paths["path"] = flight
        curves = Curves()
        fc = curves(flight)
        dist = [curve_distance(fc, curves(e["path"])) / case.diagonal for e in exs]
        if dist:
            i = int(np.argmin(dist))
            out["nearest_extremal"] = {"extremal": i, "distance": dist[i], "J": exs[i]["J"],
                                       "local_min": bool(exs[i].get("local_min")),
                                       "conjugate": exs[i].get("conjugate") is not None}
        if not feas["reasons"]:  # the engine is started on paths with a feasible geometry only
            t0 = time.perf_counter()
            if run_how == "solved":
                fi, fpath = _solved_minimum(case, flight, exs, htol, curves)
                timings["falls_into"] = time.perf_counter() - t0
            else:
                fi, fpath = _stored_minimum(run, fc, curves, case.diagonal)
            if fi is not None and fpath is not None:
                fi["distance"] = curve_distance(fc, curves(fpath)) / case.diagonal
                if glob:
                    fi["gap"] = _gap(fi["J"], glob["J"])
                paths["falls_into"] = fpath
            out["falls_into"] = fi
        if glob:
            paths["global"] = exs[glob["extremal"]]["path"]
    verdict = _verdict(out, reasons, exs, glob, run, htol, tol_rel, case, paths)
    timings["total"] = time.perf_counter() - t_start
    return Judgement(verdict=verdict, reasons=reasons, timings=timings, paths=paths, **out)


def _gap(J, J_star):
    return {"absolute": J - J_star, "relative": (J - J_star) / abs(J_star)}


def _verdict(out, reasons, exs, glob, run, htol, tol_rel, case, paths):
    """The verdict (module docstring); fills ``out["gap"]`` and ``out["local_minimum"]`` and
    appends what was shown to ``reasons``."""
    if reasons:
        if out["J"] is not None:
            reasons.append(f"re-timed at vmax it costs J = {out['J']:.10g}" +
                           (f" ({_gap(out['J'], glob['J'])['relative']:.3g} relative to the global optimum)" if glob
                            else ""))
        return "infeasible"
    if glob is None:
        why = run.indirect.get("message")
        reasons.append("the engines found no global candidate (no extremal without a conjugate point)"
                       + (f": {why}" if why else ""))
        return None
    J, J_err = out["J"], out["J_error"]
    gap = _gap(J, glob["J"])
    gap["allowed"] = tol_rel * abs(glob["J"]) + J_err + glob["J_error"]
    out["gap"] = gap
    resolved = J_err <= tol_rel * abs(glob["J"])  # the path's cost known to within what the suite accepts
    if gap["absolute"] <= gap["allowed"] and not resolved:
        reasons.append(f"J = {J:.10g} is known only to +- {J_err:.2g} from the path's points (their interpolation and "
                       f"quadrature), more than the tolerance {tol_rel:g} |J*| = {tol_rel * abs(glob['J']):.3g}: its gap "
                       f"to the global optimum J* = {glob['J']:.10g} ({gap['absolute']:.3g}) cannot be told from zero; "
                       f"give the path more points")
        return "unresolved"
    if gap["absolute"] <= gap["allowed"]:
        reasons.append(f"J = {J:.10g} (+- {J_err:.2g}) is within {tol_rel:g} (relative) of the global optimum "
                       f"J* = {glob['J']:.10g} (+- {glob['J_error']:.2g}, extremal {glob['extremal']}): gap "
                       f"{gap['absolute']:.3g} <= {gap['allowed']:.3g}")
        if gap["absolute"] < -(J_err + glob["J_error"]):
            out["warnings"].append(f"the path is cheaper than the global candidate by {-gap['absolute']:.3g} (beyond both "
                                   "error bars): a cheaper minimum the engines did not find?")
        return "optimal"
    curves = Curves()
    fc = curves(paths["path"])
    minima = [(f"extremal {i}", e["J"], e["path"], _J_error(run, i, htol)["J_error"], i)
              for i, e in enumerate(exs) if e.get("local_min") and i != glob["extremal"]]
    fi = out["falls_into"]
    if fi and fi.get("success") and fi.get("extremal") is None and "falls_into" in paths:
        minima.append(("the direct minimum it falls into (no extremal)", fi["J"], paths["falls_into"],
                       htol.J_rel * abs(fi["J"]), None))
    hits = []
    for name, Jm, pm, err_m, k in minima:
        d = curve_distance(fc, curves(pm)) / case.diagonal
        allowed = tol_rel * abs(Jm) + J_err + err_m
        if abs(J - Jm) <= allowed and d <= htol.match_path:
            hits.append((0 if fi and fi.get("extremal") == k else 1, d, name, Jm, k, allowed))
    if hits and not resolved:
        reasons.append(f"J = {J:.10g} is known only to +- {J_err:.2g} from the path's points, more than the "
                       f"tolerance {tol_rel:g} |J*| = {tol_rel * abs(glob['J']):.3g}: whether it is a local minimum "
                       f"cannot be told; give the path more points")
        return "unresolved"
    if hits:
        _, d, name, Jm, k, allowed = min(hits, key=lambda h: h[:2])
        out["local_minimum"] = {"name": name, "extremal": k, "J": Jm, "distance": d, "gap": _gap(Jm, glob["J"])}
        reasons.append(f"J = {J:.10g} is within {tol_rel:g} of {name} (J = {Jm:.10g}; |dJ| = {abs(J - Jm):.3g} <= "
                       f"{allowed:.3g}) and its path within {d:.3g} diagonals of that minimum's (match_path "
                       f"{htol.match_path:g}); that minimum is {_gap(Jm, glob['J'])['relative']:.3g} (relative) above "
                       f"the global optimum J* = {glob['J']:.10g} (extremal {glob['extremal']})")
        return "local"
    ne = out["nearest_extremal"]
    reasons.append(f"J = {J:.10g} is {gap['relative']:.3g} (relative) above the global optimum J* = {glob['J']:.10g} "
                   f"(extremal {glob['extremal']}), more than {tol_rel:g} and the errors allow ({gap['allowed']:.3g})")
    reasons.append("it has no minimum's cost: " + (f"the nearest extremal is {ne['extremal']} (J = {ne['J']:.10g}) at "
                                                 f"{ne['distance']:.3g} diagonals" if ne else "there is no extremal")
                   + f"; {_falls_text(fi)}")
    return "suboptimal"


def check_out_folder(out_dir):
    """CaseError (``--out``) when ``out_dir`` holds a ``result.json`` that is not a judgement
    (a tfcheck run's, say): the judge would overwrite it."""
    import json
    p = Path(out_dir) / "result.json"
    if not p.is_file():
        return
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        data = None
    if not (isinstance(data, dict) and data.get("command") == "judge"):
        raise CaseError("--out", f"{str(out_dir)!r} holds a result.json that is not a judgement (a tfcheck run's?): "
                                 "give another folder")


def write_judgement(case, judgement, out_dir, formats=("png",), dpi=None, given=None, figure=True):
    """``out_dir/result.json`` (atomic, sorted keys; ``figures`` lists the files drawn) and, with
    ``figure``, the figure (:mod:`compare.paths.figure`). Returns the names written."""
    from ocp.io import atomic_write_json
    names = []
    if figure and judgement.paths:
        from .figure import write_figure
        names = write_figure(case, judgement, out_dir, formats, dpi, given)
    data = judgement.to_json()
    data["figures"] = names
    atomic_write_json(Path(out_dir) / "result.json", data)
    return ["result.json"] + names
