"""ocp.brent.brentq against scipy.optimize.brentq: the same iterates, so the same root bit for
bit and the same number of function calls, on functions that take every branch (secant, inverse
quadratic, bisection, a root at an end, a jump)."""
import math

import numpy as np
import pytest
from scipy.optimize import brentq as scipy_brentq

from ocp.brent import brentq

FUNCTIONS = [
    ("cubic", lambda x: x ** 3 - 2 * x - 5, 2.0, 3.0),
    ("cos", lambda x: math.cos(x) - x, 0.0, 1.0),
    ("steep", lambda x: math.tanh(50 * (x - 0.3)), -1.0, 2.0),
    ("flat", lambda x: (x - 1.0) ** 5, 0.0, 3.0),
    ("jump", lambda x: -1.0 if x < 0.7 else 1.0, 0.0, 1.0),  # no root: converges on the jump
    ("root at a", lambda x: x, 0.0, 1.0),
    ("root at b", lambda x: x - 1.0, 0.0, 1.0),
    ("wide", lambda x: math.sin(x), 2.0, 4.0 + 1e-9),
    ("tiny", lambda x: x - 1e-300, -1.0, 1.0),
]


@pytest.mark.parametrize("name,f,a,b", FUNCTIONS, ids=[f[0] for f in FUNCTIONS])
@pytest.mark.parametrize("xtol,rtol", [(2e-12, 4 * np.finfo(float).eps), (1e-15, 1e-15), (5e-324, 4 * np.finfo(float).eps)])
def test_same_root_and_calls_as_scipy(name, f, a, b, xtol, rtol):
    calls = {"ours": 0, "scipy": 0}

    def counted(who):
        def g(x):
            calls[who] += 1
            return f(x)
        return g
    ours = brentq(counted("ours"), a, b, xtol=xtol, rtol=rtol, maxiter=200)
    ref = scipy_brentq(counted("scipy"), a, b, xtol=xtol, rtol=rtol, maxiter=200)
    assert ours == ref  # bitwise
    assert calls["ours"] == calls["scipy"]


def test_args_are_passed():
    assert brentq(lambda x, c: x * x - c, 0.0, 3.0, args=(2.0,), xtol=1e-15) == pytest.approx(math.sqrt(2.0), abs=2e-15)


def test_errors_as_scipy():
    with pytest.raises(ValueError, match="different signs"):
        brentq(lambda x: x * x + 1, -1.0, 1.0)
    with pytest.raises(ValueError, match="NaN"):
        brentq(lambda x: math.nan if x > 0.2 else x - 0.5, 0.0, 1.0)
    with pytest.raises(ValueError, match="rtol too small"):
        brentq(lambda x: x, -1.0, 1.0, rtol=1e-17)
    with pytest.raises(ValueError, match="xtol too small"):
        brentq(lambda x: x, -1.0, 1.0, xtol=0.0)
    with pytest.raises(RuntimeError, match="failed to converge after 3 iterations"):
        brentq(lambda x: x ** 3 - 2 * x - 5, 2.0, 3.0, xtol=1e-15, maxiter=3)
    with pytest.raises(RuntimeError):
        scipy_brentq(lambda x: x ** 3 - 2 * x - 5, 2.0, 3.0, xtol=1e-15, maxiter=3)
