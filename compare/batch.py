"""``tfcheck report`` and ``tfcheck demo``: run several cases, each into ``OUT/<case>/`` with its
own report, and write the batch's ``OUT/report.md`` (rendered by :mod:`compare.report`).

With ``compare_laws`` the indirect engine also runs two-hills with the printed Eq. (25) as its
heading-rate law (:func:`law_comparison`), for the report's section on it.
"""
import time
from pathlib import Path

import numpy as np

from .match import curve_distance, path_curve
from .report import write_batch_report
from .run import run_case, run_indirect
from .tolerances import DEFAULT


def law_comparison(case, result_exact, tol=DEFAULT):
    """The printed Eq. (25) against the exact law on one case: each law's extremals to the goal."""
    paper, _ = run_indirect(case, heading_rate="paper")
    ex = result_exact.get("indirect", {}).get("extremals", [])
    pe = paper.get("extremals", [])
    curves = [path_curve(p["path"]) for p in pe]  # each printed-law path resampled once
    rows = []
    L_ref = case.diagonal
    for i, e in enumerate(ex):
        if not pe:
            rows.append((i, e, None, None))
            continue
        c = path_curve(e["path"])
        d = [curve_distance(pc, c) for pc in curves]
        k = int(np.argmin(d))
        rows.append((i, e, pe[k], d[k] / L_ref))
    return paper, rows


def run_report(cases, out, tol=DEFAULT, progress=None, title="tfcheck report", compare_laws=False):
    """Run every case (loaded :class:`ocp.case.Case` objects, so that a bad one fails before any
    runs) into ``out/<case>/`` and write ``out/report.md``. Returns the worst exit code (0 agree,
    3 some disagreement)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    runs = []
    for case in cases:
        t0 = time.perf_counter()
        if progress:
            progress.write(f"[{len(runs) + 1}/{len(cases)}] {case.name} ...")
            progress.flush()
        result = run_case(case, out_dir=out / case.name, tol=tol)
        runs.append((case, result))
        if progress:
            progress.write(f" {result.get('verdict')} ({time.perf_counter() - t0:.1f} s)\n")
    laws = []
    if compare_laws:
        sel = [(c, r) for c, r in runs if c.name == "two-hills"] or runs[:1]
        laws = [(c, r, *law_comparison(c, r, tol)) for c, r in sel]
    write_batch_report(runs, out, title, laws)
    return 3 if any(r.get("verdict") == "disagree" for _, r in runs) else 0
