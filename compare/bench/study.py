"""Benchmark of the convergence study (``tfcheck bench --engine study``).

:func:`run` times the default study (:func:`compare.study.convergence.run_study`: every
transcription on its default meshes, the indirect integrators, the cold starts) of the shipped
case ``two-hills-flank``, repeated and summarised by medians and spreads, against a target of
about 30 s. Its physical floor, measured in the same run, is the sum of the timed solves it
reports (each row's median IPOPT solve, the indirect integrators' and the cold starts'): the rest
is building the NLPs, the truth and the error measures. Writes ``out_dir/bench-study.json`` and
``.md`` atomically. Timings on a shared machine are noisy: medians, with the repeats and the
spread.
"""
import time

from ocp.case import load_case
from ocp.io import write_bench
from ocp.provenance import stamp

from .timing import summary

CASE = "two-hills-flank"  # the study's smooth shipped case (its default meshes' asymptotic ranges)
TARGET_S = 30.0  # target: the default study of a shipped case in about 30 s
REPEATS = {False: 3, True: 1}  # (full, quick)


def _floor(study):
    """The seconds of the timed solves the study reports (its rows, the indirect rows, the cold
    starts): what it cannot take less than."""
    rows = sum(r.get("solve_time") or 0.0 for r in study.get("rows", []))
    ind = sum(r.get("time") or 0.0 for r in (study.get("indirect") or {}).get("rows", []))
    cold = sum(r.get("time") or 0.0 for r in (study.get("cold_starts") or {}).get("rows", []))
    return rows + ind + cold


def run(out_dir, quick=False):
    """Run the benchmark and write ``out_dir/bench-study.json`` and ``.md``; returns the dict.
    ``quick`` (a smoke test) runs the study once, on two transcriptions, not other code."""
    from compare.study.convergence import check_options, run_study
    case = load_case(CASE)
    transcriptions = ["trapezoidal", "hermite-simpson"] if quick else ["trapezoidal", "hermite-simpson", "legendre",
                                                                       "radau"]
    opts = check_options(transcriptions, [3], None)
    walls, floors, orders = [], [], None
    for _ in range(REPEATS[quick]):
        t0 = time.perf_counter()
        study = run_study(case, *opts)
        walls.append(time.perf_counter() - t0)
        floors.append(_floor(study))
        orders = [{"transcription": o["transcription"], "degree": o["degree"], "J_order": o["J_order"],
                   "J_theory": o["J_theory"]} for o in study["orders"]]
    wall, floor = summary(walls), summary(floors)
    out = stamp({"bench": "study", "quick": bool(quick), "case": CASE, "transcriptions": transcriptions,
                 "target_s": TARGET_S, "wall": wall, "floor_solves": floor, "orders": orders,
                 "meets_target": bool(wall["median_s"] <= TARGET_S),
                 "note": "wall-clock medians on a shared machine (other jobs running): noisy"})
    write_bench(out_dir, "bench-study", out, markdown(out))
    return out


def markdown(b):
    """The benchmark as Markdown."""
    p = b["provenance"]
    w, f = b["wall"], b["floor_solves"]
    L = [f"# Study benchmark ({p['date']}, {p['machine']['platform']}, {p['machine']['cpus']} CPUs)", "",
         f"`tfcheck study {b['case']}` with its default meshes ({', '.join(b['transcriptions'])}; the indirect "
         f"integrators; the cold starts), median of {w['repeats']} (min-max); target {b['target_s']:g} s. Floor: "
         f"the timed solves the study reports, summed, in the same runs. {b['note']}.", "",
         "| wall s | floor: timed solves s | meets target |", "|---|---|---|",
         f"| {w['median_s']:.1f} ({w['min_s']:.1f}-{w['max_s']:.1f}) | {f['median_s']:.1f} ({f['min_s']:.1f}-"
         f"{f['max_s']:.1f}) | {'yes' if b['meets_target'] else 'no'} |", "",
         "| transcription | degree | fitted J order | theory |", "|---|---|---|---|"]
    for o in b["orders"] or []:
        L.append(f"| {o['transcription']} | {o['degree'] if o['degree'] is not None else '-'} | "
                 f"{'-' if o['J_order'] is None else format(o['J_order'], '.2f')} | {o['J_theory']} |")
    return "\n".join(L) + "\n"
