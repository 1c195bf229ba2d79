"""Benchmark of the global referee (kept apart from the tests; ``tfcheck bench --engine referee``).

:func:`run_bench` measures, as medians of repeated runs on this machine, :func:`compare.referee.solve.
solve_referee` at the default grid on the two-hill cases (target: about 2 s with an error
estimate below 1e-5). Its sampling of the case on the fine grid (the spline's grid
evaluation) is measured beside a plain baseline in the same run: the same fields sampled point by
point (``Surface.jet`` at every node). The physical floor of the method is the fine grid's march
itself (HFM's own ``FMCPUTime`` plus ``StencilCPUTime``), reported beside.

Writes ``out_dir/bench-referee.json`` (sorted keys, machine and versions) and
``out_dir/bench-referee.md`` atomically. Timings on a shared machine are noisy: medians, with
the repeats and the spread.
"""

import numpy as np

from ocp.case import load_case
from ocp.io import write_bench
from ocp.provenance import stamp
from .timing import timed

from compare.referee import solve as R
from compare.referee import metric as rm

BENCH_CASES = ("two-hills", "two-hills-k0", "two-hills-wind", "two-hills-threat")
TARGET_S = 2.0  # target: "within about 2 s" at the default grid
TARGET_ERROR = 1e-5  # target: the error estimate at the default grid


def _pointwise_sample(case, grid):
    """The baseline's sampling: F, F_x, F_y (and M) by ``Surface.jet`` at every node."""
    X, Y = np.meshgrid(grid.xs, grid.ys, indexing="ij")
    jet = case.F.jet(X, Y)
    M = jet[..., 0] if case.M is case.F else case.M(X, Y)
    Fx, Fy = jet[..., 1], jet[..., 2]
    u = v = None
    if case.has_wind:
        u, v = rm.wind_on(case, X, Y)
    return rm.GridMetric(grid, jet[..., 0], 1.0 + Fx * Fx, Fx * Fy, 1.0 + Fy * Fy,
                         (1.0 - case.K) + case.K * M, u, v, rm.airspeed(case, jet[..., 0]))


def _hfm_floor(case, points):
    """HFM's own CPU time for the fine grid's march and stencils (s)."""
    grid = rm.aligned_grids(case, points)[-1]
    model, metric = rm.hfm_metric(rm.sample(case, grid))
    out = R.run_hfm(model, metric, grid, grid.to_grid(*case.goal))
    return float(out["FMCPUTime"] + out["StencilCPUTime"])


def run_bench(out_dir, quick=False):
    """Run the benchmark and write ``out_dir/bench-referee.json`` and ``.md``; returns the dict.
    ``quick`` (a smoke test) uses one repeat, two cases and a 201-point grid, not other code."""
    repeats = 1 if quick else 3
    points = 201 if quick else R.DEFAULT_GRID
    rows = []
    for name in BENCH_CASES[:2] if quick else BENCH_CASES:
        case = load_case(name)
        ref, t = timed(lambda: R.solve_referee(case, points), repeats)
        fine = rm.aligned_grids(case, points)[-1]
        gm, ts = timed(lambda: rm.sample(case, fine), repeats)
        gb, tb = timed(lambda: _pointwise_sample(case, fine), repeats)
        same = float(max(np.max(np.abs(gm.a11 - gb.a11)), np.max(np.abs(gm.w - gb.w))))
        rows.append({"case": name, "grid": ref.grid, "median_s": t["median_s"], "min_s": t["min_s"],
                     "max_s": t["max_s"], "repeats": t["repeats"], "J": ref.J,
                     "error_bar": ref.error_bar, "timings": ref.timings,
                     "meets_target": bool(t["median_s"] <= TARGET_S and ref.error_bar is not None
                                          and ref.error_bar < TARGET_ERROR),
                     "floor_hfm_cpu_s": _hfm_floor(case, points),
                     "sample_s": ts["median_s"],
                     "baseline": {"what": "the fine grid's fields sampled point by point (Surface.jet)",
                                  "median_s": tb["median_s"], "min_s": tb["min_s"], "max_s": tb["max_s"],
                                  "max_abs_difference": same}})
    from importlib.metadata import version  # agd has no __version__; its distribution's metadata does
    out = stamp({"bench": "referee", "quick": bool(quick), "repeats": repeats, "grid": points,
                 "target_s": TARGET_S, "target_error": TARGET_ERROR,
                 "note": "medians of wall-clock times on a shared machine (other jobs running): noisy",
                 "results": rows})
    out["provenance"]["versions"].update({name: version(name) for name in ("agd", "hfmpy")})  # beside the rest
    write_bench(out_dir, "bench-referee", out, bench_markdown(out))
    return out


def bench_markdown(b):
    """The benchmark as a Markdown table."""
    p = b["provenance"]
    L = [f"# Referee benchmark ({p['date']}, {p['machine']['platform']}, {p['machine']['cpus']} CPUs, "
         f"agd {p['versions']['agd']}, hfmpy {p['versions']['hfmpy']})", "",
         f"solve_referee at {b['grid']} points per axis (both grids, sampling and geodesic included), "
         f"median of {b['repeats']} (min-max); target {b['target_s']:g} s with an error bar (GCI) below "
         f"{b['target_error']:g}. Sampling the fine grid (the spline's grid evaluation) beside the "
         f"baseline measured in the same run, the same fields point by point. Floor: HFM's own CPU time "
         f"for the fine grid's stencils and march. {b['note']}.", "",
         "| case | grid | referee s | floor (HFM CPU) s | sampling s | baseline: point by point s | "
         "error bar | meets target |", "|---|---|---|---|---|---|---|---|"]
    for r in b["results"]:
        L.append(f"| {r['case']} | {r['grid'][0]} x {r['grid'][1]} | {r['median_s']:.2f} ({r['min_s']:.2f}-"
                 f"{r['max_s']:.2f}) | {r['floor_hfm_cpu_s']:.2f} | {r['sample_s']:.3f} | "
                 f"{r['baseline']['median_s']:.2f} ({r['baseline']['min_s']:.2f}-{r['baseline']['max_s']:.2f}) | "
                 f"{'-' if r['error_bar'] is None else format(r['error_bar'], '.1e')} | "
                 f"{'yes' if r['meets_target'] else 'no'} |")
    return "\n".join(L) + "\n"
