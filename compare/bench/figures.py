"""Benchmark of the figures (``tfcheck bench --engine figures``; kept apart from the tests).

One case (two-hills, both engines; ``quick``: the indirect engine only) is solved once, untimed;
then, as medians of alternating repeats in the same process (so both see the same machine):

* ``case_set``: every figure of the case as ``tfcheck run`` draws it (:func:`compare.figures.case.draw_case`,
  PNG at the default 150 dpi), target <= :data:`TARGET_CASE_SET_S`;
* ``case_set_110dpi``: the same set at 110 dpi (pixels are part of the cost);
* ``per_figure``: each figure's share (build, then encode and write);
* ``cold_process``: a fresh interpreter that imports the figures module, reads result.json and
  draws the set -- matplotlib's import, font loading and the first draw included -- beside one
  that only imports and reads (so the difference is what the figures add to ``tfcheck run``);
* ``phase``: the figures phase as ``tfcheck run`` meets it (a fresh process that starts the
  figure worker first and runs the case: ``timings["figures"]``, the wait for the worker's
  child, whose matplotlib import and font load overlap the start-up and the engines), target <=
  :data:`TARGET_PHASE_S`. Importing matplotlib on a thread beside the engines was tried and
  rejected (measured on this 2-core machine: the phase 0.60 -> 0.31 s, but the engines slowed by
  as much: indirect 0.39 -> 0.70-0.81 s, direct 1.6 -> 1.9-2.1 s).

With ``against`` (``tfcheck bench --against REV``), ``against``: this tfcheck's and the git
revision REV's (a temporary worktree, :mod:`compare.bench.revision`) command lines, interleaved in
the same repeats, each measured the same way in fresh processes: the figures phase of ``tfcheck
run CASE --out D`` (``timings.figures`` of its result.json) and ``tfcheck report --from D`` (a
fresh process that redraws every figure and the report of that run, solving nothing), medians and
spreads side by side.

The floor: PNG compression touches every pixel (about 3.5 million for two-hills' set at 150 dpi,
about 0.05 s at zlib level 1 here, on the writer's thread beside the drawing) and about 150
strings of text (2050 characters) are drawn (0.05 s of the draw's 0.21 s, measured); the rest is
matplotlib building its artists and drawing them (the ticks, built at the draw, the largest part:
hiding them saved 0.03 s of the paths figure's draw and 0.045 s of the overlay's), which the
layout keeps to one pass. matplotlib's own import (about 0.25 s, with the font) is
outside a warm process's reach.

Writes ``out_dir/bench-figures.json`` (sorted keys, the format version and provenance) and
``.md`` atomically.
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
from .commands import machine_line
from .revision import THIS, Revision
from .timing import summary

CASE = "two-hills"
TARGET_CASE_SET_S = 0.7  # target: all figures of one case
TARGET_PHASE_S = 0.35  # target: the figures phase of `tfcheck run two-hills`
REPEATS = {False: 7, True: 2}
COLD_REPEATS = {False: 3, True: 1}


def _solve(quick):
    from ocp.case import load_case
    from compare.run import run_case
    case = load_case(CASE)
    engines = ("indirect",) if quick else ("indirect", "direct")
    with tempfile.TemporaryDirectory() as d:
        run_case(case, out_dir=d, engine_options={"engines": engines}, report_options=None)
        text = (Path(d) / "result.json").read_text()
    return case, json.loads(text), text


def _alternating(fns, repeats):
    """Time each of ``fns`` (name -> callable) ``repeats`` times, alternating between them:
    wall-clock summaries, each with ``cpu`` (this process's CPU time: on a machine shared with
    other jobs, the better estimate of the quiet wall time, drawing being single-threaded)."""
    wall = {k: [] for k in fns}
    cpu = {k: [] for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            c0, t0 = time.process_time(), time.perf_counter()
            fn()
            wall[k].append(time.perf_counter() - t0)
            cpu[k].append(time.process_time() - c0)
    return {k: {**summary(wall[k]), "cpu": summary(cpu[k])} for k in fns}


def _phase(out_dir, engines, repeats):
    """The figures phase as ``tfcheck run`` meets it: a fresh process that starts the figure
    worker first (:mod:`compare.figures.worker`), as the command line does, then runs the case
    with ``engines`` and the worker, and reports ``timings["figures"]`` (the wait for the child;
    its import of matplotlib and its font load overlap the start-up and the engines)."""
    code = ("import sys; from compare.figures.worker import FigureWorker; w = FigureWorker()\n"
            "from compare.run import run_case; from ocp.case import load_case\n"
            "with w: r = run_case(load_case(sys.argv[1]), engine_options={'engines': sys.argv[3].split(',')}, "
            "out_dir=sys.argv[2], report_options={'worker': w})\n"
            "print(r['timings']['figures'])")
    wall = []
    for k in range(repeats):
        out = subprocess.run([sys.executable, "-c", code, CASE, str(Path(out_dir) / f"run-{k}"), ",".join(engines)],
                             check=True, capture_output=True, text=True, cwd=Path(__file__).resolve().parents[2])
        wall.append(float(out.stdout.split()[-1]))
    return summary(wall)


def _cold(result_path, out_dir, draw, repeats):
    code = ("import json, sys; from compare.figures import case as plotting; r = json.load(open(sys.argv[1]))"
            + ("; plotting.draw_case(r, sys.argv[2])" if draw else ""))
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code, str(result_path), str(out_dir)], check=True,
                       cwd=Path(__file__).resolve().parents[2])
        ts.append(time.perf_counter() - t0)
    return summary(ts)


def _against(other, out_dir, engines, repeats):
    """This tfcheck's and ``other``'s figures phase and redraw (module docstring), interleaved."""
    sides = {"this": THIS, "against": other}
    phase, redraw = {k: [] for k in sides}, {k: [] for k in sides}
    args = ["--engines", ",".join(engines)]
    for r in range(repeats + 1):  # the first round untimed (a revision's kernels build into the cache)
        for k, side in sides.items():
            d = Path(out_dir) / f"{k}-{r}"
            subprocess.run(side.command(["run", CASE, "--out", str(d), *args]), check=True, capture_output=True,
                           env=side.env, cwd=out_dir)
            t0 = time.perf_counter()
            subprocess.run(side.command(["report", "--from", str(d)]), check=True, capture_output=True,
                           env=side.env, cwd=out_dir)
            if r:
                redraw[k].append(time.perf_counter() - t0)
                phase[k].append(json.loads((d / "result.json").read_text())["timings"]["figures"])
    out = {"revision": other.rev, "commit": other.commit,
           **{k: {"phase": summary(phase[k]), "redraw": summary(redraw[k])} for k in sides}}
    out["this_over_against"] = {m: statistics.median(out["this"][m]["samples"]) / statistics.median(out["against"][m]["samples"])
                                for m in ("phase", "redraw")}
    return out


def run(out_dir, quick=False, against=None):
    """Run the benchmark and write ``out_dir/bench-figures.json`` and ``.md``; returns the dict.
    ``against``: a git revision measured beside this tfcheck (module docstring)."""
    if against is None:
        return _run(out_dir, quick, None)
    with Revision(against) as other:
        return _run(out_dir, quick, other)


def _run(out_dir, quick, other):
    from compare.figures import case as plotting
    case, result, text = _solve(quick)
    reps = REPEATS[bool(quick)]
    engines = ("indirect",) if quick else ("indirect", "direct")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        new_dir, dpi_dir = tmp / "new", tmp / "new110"
        for d in (new_dir, dpi_dir):
            d.mkdir()
        plotting.draw_case(result, new_dir)  # warm: fonts, colour maps, first-use imports
        sets = _alternating({"new": lambda: plotting.draw_case(result, new_dir),
                             "new_110dpi": lambda: plotting.draw_case(result, dpi_dir, dpi=110)}, reps)
        figs = {"paths": lambda: plotting.paths_figure(result), "altitude": lambda: plotting.altitude_figure([result]),
                "determinant": lambda: plotting.determinant_figures(result)[0]}
        if result.get("comparison"):
            figs["overlay"] = lambda: plotting.overlay_figure(result)
        if result.get("direct"):
            figs["mesh"] = lambda: plotting.mesh_figure(result)
        per = {}
        for name, build in figs.items():
            holder = {}
            t = _alternating({"build": lambda: holder.__setitem__("f", build()),
                              "save": lambda: plotting.save(holder["f"], new_dir, name)}, reps)
            per[name] = {"build": t["build"], "save": t["save"]}
        sizes = {p.name: p.stat().st_size for p in sorted(new_dir.iterdir())}
        rpath = tmp / "result.json"
        rpath.write_text(text)
        (tmp / "cold").mkdir()
        cold = {"draw": _cold(rpath, tmp / "cold", True, COLD_REPEATS[bool(quick)]),
                "import_only": _cold(rpath, tmp / "cold", False, COLD_REPEATS[bool(quick)])}
        phase = {**_phase(tmp / "phase", engines, COLD_REPEATS[bool(quick)]), "target_s": TARGET_PHASE_S}
        if other is not None:
            (tmp / "against").mkdir()
            versus = _against(other, tmp / "against", engines, COLD_REPEATS[bool(quick)])
    n_ext = len((result.get("indirect") or {}).get("extremals", []))
    from importlib.metadata import version
    out = stamp({"bench": "figures", "quick": bool(quick), "case": CASE, "engines": list(engines), "extremals": n_ext,
                 "pillow": version("pillow"),
                 "note": "medians of alternating repeats on a shared machine (other jobs running): noisy",
                 "results": {"case_set": {**sets["new"], "target_s": TARGET_CASE_SET_S,
                                          "meets_target": sets["new"]["median_s"] <= TARGET_CASE_SET_S,
                                          "files": sizes, "dpi": plotting.DPI},
                             "case_set_110dpi": sets["new_110dpi"], "per_figure": per, "cold_process": cold,
                             "phase": phase}})
    if other is not None:
        out["results"]["against"] = versus
    write_bench(out_dir, "bench-figures", out, markdown(out))
    return out


def _s(t):
    text = f"{t['median_s']:.3f} s (min {t['min_s']:.3f}, max {t['max_s']:.3f}, n = {t['repeats']})"
    return text + (f"; CPU {t['cpu']['median_s']:.3f} s" if "cpu" in t else "")


def markdown(b):
    """The benchmark dict as a Markdown report."""
    r = b["results"]
    c, p = r["case_set"], r["phase"]
    L = [f"# Figures benchmark ({b['case']}, engines: {', '.join(b['engines'])}, {b['extremals']} extremals)", "",
         f"{machine_line(b)}, matplotlib {b['provenance']['versions']['matplotlib']}; {b['note']}.", "",
         "| workload | tfcheck | target | in-run baseline |", "|---|---|---|---|",
         f"| all figures of the case, PNG {c['dpi']} dpi | {_s(c)} | <= {c['target_s']} s "
         f"({'met' if c['meets_target'] else 'missed'}; "
         f"CPU time {'meets' if c['cpu']['median_s'] <= c['target_s'] else 'misses'} it) | |",
         f"| the same at 110 dpi | {_s(r['case_set_110dpi'])} | | |",
         f"| a fresh process: import, read result.json, draw | {_s(r['cold_process']['draw'])} | | "
         f"import and read only: {_s(r['cold_process']['import_only'])} |",
         f"| the figures phase of `tfcheck run` (a fresh process: the figure worker's child started first, "
         f"then the case run; the wait for the child) | {_s(p)} | <= {p['target_s']} s "
         f"({'met' if p['median_s'] <= p['target_s'] else 'missed'}) | |",
         "",
         "CPU: this process's CPU time over the same repeats, the PNG writer's thread included (wall time on a "
         "shared machine counts other jobs' time too)."]
    if "against" in r:
        a = r["against"]
        L += ["", f"## Against {a['revision']} ({a['commit'][:10]}), the same repeats interleaved", "",
              "| measurement | this tfcheck | the revision | this / the revision |", "|---|---|---|---|"]
        for m, what in (("phase", f"the figures phase of `tfcheck run {b['case']}` (timings.figures)"),
                        ("redraw", "`tfcheck report --from D`: a fresh process redrawing the run's figures and report")):
            L.append(f"| {what} | {_s(a['this'][m])} | {_s(a['against'][m])} | {a['this_over_against'][m]:.3f} |")
    L += ["", "## Per figure (medians)", "",
         "| figure | build | encode and write | file |", "|---|---|---|---|"]
    for name, t in r["per_figure"].items():
        L.append(f"| {name} | {1e3 * t['build']['median_s']:.0f} ms | {1e3 * t['save']['median_s']:.0f} ms | "
                 f"{c['files'].get(name + '.png', 0) / 1024:.0f} KiB |")
    return "\n".join(L) + "\n"
