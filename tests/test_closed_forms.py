"""Every engine and scheme against the closed forms (compare.judging.oracles, the one case-to-oracle
mapping, for_case): J and tf, and chi(0) where the oracle gives it, through one assertion helper.

The indirect engine: the search (adaptive refinement) with either shooter, the compiled kernel and
the reference (scipy per shot). The direct engine: Legendre or Radau collocation, refined from a
coarse mesh until J changes by less than refine_tol, and Hermite-Simpson the same way (the
trapezoid, order 2, reaches refine_tol only beyond the mesh cap: its orders are tested in
tests/test_transcriptions.py)."""
import math

import pytest

from compare.judging.oracles import for_case
from indirect import search
from ocp.case import load_case
from ocp.direct import solve_direct, straight_line_guess
from tests.indirect_helpers import make_shooter

CASES = ("flat", "plane-k0", "xonly-k0", "zermelo-constant", "zermelo-shear", "brachistochrone", "flight-path-plane")
# (engine, scheme) and its bounds: relative on J and tf, absolute (rad) on chi(0). The indirect
# engine hits the goal to MISS_TOL = 1e-10 with an adaptive local error of 1e-12 (the kernel's
# own test had 1e-10 on J and tf, the search's 1e-9: both variants meet 1e-10); the direct
# engine's J is resolved to refine_tol = 1e-8 (measured: 5e-14 relative, xonly-k0 4e-11) and its
# first heading is a value of the first interval's control polynomial
VARIANTS = {("indirect", "kernel"): (1e-10, 1e-9), ("indirect", "reference"): (1e-10, 1e-9),
            ("direct", "legendre"): (1e-9, 1e-6), ("direct", "radau"): (1e-9, 1e-6),
            ("direct", "hermite-simpson"): (1e-9, 1e-6)}
N_SCAN = 72  # a 5-degree scan: these cases have a single extremal


def assert_closed_form(J, tf, chi0, oracle, rel, chi_tol):
    """The one assertion: J and tf within ``rel`` of the closed form, chi(0) within ``chi_tol``
    (modulo 2 pi) where the oracle has it."""
    assert abs(J - oracle["J"]) <= rel * oracle["J"], (J, oracle["J"])
    assert abs(tf - oracle["tf"]) <= rel * oracle["tf"], (tf, oracle["tf"])
    if "chi0" in oracle:
        assert abs(math.remainder(chi0 - oracle["chi0"], 2 * math.pi)) <= chi_tol, (chi0, oracle["chi0"])


def solve(case, engine, scheme):
    """(J, tf, chi0) of the engine's best answer, after the engine's own success checks."""
    if engine == "indirect":
        res = search.find_extremals(make_shooter(case, scheme), n_scan=N_SCAN)
        assert res.success and len(res.extremals) == 1, res.message
        h = res.extremals[0]
        assert abs(h.miss) < search.MISS_TOL
        return h.J, h.tf, h.chi0
    r = solve_direct(case, transcription=scheme, intervals=6, guesses=[straight_line_guess(case)],
                     second_order=False)
    assert r.status == 0, r.message
    s = r.solutions[0]
    assert s.success and s.status == "Solve_Succeeded" and s.refine_converged
    assert len(s.mesh) >= 2 and s.mesh[-1]["rel_change"] < 1e-8
    return s.J, s.tf, float(s.path["chi"][0])


@pytest.mark.parametrize("engine, scheme", list(VARIANTS), ids=[f"{e}-{s}" for e, s in VARIANTS])
@pytest.mark.parametrize("name", CASES)
def test_closed_form(name, engine, scheme):
    case = load_case(name)
    assert_closed_form(*solve(case, engine, scheme), for_case(case), *VARIANTS[engine, scheme])
