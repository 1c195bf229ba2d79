"""Richardson extrapolation of a penalty continuation's cost to the bounded problem's.

The exterior penalty w max(0, |gamma| - gamma_max)^2 added to the integrand of Eq. (17) replaces
the bound |gamma| <= gamma_max of the paper's "direct state-control variable constraints"; its
minimum J(w) approaches the bounded minimum J_con from below (a path that keeps the bound pays no
penalty, so J(w) <= J_con) as

    J(w) = J_con - c1 h - c2 h^2 - ...,   h = 1/w,                                   (R1)

(the violation, and so the gap, fall as 1/w: measured on two-hills, where successive
differences fall tenfold per decade of w). Richardson extrapolation in h fits the polynomial of
(R1) through the points and evaluates it at h = 0: Neville's table

    T[i][0] = J(w_i),   T[i][k] = T[i][k-1] + (T[i][k-1] - T[i-1][k-1]) h_i / (h_{i-k} - h_i),  (R2)

whose diagonal T[i][i] uses the first i + 1 weights. The estimate is the last diagonal entry; its
error bar is the change of the diagonal when the last weight was added, |T[n][n] - T[n-1][n-1]|,
or the values' own error carried through the table (the sum of the magnitudes of its weights on
the values, the Lagrange basis at h = 0), whichever is larger.

**The assumption** behind the bar: the points are in the asymptotic range of (R1), where each
diagonal entry is far closer to J_con than the one before, so the last change bounds the error
of the newest. It is checked, not assumed: the values must be monotone in w (every difference of
one sign), and the last two differences must fall as h does, the observed order
p = ln(d_i / d_{i+1}) / ln(e_i) within :data:`ORDER_TOL` of 1, with d_i = J(w_{i+1}) - J(w_i)
and e_i = (h_i - h_{i+1}) / (h_{i+1} - h_{i+2}) the ratio (R1) gives to first order (the weight
ratio for weights in geometric progression). A sequence failing either is ``unresolved`` with the
reason: the table is kept, no estimate is claimed.
"""
import math
from dataclasses import asdict, dataclass, field

MIN_POINTS = 3  # two differences are the least that show their ratio (the order check)
ORDER_TOL = 0.25  # |p - 1| accepted for the last observed order: on two-hills (K = 0.99,
#   gamma_max = 0.2) the orders over 10..1e5 are 0.92, 0.99, 1.00, 1.00 (the first with the
#   1/w^2 term still visible); growth like log w gives p = 0 and growth like w gives p = -1, both
#   far outside; the study's asymptotic range allows 0.3 between successive orders, the referee's
#   2 +- 0.5 on its order


@dataclass
class Extrapolation:
    """The Richardson extrapolation of J(w) to h = 1/w = 0 (see the module docstring).
    ``resolved``: the assumption held and ``estimate`` (J_con) and ``error`` (its absolute error
    bar) are given; otherwise both are None and ``reason`` says why. ``weights``, ``values``: the
    points; ``table``: the rows of (R2), row i holding T[i][0..i]; ``differences``: d_i;
    ``orders``: the observed orders p_i (None where a difference is zero); ``noise``: the values'
    absolute error used; ``amplification``: the table's gain on it."""
    resolved: bool
    estimate: float | None
    error: float | None
    reason: str
    weights: list
    values: list
    table: list = field(default_factory=list)
    differences: list = field(default_factory=list)
    orders: list = field(default_factory=list)
    noise: float = 0.0
    amplification: float | None = None

    def __repr__(self):
        head = (f"J_con = {self.estimate:.12g} +- {self.error:.3g}" if self.resolved
                else f"unresolved: {self.reason}")
        return f"Extrapolation({head}, {len(self.values)} weights {self.weights[0]:g}..{self.weights[-1]:g})"

    @property
    def relative_error(self):
        """``error / |estimate|`` (None when unresolved)."""
        return None if not self.resolved else self.error / max(abs(self.estimate), 1e-300)

    def to_json(self):
        return asdict(self)


def neville_table(h, values):
    """Rows of (R2) for the abscissae ``h`` (distinct) and ``values``: row i holds T[i][0..i],
    T[i][k] the value at 0 of the polynomial of degree k through points i-k..i."""
    table = []
    for i, v in enumerate(values):
        row = [float(v)]
        for k in range(1, i + 1):
            prev = table[i - 1][k - 1]
            row.append(row[k - 1] + (row[k - 1] - prev) * h[i] / (h[i - k] - h[i]))
        table.append(row)
    return table


def amplification(h):
    """Sum over the points of |l_j(0)|, l_j the Lagrange basis on ``h``: how much the last
    diagonal entry of (R2) can magnify an error of the values (1 for one point)."""
    total = 0.0
    for j, hj in enumerate(h):
        lj = 1.0
        for m, hm in enumerate(h):
            if m != j:
                lj *= hm / (hm - hj)
        total += abs(lj)
    return total


def observed_orders(h, values):
    """(differences d_i, observed orders p_i) of the module docstring; p_i is None where a
    difference is zero or the two differ in sign (no order)."""
    d = [values[i + 1] - values[i] for i in range(len(values) - 1)]
    orders = []
    for i in range(len(d) - 1):
        e = (h[i] - h[i + 1]) / (h[i + 1] - h[i + 2])
        q = d[i] / d[i + 1] if d[i + 1] != 0 else math.inf
        orders.append(math.log(q) / math.log(e) if 0 < q < math.inf else None)
    return d, orders


def richardson(weights, values, noise=0.0):
    """The :class:`Extrapolation` of J(w) (``values`` at the increasing, positive ``weights``) to
    w = infinity under (R1). ``noise``: the absolute error of each value (the solver's), carried
    into the error bar. Differences within twice ``noise`` of zero are below what the values
    resolve: the sequence has converged to its own error when the last one is (then the bar is the
    carried noise). ValueError on weights that are not increasing and positive or lengths that
    differ."""
    w = [float(x) for x in weights]
    v = [float(x) for x in values]
    if len(w) != len(v):
        raise ValueError(f"richardson: {len(w)} weights but {len(v)} values")
    if not all(x > 0 and math.isfinite(x) for x in w) or any(b <= a for a, b in zip(w, w[1:])):
        raise ValueError(f"richardson: the weights must be positive, finite and increasing, got {w}")
    h = [1.0 / x for x in w]
    out = Extrapolation(False, None, None, "", w, v, noise=float(noise))
    if not all(math.isfinite(x) for x in v):
        out.reason = "a value is not finite"
        return out
    out.table = neville_table(h, v)
    out.differences, out.orders = observed_orders(h, v)
    if len(v) < MIN_POINTS:
        out.reason = (f"{len(v)} weight(s): the order check needs at least {MIN_POINTS} (two differences "
                      f"and their ratio)")
        return out
    floor = 2.0 * noise
    d = out.differences
    signs = {math.copysign(1.0, x) for x in d if abs(x) > floor}
    if len(signs) > 1:
        out.reason = ("J(w) is not monotone in w (its differences " + ", ".join(f"{x:.3g}" for x in d)
                      + " change sign): not the approach of J_con - c1/w - c2/w^2 - ...")
        return out
    out.amplification = amplification(h)
    carried = out.amplification * noise
    if abs(d[-1]) <= floor:  # converged to the values' own error: nothing left to extrapolate
        out.resolved, out.estimate = True, v[-1]
        out.error = max(carried, abs(d[-1]))
        out.reason = f"the last difference {d[-1]:.3g} is within the values' error {noise:.3g}"
        return out
    p = out.orders[-1]
    if p is None or abs(p - 1.0) > ORDER_TOL:
        said = "none (the differences do not fall)" if p is None else f"{p:.3g}"
        out.reason = (f"the last differences ({d[-2]:.3g}, {d[-1]:.3g}) do not fall as 1/w: observed order {said}, "
                      f"outside 1 +- {ORDER_TOL:g}")
        return out
    diag = [row[-1] for row in out.table]
    out.resolved, out.estimate = True, diag[-1]
    out.error = max(abs(diag[-1] - diag[-2]), carried)
    out.reason = f"observed order {p:.4g} over the last three weights"
    return out
