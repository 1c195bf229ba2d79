"""Hard bounds of the case file's ``[constraints]`` (ocp.variants.parse_constraints,
ocp.limits.check_bounds): |gamma| <= flight_path_max and chi in [lo, hi].

The headings that keep the flight-path bound at a point against a brute-force scan of
sin(gamma) (Eq. 14, ocp.model.sin_flight_path) over 20001 headings; bad input as one line naming
the field; the penalty form that replaces the bound; the indirect engine refusing a bound it can
only take as a penalty."""
import math

import casadi as ca
import numpy as np
import pytest

from conftest import BASE_CASE
from indirect.engine import check_case_options
from ocp import model
from ocp.case import load_case
from ocp.errors import CaseError
from ocp.limits import feasible_headings
from ocp.variants import Formulation

SCAN = 20001  # headings of the brute-force scan over [0, 2 pi): 3.1e-4 rad apart
SCAN_TOL = 2 * math.pi / (SCAN - 1)  # an arc's end is found to within one scan step


def _sin_gamma(Fx, Fy, chi):
    return float(model.sin_flight_path(ca.DM(Fx), ca.DM(Fy), ca.DM(chi))[0])


@pytest.mark.parametrize("Fx, Fy, gmax", [(0.3, -0.1, 0.1), (0.0, 0.5, 0.2), (-0.7, 0.4, 0.3), (0.05, 0.02, 0.2),
                                          (1.5, 1.0, 0.05)])
def test_feasible_headings_are_the_scan_of_sin_gamma(Fx, Fy, gmax):
    chi = np.linspace(0.0, 2 * math.pi, SCAN)
    s = np.array([_sin_gamma(Fx, Fy, c) for c in chi])
    ok = np.abs(s) <= math.sin(gmax)
    arcs = feasible_headings(Fx, Fy, gmax)
    inside = np.zeros(chi.size, bool)
    for a, b in arcs:
        for k in (-1, 0, 1):
            inside |= (chi >= a + 2 * math.pi * k) & (chi <= b + 2 * math.pi * k)
    # every scanned heading is classed alike, but for those within a scan step of an arc's end
    near_end = np.zeros(chi.size, bool)
    for a, b in arcs:
        for e in (a, b):
            for k in (-1, 0, 1):
                near_end |= np.abs(chi - (e + 2 * math.pi * k)) <= SCAN_TOL
    assert np.array_equal(ok[~near_end], inside[~near_end])
    if ok.all():
        assert arcs == [(0.0, 2 * math.pi)]
    else:  # the ends are where |sin gamma| = sin(gmax)
        for a, b in arcs:
            for e in (a, b):
                assert abs(abs(_sin_gamma(Fx, Fy, e)) - math.sin(gmax)) < 1e-12


CONSTRAINED = BASE_CASE + "[constraints]\nflight_path_max = 0.2\nheading = [-1.0, 1.0]\n"
BAD = [
    ("a bound of zero", CONSTRAINED.replace("flight_path_max = 0.2", "flight_path_max = 0.0"),
     "constraints.flight_path_max", "must be in (0, pi/2)"),
    ("a bound past pi/2", CONSTRAINED.replace("flight_path_max = 0.2", "flight_path_max = 2.0"),
     "constraints.flight_path_max", "must be in (0, pi/2)"),
    ("an empty heading interval", CONSTRAINED.replace("[-1.0, 1.0]", "[1.0, 1.0]"), "constraints.heading",
     "is empty"),
    ("a reversed heading interval", CONSTRAINED.replace("[-1.0, 1.0]", "[1.0, -1.0]"), "constraints.heading",
     "is empty"),
    ("a heading interval of text", CONSTRAINED.replace("[-1.0, 1.0]", '["a", 1.0]'), "constraints.heading",
     "must be a pair of numbers"),
    ("an unknown key", CONSTRAINED + "bank_max = 0.5\n", "constraints.bank_max", "unknown key"),
    ("an empty table", BASE_CASE + "[constraints]\n", "constraints", "is empty"),
    ("the bound twice", CONSTRAINED + "[penalties]\nflight_path_excess = { weight = 10.0, max = 0.2 }\n",
     "constraints.flight_path_max", "not both"),
    ("no heading at the start keeps the bound",
     CONSTRAINED.replace("flight_path_max = 0.2", "flight_path_max = 0.001").replace("[-1.0, 1.0]", "[-0.1, 0.1]"),
     "constraints.heading", "at the start (0.1, 0.5)"),
]


@pytest.mark.parametrize("label, text, fld, needle", BAD, ids=[b[0] for b in BAD])
def test_bad_constraint_input(write_case, label, text, fld, needle):
    with pytest.raises(CaseError) as err:
        load_case(write_case(text))
    assert err.value.field == fld, str(err.value)
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_the_constraints_are_read_and_written_back(write_case):
    case = load_case(write_case(CONSTRAINED))
    form = case.formulation
    assert form.flight_path_max == 0.2 and form.heading_bounds == (-1.0, 1.0)
    assert form.has_bounds and not form.is_base and not form.has_penalty
    assert case.to_dict()["constraints"] == {"flight_path_max": 0.2, "heading": [-1.0, 1.0]}
    assert form.names() == ["flight_path_max", "heading_bounds"]


def test_the_penalty_form_replaces_the_flight_path_bound():
    form = Formulation(flight_path=0.1, flight_path_max=0.2, heading_bounds=(-1.0, 1.0))
    pen = form.penalty_form(100.0)
    assert (pen.excess_weight, pen.excess_max, pen.flight_path_max) == (100.0, 0.2, None)
    assert pen.heading_bounds == (-1.0, 1.0) and pen.flight_path == 0.1
    with pytest.raises(ValueError, match="no flight-path bound"):
        Formulation().penalty_form(10.0)
    with pytest.raises(ValueError, match="must be > 0"):
        form.penalty_form(0.0)


def test_the_indirect_engine_refuses_a_hard_bound(write_case):
    case = load_case(write_case(CONSTRAINED))
    with pytest.raises(ValueError, match="only as a penalty"):
        check_case_options(case, "exact")
