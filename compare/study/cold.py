"""Work-precision from cold starts: what it costs each transcription to find the global minimum
from the direct engine's own starts, beside what it costs the indirect engine's heading scan.

For each transcription (and degree) one mesh, the middle one of its study meshes (in the
asymptotic range on a smooth case: :data:`compare.study.convergence.DEFAULT_MESHES`), is solved
from every start of :func:`ocp.direct.multistart_guesses` (the straight line, paths bent to
either side, skewed bends: no knowledge of the answer). Each start ends on the global minimum
(IPOPT solved it and its path is within the judge's ``match_path`` of the truth's: the indirect
engine's global candidate), on another minimum, or fails. Reported per transcription: the
success rate (starts on the global minimum / starts), the robustness counts (other minimum,
failed), the time and iterations of all starts together and per start, and the J error of the
best start on the global minimum. The indirect side is the search that produced the truth: its
time, scan headings, shots and extremals found.
"""
import time

import numpy as np


def cold_start_study(case, truth, methods, meshes, match_path=None):
    """The cold-start record of study.json (module docstring). ``methods``: (transcription,
    degree or None) pairs; ``meshes``: {label: [N, ...]} as in the study's options."""
    from ocp.direct import DirectProblem, multistart_guesses
    from compare.tolerances import DEFAULT
    from .orders import ipopt_outcome
    match_path = DEFAULT.match_path if match_path is None else match_path
    starts = multistart_guesses(case)
    rows = []
    for t, d in methods:
        label = t if d is None else f"{t} d={d}"
        Ns = meshes[label]
        N = Ns[len(Ns) // 2]
        prob = DirectProblem(case, transcription=t, degree=d, intervals=N)
        ends, times, iters, best = [], [], [], None
        for g in starts:
            t0 = time.perf_counter()
            sol = prob.solve(guess=g)
            times.append(time.perf_counter() - t0)
            iters.append(int(sol.iterations))
            if ipopt_outcome(sol.status) == "failed":
                ends.append("failed")
                continue
            err = truth.errors(sol)
            if err["path_error"] <= match_path:
                ends.append("global")
                best = err["J_error"] if best is None else min(best, err["J_error"])
            else:
                ends.append("other minimum")
        rows.append({"transcription": t, "degree": d, "intervals": N, "starts": len(starts),
                     "global": ends.count("global"), "other_minimum": ends.count("other minimum"),
                     "failed": ends.count("failed"), "success_rate": ends.count("global") / len(starts),
                     "time": float(np.sum(times)), "time_per_start": float(np.median(times)),
                     "iterations": int(np.sum(iters)), "iterations_per_start": float(np.median(iters)),
                     "best_J_error": best, "ends": ends, "build_time": prob.build_time})
    search = truth.result.search
    ind = {"time": truth.solve_time, "scan_headings": len(search.scan.get("chi0", [])), "shots": int(search.nshots),
           "extremals": len(truth.result.extremals), "found_global": True,
           "note": "the truth is this search's global candidate: it finds the global minimum by definition; the "
                   "referee (tfcheck run --referee) judges that independently"}
    return {"starts": [g.get("label", "") for g in starts], "match_path": match_path, "rows": rows,
            "indirect": ind}
