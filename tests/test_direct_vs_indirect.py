"""On two-hills the refined direct J agrees with the indirect engine's extremals.
Each indirect extremal that is a local minimum (no conjugate point) is the start of a
direct solve (its path and costates: IPOPT's warm mode); the refined direct minimum must match its
J to 1e-8 relative and its tf to 1e-7, and the reduced Hessian must confirm a strict minimum --
the direct counterpart of the conjugate-point test agreeing with it."""
import pytest

from ocp.case import load_case
from ocp.direct import solve_direct

pytestmark = pytest.mark.slow  # both engines on a whole case, every minimum refined

AGREE_J_REL = 1e-8  # required: "the refined J agrees with the indirect engine's best extremal to 1e-8"
AGREE_TF_REL = 1e-7  # tf is flatter in the cost than J


@pytest.fixture(scope="module")
def two_hills_both():
    from indirect.engine import solve_indirect
    c = load_case("two-hills")
    ri = solve_indirect(c, fan=False, bisection=False, paper_delta=False)
    assert ri.success
    return c, ri


def test_direct_matches_every_indirect_minimum(two_hills_both):
    c, ri = two_hills_both
    minima = [e for e in ri.extremals if e.local_min]
    assert len(minima) >= 2
    for e in minima:
        r = solve_direct(c, guesses=[e])
        s = r.solutions[0]
        assert r.status == 0 and s.refine_converged and s.guess == "extremal"
        assert s.is_local_min and s.reduced_hessian["min_eig"] > 0
        assert abs(s.J - e.J) <= AGREE_J_REL * e.J, (s.J, e.J)
        assert abs(s.tf - e.tf) <= AGREE_TF_REL * e.tf, (s.tf, e.tf)


def test_best_direct_minimum_is_the_best_indirect_extremal(two_hills_both):
    c, ri = two_hills_both
    best = min(ri.extremals, key=lambda e: e.J)
    s = solve_direct(c, second_order=False).solutions[0]
    assert abs(s.J - best.J) <= AGREE_J_REL * best.J
