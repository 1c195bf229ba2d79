"""The direct engine's driver: :func:`solve_direct` solves a case from several starts, merges
the starts that reached one minimum, refines each distinct minimum's mesh and checks its second
order."""
import threading
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import replace

import numpy as np

from .guesses import multistart_guesses
from ..curves import costate_gap, curve_distance, path_curve
from ..options import check_choice, check_options
from ..threads import single_threaded_blas
from .options import (BOUND_START_WEIGHT, BOUND_STARTS, EXCESS_PENALTY_FORMS, TRANSCRIPTIONS, MERGE_J_REL,
                      MERGE_PATH_REL, PROBLEM_OPTIONS, REDUCED_HESSIAN_MAX_VARIABLES, REFINE_MODES, REFINE_STALL_RATIO,
                      RESULT_MESSAGES, SOLVE_OPTIONS, THREADS, DirectTolerances, check_method)
from .result import DirectResult, DirectSolution
from .transcription import DirectProblem


def _path_distance(a, b):
    """Max distance between two solutions' paths resampled on t / tf."""
    s = np.linspace(0.0, 1.0, 201)
    pa = [np.interp(s, a.path["t"] / a.tf, a.path[k]) for k in ("x", "y")]
    pb = [np.interp(s, b.path["t"] / b.tf, b.path[k]) for k in ("x", "y")]
    return float(np.max(np.hypot(pa[0] - pb[0], pa[1] - pb[1])))


def same_solution(a, b, case):
    """Two solutions are the same local minimum: J within MERGE_J_REL and paths within
    MERGE_PATH_REL of the extent's diagonal."""
    return (abs(a.J - b.J) <= MERGE_J_REL * max(abs(a.J), abs(b.J))
            and _path_distance(a, b) <= MERGE_PATH_REL * case.diagonal)


def _merge(solutions, case):
    """Distinct solutions (the lowest-J representative of each group), sorted by J, and for each
    input the index of its representative."""
    order = sorted(range(len(solutions)), key=lambda i: solutions[i].J)
    kept, index = [], {}
    for i in order:
        for m, s in enumerate(kept):
            if same_solution(solutions[i], s, case):
                index[i] = m
                break
        else:
            index[i] = len(kept)
            kept.append(solutions[i])
    return kept, [index[i] for i in range(len(solutions))]


def _costate_change(prev, sol):
    """The costates' change from the level ``prev`` to ``sol`` at ``sol``'s collocation points
    (:func:`ocp.curves.costate_gap`, relative to max |lambda| of ``prev``)."""
    c, cp = sol.costates, prev.costates
    return costate_gap(np.asarray(c["t"]) / sol.tf, (c["lambda_x"], c["lambda_y"]),
                       np.asarray(cp["t"]) / prev.tf, (cp["lambda_x"], cp["lambda_y"]))


def _mesh_row(sol, prev, case, curves=None):
    """One level of the refinement table. With the level before (``prev``), the changes between
    the two: the estimate of the coarser level's error by the finer, which the refinement's stop
    rule (:func:`_met`) and the judge read as the solution's error estimate (a conservative one:
    the finer level's own error is smaller by the transcription's order). Relative to J, tf,
    the extent's diagonal and max |lambda|; ``hamiltonian_rel`` is max |H| (0 at the exact
    solution, Eq. 22) over the integrand's size (:attr:`ocp.case.Case.hamiltonian_scale`)."""
    row = {"intervals": sol.intervals, "degree": sol.degree, "J": sol.J, "tf": sol.tf,
           "rel_change": None, "tf_change": None, "path_change": None, "costate_change": None,
           "status": sol.status, "success": sol.success,
           "iterations": sol.iterations, "solve_time": sol.solve_time,
           "defect_max": sol.defect_max, "hamiltonian_max_abs": sol.hamiltonian_max_abs,
           "hamiltonian_rel": sol.hamiltonian_max_abs / case.hamiltonian_scale}
    if prev is not None and sol.success and sol.J != 0:
        row["rel_change"] = abs(sol.J - prev.J) / abs(sol.J)
        row["tf_change"] = abs(sol.tf - prev.tf) / abs(sol.tf)
        curve = curves if curves is not None else {}  # each level's curve, kept for the next level's row
        for lv in (sol, prev):
            if id(lv) not in curve:
                curve[id(lv)] = path_curve(lv.path)
        row["path_change"] = curve_distance(curve[id(sol)], curve[id(prev)]) / case.diagonal
        row["costate_change"] = _costate_change(prev, sol)
    return row


# the refinement's targets: (option, the mesh row's estimate) -- J's always, the others when set
REFINE_TARGETS = (("refine_tol", "rel_change"), ("refine_tf_tol", "tf_change"),
                  ("refine_path_tol", "path_change"), ("refine_costate_tol", "costate_change"),
                  ("refine_hamiltonian_tol", "hamiltonian_rel"))


def _met(row, o):
    """Whether a refinement level meets every target set in ``o`` (see :data:`REFINE_TARGETS`)."""
    for opt, key in REFINE_TARGETS:
        if o.get(opt) is not None and not (row[key] is not None and row[key] <= o[opt]):
            return False
    return True


class _Problems:
    """DirectProblem cache keyed by (degree, intervals), shared by the worker threads: each
    problem is built once, by the first thread that asks for it (under that key's lock, so a
    second thread asking meanwhile waits for that build instead of making its own; other keys
    build meanwhile), and reused by every start and refinement of every thread. What a solve
    must not share, its IPOPT solver, each solve checks out of the problem for itself
    (:class:`~ocp.direct.transcription.DirectProblem`'s docstring says what is shared and why).
    One build a key on two threads as on one is tested."""

    def __init__(self, case, options):
        self.case, self.options = case, options
        self.lock, self.slots = threading.Lock(), {}

    def get(self, degree, intervals):
        key = (degree, intervals)
        with self.lock:
            slot = self.slots.get(key)
            if slot is None:
                slot = self.slots[key] = [threading.Lock(), None]  # the key's lock, its problem
        with slot[0]:
            if slot[1] is None:  # a build that raised leaves None: the next caller tries again
                slot[1] = DirectProblem(self.case, **dict(self.options, degree=degree, intervals=intervals))
        return slot[1]


class _Workers:
    """The worker threads of one :func:`solve_direct` call (THREADS of them), shared by its two
    stages; ``submit(fn, *args)`` returns a Future. With THREADS = 1 there are none: a task
    runs when it is submitted, in the caller's thread. Each task is independent (the problems
    are shared, each solve has a solver of its own: see _Problems) and every result is
    collected in the order of the starts and minima, never of completion, so the outcome is the
    same as one thread's, bitwise (tested); CasADi releases the GIL while IPOPT runs, so two
    threads solve at once. Both workers solve while ``more_guesses`` is computed beside them
    (keeping one idle for the indirect engine's core gained nothing above the machine's noise:
    two-hills' engines, interleaved runs, medians within their IQRs; the same minima)."""

    def __init__(self, threads):
        self.pool = ThreadPoolExecutor(max_workers=threads, thread_name_prefix="direct") if threads > 1 else None

    def submit(self, fn, *args):
        if self.pool is not None:
            return self.pool.submit(fn, *args)
        fut = Future()
        try:
            fut.set_result(fn(*args))
        except Exception as exc:  # noqa: BLE001 -- handed to whoever waits, as the pool does
            fut.set_exception(exc)
        return fut

    def __enter__(self):
        return self

    def __exit__(self, kind, *exc):
        if self.pool is not None:  # on an error, the queued tasks are dropped, the running ones finish
            self.pool.shutdown(wait=True, cancel_futures=kind is not None)
        return False


def _refine(problems, sol, o):
    """Mesh refinement from a converged solution: double N (or raise the degree by one), solve
    from the previous level's path, until the change between two levels meets every target of
    :data:`REFINE_TARGETS` that is set (|dJ| / |J| < refine_tol always). Returns the finest
    converged solution, with the convergence table in ``mesh`` and ``refine_converged`` set,
    and the list of converged levels (coarse to fine). A refinement whose max |H| stalls above its
    target (:func:`_stalled`) stops there, its last row marked ``stalled``, unconverged."""
    case = problems.case
    curves = {}  # id -> arc-length curve of the levels (kept alive in ``levels``, so no id is reused)
    mesh = [_mesh_row(sol, None, case)]
    cur, converged, levels = sol, False, [sol]
    while True:
        if o["refine_by"] == "intervals":
            nd, nN = cur.degree, cur.intervals * 2
            if nN > o["max_intervals"]:
                break
        else:
            nd, nN = cur.degree + 1, cur.intervals
            if nd > o["max_degree"]:
                break
        nxt = problems.get(nd, nN).solve(guess=cur)
        row = _mesh_row(nxt, cur, case, curves)
        mesh.append(row)
        if not nxt.success:
            break
        cur = nxt
        levels.append(cur)
        if _met(row, o):
            converged = True
            break
        if _stalled(mesh, o):
            row["stalled"] = True
            break
    cur.mesh, cur.refine_converged = mesh, converged
    cur.guess = sol.guess
    return cur, levels


def _stalled(mesh, o):
    """Whether a refinement with a max |H| target (``refine_hamiltonian_tol``) has stalled: the
    target unmet and max |H| not fallen by REFINE_STALL_RATIO over the last two levels."""
    tol = o.get("refine_hamiltonian_tol")
    H = [m["hamiltonian_rel"] for m in mesh if m.get("success")]
    return tol is not None and len(H) >= 3 and H[-1] > tol and H[-1] > H[-3] / REFINE_STALL_RATIO


def _second_order(problems, levels):
    """The reduced-Hessian check on the finest converged level small enough for the dense
    linear algebra (REDUCED_HESSIAN_MAX_VARIABLES); the dict says which level was used."""
    for s in reversed(levels):
        prob = problems.get(s.degree, s.intervals)
        if prob.layout.n <= REDUCED_HESSIAN_MAX_VARIABLES:
            return prob.reduced_hessian(s)
    return {"min_eig": None, "skipped": f"every converged level has more than "
                                        f"{REDUCED_HESSIAN_MAX_VARIABLES} variables"}


def _guess_label(g):
    """A start's name for messages: its label, else its kind."""
    label = g.get("label") if isinstance(g, dict) else getattr(g, "guess", None)
    return str(label or ("given path" if isinstance(g, dict) else type(g).__name__))


def _more(more_guesses):
    """The guesses of ``more_guesses`` (a Future, or a callable taking no argument) as a list."""
    value = more_guesses.result() if isinstance(more_guesses, Future) else more_guesses()
    return list(value)


def checked_options(options):
    """:func:`solve_direct`'s ``options`` completed from the option tables and checked (ValueError
    naming the option), without solving: the harness checks them before any engine starts."""
    check_options(options, {**PROBLEM_OPTIONS, **SOLVE_OPTIONS}, "solve_direct")
    o = {**PROBLEM_OPTIONS, **SOLVE_OPTIONS, **options}
    check_choice(o["refine_by"], REFINE_MODES, "refine_by")
    check_choice(o["excess_penalty"], EXCESS_PENALTY_FORMS, "excess_penalty")
    check_choice(o["bound_start"], BOUND_STARTS, "bound_start")
    o["degree"] = check_method(o["transcription"], o["degree"])  # None: the default (None for a fixed stencil)
    for opt, _ in REFINE_TARGETS:
        v = o[opt]
        if v is not None and not (isinstance(v, (int, float)) and 0 < v < np.inf):
            raise ValueError(f"{opt} must be a positive number{' or None' if opt != 'refine_tol' else ''}, got {v!r}")
    if o["refine_by"] == "degree" and not TRANSCRIPTIONS[o["transcription"]].has_degree:
        raise ValueError(f"refine_by='degree' needs a transcription with a degree; {o['transcription']} has none "
                         "(refine_by='intervals')")
    return o


def solve_direct(case, *, more_guesses=None, **options):
    """Solve a case by a direct transcription from several starts; refine each distinct minimum.

    Options (unknown names raise ValueError listing these): ``transcription`` ("legendre",
    "radau", "trapezoidal" or "hermite-simpson": :data:`~ocp.direct.options.TRANSCRIPTIONS`),
    ``degree`` (legendre and radau only; None: the registry's default, 3), ``intervals`` (50,
    the first mesh), ``speed_control`` (False: V = vmax; True: V in [vmin, vmax] is a control),
    ``excess_penalty`` ("max" or "slack": how the NLP writes the exterior penalty,
    :data:`~ocp.direct.options.EXCESS_PENALTY_FORMS`), ``bound_start`` ("penalty": with a hard
    flight-path bound each start solves the exterior penalty at
    :data:`~ocp.direct.options.BOUND_START_WEIGHT` first; "guess": the bounded problem from the
    guess itself), ``guesses`` (None: the multi-start of
    :func:`multistart_guesses` -- the straight line, paths bent by ``bend_amounts`` ((0.15,
    0.3, 0.5) of |goal - start|) to each side, and by the largest amount bulging early and late
    (``skew_peaks``, (0.3, 0.7)); else a list of paths {t, x, y, chi[, V][, costates]},
    DirectSolutions, indirect Extremals or Trajectories -- with costates a start uses IPOPT's
    warm mode), ``refine`` (True), ``refine_tol`` (1e-8, on |dJ|/|J| between levels),
    ``refine_by`` ("intervals": double N; "degree": raise d by one, legendre and radau only),
    ``max_intervals`` (800),
    ``max_degree`` (7), ``second_order`` (True: the reduced-Hessian check), ``max_iter``
    (500), ``max_wall_time`` (60 s per IPOPT solve: a start over it ends with status
    Maximum_WallTime_Exceeded, as a failed start), ``ipopt_tol`` (1e-11), ``ipopt_options``
    (dict passed to IPOPT), ``verbose`` (False: IPOPT silent).

    ``more_guesses`` (not an option: it is not stored in the result): starts that become known
    while the first ones run -- a ``concurrent.futures.Future`` or a callable taking no
    argument, giving a list of guesses as above. It is waited for (called) once the starts of
    ``guesses`` are handed to the worker threads, which go on solving them meanwhile; its
    starts are solved after those and their attempts follow in order, so the result is bitwise
    that of ``guesses`` + more given at once. The harness passes the indirect engine's
    extremals this way, its cold starts running while that engine searches
    (:func:`compare.run.run_engines`). If it raises, the starts not yet running are dropped and
    the exception propagates.

    Returns a :class:`DirectResult`; non-convergence is a status in it, never an exception.
    """
    o = checked_options(options)
    prob_opts = {k: o[k] for k in PROBLEM_OPTIONS if k not in ("degree", "intervals")}
    problems = _Problems(case, prob_opts)
    guesses = (multistart_guesses(case, o["bend_amounts"], o["skew_peaks"]) if o["guesses"] is None
               else list(o["guesses"]))
    if not guesses:
        raise ValueError("guesses must not be empty (None means the default multi-start)")
    # one BLAS thread throughout (ocp.threads): the starts already keep every core busy, and the
    # threads of CasADi's OpenBLAS (under MUMPS) only spun beside them (tfcheck run two-hills: the
    # same result bitwise, 0.2 s less CPU)
    with single_threaded_blas(), _Workers(THREADS) as workers:
        penalised = None  # the problems of the penalty that begins each start of a bounded case
        if case.formulation.flight_path_max is not None and o["bound_start"] == "penalty":
            penalised = _Problems(replace(case, formulation=case.formulation.penalty_form(BOUND_START_WEIGHT)),
                                  prob_opts)

        def solve(g):
            """One start: a start that raises (a guess the problem cannot take, an error in a
            build) is a failed attempt with the exception as its message, and the others run.
            With a flight-path bound and ``bound_start="penalty"``, the start solves the
            exterior penalty first and the bounded problem from its minimum (from the guess
            itself if the penalty's solve failed)."""
            try:
                if penalised is not None:
                    first = penalised.get(o["degree"], o["intervals"]).solve(guess=g)
                    if first.success:
                        sol = problems.get(o["degree"], o["intervals"]).solve(guess=first)
                        sol.guess = f"{_guess_label(g)} through the penalty at w = {BOUND_START_WEIGHT:g}"
                        return sol
                return problems.get(o["degree"], o["intervals"]).solve(guess=g)
            except Exception as exc:  # noqa: BLE001 -- one start's failure is a result, not the engine's
                return DirectSolution.raised(_guess_label(g), exc, o)
        started = [workers.submit(solve, g) for g in guesses]
        if more_guesses is not None:  # waited for while the workers solve the first starts
            later = _more(more_guesses)
            guesses += later
            started += [workers.submit(solve, g) for g in later]
        sols = [f.result() for f in started]
        attempts = [{"guess": s.guess, "status": s.status, "success": s.success, "J": s.J,
                     "iterations": s.iterations, "solve_time": s.solve_time} for s in sols]
        warnings = []
        for k, s in enumerate(sols):
            if s.status == "raised":
                attempts[k]["message"] = s.message
                warnings.append(f"start {k} ({s.guess}) raised {s.message}: dropped, the other starts ran")
        ok = [i for i, s in enumerate(sols) if s.success]
        if not ok:
            failed = sorted(sols, key=lambda s: (not np.isfinite(s.J), s.J))
            for s in failed:
                s.mesh = [_mesh_row(s, None, case)]
            counts = {}
            for s in sols:
                counts[s.status] = counts.get(s.status, 0) + 1
            message = (f"{RESULT_MESSAGES[-1]} ({len(sols)} starts: "
                       + ", ".join(f"{n} {st}" for st, n in sorted(counts.items(), key=lambda kv: -kv[1])) + ")")
            return DirectResult(False, -1, message, failed, attempts, o, DirectTolerances.in_effect(o), warnings)
        distinct, idx = _merge([sols[i] for i in ok], case)

        def finish(sol):
            """Refine one distinct minimum and check its second order (on the shared problems of
            its levels; a minimum that merges into another below has its check discarded). One
            task a minimum: the refinement's work is mostly Python holding the GIL (the defects,
            the reduced Hessian), so a level a task, finer levels first, measured the same (0.855
            against 0.86 s for two-hills' 4 minima, quiet machine)."""
            if o["refine"]:
                sol, levels = _refine(problems, sol, o)
            else:
                levels = [sol]
                sol.mesh, sol.refine_converged = [_mesh_row(sol, None, case)], None
            if o["second_order"]:
                sol.reduced_hessian = _second_order(problems, levels)
            return sol
        finished = [f.result() for f in [workers.submit(finish, sol) for sol in distinct]]
    if o["refine"]:
        distinct, idx2 = _merge(finished, case)  # two coarse minima may refine to one
        idx = [idx2[i] for i in idx]
    for a, i in zip((attempts[i] for i in ok), idx):
        a["solution"] = i
    order = sorted(range(len(distinct)), key=lambda i: distinct[i].J)
    remap = {old: new for new, old in enumerate(order)}
    distinct = [distinct[i] for i in order]
    for a in attempts:
        if "solution" in a:
            a["solution"] = remap[a["solution"]]
    status = 0 if (not o["refine"] or all(s.refine_converged for s in distinct)) else 1
    return DirectResult(True, status, RESULT_MESSAGES[status], distinct, attempts, o, DirectTolerances.in_effect(o),
                        warnings)
