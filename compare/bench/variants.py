"""Benchmark of the variants' whole check (``tfcheck bench --engine variants``).

:func:`run` times the whole check ``tfcheck run CASE --out D`` (both engines, judge, result.json,
report with figures, as the whole-check bench :func:`compare.bench.commands.run_bench` times
two-hills) of the base case two-hills and of each shipped variant on its terrain (the cases
``two-hills-*`` whose formulation is not the base problem: :func:`variant_cases`), in child
processes, the repeats interleaved (base, each variant, base, each variant, ...) so that the
machine's drift falls on all of them alike. Per case: the median, min - max and inter-quartile
range, and the ratio of its median to the base case's (target: :data:`TARGET_RATIO`, the variants' speed goal:
"a variant case's whole check within 1.5x of the base case's on the same terrain"), with the
ratio of every repeat to the base run of the same repeat beside it.

Where the time goes: each run's result.json (the last repeat's) gives the engines' wall times
(``timings``), the indirect engine's phases (its ``timings``: kernel build, scan and polish
``search``, ``bisection``, ``conjugate`` tests, ``checks``, ``fan``) and counts (extremals,
brackets, shots), and the direct engine's work: its starts (cold and warm from the extremals),
the distinct minima it refines, the summed IPOPT seconds of the starts and of the refinement
levels, and the levels by mesh. Writes ``out_dir/bench-variants.{json,md}`` through
:func:`ocp.io.write_bench` (the format version and provenance: :func:`ocp.provenance.stamp`).
"""
import json
import statistics
import tempfile
from pathlib import Path

from ocp.case import load_case, shipped_cases
from ocp.io import write_bench

from .commands import _envelope, _wall, machine_line
from .revision import THIS
from .timing import summary

BASE_CASE = "two-hills"
TARGET_RATIO = 1.5  # the goal: a variant's whole check within 1.5x of the base case's, same terrain, same run
BOUNDED_TARGET_RATIO = 3.0  # a case with hard bounds (the penalty continuation's weights counted): within 3x


def target_ratio(case):
    """The whole check's target ratio to the base case for ``case``: :data:`BOUNDED_TARGET_RATIO`
    with hard bounds, else :data:`TARGET_RATIO`."""
    return BOUNDED_TARGET_RATIO if case.formulation.has_bounds else TARGET_RATIO
REPEATS = {False: 5, True: 1}  # (full, quick)


def variant_cases(base=BASE_CASE):
    """The shipped cases on ``base``'s terrain that pose one of the paper's variants: named
    ``base-*`` with a formulation other than the base problem (ocp.variants)."""
    return [n for n in shipped_cases() if n.startswith(base + "-") and not load_case(n).formulation.is_base]


def work(result):
    """Where a whole check's time went, from its result.json (module docstring)."""
    ind, d = result.get("indirect") or {}, result.get("direct") or {}
    attempts = d.get("attempts") or []
    levels = [row for s in d.get("solutions") or [] for row in (s.get("mesh") or [])[1:]]
    by_mesh = {}
    for row in levels:
        by_mesh[str(row["intervals"])] = by_mesh.get(str(row["intervals"]), 0) + 1
    return {"engines_s": {k: v for k, v in (result.get("timings") or {}).items()},
            "indirect_phases_s": dict(ind.get("timings") or {}), "indirect_counts": dict(ind.get("counts") or {}),
            "direct": {"starts": len(attempts), "warm_starts": len(d.get("warm_starts") or []),
                       "minima_refined": len(d.get("solutions") or []),
                       "starts_ipopt_s": sum(a.get("solve_time") or 0.0 for a in attempts),
                       "starts_iterations": sum(a.get("iterations") or 0 for a in attempts),
                       "refinement_levels": len(levels), "refinement_levels_by_N": by_mesh,
                       "refinement_ipopt_s": sum(row.get("solve_time") or 0.0 for row in levels),
                       "refinement_iterations": sum(row.get("iterations") or 0 for row in levels)}}


def run(out_dir, quick=False, base=BASE_CASE, cases=None):
    """Run the benchmark; writes ``out_dir/bench-variants.json`` and ``.md``, returns the dict.
    ``cases``: the variants (default :func:`variant_cases` of ``base``)."""
    cases = variant_cases(base) if cases is None else list(cases)
    names = [base] + cases
    walls = {n: [] for n in names}
    works = {}
    with tempfile.TemporaryDirectory(prefix="tfcheck-bench-variants-") as tmp:
        for n in names:  # once untimed: the kernels of each formulation build into the cache
            _wall(THIS.command(["run", n, "--out", str(Path(tmp) / "warm" / n)]), tmp, THIS.env)
        for r in range(REPEATS[bool(quick)]):
            for n in names:
                folder = Path(tmp) / f"{n}-{r}"
                walls[n].append(_wall(THIS.command(["run", n, "--out", str(folder)]), tmp, THIS.env)[0])
                works[n] = work(json.loads((folder / "result.json").read_text()))
    b = statistics.median(walls[base])
    res = {"base": base, "target_ratio": TARGET_RATIO, "bounded_target_ratio": BOUNDED_TARGET_RATIO, "cases": {}}
    for n in names:
        s = summary(walls[n])
        ratio = s["median_s"] / b
        case = load_case(n)
        res["cases"][n] = {"command": f"tfcheck run {n} --out D", "variants": case.formulation.names(), **s,
                           "ratio": ratio, "ratio_per_repeat": [w / x for w, x in zip(walls[n], walls[base])],
                           "target": target_ratio(case), "meets_target": ratio <= target_ratio(case), "work": works[n]}
    out = _envelope("variants", quick, res)
    write_bench(out_dir, "bench-variants", out, markdown(out))
    return out


def markdown(b):
    r = b["results"]
    base = r["cases"][r["base"]]
    L = [f"# Variants' whole check against {r['base']}", "",
         f"{machine_line(b)}; {base['repeats']} interleaved repeats. {b['note']}.", "",
         f"Target: a variant's whole check within {r['target_ratio']:g}x of the base case's "
         f"({r.get('bounded_target_ratio', r['target_ratio']):g}x with hard bounds, the penalty continuation's weights "
         "counted).", "",
         "| command | variants | median | min - max | IQR | ratio to the base | per repeat | target |",
         "|---|---|---|---|---|---|---|---|"]
    for n, v in r["cases"].items():
        L.append(f"| `{v['command']}` | {', '.join(v['variants']) or 'base'} | {v['median_s']:.2f} s | "
                 f"{v['min_s']:.2f} - {v['max_s']:.2f} s | {v['iqr_s']:.2f} s | {v['ratio']:.2f}x | "
                 f"{', '.join(f'{x:.2f}' for x in v['ratio_per_repeat'])} | "
                 + ("-" if n == r["base"] else ("met" if v["meets_target"] else "missed")
                    + f" ({v.get('target', r['target_ratio']):g}x)") + " |")
    L += ["", "## Where the time goes (the last repeat's result.json)", "",
          "| case | indirect s | direct s | indirect: build, search, bisection, conjugate, checks s | extremals "
          "| direct starts (warm) | starts' IPOPT s | minima refined | levels (by N) | levels' IPOPT s |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for n, v in r["cases"].items():
        w, e, p, d = v["work"], v["work"]["engines_s"], v["work"]["indirect_phases_s"], v["work"]["direct"]
        phases = ", ".join(f"{p.get(k, 0.0):.2f}" for k in ("build", "search", "bisection", "conjugate", "checks"))
        levels = ", ".join(f"{k}: {c}" for k, c in sorted(d["refinement_levels_by_N"].items(), key=lambda kv: int(kv[0])))
        L.append(f"| {n} | {e.get('indirect', 0.0):.2f} | {e.get('direct', 0.0):.2f} | {phases} | "
                 f"{w['indirect_counts'].get('extremals', '-')} | {d['starts']} ({d['warm_starts']}) | "
                 f"{d['starts_ipopt_s']:.2f} | {d['minima_refined']} | {d['refinement_levels']} ({levels}) | "
                 f"{d['refinement_ipopt_s']:.2f} |")
    L += ["", "The engines run at once (the direct engine's cold starts beside the indirect search; its warm starts "
          "from the extremals after it), the direct engine on two worker threads: its IPOPT seconds are summed "
          "over both."]
    return "\n".join(L) + "\n"
