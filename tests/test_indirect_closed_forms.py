"""Closed forms through the search (adaptive scheme), with both shooters: J and tf within 1e-9
relative of tests/oracles.py, and chi(0) where the oracle gives it."""
import pytest

from ocp.case import load_case
from indirect import search
from tests import oracles
from tests.indirect_helpers import SHOOTERS, make_shooter

REL_TOL = 1e-9  # relative error on J and tf (the accuracy target)
CHI_TOL = 1e-9  # rad, on chi(0)
N_SCAN = 72  # 5-degree scan: these cases have a single extremal


def _oracle(name, case):
    if name == "flat":
        return oracles.flat(case.start, case.goal, case.vmax, case.K, 1.2)
    if name == "plane-k0":
        return oracles.inclined_plane_k0(case.start, case.goal, case.vmax, 0.3, 0.2)
    if name == "xonly-k0":
        return oracles.catenary_cylinder_k0(case.start, case.goal, case.vmax)
    if name == "zermelo-constant":
        return oracles.zermelo_constant(case.start, case.goal, case.vmax, (0.3, 0.1))
    return oracles.zermelo_shear(case.start, case.goal, case.vmax, 0.5)


@pytest.mark.parametrize("shooter", SHOOTERS)
@pytest.mark.parametrize("name", ["flat", "plane-k0", "xonly-k0", "zermelo-constant", "zermelo-shear"])
def test_closed_form(name, shooter):
    case = load_case(name)
    o = _oracle(name, case)
    res = search.find_extremals(make_shooter(case, shooter), n_scan=N_SCAN)
    assert res.success and len(res.extremals) == 1, res.message
    h = res.extremals[0]
    assert abs(h.miss) < search.MISS_TOL
    assert abs(h.J - o["J"]) < REL_TOL * o["J"]
    assert abs(h.tf - o["tf"]) < REL_TOL * o["tf"]
    if "chi0" in o:
        assert abs(h.chi0 - o["chi0"]) < CHI_TOL
