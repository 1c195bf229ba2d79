"""The referee's error bar: Roache's grid convergence index from three grids.

Values f1 (fine), f2, f3 (coarsest) on grids whose steps grow by the ratio r = 2 (exactly:
:func:`compare.referee.metric.aligned_grids`). With e21 = f2 - f1 and e32 = f3 - f2 [1, 2]:

    observed order     p = ln(e32 / e21) / ln r          (e32 / e21 > 0: monotone convergence)
    extrapolated       f_ext = f1 - e21 / (r^p - 1)       (Richardson at the observed order)
    error bar (fine)   GCI = Fs |e21 / f1| / (r^p - 1),   Fs = 1.25 for three grids

The bar is relative and applies to the fine-grid value f1: the exact value lies in
f1 (1 +- GCI) with the confidence Roache quotes (about 95 %) **only when the grids are in the
asymptotic range**, where the observed order is the scheme's formal order (here HFM's second-order
scheme, 2). The rule used: p within :data:`ORDER_BAND` of the formal order. Outside it (an order
far from 2, oscillatory convergence e32 / e21 < 0) there is no bar, and :func:`needed_grid` says
which fine grid would bring the bar to a target if convergence went on at a stated order.

When both differences are at rounding level (constant metrics: the semi-Lagrangian scheme is
exact to 2e-13), the value is exact on these grids: no order, the bar is the rounding floor.

[1] P. J. Roache, Verification and Validation in Computational Science and Engineering, Hermosa
    1998, Ch. 5 (the GCI, Fs = 1.25 with three grids and an observed order).
[2] I. B. Celik et al., Procedure for estimation and reporting of uncertainty due to discretization
    in CFD applications, J. Fluids Eng. 130 (2008) 078001.
"""
import math

RATIO = 2  # the steps of successive grids differ by exactly this factor (metric.aligned_grids)
SAFETY_FACTOR = 1.25  # Roache's Fs for a three-grid study with an observed order [1, 2]
FORMAL_ORDER = 2  # HFM's second-order scheme ('order': 2, compare.referee.solve.SCHEME_ORDER)
ORDER_BAND = 0.5  # asymptotic when |p - 2| <= 0.5: measured 2.03-2.07 over 221-1761 points on
#   two-hills; a coarser band would accept the first-order error of a rough DEM as asymptotic
ROUNDING_REL = 1e-12  # differences below this (relative) are the march's rounding: constant metrics
#   gave <= 2.1e-13 at 41-201 points (tests/test_referee.py) ...
ROUNDING_PER_POINT = 5e-15  # ... and it accumulates along the march: below this times the fine
#   grid's points per axis (plane-k0 at 221/441/881: 1.3e-12, against 4.4e-12 allowed)
FALLBACK_ORDER = 1  # the order assumed for needed_grid when the observed one is not usable: the
#   scheme's first order where the metric is not smooth (Riemann2 on plane-k0 measured 1)


def grid_convergence(values, formal_order=FORMAL_ORDER, points=0):
    """The three-grid study of ``values`` = (f3, f2, f1), coarsest first, the fine grid with
    ``points`` per axis (its rounding floor, :data:`ROUNDING_PER_POINT`). Returns {order (p or
    None), extrapolated, bar (relative GCI of f1, or None), asymptotic (bool), reason (why not, or
    None)} (module docstring)."""
    f3, f2, f1 = (float(v) for v in values)
    e21, e32 = f2 - f1, f3 - f2
    scale = abs(f1)
    floor = max(ROUNDING_REL, ROUNDING_PER_POINT * points)
    if abs(e21) <= floor * scale and abs(e32) <= floor * scale:
        return {"order": None, "extrapolated": f1, "bar": floor, "asymptotic": True,
                "reason": None, "exact": True}
    if e21 == 0.0 or e32 / e21 <= 0.0:
        return {"order": None, "extrapolated": None, "bar": None, "asymptotic": False, "exact": False,
                "reason": f"oscillatory convergence: the value moves by {-e32 / scale:+.3g} then {-e21 / scale:+.3g} "
                          "(relative) from grid to grid"}
    p = math.log(e32 / e21) / math.log(RATIO)
    factor = RATIO ** p - 1.0
    out = {"order": p, "extrapolated": f1 - e21 / factor, "bar": SAFETY_FACTOR * abs(e21 / f1) / factor,
           "asymptotic": abs(p - formal_order) <= ORDER_BAND, "exact": False, "reason": None}
    if not out["asymptotic"]:
        out["bar"] = None
        out["reason"] = (f"observed order {p:.3g} outside the asymptotic range {formal_order} +- {ORDER_BAND:g} "
                         "(the grids do not yet resolve the metric's variation)")
    return out


def needed_grid(points, values, target, formal_order=FORMAL_ORDER):
    """The fine grid (points on the longer axis) at which the bar would reach ``target`` (relative)
    if the error fell from the fine grid's |f2 - f1| at the observed order (clipped to
    [FALLBACK_ORDER, formal order]; FALLBACK_ORDER when it is not usable). Returns (points, order used)."""
    f3, f2, f1 = (float(v) for v in values)
    e21, e32 = f2 - f1, f3 - f2
    p = FALLBACK_ORDER
    if e21 != 0.0 and e32 / e21 > 0.0:
        p = min(max(math.log(e32 / e21) / math.log(RATIO), FALLBACK_ORDER), formal_order)
    now = SAFETY_FACTOR * abs(e21 / f1) / (RATIO ** p - 1.0)
    if now <= target:
        return int(points), p
    return int(math.ceil(points * (now / target) ** (1.0 / p))), p
