"""The engines at once (compare.run.run_engines), the direct engine's late starts
(solve_direct's ``more_guesses``, computed while the workers solve the first starts) and its worker threads'
shared problems (each built once, a solver per solve): each gives bitwise the result of running
everything one after the other; failures stay results; an interrupt stops both engines."""
import json
import threading
from concurrent.futures import Future
from contextlib import contextmanager

import pytest

import compare.run as run_mod
from compare.options import EngineOptions
from ocp.case import load_case
from ocp.direct import driver, multistart_guesses

CASE = "zermelo-shear"  # closed form, one minimum, 11 cold starts: the cheapest whole solve
BOTH = EngineOptions()  # both engines, their defaults


def _without_times(d):
    """A JSON section without what a clock measures (solve_time, timings)."""
    if isinstance(d, dict):
        return {k: _without_times(v) for k, v in d.items() if k not in ("solve_time", "timings")}
    if isinstance(d, list):
        return [_without_times(v) for v in d]
    return d


def _json(obj):
    return json.dumps(_without_times(obj), sort_keys=True)


def _threads(monkeypatch, n):
    """The direct engine's worker threads (the harness reads the count from the options module)."""
    from ocp.direct import options
    monkeypatch.setattr(driver, "THREADS", n)
    monkeypatch.setattr(options, "THREADS", n)


@pytest.fixture(scope="module")
def case():
    return load_case(CASE)


@pytest.fixture(scope="module")
def sequential(case):
    """Both engines one after the other, on one direct thread (the reference)."""
    mp = pytest.MonkeyPatch()
    _threads(mp, 1)
    try:
        run = run_mod.run_engines(case, BOTH)
    finally:
        mp.undo()
    return run.sections, run.timings


def test_engines_at_once_change_nothing(case, sequential, monkeypatch):
    """With two direct threads the direct engine's multi-start runs beside the indirect engine
    and its warm starts follow: every number of both sections (warm_starts included) is the
    sequential run's; the timings say how long they overlapped."""
    _threads(monkeypatch, 2)
    run = run_mod.run_engines(case, BOTH)
    sections, timings = run.sections, run.timings
    assert _json(sections) == _json(sequential[0])
    assert sequential[1]["overlap"] == 0.0
    assert 0.0 < timings["overlap"] <= min(timings["indirect"], timings["direct"])
    assert len(sections["direct"]["warm_starts"]) == len(sections["indirect"]["extremals"]) >= 1


def test_progress_and_emit_follow_each_engine(case, monkeypatch):
    """Both engines are announced at their start; each is emitted (the time-limited child's
    report) and its end told when it finishes, the indirect engine first."""
    _threads(monkeypatch, 2)
    calls, emitted = [], []
    run_mod.run_engines(case, BOTH, progress=lambda p, s: calls.append((p, s)),
                        emit=lambda e, sec, s: emitted.append((e, s)))
    assert [c for c in calls if c[1] is None] == [("indirect", None), ("direct", None)]
    assert [e for e, _ in emitted] == ["indirect", "direct"]


def test_an_indirect_failure_is_a_result_and_the_direct_engine_runs_cold(case, sequential, monkeypatch):
    """The indirect engine raising while the direct engine runs beside it: its section records
    the failure, and the direct engine finishes with its cold starts alone (no warm starts), the
    same as the sequential run's cold starts."""
    def boom(*a, **k):
        raise RuntimeError("indirect exploded")
    _threads(monkeypatch, 2)
    monkeypatch.setattr(run_mod, "run_indirect", boom)
    sections = run_mod.run_engines(case, BOTH).sections
    assert sections["indirect"]["status"] == run_mod.ENGINE_RAISED and "indirect exploded" in sections["indirect"]["message"]
    d = sections["direct"]
    assert d["success"] and d["warm_starts"] == []
    n_cold = len(multistart_guesses(case))
    assert len(d["attempts"]) == n_cold
    assert _json(d["attempts"]) == _json(sequential[0]["direct"]["attempts"][:n_cold])


def test_an_interrupt_during_the_indirect_engine_stops_the_direct_one(case, monkeypatch):
    """Ctrl-C (or SIGTERM, which the command line turns into it) in the indirect engine: the
    direct engine's thread stops waiting for its warm starts and ends, and the interrupt
    propagates; no thread is left running."""
    def interrupted(*a, **k):
        raise KeyboardInterrupt
    _threads(monkeypatch, 2)
    monkeypatch.setattr(run_mod, "run_indirect", interrupted)
    before = threading.active_count()
    with pytest.raises(KeyboardInterrupt):
        run_mod.run_engines(case, BOTH)
    assert threading.active_count() == before


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("how", ["future", "callable"])
def test_more_guesses_are_the_guesses_given_at_once(case, threads, how, monkeypatch):
    """solve_direct(guesses=A, more_guesses=B) is bitwise solve_direct(guesses=A + B): the same
    attempts in the same order, the same minima, refinement tables and second-order checks."""
    _threads(monkeypatch, threads)
    cold = multistart_guesses(case)
    first, later = cold[:4], cold[4:]
    at_once = driver.solve_direct(case, guesses=cold, intervals=20)
    if how == "future":
        more = Future()
        more.set_result(later)
    else:
        def more():
            return later
    split = driver.solve_direct(case, guesses=first, more_guesses=more, intervals=20)
    assert _json(split.to_json()) == _json(at_once.to_json())
    assert [a["guess"] for a in split.attempts] == [g["label"] for g in cold]


def test_more_guesses_that_raise_propagate(case, monkeypatch):
    _threads(monkeypatch, 2)

    def more():
        raise ValueError("no more")
    with pytest.raises(ValueError, match="no more"):
        driver.solve_direct(case, guesses=multistart_guesses(case), more_guesses=more, intervals=20)


@pytest.mark.parametrize("name", ["zermelo-shear", pytest.param("two-hills", marks=pytest.mark.slow)])
def test_refinement_by_degree_on_threads_changes_nothing(name, monkeypatch):
    """Refinement by degree (test_direct's test_threads_change_nothing refines by intervals) on
    two threads against one: bitwise the same (two-hills: several minima, each its levels)."""
    case = load_case(name)
    out = []
    for threads in (1, 2):
        _threads(monkeypatch, threads)
        r = driver.solve_direct(case, intervals=10, refine_by="degree", max_degree=5, second_order=False)
        out.append(_json(r.to_json()))
    assert out[0] == out[1]
    assert json.loads(out[0])["solutions"][0]["mesh"][-1]["degree"] > 3  # it did refine


def test_two_threads_build_each_problem_once_and_change_nothing(monkeypatch):
    """solve_direct's worker threads share its problems: each (degree, intervals) is built once
    on two threads as on one (two-hills from N = 10: the 11 starts' N = 10, then 20 and 40, the
    levels every one of its 3 minima refines through), both threads solve on the problems of
    N = 10, 20 and 40, and the result is bitwise the one-thread result: every J, path,
    iteration count, mesh table and second-order check of its JSON (wall-clock times aside)."""
    from ocp.direct import transcription
    case = load_case("two-hills")
    seen = {}

    class Counted(transcription.DirectProblem):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            seen["built"].append((self.d, self.N))

        def solve(self, *a, **k):
            seen["solved_by"].setdefault(self.N, set()).add(threading.current_thread().name)
            return super().solve(*a, **k)
    monkeypatch.setattr(driver, "DirectProblem", Counted)
    out, solved_by = [], []
    for threads in (1, 2):
        _threads(monkeypatch, threads)
        seen.update(built=[], solved_by={})
        res = driver.solve_direct(case, intervals=10, max_intervals=40)
        assert sorted(seen["built"]) == [(3, 10), (3, 20), (3, 40)]
        solved_by.append(seen["solved_by"])
        out.append(_json(res.to_json()))
    assert len(json.loads(out[0])["solutions"]) == 3
    assert all(len(solved_by[1][N]) == 2 for N in (10, 20, 40))  # the sharing was exercised
    assert out[0] == out[1]


def test_one_problem_solved_by_two_threads_at_once(case):
    """A DirectProblem solved from two threads at once gives each solve its own IPOPT solver
    (one solver called by two threads at once crashed the process, and its stats() are one
    memory object's): the same J, iterations, status and decision vector, bitwise, as the same
    starts solved one after the other; two cold solvers for the two solves held at once, reused
    by the four after them."""
    from concurrent.futures import ThreadPoolExecutor

    from ocp.direct import DirectProblem
    guesses = multistart_guesses(case)[:6]
    P = DirectProblem(case, intervals=20)
    one = [P.solve(guess=g) for g in guesses]
    assert P.built_solvers(False) == 1
    together, calls = threading.Barrier(2), []

    class Held(DirectProblem):
        @contextmanager
        def checkout(self, warm):  # the first two solves each hold a solver before either runs IPOPT
            with super().checkout(warm) as slv:
                calls.append(slv)
                if len(calls) <= 2:
                    together.wait(10)
                yield slv
    Q = Held(case, intervals=20)

    def solve(g):
        return Q.solve(guess=g)
    with ThreadPoolExecutor(2) as pool:
        two = list(pool.map(solve, guesses))
    for a, b in zip(one, two):
        assert (a.J, a.iterations, a.status) == (b.J, b.iterations, b.status)
        assert a.w.tobytes() == b.w.tobytes()
    assert Q.built_solvers(False) == 2


