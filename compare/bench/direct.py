"""Benchmarks of the direct engine (kept apart from the tests; wired into ``tfcheck bench``).

:func:`run_bench` measures, as medians of repeated runs on this machine, each beside a plain
baseline measured in the same run:

* ``one_solve``: two-hills, N = 100, degree 3, from the straight line, NLP construction included
  (the case's per-point SX functions too: their cache is emptied before each repeat; target
  <= 0.1 s), with its split (medians over the repeats) (construction, IPOPT, post-processing), IPOPT's time per
  iteration split into function evaluations (CasADi's ``t_wall_nlp_*``, also per callback: f, g,
  grad_f, jac_g, hess_lag, in ms a call, and whether the point functions ran compiled,
  :mod:`ocp.direct.compiled`) and the rest (the
  linear algebra of the KKT systems and IPOPT's own work), beside the limit estimated from the
  operation count (:func:`iteration_limit`); baseline: the same transcription written naively with ``casadi.Opti`` (one
  symbolic variable per node, the dynamics expanded per point, the terrain through
  ``Surface.casadi_function`` with its default knot search), built and solved per call;
* ``warm_resolve``: a re-solve of the built NLP from the previous solution (target <= 30 ms);
  baseline: the cold solve of the built NLP from the straight line;
* ``defect``: the a posteriori defect of the N = 100 solution (RK4 through every interval at
  DEFECT_SUBSTEPS and half as many substeps, :func:`ocp.direct.postprocess.a_posteriori_defect`),
  its first call (building its functions) and repeats, compiled where it can be
  (:mod:`ocp.direct.compiled`) and in its MX form; baseline: :func:`plain_rk4_defect`, the
  same RK4 as a plain Python loop of mapped dynamics calls;
* ``solve_direct``: :func:`ocp.direct.solve_direct` on two-hills with everything it does by
  default (the multi-start, the merge, each distinct minimum's refinement and reduced-Hessian
  check; the case's point functions built afresh each repeat) on the engine's worker threads
  (target <= 2 s); baseline: the same call on one thread, repeats alternated;
* ``scaling_N``: solve time and IPOPT iterations for N = 50 ... 800 (construction included), the
  naive Opti baseline beside it up to ``OPTI_MAX_N``;
* ``scaling_lattice``: two-hills rebuilt on lattices of 26^2 ... 201^2 nodes, N = 100: the
  engine beside the naive Opti baseline on the same lattice.

Writes ``out_dir/bench-direct.json`` (sorted keys, machine and versions) and
``out_dir/bench-direct.md`` atomically. Timings on a shared machine are noisy: the medians, not
the minima, are reported, with the number of repeats.
"""
import os
import statistics
import time

import casadi as ca
import numpy as np

from .timing import timed

from ocp import model
from ocp.case import load_case
from ocp.io import write_bench
from ocp.provenance import stamp
from ocp.direct.collocation import Coefficients
from ocp.direct.guesses import straight_line_guess
from ocp.direct import pointwise
from ocp.direct.options import DEFAULT_DEGREE, DEFECT_SUBSTEPS, IPOPT_TOL
from ocp.direct import postprocess
from ocp.direct.postprocess import a_posteriori_defect as defect
from ocp.direct.transcription import DirectProblem

BENCH_CASE = "two-hills"
TARGET_ONE_SOLVE_S = 0.1  # target: one solve at N = 100, d = 3, construction included
TARGET_WARM_RESOLVE_S = 0.03  # target: a re-solve of the built NLP from a warm start
TARGET_SOLVE_DIRECT_S = 2.0  # target: solve_direct(two-hills), multi-start to second order
NS_PER_OPERATION = 1.0  # the limit estimate's cost of one floating-point operation (with its
#   loads and stores; about what one instruction of CasADi's SX virtual machine costs here)
OPTI_MAX_N = 200  # the naive baseline is slow to build; it is measured up to this N
LATTICE_SPACINGS = (0.04, 0.02, 0.01, 0.005)  # two-hills lattices of 26, 51, 101, 201 nodes a side


def _median_time(fn, repeats):
    out, t = timed(fn, repeats)
    return t["median_s"], t["samples"], out


def bench_case(spacing=None):
    return load_case(BENCH_CASE, None if spacing is None else {"terrain.spacing": spacing})


def opti_naive_solve(case, N, degree=DEFAULT_DEGREE, transcription="legendre"):
    """The baseline: the same Legendre collocation NLP (same scaling of nothing, same IPOPT
    tolerance) written as one usually first writes it with ``casadi.Opti``, rebuilt per call.
    Returns (J, iterations, status)."""
    co = Coefficients(transcription, degree)
    Ffun = case.F.casadi_function()
    opti = ca.Opti()
    tf = opti.variable()
    Xk = opti.variable(2)
    opti.subject_to(Xk == ca.DM(case.start))
    J = 0
    guess = straight_line_guess(case)
    d = co.d
    for k in range(N):
        Xc = [opti.variable(2) for _ in range(d)]
        chi = [opti.variable() for _ in range(d)]
        Xend = co.D[0] * Xk
        for j in range(1, d + 1):
            xp = co.C[0, j - 1] * Xk
            for r in range(1, d + 1):
                xp = xp + co.C[r, j - 1] * Xc[r - 1]
            P = Xc[j - 1]
            F = Ffun(P[0], P[1])
            g = ca.gradient(F, P)
            vx, vy = model.velocity(g[0], g[1], chi[j - 1], case.vmax, case.wind_u(P[0], P[1]),
                                    case.wind_v(P[0], P[1]))
            opti.subject_to(tf / N * ca.vertcat(vx, vy) == xp)
            J = J + co.B[j] * model.integrand(case.K, F) * tf / N
            Xend = Xend + co.D[j] * Xc[j - 1]
            s = (k + co.tau[j]) / N
            opti.set_initial(Xc[j - 1], [np.interp(s, guess["t"] / guess["t"][-1], guess[a]) for a in ("x", "y")])
            opti.set_initial(chi[j - 1], guess["chi"][0])
        Xk = opti.variable(2)
        opti.subject_to(Xk == Xend)
        opti.set_initial(Xk, [np.interp((k + 1) / N, guess["t"] / guess["t"][-1], guess[a]) for a in ("x", "y")])
    opti.subject_to(Xk == ca.DM(case.goal))
    opti.subject_to(tf >= 1e-3)
    opti.set_initial(tf, guess["t"][-1])
    opti.minimize(J)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "tol": IPOPT_TOL})
    try:
        sol = opti.solve()
        stats = sol.stats()
        return float(sol.value(J)), int(stats["iter_count"]), str(stats["return_status"])
    except RuntimeError:
        stats = opti.stats()
        return float(opti.debug.value(J)), int(stats.get("iter_count", -1)), str(stats.get("return_status"))


def plain_rk4_defect(P, s, K):
    """The a posteriori defect of solution ``s`` of problem ``P`` by the textbook loop: for each of
    the m substeps of every interval, RK4 stages k1..k4 of the engine's physical dynamics
    (``P.dynamics``) at the controls of the interval's control polynomial at the substep's start,
    middle and end; returns (per-interval |z(1) - X_{k+1}| at m = DEFECT_SUBSTEPS (length units),
    (z_m - z_{m/2}) / 15, the RK4 error estimate). The bench's baseline for the engine's defect
    and the tests' oracle for it (the same mathematics, written the plain way)."""
    blk = P.layout.unpack(s.w)
    X = P.origin[:, None] + P.L_s * blk["X"]
    chi, Vs = P.controls_at(blk)
    V = Vs * P.case.vmax if P.speed_control else np.full(chi.size, P.case.vmax)
    ic = P.tr.interval_controls(P.N)
    chi_c, V_c = chi[ic].T, V[ic].T
    dyn = P.dynamics.map(P.N)
    ends = {}
    for m in (DEFECT_SUBSTEPS, DEFECT_SUBSTEPS // 2):
        hs = s.tf / P.N / m
        z = X[:, :P.N].copy()
        for j in range(m):
            w0, wm, w1 = P.tr.control_weights(np.array([j, j + 0.5, j + 1.0]) / m)
            f = lambda zz, w: np.asarray(dyn(zz[0], zz[1], w @ chi_c, w @ V_c, K)[0])  # noqa: E731
            k1 = f(z, w0)
            k2 = f(z + 0.5 * hs * k1, wm)
            k3 = f(z + 0.5 * hs * k2, wm)
            k4 = f(z + hs * k3, w1)
            z = z + hs / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        ends[m] = z
    return (np.hypot(*(ends[DEFECT_SUBSTEPS] - X[:, 1:])),
            float(np.max(np.hypot(*(ends[DEFECT_SUBSTEPS] - ends[DEFECT_SUBSTEPS // 2]))) / 15.0))


def _defect_bench(P, s, repeats):
    """The engine's defect of ``s`` (first call, then repeats; compiled where it can be, see
    :mod:`ocp.direct.compiled`), its MX form, and :func:`plain_rk4_defect` as the baseline."""
    blk = P.layout.unpack(s.w)
    X = P.origin[:, None] + P.L_s * blk["X"]
    chi, _ = P.controls_at(blk)
    V = np.full(chi.size, P.case.vmax)
    ic = P.tr.interval_controls(P.N)
    args = (P, X, chi[ic].T, V[ic].T, s.tf, P.case.K)
    P.points.cache.clear()  # the first call builds (or loads) the RK4 functions, as a new case's does
    t0 = time.perf_counter()
    defect(*args)
    first = time.perf_counter() - t0
    med, times, (d, err) = _median_time(lambda: defect(*args), repeats)
    saved, postprocess.COMPILED = postprocess.COMPILED, False
    try:
        mx_med, mx_times, (d1, _) = _median_time(lambda: defect(*args), repeats)
    finally:
        postprocess.COMPILED = saved
    b_med, b_times, (d0, err0) = _median_time(lambda: plain_rk4_defect(P, s, P.case.K), max(1, repeats // 2))
    return {"N": P.N, "substeps": [DEFECT_SUBSTEPS, DEFECT_SUBSTEPS // 2], "first_call_s": first,
            "compiled": P.points.cache.get("defect_kernel") is not None,
            "median_s": med, "times_s": times, "mx_median_s": mx_med, "mx_times_s": mx_times,
            "defect_max": float(np.max(d)), "integration_error": err,
            "max_abs_difference_from_baseline": float(np.max(np.abs(d - d0))),
            "max_abs_difference_mx": float(np.max(np.abs(d - d1))),
            "baseline": {"what": "the same RK4 as a plain Python loop of mapped dynamics calls",
                         "median_s": b_med, "times_s": b_times, "integration_error": err0}}


def _engine_cold(case, N, fresh=True, **opts):
    """Build and solve from the straight line; ``fresh``: the case's per-point SX functions are
    built too (as for the first solve of a case), not taken from the cache."""
    if fresh:
        pointwise.clear_models()
    P = DirectProblem(case, intervals=N, **opts)
    return P, P.solve()


def _solve_direct_bench(case, repeats):
    """solve_direct(case) on the engine's THREADS worker threads and on one, alternated: medians,
    samples, the distinct minima's J and the threads used."""
    from ocp.direct import driver
    threads = driver.THREADS
    samples, Js = {threads: [], 1: []}, {}
    for _ in range(repeats):
        for n in (threads, 1):
            driver.THREADS = n
            try:
                pointwise.clear_models()
                t0 = time.perf_counter()
                r = driver.solve_direct(case)
                samples[n].append(time.perf_counter() - t0)
            finally:
                driver.THREADS = threads
            Js[n] = [s.J for s in r.solutions]
    return {"threads": threads, "median_s": statistics.median(samples[threads]), "times_s": samples[threads],
            "minima_J": Js[threads], "status": r.status, "target_s": TARGET_SOLVE_DIRECT_S,
            "meets_target": statistics.median(samples[threads]) <= TARGET_SOLVE_DIRECT_S,
            "baseline": {"what": "the same call on one thread", "median_s": statistics.median(samples[1]),
                         "times_s": samples[1], "minima_J": Js[1]}}


def iteration_limit(P):
    """Estimated floor of one IPOPT iteration of the NLP ``P`` in seconds, from its operation
    count at NS_PER_OPERATION: the per-point SX functions evaluated once each (values twice: f
    and g; values with Jacobians twice: grad_f and jac_g; the Hessian once) at every point, plus a banded
    LDL^T factorization of the KKT matrix, (n + m) b^2 flops with b the variables and
    constraints of one interval (its stage: what couples to the next interval)."""
    pts = P.points
    npts = P.N * P.d
    fun_ops = npts * (2 * pts.q.n_instructions() + 2 * pts.dq.n_instructions() + pts.hq.n_instructions())
    stage = (P.layout.n + P.ng) / P.N
    kkt_ops = (P.layout.n + P.ng) * stage ** 2
    return {"function_operations": int(fun_ops), "kkt_operations": int(kkt_ops),
            "ns_per_operation": NS_PER_OPERATION,
            "limit_s": (fun_ops + kkt_ops) * NS_PER_OPERATION * 1e-9}


def _split(P, sol, total_s):
    """The one solve's split: construction, IPOPT, the rest (post-processing), and IPOPT's time
    per iteration into function evaluations and the rest."""
    st = P.solver.stats()
    fun = sum(v for k, v in st.items() if k.startswith("t_wall_nlp"))
    it = max(sol.iterations, 1)
    calls = {k[len("t_wall_nlp_"):]: 1e3 * v / max(st.get("n_call_nlp_" + k[len("t_wall_nlp_"):], 0), 1)
             for k, v in st.items() if k.startswith("t_wall_nlp_") and st.get("n_call_nlp_" + k[len("t_wall_nlp_"):])}
    compiled = P.points.derivative_functions()[0] is not P.points.dq
    return {"callback_ms": calls, "compiled_point_functions": compiled, "build_s": P.build_time, "ipopt_s": sol.solve_time,
            "post_s": total_s - P.build_time - sol.solve_time,
            "ms_per_iteration": 1e3 * sol.solve_time / it, "functions_ms_per_iteration": 1e3 * fun / it,
            "linear_algebra_ms_per_iteration": 1e3 * (sol.solve_time - fun) / it,
            "limit_ms_per_iteration": 1e3 * iteration_limit(P)["limit_s"], "limit": iteration_limit(P)}


def run_bench(out_dir, quick=False):
    """Run the benchmarks and write ``out_dir/bench-direct.json`` and ``.md``; returns the dict.
    ``quick`` uses fewer repeats and sizes (for a smoke test), not different code."""
    repeats = 2 if quick else 5
    Ns = (50, 100) if quick else (50, 100, 200, 400, 800)
    spacings = LATTICE_SPACINGS[1:3] if quick else LATTICE_SPACINGS
    case = bench_case()
    res = {}
    # one solve, construction included
    runs = []  # each repeat's (problem, solution, seconds), for the split of every repeat

    def cold():
        t0 = time.perf_counter()
        P, s = _engine_cold(case, 100)
        runs.append((P, s, time.perf_counter() - t0))
        return P, s
    med, times, (P, s) = _median_time(cold, repeats)
    splits = [_split(*r) for r in runs]
    split = {k: (statistics.median(sp[k] for sp in splits) if k not in ("limit", "callback_ms", "compiled_point_functions")
                 else splits[-1][k])
             for k in splits[-1]}
    split["callback_ms"] = {k: statistics.median(sp["callback_ms"].get(k, 0.0) for sp in splits)
                            for k in splits[-1]["callback_ms"]}
    b_med, b_times, b_out = _median_time(lambda: opti_naive_solve(case, 100), 1 if quick else 3)
    res["one_solve"] = {"N": 100, "degree": P.d, "median_s": med, "times_s": times, "iterations": s.iterations,
                        "split": split,
                        "status": s.status, "J": s.J, "target_s": TARGET_ONE_SOLVE_S,
                        "meets_target": med <= TARGET_ONE_SOLVE_S,
                        "baseline": {"what": "casadi.Opti, naive per-point transcription, rebuilt per solve",
                                     "median_s": b_med, "times_s": b_times, "J": b_out[0],
                                     "iterations": b_out[1], "status": b_out[2]}}
    # warm re-solve of the built NLP
    med, times, s2 = _median_time(lambda: P.solve(warm_start=s), repeats)
    c_med, c_times, s3 = _median_time(lambda: P.solve(), repeats)
    res["warm_resolve"] = {"N": 100, "median_s": med, "times_s": times, "iterations": s2.iterations,
                           "status": s2.status, "J": s2.J, "target_s": TARGET_WARM_RESOLVE_S,
                           "meets_target": med <= TARGET_WARM_RESOLVE_S,
                           "baseline": {"what": "the built NLP re-solved cold from the straight line",
                                        "median_s": c_med, "times_s": c_times, "iterations": s3.iterations}}
    res["defect"] = _defect_bench(P, s, repeats)
    res["solve_direct"] = _solve_direct_bench(case, 1 if quick else 3)
    # growth with N
    rows = []
    for N in Ns:
        med, times, (PN, sN) = _median_time(lambda: _engine_cold(case, N), 1 if N >= 400 or quick else 3)
        row = {"N": N, "median_s": med, "iterations": sN.iterations, "status": sN.status, "J": sN.J,
               "variables": PN.layout.n, "constraints": PN.ng}
        if N <= OPTI_MAX_N:
            b_med, _, b_out = _median_time(lambda: opti_naive_solve(case, N), 1)
            row["baseline_median_s"], row["baseline_iterations"] = b_med, b_out[1]
        rows.append(row)
    res["scaling_N"] = rows
    # growth with the terrain lattice
    rows = []
    for sp in spacings:
        c = bench_case(sp)
        med, _, (_, sl) = _median_time(lambda: _engine_cold(c, 100), repeats)
        b_med, _, b_out = _median_time(lambda: opti_naive_solve(c, 100), 1)
        rows.append({"spacing": sp, "lattice": [int(c.F.xg.size), int(c.F.yg.size)], "median_s": med,
                     "iterations": sl.iterations, "J": sl.J, "baseline_median_s": b_med,
                     "baseline_iterations": b_out[1],
                     "baseline": "casadi.Opti, naive per-point transcription, rebuilt per solve"})
    res["scaling_lattice"] = rows
    out = stamp({"bench": "direct",
           "quick": bool(quick), "repeats": repeats, "case": BENCH_CASE,
           "loadavg": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
           "note": "medians of wall-clock times on a shared machine (other jobs running): noisy",
           "results": res})
    write_bench(out_dir, "bench-direct", out, bench_markdown(out))
    return out


def bench_markdown(b):
    """The benchmark dict as a Markdown report."""
    r = b["results"]
    o, w, df, sd = r["one_solve"], r["warm_resolve"], r["defect"], r["solve_direct"]
    sp = o["split"]
    L = [f"# Direct engine benchmark ({b['case']})", "",
         f"{b['provenance']['date']}, {b['provenance']['machine']['platform']}, "
         f"{b['provenance']['machine']['cpus']} CPUs, casadi {b['provenance']['versions']['casadi']}; "
         f"medians of {b['repeats']} runs. {b['note']}.", "",
         "| measurement | engine | target | baseline | baseline is |", "|---|---|---|---|---|",
         f"| one solve N=100 d=3, construction included | {o['median_s']:.3f} s ({o['iterations']} it) | "
         f"<= {o['target_s']} s ({'met' if o['meets_target'] else 'missed'}) | {o['baseline']['median_s']:.3f} s "
         f"({o['baseline']['iterations']} it) | {o['baseline']['what']} |",
         f"| warm re-solve of the built NLP | {w['median_s']:.3f} s ({w['iterations']} it) | "
         f"<= {w['target_s']} s ({'met' if w['meets_target'] else 'missed'}) | {w['baseline']['median_s']:.3f} s "
         f"({w['baseline']['iterations']} it) | {w['baseline']['what']} |",
         f"| solve_direct(two-hills): {len(sd['minima_J'])} minima, multi-start, refinement, second order, "
         f"{sd['threads']} threads | {sd['median_s']:.3f} s | <= {sd['target_s']} s "
         f"({'met' if sd['meets_target'] else 'missed'}) | {sd['baseline']['median_s']:.3f} s | "
         f"{sd['baseline']['what']} |", "",
         "## One IPOPT iteration (N = 100, medians over the cold repeats)", "",
         "| | ms per iteration |", "|---|---|",
         f"| whole iteration (IPOPT's wall time / iterations) | {sp['ms_per_iteration']:.2f} |",
         f"| function evaluations (CasADi's t_wall_nlp_*: f, g, gradient, Jacobian, Hessian) | "
         f"{sp['functions_ms_per_iteration']:.2f} |",
         f"| the rest: KKT linear algebra (MUMPS) and IPOPT's own work | {sp['linear_algebra_ms_per_iteration']:.2f} |",
         "| one call of each callback (ms): " + ", ".join(f"{k} {v:.3f}" for k, v in sorted(sp["callback_ms"].items()))
         + ("; grad_f, jac_g, hess_l on the compiled point functions" if sp["compiled_point_functions"]
            else "; all in CasADi (no compiler or TFCHECK_COMPILED=0)") + " | |",
         f"| limit from the operation count ({sp['limit']['function_operations']} function and "
         f"{sp['limit']['kkt_operations']} factorization operations at {sp['limit']['ns_per_operation']} ns) | "
         f"{sp['limit_ms_per_iteration']:.2f} |", "",
         f"Split of the cold solve: construction {1e3 * sp['build_s']:.1f} ms, IPOPT {1e3 * sp['ipopt_s']:.1f} ms, "
         f"post-processing (path, costates, H, defect) {1e3 * sp['post_s']:.1f} ms.", "",
         "## The a posteriori defect (N = 100 solution)", "",
         "| | engine | baseline (" + df["baseline"]["what"] + ") |", "|---|---|---|",
         f"| RK4 at {df['substeps'][0]} and {df['substeps'][1]} substeps through every interval"
         f"{', compiled' if df['compiled'] else ' (no compiler: MX form)'} | "
         f"{1e3 * df['median_s']:.1f} ms (first call, building or loading its functions: {1e3 * df['first_call_s']:.1f} ms) | "
         f"{1e3 * df['baseline']['median_s']:.1f} ms |",
         f"| the same in CasADi's MX virtual machine (TFCHECK_COMPILED=0) | {1e3 * df['mx_median_s']:.1f} ms | |",
         f"| largest defect; RK4 error estimate; largest difference from the baseline | {df['defect_max']:.3g}; "
         f"{df['integration_error']:.2g}; {df['max_abs_difference_from_baseline']:.2g} | |", "",
         "## Solve time against N (degree 3, straight-line start, construction included)", "",
         "| N | variables | engine | iterations | naive Opti baseline |", "|---|---|---|---|---|"]
    for row in r["scaling_N"]:
        base = f"{row['baseline_median_s']:.3f} s ({row['baseline_iterations']} it)" if "baseline_median_s" in row else "not run"
        L.append(f"| {row['N']} | {row['variables']} | {row['median_s']:.3f} s | {row['iterations']} | {base} |")
    L += ["", "## Solve time against the terrain lattice (N = 100)", "",
          "| lattice | engine | iterations | naive Opti baseline |", "|---|---|---|---|"]
    for row in r["scaling_lattice"]:
        L.append(f"| {row['lattice'][0]} x {row['lattice'][1]} | {row['median_s']:.3f} s | {row['iterations']} | "
                 f"{row['baseline_median_s']:.3f} s |")
    return "\n".join(L) + "\n"
