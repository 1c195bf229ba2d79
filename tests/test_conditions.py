"""The path checks' compiled functions (indirect.conditions._check_functions: CasADi's C of the
diagnostics and costate-rate SX functions, ocp.cbuild.compile_functions) give the SX functions'
numbers bitwise, and path_checks gives the same dict either way."""
import numpy as np
import pytest

from indirect import conditions
from indirect.kernel import EulerKernel
from ocp import model
from ocp.case import load_case


def _sx_forms():
    return model.diagnostics_function(), conditions._costate_rate_function()


@pytest.mark.parametrize("name", ["two-hills", "two-hills-wind", "sphere"])
def test_compiled_check_functions_are_the_sx_ones_bitwise(name):
    compiled = conditions._check_functions()
    sx = _sx_forms()
    assert all(c is not s for c, s in zip(compiled, sx)), "no compiler here: the test needs gcc"
    case = load_case(name)
    rng = np.random.default_rng(4)
    (x0, x1), (y0, y1) = case.extent
    n = 257
    x, y, chi = rng.uniform(x0, x1, n), rng.uniform(y0, y1, n), rng.uniform(-np.pi, np.pi, n)
    jets = model.fields_jet(case, x, y).T
    args = (np.vstack([x, y, chi]), jets, case.K, case.vmax)
    for got, want in zip(compiled[0].map(n)(*args), sx[0].map(n)(*args)):
        assert np.array_equal(np.asarray(got), np.asarray(want))
    got = compiled[1].map(n)(chi[None, :], jets, case.K, case.vmax)
    want = sx[1].map(n)(chi[None, :], jets, case.K, case.vmax)
    assert np.array_equal(np.asarray(got), np.asarray(want))
    assert np.abs(np.asarray(want)).max() > 0  # not a vacuous comparison


def test_path_checks_the_same_compiled_or_not(monkeypatch):
    case = load_case("two-hills")
    k = EulerKernel(case)
    tr = k.shoot(0.8081473909)
    compiled = conditions.path_checks(case, k, tr)
    monkeypatch.setattr(conditions, "_check_functions", _sx_forms)
    assert conditions.path_checks(case, k, tr) == compiled
