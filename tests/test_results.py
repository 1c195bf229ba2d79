"""The result objects in a REPL: a repr of a few lines (counts, best J, status), not the arrays;
to_json() that json.dumps takes as it is; paths of one type on both sides."""
import json

import numpy as np
import pytest

from compare.judging.judge import judge
from compare.run import run_case
from compare.tolerances import DEFAULT
from indirect.engine import solve_indirect
from ocp.case import load_case
from ocp.direct import solve_direct

MAX_LINES, MAX_CHARS = 4, 600


def _short(obj):
    text = repr(obj)
    assert text.count("\n") < MAX_LINES and len(text) < MAX_CHARS, text
    return text


@pytest.fixture(scope="module")
def flat_results():
    case = load_case("flat")
    return case, solve_indirect(case), solve_direct(case)


def test_every_result_object_has_a_short_repr(flat_results):
    _, ind, dr = flat_results
    e, s = ind.extremals[0], dr.solutions[0]
    assert f"best J={e.J:.10g}" in _short(ind) and "status=0" in _short(ind)
    assert f"J={e.J:.10g}" in _short(e) and f"{len(e.path['t'])} nodes" in _short(e)
    for obj in (e.trajectory, e.conjugate_test, e.bisection, ind.search, ind.search.extremals[0],
                ind.search.brackets[0], ind.tolerances, dr.tolerances):
        _short(obj)
    assert f"best J={s.J:.10g}" in _short(dr) and f"J={s.J:.10g}" in _short(s)


def test_to_json_passes_json_dumps_as_it_is(flat_results):
    _, ind, dr = flat_results
    for res in (ind, dr):
        out = json.loads(json.dumps(res.to_json()))
        assert out["status"] == 0 and out["tolerances"] == res.tolerances.to_dict()


def test_paths_are_arrays_on_both_sides_and_lists_in_json(flat_results):
    _, ind, dr = flat_results
    e, s = ind.extremals[0], dr.solutions[0]
    for c, js in ((e.costates, ind.to_json()["extremals"][0]["costates"]),
                  (s.costates, dr.to_json()["solutions"][0]["costates"])):
        for k in ("t", "lambda_x", "lambda_y"):
            assert isinstance(c[k], np.ndarray) and js[k] == c[k].tolist()
    for path, js in ((ind.extremals[0].path, ind.to_json()["extremals"][0]["path"]),
                     (dr.solutions[0].path, dr.to_json()["solutions"][0]["path"])):
        assert {"t", "x", "y", "chi"} <= set(path)
        for k in ("t", "x", "y", "chi"):
            assert isinstance(path[k], np.ndarray) and path[k].dtype == float and path[k].ndim == 1
            assert js[k] == path[k].tolist()


@pytest.mark.slow
def test_the_run_and_its_comparison_have_short_reprs(flat_results):
    case, _, _ = flat_results
    res = run_case(case)
    assert "verdict='agree'" in _short(res) and json.loads(json.dumps(res))["verdict"] == "agree"
    cmp = judge(res["indirect"], res["direct"], DEFAULT, case.diagonal)
    assert "verdict='agree'" in _short(cmp)
