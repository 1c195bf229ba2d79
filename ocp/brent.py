"""Brent's method for a root of a scalar function in a bracket: :func:`brentq`.

The algorithm and its every branch are those of scipy's ``scipy.optimize.brentq`` (its C file
``Zeros/brentq.c`` by Charles Harris, BSD licence; Brent 1973, ch. 4), written out here so that
the engines do not import ``scipy.optimize`` (0.1-0.15 s on this machine, a quarter of the
indirect engine's whole solve) for one 40-line loop. Same iterates, so the same root to the last
bit and the same number of calls (``tests/test_brent.py`` checks both against scipy on smooth,
flat, steep and discontinuous functions).
"""
import math

BRENT_RTOL_MIN = 4 * 2.220446049250313e-16  # scipy's floor on rtol: 4 machine epsilons
BRENT_DEFAULT_XTOL = 2e-12  # scipy's default absolute tolerance
BRENT_DEFAULT_MAXITER = 100  # scipy's default iteration cap


def brentq(f, a, b, args=(), xtol=BRENT_DEFAULT_XTOL, rtol=BRENT_RTOL_MIN, maxiter=BRENT_DEFAULT_MAXITER):
    """A root of ``f(x, *args)`` in [a, b], where f(a) and f(b) differ in sign.

    Stops when the bracket's half-width is below ``(xtol + rtol |x|) / 2`` (so the root is
    within xtol + rtol |x| of the returned x) or f is exactly 0. Raises ValueError when f(a)
    and f(b) have the same sign, when f returns NaN, or for xtol <= 0 or rtol below
    :data:`BRENT_RTOL_MIN`; RuntimeError when ``maxiter`` iterations do not converge (as scipy's
    brentq with ``disp=True``)."""
    if not isinstance(args, tuple):
        args = (args,)
    if xtol <= 0:
        raise ValueError(f"xtol too small ({xtol:g} <= 0)")
    if rtol < BRENT_RTOL_MIN:
        raise ValueError(f"rtol too small ({rtol:g} < {BRENT_RTOL_MIN:g})")

    def fun(x):
        fx = float(f(x, *args))
        if math.isnan(fx):
            raise ValueError(f"The function value at x={x} is NaN; solver cannot continue.")
        return fx

    xpre, xcur = float(a), float(b)
    xblk = fblk = spre = scur = 0.0
    fpre, fcur = fun(xpre), fun(xcur)
    if fpre == 0:
        return xpre
    if fcur == 0:
        return xcur
    if math.copysign(1.0, fpre) == math.copysign(1.0, fcur):
        raise ValueError("f(a) and f(b) must have different signs")
    for _ in range(maxiter):
        if fpre != 0 and fcur != 0 and math.copysign(1.0, fpre) != math.copysign(1.0, fcur):
            xblk, fblk = xpre, fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):  # keep the smaller |f| at xcur
            xpre, xcur, xblk = xcur, xblk, xcur
            fpre, fcur, fblk = fcur, fblk, fcur
        delta = (xtol + rtol * abs(xcur)) / 2
        sbis = (xblk - xcur) / 2
        if fcur == 0 or abs(sbis) < delta:
            return xcur
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:  # secant (interpolate)
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:  # inverse quadratic interpolation (extrapolate)
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2 * abs(stry) < min(abs(spre), 3 * abs(sbis) - delta):  # a good short step
                spre, scur = scur, stry
            else:  # bisect
                spre = scur = sbis
        else:  # bisect
            spre = scur = sbis
        xpre, fpre = xcur, fcur
        xcur += scur if abs(scur) > delta else (delta if sbis > 0 else -delta)
        fcur = fun(xcur)
    raise RuntimeError(f"failed to converge after {maxiter} iterations, value is {xcur}")
