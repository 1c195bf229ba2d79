"""``tfcheck references``: the reference optima of cases, for optimisers checked without tfcheck.

For each case, from a complete run of both engines (:func:`compare.run.run_case`), two files:

* ``<case>.json`` (versioned: ``schema_version`` and ``provenance`` of :mod:`ocp.provenance`, the
  run's own provenance as ``run_provenance``, sorted keys, written atomically): ``global_optimum``
  (the indirect engine's global candidate: J, tf, chi0, its path sampled at
  :data:`REFERENCE_POINTS` points equally spaced in arc length ``s`` with their times, and the
  costates lambda_x, lambda_y (Eqs. 23-24) at those times), ``minima`` (every extremal without a
  conjugate point, the global one first, each as above), ``conjugate_points`` (every extremal with
  one: where and when), ``closed_form`` (the shipped closed-form cases' answer, else null), the
  run's ``verdict`` and the harness's ``tolerances``. A case with hard bounds has as its one
  minimum the direct engine's bounded best where the global verdict agrees (the extremals are the
  exterior penalty's), its error bar from the penalty continuation's J_con, and none otherwise;
* ``<case>.csv``: every minimum's samples, one a line, columns :data:`CSV_COLUMNS` (``minimum``
  indexes ``minima``; ``global`` is 1 on the global optimum's rows).

**Error bars.** A minimum's ``J_error``, ``tf_error`` and ``path_error`` (length units) are the
differences to the direct engine's minimum on the same path (``J_error_source`` says so): two
independent methods, each converged to its own tolerance, so the difference is a measured error
bar, not a bound. An extremal without a direct counterpart gets the harness's agreement
tolerances (``J_rel`` |J|, ``tf_rel`` tf), labelled as such. A conjugate point's time is located
to :data:`indirect.conjugate.T_XTOL` on D(t) integrated at the indirect engine's
``variational_rtol`` (both stated; on the sphere case, where it is known, it is within 2e-11).
"""
import csv
import io
from pathlib import Path

import numpy as np

from ocp.io import atomic_write_json, atomic_write_text

from .cost import Curve
from .runs import run_sections, run_tolerances

REFERENCE_POINTS = 201  # samples of each path, equally spaced in arc length: the judge's path
# distance from them to the extremal is 4e-9 to 1.3e-7 of the diagonal on two-hills' minima
# (measured), below the harness's path tolerance 1e-6
DENSE_POINTS = 4001  # the spline in t is evaluated at this many times to measure arc length, as the
# judge densifies paths (compare.judging.match.DENSE_POINTS)
CSV_COLUMNS = ("minimum", "extremal", "global", "s", "t", "x", "y", "lambda_x", "lambda_y")


def _increasing(t, *arrays):
    keep = np.concatenate([[True], np.diff(t) > 0])
    return (np.asarray(t, float)[keep],) + tuple(np.asarray(a, float)[keep] for a in arrays)


def sample_by_arclength(path, costates, n=REFERENCE_POINTS):
    """(path {s, t, x, y}, costates {t, lambda_x, lambda_y}) of an extremal at n points equally
    spaced in arc length: the not-a-knot spline in t of its nodes (the judge's interpolant),
    its length measured on DENSE_POINTS times, the times of the arc-length points interpolated,
    and the costates by the same kind of spline in their own times."""
    t, x, y = _increasing(path["t"], path["x"], path["y"])
    curve = Curve(t, x, y)
    td = np.linspace(t[0], t[-1], DENSE_POINTS)
    xd, yd = curve.at(td)
    sd = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(xd), np.diff(yd)))])
    s = np.linspace(0.0, sd[-1], n)
    ts = np.interp(s, sd, td)
    xs, ys = curve.at(ts)
    xs[0], ys[0], xs[-1], ys[-1] = x[0], y[0], x[-1], y[-1]
    lam = None
    if costates and costates.get("lambda_x"):
        tc, lx, ly = _increasing(costates["t"], costates["lambda_x"], costates["lambda_y"])
        lx_s, ly_s = Curve(tc, lx, ly).at(np.clip(ts, tc[0], tc[-1]))
        lam = {"t": ts.tolist(), "lambda_x": lx_s.tolist(), "lambda_y": ly_s.tolist()}
    return {"s": s.tolist(), "t": ts.tolist(), "x": xs.tolist(), "y": ys.tolist()}, lam


def _errors(run, k, diag):
    """Extremal k's error bars (module docstring)."""
    tol = run_tolerances(run)
    ex = run.indirect["extremals"][k]
    for p in (run.comparison or {}).get("pairs", []):
        d = p.get("differences")
        if p.get("extremal") == k and d:
            sol = run.direct["solutions"][p["index"]]
            return {"J_error": abs(sol["J"] - ex["J"]), "tf_error": abs(sol["tf"] - ex["tf"]),
                    "path_error": d["path"] * diag, "direct_J": sol["J"],
                    "error_source": f"difference to direct minimum {p['index']} (two independent methods)"}
    return {"J_error": tol.J_rel * abs(ex["J"]), "tf_error": tol.tf_rel * abs(ex["tf"]), "path_error": None,
            "direct_J": None, "error_source": "the harness's agreement tolerances J_rel and tf_rel (no direct "
                                              "counterpart)"}


def _bounded_minima(run, global_verdict):
    """The minima of a case with hard bounds: the indirect engine's extremals are those of the
    exterior penalty (the continuation), none a minimum of the bounded problem, so the reference
    is the direct engine's best bounded solution where the global verdict agrees, its error bar
    the difference to the continuation's extrapolated J_con or that extrapolation's own bar,
    whichever is larger (two independent methods); none otherwise."""
    if global_verdict != "agree":
        return []
    gc = (run.comparison or {}).get("global_candidate") or {}
    sol = run.direct["solutions"][gc["direct_best"]]
    path, lam = sample_by_arclength(sol["path"], sol.get("costates"))
    err = max(abs(sol["J"] - gc["J"]), gc.get("J_error") or 0.0)
    return [{"extremal": None, "direct": gc["direct_best"], "global": True, "J": sol["J"], "tf": sol["tf"],
             "chi0": sol["path"]["chi"][0], "J_error": err, "tf_error": None, "path_error": None, "direct_J": sol["J"],
             "error_source": "the direct engine's bounded minimum against the penalty continuation's extrapolated "
                             f"J_con = {gc['J']:.12g} +- {gc.get('J_error') or 0.0:.2g} (two independent methods)",
             "bounds": sol.get("bounds", {}).get("arcs"), "path": path, "costates": lam}]


def references(case, result):
    """The reference record of ``case`` from a run's ``result`` (module docstring), JSON-ready."""
    from indirect.conjugate import T_XTOL
    from ocp.provenance import stamp
    from compare.judging.oracles import for_case
    run = run_sections(result)
    if case.formulation.has_bounds:
        data = result.to_json() if hasattr(result, "to_json") else result
        minima = _bounded_minima(run, ((data.get("verdicts") or {}).get("global") or {}).get("verdict"))
        return stamp({"run_provenance": run.provenance, "case": run.case, "verdict": run.verdict,
                      "reasons": run.reasons, "tolerances": run.tolerances,
                      "global_optimum": minima[0] if minima else None, "minima": minima, "conjugate_points": [],
                      "closed_form": for_case(case),
                      "units": {"length": "the case's length unit", "time": "the case's time unit (length / speed)"}})
    exs = (run.indirect or {}).get("extremals", [])
    gc = ((run.comparison or {}).get("global_candidate") or {}).get("extremal")
    order = ([gc] if gc is not None else []) + [i for i, e in enumerate(exs) if e.get("local_min") and i != gc]
    minima = []
    for i in order:
        e = exs[i]
        path, lam = sample_by_arclength(e["path"], e.get("costates"))
        minima.append({"extremal": i, "global": i == gc, "J": e["J"], "tf": e["tf"], "chi0": e["chi0"],
                       **_errors(run, i, case.diagonal), "path": path, "costates": lam})
    ind_tol = (run.indirect or {}).get("tolerances") or {}
    conj = [{"extremal": i, "J": e["J"], "time": e["conjugate"]["time"], "x": e["conjugate"]["x"],
             "y": e["conjugate"]["y"], "time_tolerance": T_XTOL, "variational_rtol": ind_tol.get("variational_rtol")}
            for i, e in enumerate(exs) if e.get("conjugate")]
    return stamp({"run_provenance": run.provenance,
                  "case": run.case, "verdict": run.verdict, "reasons": run.reasons, "tolerances": run.tolerances,
                  "global_optimum": minima[0] if minima and minima[0]["global"] else None, "minima": minima,
                  "conjugate_points": conj, "closed_form": for_case(case),
                  "units": {"length": "the case's length unit", "time": "the case's time unit (length / speed)"}})


def references_csv(record):
    """The CSV text of a reference record: every minimum's samples (:data:`CSV_COLUMNS`)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for m, rec in enumerate(record["minima"]):
        p, lam = rec["path"], rec["costates"] or {}
        for k in range(len(p["s"])):
            lx = lam.get("lambda_x", [None] * len(p["s"]))[k]
            ly = lam.get("lambda_y", [None] * len(p["s"]))[k]
            w.writerow([m, rec["extremal"], int(rec["global"])] + [repr(float(p[c][k])) for c in ("s", "t", "x", "y")]
                       + ["" if v is None else repr(float(v)) for v in (lx, ly)])
    return buf.getvalue()


def write_references(case, result, out_dir):
    """``out_dir/<case>.json`` and ``out_dir/<case>.csv`` (atomically); returns their paths."""
    out = Path(out_dir)
    rec = references(case, result)
    atomic_write_json(out / f"{case.name}.json", rec)
    atomic_write_text(out / f"{case.name}.csv", references_csv(rec))
    return [out / f"{case.name}.json", out / f"{case.name}.csv"]


def run_references(cases, out_dir, progress=None):
    """Run both engines on every case (loaded :class:`~ocp.case.Case` objects) and write its
    references into ``out_dir``; returns the paths written."""
    from compare.run import run_case
    written = []
    for n, case in enumerate(cases, start=1):
        if progress:
            progress.write(f"[{n}/{len(cases)}] {case.name} ...\n")
            progress.flush()
        written += write_references(case, run_case(case, report_options=None), out_dir)
    return written
