"""The direct engine's independence: its cold starts alone (the multi-start guesses, no indirect
warm start) find every minimum of the recorded oracle, on every shipped case.

The oracle, tests/data/cold_start_minima.json, holds the minima
``solve_direct(load_case(name))`` finds with the default options, measured at commit 0d6102f;
the file says how. A minimum is found when a converged direct solution has its J within
REGRESSION_TOL["J_shift_rel"] and its tf within REGRESSION_TOL["tf_shift_rel"] (the regression
check's bounds: J is refined to |dJ|/J < 1e-8, so a changed mesh path moves it by less), with
the same second-order verdict. Slow (every shipped case, about 5-100 s in all)."""
import json

import pytest

from compare.judging.summary import REGRESSION_TOL
from conftest import ROOT
from ocp.case import load_case
from ocp.direct import solve_direct

ORACLE = json.loads((ROOT / "tests" / "data" / "cold_start_minima.json").read_text())


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(ORACLE["cases"]))
def test_cold_starts_find_every_minimum_of_the_oracle(name):
    res = solve_direct(load_case(name))
    found = [s for s in res.solutions if s.success]
    for m in ORACLE["cases"][name]:
        hits = [s for s in found if abs(s.J - m["J"]) <= REGRESSION_TOL["J_shift_rel"] * abs(m["J"])
                and abs(s.tf - m["tf"]) <= REGRESSION_TOL["tf_shift_rel"] * abs(m["tf"])]
        assert hits, f"{name}: the cold starts do not find the minimum J = {m['J']:.10g}, tf = {m['tf']:.10g}; " \
                     f"found {[(round(s.J, 10), round(s.tf, 10)) for s in found]}"
        assert hits[0].is_local_min == m["is_local_min"], (name, m, hits[0].reduced_hessian)
