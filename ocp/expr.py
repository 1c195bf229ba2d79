"""Whitelisted arithmetic expressions in x and y, parsed with :mod:`ast` straight into CasADi.

Never ``eval``: the text is parsed into a syntax tree and only these nodes are accepted --
numbers, the names ``x``, ``y``, ``pi`` and ``e``, the operators ``+ - * / **``, unary minus/plus,
and calls of ``exp log sqrt sin cos tan tanh atan2 abs min max``. Anything else (attributes,
subscripts, other names, keywords, lambdas, comprehensions, strings, ...) is rejected with a
:class:`~ocp.errors.CaseError` naming the field.

The result is a callable ``expr(x, y)`` that works on CasADi SX/MX symbols and on floats/NumPy
arrays alike (through :func:`casadi.Function` for the latter).
"""
import ast
import math

import casadi as ca
import numpy as np

from .errors import CaseError

_FUNCS1 = {
    "exp": ca.exp, "log": ca.log, "sqrt": ca.sqrt, "sin": ca.sin, "cos": ca.cos,
    "tan": ca.tan, "tanh": ca.tanh, "abs": ca.fabs,
}
_FUNCS2 = {"atan2": ca.atan2, "min": ca.fmin, "max": ca.fmax}
_CONSTS = {"pi": math.pi, "e": math.e}
_BINOPS = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b,
           ast.Mult: lambda a, b: a * b, ast.Div: lambda a, b: a / b,
           ast.Pow: lambda a, b: a ** b}
_OP_NAMES = {ast.Add: "a sum", ast.Sub: "a difference", ast.Mult: "a product", ast.Div: "a quotient",
             ast.Pow: "a power"}
MAX_EXPR_LENGTH = 2000  # characters; a guard against pathological inputs, not a maths limit
# Nesting depth of the syntax tree (operators and calls inside one another). The builder recurses
# once per level; Python's default recursion limit (1000) is reached near 330 nested unary minus
# signs, so deeper trees are refused up front with a message instead of a RecursionError.
MAX_EXPR_DEPTH = 100
_NOT_FINITE_NAMES = {"inf", "nan", "infinity"}


def _depth(tree):
    """Nesting depth of ``tree``, iteratively (a recursive walk would fail where _build would)."""
    deepest, stack = 0, [(tree, 1)]
    while stack:
        node, d = stack.pop()
        deepest = max(deepest, d)
        if d > MAX_EXPR_DEPTH:
            break
        stack.extend((c, d + 1) for c in ast.iter_child_nodes(node))
    return deepest


def _arith(fn, a, b, field, what):
    """``fn(a, b)`` where overflow or division by zero of constants is bad input, not a crash."""
    try:
        v = fn(a, b)
    except (OverflowError, ZeroDivisionError) as exc:
        raise CaseError(field, f"{what} of constants is not finite ({exc.args[-1] if exc.args else exc})") from None
    if isinstance(v, complex):
        raise CaseError(field, f"{what} of constants is not a real number ({a!r} ** {b!r})")
    if isinstance(v, float) and not math.isfinite(v):
        raise CaseError(field, f"{what} of constants is not finite ({v!r})")
    return v


def _build(node, x, y, field):
    if isinstance(node, ast.Expression):
        return _build(node.body, x, y, field)
    if isinstance(node, ast.Constant) and type(node.value) in (int, float):
        try:
            v = float(node.value)
        except OverflowError:
            v = math.inf
        if not math.isfinite(v):
            raise CaseError(field, "a number in the expression is not finite (it overflows double precision)")
        return v
    if isinstance(node, ast.Name):
        if node.id == "x":
            return x
        if node.id == "y":
            return y
        if node.id in _CONSTS:
            return _CONSTS[node.id]
        if node.id.lower() in _NOT_FINITE_NAMES:
            raise CaseError(field, f"{node.id!r} is not finite: expressions take finite numbers only")
        raise CaseError(field, f"unknown name {node.id!r} in expression (allowed: x, y, pi, e)")
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        v = _build(node.operand, x, y, field)
        return -v if isinstance(node.op, ast.USub) else v
    if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
        a, b = _build(node.left, x, y, field), _build(node.right, x, y, field)
        return _arith(_BINOPS[type(node.op)], a, b, field, _OP_NAMES[type(node.op)])
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name):
            raise CaseError(field, "only plain function calls are allowed in expressions")
        name = node.func.id
        if node.keywords:
            raise CaseError(field, f"keyword arguments are not allowed (in call of {name!r})")
        if name not in _FUNCS1 and name not in _FUNCS2:
            allowed = ", ".join(sorted([*_FUNCS1, *_FUNCS2]))
            raise CaseError(field, f"function {name!r} is not allowed (allowed: {allowed})")
        args = [_build(a, x, y, field) for a in node.args]
        if name in _FUNCS1:
            if len(args) != 1:
                raise CaseError(field, f"{name}() takes 1 argument, got {len(args)}")
            return _FUNCS1[name](args[0])
        if len(args) != 2:
            raise CaseError(field, f"{name}() takes 2 arguments, got {len(args)}")
        return _FUNCS2[name](args[0], args[1])
    what = type(node).__name__
    if isinstance(node, ast.Constant):
        what = f"constant {node.value!r}"
    raise CaseError(field, f"{what} is not allowed in expressions")


class Expression:
    """A parsed expression ``text`` in x and y. Call it on CasADi symbols or on numbers."""

    def __init__(self, text, field):
        if isinstance(text, bool) or not isinstance(text, (str, int, float)):
            raise CaseError(field, f"must be a number or an expression string, got {type(text).__name__}")
        if isinstance(text, float) and not math.isfinite(text):
            raise CaseError(field, f"must be finite, got {text!r}")
        self.text = str(text)
        self.field = field
        if len(self.text) > MAX_EXPR_LENGTH:
            raise CaseError(field, f"expression longer than {MAX_EXPR_LENGTH} characters")
        try:
            self._tree = ast.parse(self.text.strip(), mode="eval")
        except SyntaxError as exc:
            raise CaseError(field, f"cannot parse expression {self.text[:60]!r}: {exc.msg}") from None
        except (RecursionError, MemoryError):
            raise CaseError(field, "expression nested too deeply to parse") from None
        if _depth(self._tree) > MAX_EXPR_DEPTH:
            raise CaseError(field, f"expression nested more than {MAX_EXPR_DEPTH} levels deep")
        xs, ys = ca.SX.sym("x"), ca.SX.sym("y")
        expr = _build(self._tree, xs, ys, field)  # validates the whole tree once
        self._fun = ca.Function("expr", [xs, ys], [ca.SX(expr)])

    def __call__(self, x, y):
        if isinstance(x, (ca.SX, ca.MX)) or isinstance(y, (ca.SX, ca.MX)):
            return _build(self._tree, x, y, self.field)
        xa, ya = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        if xa.size == 0:
            return np.zeros(xa.shape)
        out = self._fun.map(xa.size)(xa.ravel()[None, :], ya.ravel()[None, :])
        return np.asarray(out).reshape(xa.shape)

    def __repr__(self):
        return f"Expression({self.text!r})"
