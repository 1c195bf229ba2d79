"""``tfcheck report`` and ``tfcheck demo``: run several cases, each into ``OUT/<case>/`` with its
own report, and write the batch's ``OUT/report.md`` (rendered by :mod:`compare.report`).

With ``compare_laws`` the indirect engine also runs two-hills with the printed Eq. (25) as its
heading-rate law (:func:`law_comparison`), for the report's section on it; the record is kept in
``OUT/laws-<case>.json`` so that ``tfcheck report --from`` redraws it without solving. Each case's
reference optima go into ``OUT/references/`` (:mod:`compare.paths.references`).
"""
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from compare.figures.worker import FigureWorker
from compare.judging.match import curve_distance, path_curve
from ocp.provenance import stamp

from compare.paths.references import write_references
from .report import worst_exit, write_batch_report
from .options import RefereeOptions
from .run import DEFAULT_REPORT, run_case, run_indirect
from .tolerances import DEFAULT


def law_comparison(case, result_exact):
    """The printed Eq. (25) against the exact law on one case: the printed law's extremals to
    the goal and, for each exact extremal i, the nearest printed-law extremal k and their path
    distance / diagonal. Returns the JSON record ``{"printed": {"extremals": [...]}, "pairs":
    [[i, k or None, distance or None], ...]}`` kept in ``OUT/laws-<case>.json``."""
    paper = run_indirect(case, heading_rate="paper")
    ex = result_exact.get("indirect", {}).get("extremals", [])
    pe = paper.get("extremals", [])
    curves = [path_curve(p["path"]) for p in pe]  # each printed-law path resampled once
    pairs = []
    for i, e in enumerate(ex):
        if not pe:
            pairs.append([i, None, None])
            continue
        c = path_curve(e["path"])
        d = [curve_distance(pc, c) for pc in curves]
        k = int(np.argmin(d))
        pairs.append([i, k, d[k] / case.diagonal])
    return stamp({"case": case.name, "pairs": pairs,
                  "printed": {"extremals": [{k: e[k] for k in ("J", "tf", "chi0", "local_min", "path")} for e in pe],
                              "message": paper.get("message", "")}})


def run_report(cases, out, tol=DEFAULT, progress=None, title="tfcheck report", compare_laws=False,
               report_options=DEFAULT_REPORT, referee="off"):
    """Run every case (loaded :class:`ocp.case.Case` objects, so that a bad one fails before any
    runs) into ``out/<case>/`` and write ``out/report.md``, the figures as ``report_options`` (a
    :class:`~compare.options.ReportOptions`; its worker is this batch's own); ``referee``
    (:data:`compare.referee.options.REPORT_CHOICES`): the global referee on every case ("on" raises
    CaseError without its packages; "auto" runs it when they are installed, else the report says
    so in one line). Returns the worst exit code
    (0 agree, 3 some disagreement)."""
    from compare.referee.solve import referee_available, require_referee
    if referee == "on":
        require_referee()  # bad input before anything runs
    installed, why = referee_available() if referee == "auto" else (referee == "on", "")
    notes = [f"The global referee did not run: {why}.", ""] if referee == "auto" and not installed else []
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    runs = []
    with FigureWorker() as worker:  # each case's figures drawn in a child, as tfcheck run draws them
        for case in cases:
            t0 = time.perf_counter()
            if progress:
                progress.write(f"[{len(runs) + 1}/{len(cases)}] {case.name} ...")
                progress.flush()
            result = run_case(case, out_dir=out / case.name, tol=tol, report_options=replace(report_options, worker=worker),
                              referee_options=RefereeOptions() if installed else None)
            runs.append((case, result))
            if progress:
                progress.write(f" {result.get('verdict')} ({time.perf_counter() - t0:.1f} s)\n")
    laws = []
    if compare_laws:
        sel = [(c, r) for c, r in runs if c.name == "two-hills"] or runs[:1]
        laws = [law_comparison(c, r) for c, r in sel]
    results = [r for _, r in runs]
    for case, result in runs:  # the reference optima, from the runs just made (compare.paths.references)
        write_references(case, result, out / "references")
    write_batch_report(results, out, title, laws, report_options.formats, report_options.dpi, notes=notes)
    return worst_exit(results)


