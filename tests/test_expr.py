"""The expression whitelist: what parses, what it evaluates to, and what is refused."""
import math

import casadi as ca
import numpy as np
import pytest

from ocp.errors import CaseError
from ocp.expr import Expression


@pytest.mark.parametrize("text, x, y, value", [
    ("1 + 2*x - y/4", 0.5, 2.0, 1.5),
    ("x**2 + -y", 3.0, 1.0, 8.0),
    ("exp(log(2)) + sqrt(9) + abs(-1)", 0, 0, 6.0),
    ("sin(pi/2) + cos(0) + tan(0) + tanh(0)", 0, 0, 2.0),
    ("atan2(y, x)", 1.0, 1.0, math.pi / 4),
    ("min(x, y) + max(x, y)", 2.0, 5.0, 7.0),
    ("e", 0, 0, math.e),
    ("0.1", 0, 0, 0.1),
])
def test_values(text, x, y, value):
    e = Expression(text, "f")
    assert float(e(x, y)) == pytest.approx(value, rel=1e-15, abs=1e-15)
    xs, ys = ca.SX.sym("x"), ca.SX.sym("y")
    fun = ca.Function("f", [xs, ys], [e(xs, ys)])  # straight into CasADi, symbolic
    assert float(fun(x, y)) == pytest.approx(value, rel=1e-15, abs=1e-15)


def test_vectorised():
    e = Expression("x*y", "f")
    np.testing.assert_array_equal(e(np.array([1.0, 2.0]), np.array([3.0, 4.0])), [3.0, 8.0])


@pytest.mark.parametrize("text, needle", [
    ("__import__('os').system('true')", "only plain function calls"),
    ("__import__('os')", "'__import__' is not allowed"),
    ("open('/etc/passwd')", "'open' is not allowed"),
    ("x.__class__", "Attribute is not allowed"),
    ("(1).__class__.__bases__", "Attribute is not allowed"),
    ("globals()", "'globals' is not allowed"),
    ("eval('1')", "'eval' is not allowed"),
    ("z + 1", "unknown name 'z'"),
    ("lambda: 1", "Lambda is not allowed"),
    ("[x for x in (1, 2)]", "ListComp is not allowed"),
    ("'abc'", "constant 'abc' is not allowed"),
    ("x if y else 1", "IfExp is not allowed"),
    ("x < y", "Compare is not allowed"),
    ("x % 2", "BinOp is not allowed"),
    ("x // 2", "BinOp is not allowed"),
    ("exp(x, y)", "exp() takes 1 argument"),
    ("atan2(x)", "atan2() takes 2 arguments"),
    ("exp(x=1)", "keyword arguments"),
    ("1 +", "cannot parse"),
    ("True", "constant True is not allowed"),
])
def test_rejected(text, needle):
    with pytest.raises(CaseError) as err:
        Expression(text, "terrain.expr")
    assert err.value.field == "terrain.expr"
    assert needle in str(err.value)
    assert "\n" not in str(err.value)
