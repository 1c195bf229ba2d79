"""Synthetic engine outputs for harness tests (the shapes of the engines' JSON), and fake sweep
runners that worker processes can import."""
import os
import time

import numpy as np


def arc(bulge, n=60, start=(0.1, 0.5), goal=(0.9, 0.45), tf=1.0):
    """A path from start to goal bent sideways by ``bulge`` (length units) at its middle."""
    s = np.linspace(0.0, 1.0, n)
    x = start[0] + (goal[0] - start[0]) * s
    y = start[1] + (goal[1] - start[1]) * s + bulge * np.sin(np.pi * s)
    return {"t": list(tf * s), "x": list(x), "y": list(y), "chi": list(np.zeros(n))}


def extremal(J, bulge, conjugate=None, tf=1.0, costates=None):
    p = arc(bulge, tf=tf)
    ex = {"chi0": 0.1, "J": J, "tf": tf, "miss": 1e-12, "local_min": conjugate is None,
          "conjugate": conjugate, "path": p, "checks": {"H_max_abs": 1e-13}}
    if costates is not None:
        ex["costates"] = {"t": p["t"], "lambda_x": list(costates[0]), "lambda_y": list(costates[1])}
    return ex


RESOLVED = {"J_rel": 1e-12, "tf_rel": 1e-12, "path": 1e-12, "costate_rel": 1e-12, "hamiltonian": 1e-12,
            "at_cap": False}  # a direct solution's error estimate far inside every default tolerance


def direct_solution(J, bulge, tf=1.0, success=True, eig=0.5, n=80, costates=None, estimate=None):
    """A direct solution on the arc of ``bulge``; ``estimate``: its own error estimate (default
    :data:`RESOLVED`), as ``ocp.direct.result.DirectSolution.error_estimate`` gives it."""
    p = arc(bulge, n=n, tf=tf)
    p["V"] = [1.0] * n
    sol = {"J": J, "tf": tf, "success": success, "status": "Solve_Succeeded" if success else "Maximum_Iterations_Exceeded",
           "iterations": 12, "intervals": 50, "degree": 3, "reduced_hessian_min_eig": eig, "is_local_min": eig > 0,
           "hamiltonian_max_abs": 1e-9, "path": p, "costates": None, "mesh": [],
           "error_estimate": dict(RESOLVED if estimate is None else estimate)}
    if costates is not None:
        sol["costates"] = {"t": p["t"], "lambda_x": list(costates[0]), "lambda_y": list(costates[1])}
    return sol


# --- sweep runners (module level, so that the children can import them) ----------------------
def runner_ok(job, engines, out_dir):
    from compare.sweep.jobs import job_row
    return job_row(job, status="done", verdict="agree",
                   summary={"case": "x", "indirect": [{"J": 1.0 + (job["K"] or 0)}]})


def runner_mixed(job, engines, out_dir):
    """Crashes the process on K = 0.5, hangs on K = 0.7, works otherwise."""
    if job["K"] == 0.5:
        os._exit(7)
    if job["K"] == 0.7:
        time.sleep(60)
    return runner_ok(job, engines, out_dir)


def runner_count(job, engines, out_dir):
    """Records each job it runs in a file in the sweep folder's parent (to prove what a rerun runs)."""
    with open(os.path.join(out_dir, "..", "..", "..", "ran.txt"), "a") as fh:
        fh.write(job["label"] + "\n")
    return runner_ok(job, engines, out_dir)


def runner_fail_on(job, engines, out_dir):
    """Fails (an error row) on the jobs named in the file FAIL in the sweep folder's parent, else works."""
    fail = os.path.join(out_dir, "..", "..", "..", "FAIL")
    if os.path.exists(fail) and job["label"] in open(fail).read().splitlines():
        raise RuntimeError("asked to fail")
    return runner_count(job, engines, out_dir)


def runner_threads(job, engines, out_dir):
    """Reports the thread settings the child started with."""
    import indirect.kernel as kernel
    row = runner_ok(job, engines, out_dir)
    row["threads"] = {"OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS"),
                      "kernel": kernel.THREADS}
    return row


def runner_slow(job, engines, out_dir):
    """Sleeps 30 s, writing a marker file first (for interrupt tests)."""
    open(os.path.join(out_dir, "started"), "w").close()
    time.sleep(30)
    return runner_ok(job, engines, out_dir)
