"""Benchmarks of the whole check (kept apart from the tests; wired into ``tfcheck bench``).

``--engine run`` (:func:`run_bench`) times, in child processes on this machine:

* the whole check ``tfcheck run two-hills --out D`` (both engines, judge, result.json, report with
  figures), ``--engines indirect`` and ``--engines direct``, each as a ratio to the time of
  importing the stack, ``python -c "import casadi, numpy, scipy, matplotlib.pyplot"``, measured
  in the same run with the repeats interleaved (baseline, both, indirect, direct, baseline, ...)
  so that the machine's drift falls on all of them alike; targets: at most 4x, 2x and
  3.5x;
* the phase split of the whole check: a child that starts the figure worker
  (:mod:`compare.figures.worker`) and imports what ``tfcheck run`` imports before it runs
  anything (the command line, the case loader and the harness; timed: "import"), loads the case
  ("case") and calls :func:`compare.run.run_case` with that worker and a progress callback
  (indirect, direct, judge, figures, JSON), as ``tfcheck run`` does. The two engines run at
  once (:func:`compare.run.run_engines`): "overlap" is the seconds they shared, counted in both
  "indirect" and "direct", and "engines" their wall time together (indirect + direct -
  overlap); "other" is the child's wall time less import, case, engines, judge, figures and
  JSON (the interpreter's start, the provenance, loading the engines' modules, the figures'
  data).

With ``against`` (``tfcheck bench --against REV``) the three commands also run from a temporary
worktree of the git revision REV (:mod:`compare.bench.revision`), in the same repeats, interleaved
with this tfcheck's (baseline, this tfcheck's three, REV's three, baseline, ...), each command run
once untimed first on both sides; the report puts both side by side (medians, min - max,
inter-quartile ranges) with the ratio of their medians.

``--engine sweep`` (:func:`sweep_bench`) runs ``tfcheck sweep`` over 100 goals on two-hills-k0
(a 10 x 10 goal grid) with 2 worker processes, and reports the wall time, each job's seconds
(median and spread) and the projected cost of 1000 cases at the measured rate.

Writes ``out_dir/bench-run.{json,md}`` and ``out_dir/bench-sweep.{json,md}`` (sorted keys, the
format version and provenance: :func:`ocp.provenance.stamp`) atomically. Timings on a shared machine are noisy: medians with
min, max and the inter-quartile range are reported, with the repeats.
"""
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ocp.io import write_bench
from ocp.provenance import stamp
from .revision import THIS, Revision
from .timing import summary

CASE = "two-hills"
IMPORT_BASELINE = "import casadi, numpy, scipy, matplotlib.pyplot"
VARIANTS = {"both": [], "indirect": ["--engines", "indirect"], "direct": ["--engines", "direct"]}
TARGET_RATIOS = {"both": 4.0, "indirect": 2.0, "direct": 3.5}  # targets: times the import baseline
REPEATS = {False: 5, True: 1}  # (full, quick)
SWEEP_CASE = "two-hills-k0"
SWEEP_GRID = {False: ([0.6, 0.9, 10], [0.2, 0.8, 10]), True: ([0.7, 0.9, 2], [0.3, 0.6, 2])}
SWEEP_WORKERS = 2
SWEEP_PROJECTED_CASES = 1000

# The phase-split child: the command line's imports, the case, then run_case with a progress
# callback; it prints one JSON line of seconds per phase (and the engines' overlap).
_PHASE_CHILD = """if 1:
    import time
    t0 = time.perf_counter()
    from compare.figures.worker import FigureWorker
    worker = FigureWorker()  # first, as tfcheck run starts it
    import compare.cli, compare.run, ocp.case
    t_import = time.perf_counter() - t0
    import json, sys
    t0 = time.perf_counter()
    case = ocp.case.load_case(sys.argv[1])
    phases = {"import": t_import, "case": time.perf_counter() - t0}
    with worker:
        res = compare.run.run_case(case, out_dir=sys.argv[2], report_options={"worker": worker},
                                   progress=lambda p, s: phases.__setitem__(p, s) if s is not None else None)
    phases["overlap"] = res["timings"].get("overlap", 0.0)
    print(json.dumps(phases))
"""
PHASE_NAMES = ("import", "case", "indirect", "direct", "overlap", "engines", "judge", "json", "figures")
PHASE_NOTES = {"overlap": "seconds both engines ran at once, counted in indirect and in direct",
               "engines": "the engines' wall time together: indirect + direct - overlap",
               "figures": "waiting for the figure worker's child to draw them (result.json's large "
                          "members are encoded meanwhile)",
               "json": "the rest of result.json: its late members (figures, timings) and the write",
               "other": "the child's wall time less its phases: interpreter start, provenance, "
                        "the engines' modules, the figures' data"}


def _wall(cmd, cwd, env=None):
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, env=env)
    dt = time.perf_counter() - t0
    if r.returncode not in (0, 3):  # 3 = "disagree", still a completed check
        raise RuntimeError(f"{' '.join(cmd)} failed ({r.returncode}): {r.stderr[-500:]}")
    return dt, r


def _envelope(kind, quick, results):
    return stamp({"bench": kind, "quick": bool(quick), "results": results,
                  "note": "medians of wall-clock times on a shared machine (other jobs running): noisy"})


def machine_line(b):
    """The date, platform, CPUs and load average of a bench's provenance, for its Markdown."""
    p, m = b["provenance"], b["provenance"]["machine"]
    return (f"{p['date']}, {m['platform']}, {m['cpus']} CPUs, load average "
            f"{', '.join(f'{v:.2f}' for v in m['loadavg'] or [])}")


def run_bench(out_dir, quick=False, case=CASE, against=None):
    """The whole-check workload; writes ``out_dir/bench-run.json`` and ``.md``, returns the dict.
    ``against``: a git revision whose three commands run beside these (module docstring)."""
    if against is None:
        return _run_bench(out_dir, quick, case, None)
    with Revision(against) as other:
        return _run_bench(out_dir, quick, case, other)


def _run_bench(out_dir, quick, case, other):
    repeats = REPEATS[bool(quick)]
    sides = [THIS] + ([other] if other is not None else [])
    walls = {"import": [], **{k: [] for k in VARIANTS}}
    other_walls = {k: [] for k in VARIANTS}
    phases = []

    def check(side, k, folder):
        return _wall(side.command(["run", case, "--out", folder] + VARIANTS[k]), tmp, side.env)[0]
    with tempfile.TemporaryDirectory(prefix="tfcheck-bench-run-") as tmp:
        if other is not None:  # once untimed on both sides (a revision's kernels build into the cache)
            for side in sides:
                for k in VARIANTS:
                    check(side, k, str(Path(tmp) / "warm"))
        for r in range(repeats):
            walls["import"].append(_wall([sys.executable, "-c", IMPORT_BASELINE], tmp)[0])
            for side, into in zip(sides, (walls, other_walls)):
                for k in VARIANTS:
                    into[k].append(check(side, k, str(Path(tmp) / f"{k}-{r}")))
            dt, out = _wall([sys.executable, "-c", _PHASE_CHILD, case, str(Path(tmp) / f"phases-{r}")], tmp)
            phases.append(dict(json.loads(out.stdout.strip().splitlines()[-1]), wall=dt))
    base = statistics.median(walls["import"])
    res = {"case": case, "import_baseline": {"command": f'python -c "{IMPORT_BASELINE}"', **summary(walls["import"])},
           "runs": {}}
    for k in VARIANTS:
        s = summary(walls[k])
        ratios = [w / b for w, b in zip(walls[k], walls["import"])]  # each repeat against its own baseline
        res["runs"][k] = {"command": " ".join(["tfcheck run", case, "--out D"] + VARIANTS[k]), **s,
                          "ratio": s["median_s"] / base, "ratio_per_repeat": ratios,
                          "target_ratio": TARGET_RATIOS[k], "meets_target": s["median_s"] / base <= TARGET_RATIOS[k]}
    for ph in phases:
        ph["engines"] = ph.get("indirect", 0.0) + ph.get("direct", 0.0) - ph.get("overlap", 0.0)
    split = {p: summary([ph.get(p, 0.0) for ph in phases]) for p in PHASE_NAMES}
    serial = ("import", "case", "engines", "judge", "json", "figures")  # one after the other
    split["other"] = summary([ph["wall"] - sum(ph.get(p, 0.0) for p in serial) for ph in phases])
    for p, what in PHASE_NOTES.items():
        split[p]["what"] = what
    res["phases"] = split
    if other is not None:
        res["against"] = {"revision": other.rev, "commit": other.commit, "runs": {
            k: {**summary(other_walls[k]), "ratio": statistics.median(other_walls[k]) / base,
                "this_over_against": res["runs"][k]["median_s"] / statistics.median(other_walls[k])}
            for k in VARIANTS}}
    out = _envelope("run", quick, res)
    write_bench(out_dir, "bench-run", out, run_markdown(out))
    return out


def run_markdown(b):
    r = b["results"]
    L = [f"# Whole-check benchmark ({r['case']})", "",
         f"{machine_line(b)}; medians of "
         f"{r['import_baseline']['repeats']} interleaved runs. {b['note']}.", "",
         f"Baseline: `{r['import_baseline']['command']}` {r['import_baseline']['median_s']:.2f} s "
         f"(min {r['import_baseline']['min_s']:.2f}, max {r['import_baseline']['max_s']:.2f}).", "",
         "| command | median | min - max | ratio to the import | target |", "|---|---|---|---|---|"]
    for k, v in r["runs"].items():
        L.append(f"| `{v['command']}` | {v['median_s']:.2f} s | {v['min_s']:.2f} - {v['max_s']:.2f} s | "
                 f"{v['ratio']:.2f}x | <= {v['target_ratio']}x ({'met' if v['meets_target'] else 'missed'}) |")
    if "against" in r:
        a = r["against"]
        L += ["", f"## Against {a['revision']} ({a['commit'][:10]}), the same repeats interleaved", "",
              "| command | this tfcheck: median (min - max, IQR) | the revision: median (min - max, IQR) | this / the revision |",
              "|---|---|---|---|"]
        for k, v in a["runs"].items():
            t = r["runs"][k]
            L.append(f"| `{t['command']}` | {_spread(t)} | {_spread(v)} | {v['this_over_against']:.3f} |")
    L += ["", "## Phases of the whole check (medians)", "", "| phase | median | min - max | |", "|---|---|---|---|"]
    for p, v in r["phases"].items():
        L.append(f"| {p} | {v['median_s']:.3f} s | {v['min_s']:.3f} - {v['max_s']:.3f} s |"
                 + (f" {v['what']} |" if "what" in v else ""))
    return "\n".join(L) + "\n"


def _spread(t):
    return f"{t['median_s']:.3f} s ({t['min_s']:.3f} - {t['max_s']:.3f}, IQR {t['iqr_s']:.3f})"


def sweep_bench(out_dir, quick=False):
    """The sweep workload; writes ``out_dir/bench-sweep.json`` and ``.md``, returns the dict."""
    from compare.sweep.runner import run_sweep
    gx, gy = SWEEP_GRID[bool(quick)]
    with tempfile.TemporaryDirectory(prefix="tfcheck-bench-sweep-") as tmp:
        spec = Path(tmp) / "spec.toml"
        spec.write_text(f'cases = ["{SWEEP_CASE}"]\n[goal_grid]\nx = {gx}\ny = {gy}\n')
        t0 = time.perf_counter()
        rows = run_sweep(spec, Path(tmp) / "out", workers=SWEEP_WORKERS, progress=None)
        wall = time.perf_counter() - t0
    secs = [r["seconds"] for r in rows if "seconds" in r]
    n = len(rows)
    verdicts = {}
    for r in rows:
        key = r.get("verdict") if r["status"] == "done" else r["status"]
        verdicts[str(key)] = verdicts.get(str(key), 0) + 1
    res = {"case": SWEEP_CASE, "goal_grid": {"x": gx, "y": gy}, "jobs": n, "workers": SWEEP_WORKERS,
           "wall_s": wall, "per_job": summary(secs) if secs else None, "verdicts": verdicts,
           "projected": {"cases": SWEEP_PROJECTED_CASES, "wall_s": wall / n * SWEEP_PROJECTED_CASES,
                         "how": f"the measured wall time per job with {SWEEP_WORKERS} workers, times "
                                f"{SWEEP_PROJECTED_CASES}"},
           "command": f"tfcheck sweep SPEC --out DIR --workers {SWEEP_WORKERS} "
                      f"(SPEC: {SWEEP_CASE}, goal_grid x = {gx}, y = {gy})"}
    out = _envelope("sweep", quick, res)
    write_bench(out_dir, "bench-sweep", out, sweep_markdown(out))
    return out


def sweep_markdown(b):
    r = b["results"]
    pj = r["per_job"] or {}
    return "\n".join([
        f"# Sweep benchmark ({r['case']}, {r['jobs']} goals, {r['workers']} workers)", "",
        f"{machine_line(b)}. {b['note']}.", "",
        f"Command: `{r['command']}`.", "",
        "| measurement | value |", "|---|---|",
        f"| wall time, {r['jobs']} jobs | {r['wall_s']:.1f} s ({r['wall_s'] / r['jobs']:.2f} s a job) |",
        f"| one job (its own process) | median {pj.get('median_s', float('nan')):.2f} s, "
        f"{pj.get('min_s', float('nan')):.2f} - {pj.get('max_s', float('nan')):.2f} s |",
        f"| verdicts | {', '.join(f'{k}: {v}' for k, v in sorted(r['verdicts'].items()))} |",
        f"| projected, {r['projected']['cases']} cases | {r['projected']['wall_s'] / 60:.1f} min |", ""])


