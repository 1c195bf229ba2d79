"""A pytest helper for optimiser teams: is my planner's path for a tfcheck case its optimum?

Example (it runs in ``tests/test_judge_path.py``)::

    import numpy as np
    import pytest
    from compare.paths.testing import assert_near_optimal

    def my_planner(case):  # stands for your optimiser: points (x, y) in the case's units, start to goal
        s = np.linspace(0.0, 1.0, 40)
        return {"x": 0.1 + 0.8 * s, "y": 0.5 - 0.05 * s - 0.25 * np.sin(np.pi * s)}  # round the big hill

    def test_my_planner_is_within_one_percent_of_the_optimum():
        assert_near_optimal("two-hills", my_planner("two-hills"), tol=1e-2)

    def test_the_straight_line_is_not_optimal():
        with pytest.raises(AssertionError, match="SUBOPTIMAL"):
            assert_near_optimal("two-hills", {"x": [0.1, 0.9], "y": [0.5, 0.45]})

:func:`assert_near_optimal` judges the path (:func:`compare.paths.judge.judge_path`) and
fails with the verdict's one line unless it is ``optimal``. The engines run once per case and
process (their results are kept for the next call on the same case, keyed by the case's hash),
or not at all with ``run=`` a ``tfcheck run --out`` folder of the case.
"""
from ocp.case import case_hash, load_case

from .judge import DEFAULT_TOL, judge_path
from .runs import run_sections

RUNS = {}  # case hash -> the engines' results on it (RunSections), solved once per process or set from a stored run


def _references(case):
    key = case_hash(case)
    if key not in RUNS:
        from compare.run import run_case
        RUNS[key] = run_sections(run_case(case, report_options=None))
    return RUNS[key]


def assert_near_optimal(case, path, tol=DEFAULT_TOL, run=None, allow_local=False):
    """Fail (AssertionError with the verdict line and its reasons) unless ``path`` is optimal on
    ``case`` within ``tol`` (relative, plus the judge's error bars), or, with ``allow_local``, a
    local minimum. ``case``: a case name, file or :class:`~ocp.case.Case`; ``path``: what
    :func:`~compare.paths.judge.judge_path` takes (a file, ``{"x", "y"[, "t"]}`` arrays);
    ``run``: a ``tfcheck run`` folder or result to judge against (default: the engines' results,
    solved on first use). Returns the :class:`~compare.paths.judge.Judgement`."""
    case = case if hasattr(case, "diagonal") else load_case(case)
    res = judge_path(case, path, run=run if run is not None else _references(case), tol=tol)
    accepted = ("optimal", "local") if allow_local else ("optimal",)
    if res.verdict not in accepted:
        raise AssertionError(res.line() + "".join(f"\n  {r}" for r in res.reasons[1:]))
    return res
