"""Benchmarks of the compiled Euler kernel (:mod:`indirect.kernel`), each beside a plain baseline
measured in the same run, and the Kutta-Merson convergence table.

:func:`run` measures on the two-hills case (``ocp/cases/two-hills.toml``):

* one extremal of 100 fixed Kutta-Merson steps (target <= 1 ms) -- baselines: scipy
  ``solve_ivp`` per shot with a Python right-hand side (:class:`indirect.reference.ReferenceShooter`,
  DOP853 at :data:`BASELINE_RTOL`), and the reference's own per-step Python Kutta-Merson loop;
* a fan of 1000 headings to the terrain boundary (target <= 0.2 s) -- baseline: ``solve_ivp``
  per shot, timed on :data:`FAN_BASELINE_SHOTS` of the headings and scaled to 1000 (marked
  ``extrapolated``);
* all extremals to the goal by :func:`indirect.search.find_extremals` (target <= 0.1 s) --
  baselines: the same search on the reference shooter (Kutta-Merson refinement; one run), and
  solve_ivp per shot scaled by the search's shot count (a lower bound);
* the Kutta-Merson convergence table against the adaptive solution, on the bicubic spline
  terrain and on the closed form of the same hills.

Timings are medians of repeated runs (with min, max and the interquartile range); the machine is
shared, so they are noisy. Results go to ``out_dir/bench-indirect.json`` (sorted keys,
``schema_version`` and :func:`ocp.provenance.provenance`, with the kernel's compiler) and
``out_dir/bench-indirect.md``, written atomically.
"""
import math
import subprocess
import time

from ocp.case import load_case
from ocp.io import write_bench
from ocp.provenance import stamp
from .timing import timed

from indirect import kernel as kmod
from indirect.kernel import EulerKernel
from indirect.reference import ReferenceShooter

CASE = "two-hills"
STEPS = 100  # Kutta-Merson steps per T_ref (the paper's extremals took about 70)
FAN_HEADINGS = 1000
FAN_BASELINE_SHOTS = 12  # baseline shots timed for the fan (then scaled to FAN_HEADINGS)
REPEATS = {False: 15, True: 5}  # timing repeats (full, quick)
# The baseline solve_ivp tolerances for a single shot: about the accuracy of 100 Kutta-Merson
# steps on this case (the J errors of both are reported beside the timings).
BASELINE_RTOL = 1e-8
BASELINE_ATOL = 1e-10
TARGETS_S = {"one_extremal": 1e-3, "fan_1000": 0.2, "all_extremals": 0.1}  # the targets each bench is judged against
CONVERGENCE_STEPS = (25, 50, 100, 200, 400, 800)
# On the spline the right-hand side is only Lipschitz across knot lines: the table goes further
# to show how slowly and erratically the fixed-step error falls there.
CONVERGENCE_STEPS_SPLINE = CONVERGENCE_STEPS + (1600, 3200, 6400)
CONVERGENCE_CHI0 = 0.3  # rad: a curved extremal over the hills (its heading turns by > 1 rad)
CONVERGENCE_T = 0.8  # compare the states at this time (a time-limit event: no event error)
REFERENCE_RTOL, REFERENCE_ATOL = 1e-13, 1e-15  # the adaptive reference of the convergence table


_timed = timed  # (last result, {median_s, min_s, max_s, iqr_s, repeats, samples})


def _exact_variant(name):
    """The shipped case with its analytic terrain evaluated in closed form (exact = true)."""
    return load_case(name, {"terrain.exact": True})


def convergence_table(case, steps=CONVERGENCE_STEPS):
    """Kutta-Merson errors at t = CONVERGENCE_T from chi0 = CONVERGENCE_CHI0 against the adaptive
    solution (rtol 1e-13), and the observed orders log2(e(N) / e(2N)), per component."""
    k = EulerKernel(case)
    opts = dict(stop_at_closest=False, t_max=CONVERGENCE_T)
    ref = k.shoot(CONVERGENCE_CHI0, integrator="adaptive", rtol=REFERENCE_RTOL, atol=REFERENCE_ATOL, **opts)
    rows, prev = [], None
    for n in steps:
        tr = k.shoot(CONVERGENCE_CHI0, steps=n, **opts)
        err = {c: abs(float(getattr(tr, c)[-1] - getattr(ref, c)[-1])) for c in ("x", "y", "chi", "J")}
        row = {"steps": n, "errors": err}
        if prev is not None:
            row["orders"] = {c: (math.log2(prev[c] / err[c]) if err[c] > 0 and prev[c] > 0 else None)
                             for c in err}
        rows.append(row)
        prev = err
    return {"case": case.name, "surface": case.F.kind, "chi0": CONVERGENCE_CHI0, "t": CONVERGENCE_T,
            "reference": {"integrator": "adaptive", "rtol": REFERENCE_RTOL, "atol": REFERENCE_ATOL,
                          "nfev": ref.nfev}, "rows": rows}


def _compiler():
    """The kernel's compiler (its --version line, or None) and flags, beside the provenance."""
    try:
        cc = kmod.find_compiler()
        ccv = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    except (kmod.CompilerNotFoundError, OSError, IndexError):
        ccv = None
    return {"compiler": ccv, "compile_flags": [*kmod.COMPILE_FLAGS, kmod.NATIVE_FLAG]}


def _entry(kernel_t, base_t, target, **extra):
    d = {"kernel": kernel_t, "baseline": base_t, "target_s": target,
         "meets_target": kernel_t["median_s"] <= target,
         "speedup": base_t["median_s"] / kernel_t["median_s"] if base_t else None}
    d.update(extra)
    return d


def run(out_dir, quick=False):
    """Run the benchmarks, write ``out_dir/bench-indirect.json`` and ``.md``; return the dict."""
    from indirect import search
    reps = REPEATS[bool(quick)]
    case = load_case(CASE)
    t0 = time.perf_counter()
    k = EulerKernel(case)
    build_s = time.perf_counter() - t0
    base, base_name = ReferenceShooter(case), "indirect.reference.ReferenceShooter"
    results = stamp({"bench": "indirect", "case": CASE,
                     "quick": bool(quick), **_compiler(), "kernel_build_s": build_s,
                     "baseline_shooter": base_name, "note": "medians on a shared 2-core machine: noisy"})

    # the extremals, found once (their headings are the workload of the single-shot benchmark)
    found = search.find_extremals(k, integrator="kutta-merson", steps=STEPS)
    chi0 = found.extremals[0].chi0 if found.extremals else -math.atan2(
        case.goal[1] - case.start[1], case.goal[0] - case.start[0])
    truth = k.shoot(chi0, integrator="adaptive")  # the accuracy yardstick (rtol 1e-12, knot-aligned)

    # 1. one extremal of 100 fixed steps
    tr, tk = _timed(lambda: k.shoot(chi0, steps=STEPS), max(reps, 50))
    b_ivp, tb = _timed(lambda: base.shoot(chi0, integrator="adaptive", rtol=BASELINE_RTOL,
                                          atol=BASELINE_ATOL), reps)
    one = _entry(tk, tb, TARGETS_S["one_extremal"], chi0=chi0, nfev=tr.nfev, nodes=int(tr.t.size),
                 us_per_eval=1e6 * tk["median_s"] / tr.nfev,
                 J_error_kernel=abs(tr.J_final - truth.J_final),
                 J_error_baseline=abs(b_ivp.J_final - truth.J_final),
                 baseline_method=f"solve_ivp DOP853 rtol={BASELINE_RTOL:g} atol={BASELINE_ATOL:g}")
    _, tkm = _timed(lambda: base.shoot(chi0, steps=STEPS), reps)
    one["baseline_python_kutta_merson"] = tkm
    one["speedup_vs_python_kutta_merson"] = tkm["median_s"] / tk["median_s"]
    results["one_extremal"] = one

    # 2. a fan of 1000 headings to the boundary
    chis = search.scan_headings(FAN_HEADINGS)
    fan, tf_ = _timed(lambda: k.fan(chis, steps=STEPS, stop_at_closest=False), reps)
    nfev = sum(t.nfev for t in fan)
    sub = chis[:: FAN_HEADINGS // FAN_BASELINE_SHOTS][:FAN_BASELINE_SHOTS]
    _, tsub = _timed(lambda: [base.shoot(c, integrator="adaptive", rtol=BASELINE_RTOL, atol=BASELINE_ATOL,
                                         stop_at_closest=False) for c in sub], 1)
    scale = FAN_HEADINGS / sub.size
    tb_fan = {key: (v * scale if key.endswith("_s") else v) for key, v in tsub.items()}
    tb_fan["extrapolated_from_shots"] = int(sub.size)
    _, tm = _timed(lambda: k.misses(chis, steps=STEPS), reps)
    results["fan_1000"] = _entry(tf_, tb_fan, TARGETS_S["fan_1000"], nfev=nfev,
                                 us_per_eval=1e6 * tf_["median_s"] / nfev,
                                 statuses={s: sum(t.status == s for t in fan) for s in kmod.STATUSES},
                                 misses_scan=tm,
                                 baseline_method="solve_ivp DOP853 per shot, scaled from a subset")

    # 3. all extremals to the goal
    res, ts = _timed(lambda: search.find_extremals(k, integrator="kutta-merson", steps=STEPS), reps)
    res_ad, ts_ad = _timed(lambda: search.find_extremals(k), max(2, reps // 3))
    # extremals that reach the goal at their first closest approach only
    res_1, ts_1 = _timed(lambda: search.find_extremals(k, integrator="kutta-merson", steps=STEPS, approaches=1), reps)
    first_only = {"timing": ts_1, "shots": res_1.nshots, "extremals": len(res_1.extremals),
                  "meets_target": ts_1["median_s"] <= TARGETS_S["all_extremals"]}
    if quick:
        tb_all, n_base = None, None
    else:
        bres, tb_all = _timed(lambda: search.find_extremals(base, integrator="kutta-merson", steps=STEPS), 1)
        n_base = len(bres.extremals)
    results["all_extremals"] = _entry(
        ts, tb_all, TARGETS_S["all_extremals"], refinement="kutta-merson, 100 steps",
        extremals=[{"chi0": h.chi0, "J": h.J, "tf": h.tf, "miss": h.miss} for h in res.extremals],
        shots=res.nshots, baseline_extremals=n_base, first_approach_only=first_only,
        baseline_method="find_extremals on the reference shooter (Python Kutta-Merson), one run",
        adaptive_refinement={"timing": ts_ad, "shots": res_ad.nshots,
                             "extremals": [{"chi0": h.chi0, "J": h.J, "miss": h.miss}
                                           for h in res_ad.extremals]},
        # the plain baseline, solve_ivp per shot, scaled: the search's shots times
        # the measured solve_ivp shot to the first closest approach (a lower bound: scan shots
        # run on to the third approach)
        baseline_solve_ivp_scaled={"median_s": res.nshots * tb["median_s"], "shots": res.nshots,
                                   "shot_median_s": tb["median_s"],
                                   "speedup": res.nshots * tb["median_s"] / ts["median_s"]})

    # 4. Kutta-Merson convergence
    results["convergence"] = [convergence_table(case, CONVERGENCE_STEPS_SPLINE),
                              convergence_table(_exact_variant(CASE))]
    write_bench(out_dir, "bench-indirect", results, render_markdown(results))
    return results


def _ms(t):
    return f"{1e3 * t['median_s']:.3g} ms (min {1e3 * t['min_s']:.3g}, max {1e3 * t['max_s']:.3g}, n={t['repeats']})"


def render_markdown(r):
    """The benchmark results as a short Markdown report."""
    p, m = r["provenance"], r["provenance"]["machine"]
    lines = [f"# Indirect engine: compiled kernel benchmarks ({r['case']})", "",
             f"{p['date']}, {m['cpu']}, {m['cpus']} cores (shared: medians are noisy), "
             f"Python {p['python']}, CasADi {p['versions']['casadi']}, {r['compiler']}; kernel build "
             f"{r['kernel_build_s']:.2f} s (cached by source hash). Baseline: {r['baseline_shooter']}.", "",
             "| workload | kernel (median) | baseline (median) | speed-up | target | met |",
             "|---|---|---|---|---|---|"]
    for key, label in (("one_extremal", "one extremal, 100 KM steps"), ("fan_1000", "fan of 1000 headings"),
                       ("all_extremals", "all extremals to the goal")):
        e = r[key]
        b = _ms(e["baseline"]) if e["baseline"] else "not run (quick)"
        if e["baseline"] and e["baseline"].get("extrapolated_from_shots"):
            b += f", scaled from {e['baseline']['extrapolated_from_shots']} shots"
        sp = f"{e['speedup']:.0f}x" if e["speedup"] else "-"
        lines.append(f"| {label} | {_ms(e['kernel'])} | {b} | {sp} | {1e3 * e['target_s']:.3g} ms | "
                     f"{'yes' if e['meets_target'] else 'NO'} |")
    o = r["one_extremal"]
    lines += ["", f"One extremal: {o['nfev']} right-hand-side evaluations, {o['us_per_eval']:.2f} us each; "
                  f"J error {o['J_error_kernel']:.2g} (kernel, 100 KM steps) vs {o['J_error_baseline']:.2g} "
                  f"(baseline, {o['baseline_method']})."]
    if "baseline_python_kutta_merson" in o:
        lines.append(f"Against the reference's Python Kutta-Merson loop: {_ms(o['baseline_python_kutta_merson'])}, "
                     f"{o['speedup_vs_python_kutta_merson']:.0f}x.")
    f = r["fan_1000"]
    lines.append(f"Fan: {f['nfev']} evaluations, {f['us_per_eval']:.2f} us each; misses-only scan of the "
                 f"same 1000 headings (to the first closest approach): {_ms(f['misses_scan'])}.")
    a = r["all_extremals"]
    lines.append(f"All extremals: {len(a['extremals'])} found with {a['shots']} shots; with adaptive "
                 f"refinement (rtol 1e-12): {_ms(a['adaptive_refinement']['timing'])}.")
    if a.get("baseline_solve_ivp_scaled"):
        v = a["baseline_solve_ivp_scaled"]
        lines.append(f"Against solve_ivp per shot (the plain baseline), scaled: {v['shots']} shots x "
                     f"{1e3 * v['shot_median_s']:.3g} ms = {v['median_s']:.3g} s (a lower bound: scan shots "
                     f"run on to the third closest approach), {v['speedup']:.0f}x.")
    if a.get("first_approach_only"):
        f1 = a["first_approach_only"]
        lines.append(f"Only the extremals that reach the goal at their first closest approach: "
                     f"{f1['extremals']} found with {f1['shots']} shots in {_ms(f1['timing'])}.")
    for c in r["convergence"]:
        lines += ["", f"Kutta-Merson convergence, {c['case']} ({c['surface']} surface), chi0 = {c['chi0']}, "
                      f"states at t = {c['t']} against the adaptive solution (rtol 1e-13):", "",
                  "| steps | err x | err y | err chi | err J | order y | order J |", "|---|---|---|---|---|---|---|"]
        for row in c["rows"]:
            e, o_ = row["errors"], row.get("orders", {})
            fmt = lambda v: "-" if v is None else f"{v:.2f}"  # noqa: E731
            lines.append(f"| {row['steps']} | {e['x']:.2e} | {e['y']:.2e} | {e['chi']:.2e} | {e['J']:.2e} | "
                         f"{fmt(o_.get('y'))} | {fmt(o_.get('J'))} |")
    return "\n".join(lines) + "\n"
