"""Closed-form answers for the shipped closed-form cases, derived independently of the engines
(no tfcheck engine or model code is used here: tests and the validation report compare against them).
Each returns a dict with at least ``J`` and ``tf`` (and ``chi0``,
the initial heading in the paper's convention, where it is elementary).

Convention: chi = 0 toward +x, positive chi toward -y (Eq. 12), so a textbook heading theta
(counter-clockwise from +x) is chi = -theta.
"""
import math

import numpy as np
from ocp.brent import brentq


def flat(start, goal, V, K, F):
    """Flat terrain at height F: straight line at constant chi; J = ((1-K)+K F) |d| / V."""
    dx, dy = goal[0] - start[0], goal[1] - start[1]
    d = math.hypot(dx, dy)
    tf = d / V
    L = (1 - K) + K * F
    return {"J": L * tf, "tf": tf, "chi0": -math.atan2(dy, dx),
            "lambda": (-L / V * dx / d, -L / V * dy / d)}  # lambda = -L/V * unit direction (H = 0)


def inclined_plane_k0(start, goal, V, slope_x, slope_y):
    """K = 0 on F = b + sx x + sy y: the plane is developable, the geodesic is the straight
    segment in space, tf = sqrt(dx^2 + dy^2 + (sx dx + sy dy)^2) / V."""
    dx, dy = goal[0] - start[0], goal[1] - start[1]
    tf = math.sqrt(dx ** 2 + dy ** 2 + (slope_x * dx + slope_y * dy) ** 2) / V
    return {"J": tf, "tf": tf}


def catenary_cylinder_k0(start, goal, V):
    """K = 0 on F = cosh(x): arc length along x is s = sinh(x) (ds = sqrt(1 + sinh^2) dx), the
    surface unrolls to the (s, y) plane, so tf = sqrt((sinh x1 - sinh x0)^2 + (y1 - y0)^2) / V."""
    ds = math.sinh(goal[0]) - math.sinh(start[0])
    dy = goal[1] - start[1]
    tf = math.hypot(ds, dy) / V
    return {"J": tf, "tf": tf}


def zermelo_constant(start, goal, V, w):
    """Minimum time with a constant current w on flat terrain: the heading is constant and the
    track straight, T solves |d - w T| = V T:
    (V^2 - |w|^2) T^2 + 2 (d.w) T - |d|^2 = 0."""
    d = np.subtract(goal, start)
    w = np.asarray(w, float)
    a = V ** 2 - w @ w
    T = (-(d @ w) + math.sqrt((d @ w) ** 2 + a * (d @ d))) / a
    air = (d / T - w) / V
    return {"J": T, "tf": T, "chi0": -math.atan2(air[1], air[0])}


def zermelo_shear(start, goal, V, s):
    """Minimum time with the shear current u = s*y, v = 0 on flat terrain (Bryson & Ho, Applied
    Optimal Control, Sec. 2.7). With textbook heading theta (y_dot = V sin theta):
    tan(theta) = tan(theta0) - s t, and H = 0 gives V sec(theta) + s y = C constant, so
        y(theta) = (C - V sec theta) / s,
        x(theta) = x0 - (1/s) [ (V/2)(ln(sec + tan) - sec tan) + C tan ]_{theta0}^{theta},
    T = (tan theta0 - tan thetaf) / s. Solved for theta0 by root finding (thetaf follows from y)."""
    x0, y0 = start
    xf, yf = goal

    def G(th, C):
        sec, tan = 1 / math.cos(th), math.tan(th)
        return (V / 2) * (math.log(sec + tan) - sec * tan) + C * tan

    def final(th0, branch):
        """C and thetaf on one branch (thetaf = +-acos(V / (C - s yf))), or None if y = yf is
        never reached; tan(theta) decreases along the path, so thetaf < theta0."""
        C = s * y0 + V / math.cos(th0)
        c = V / (C - s * yf)  # cos(thetaf)
        if not 0 < c <= 1:
            return None
        thf = branch * math.acos(c)
        return (C, thf) if thf < th0 else None

    def x_err(th0, branch):
        C, thf = final(th0, branch)
        return x0 - (G(thf, C) - G(th0, C)) / s - xf

    ths = np.linspace(-1.55, 1.55, 3101)
    best = None
    for branch in (1, -1):
        vals = np.array([x_err(th, branch) if final(th, branch) else np.nan for th in ths])
        for i in range(len(ths) - 1):
            a, b = vals[i], vals[i + 1]
            if not (np.isfinite(a) and np.isfinite(b) and a * b < 0):
                continue
            th0 = brentq(x_err, ths[i], ths[i + 1], args=(branch,), xtol=1e-15, rtol=1e-15, maxiter=200)
            C, thf = final(th0, branch)
            T = (math.tan(th0) - math.tan(thf)) / s
            if T > 0 and (best is None or T < best["tf"]):
                best = {"J": T, "tf": T, "chi0": -th0, "theta_f": thf}
    if best is None:
        raise ValueError("no Zermelo shear extremal found")
    return best


def sphere_distance(p, q):
    """Great-circle distance on the unit sphere between the stereographic images of p and q:
    the metric 2|dz|/(1+|z|^2) gives d = 2 atan(|p - q| / |1 + conj(p) q|)."""
    zp, zq = complex(*p), complex(*q)
    return 2 * math.atan2(abs(zp - zq), abs(1 + zp.conjugate() * zq))


def sphere_conjugate_point(p):
    """The first conjugate point of p along every extremal of the stereographic sphere metric:
    the antipode -p/|p|^2, reached at J = pi (half a great circle)."""
    r2 = p[0] ** 2 + p[1] ** 2
    return {"x": -p[0] / r2, "y": -p[1] / r2, "J": math.pi}


def for_case(case):
    """The closed-form answer for a shipped closed-form case (by name), or None."""
    n = case.name
    if n == "flat":
        return flat(case.start, case.goal, case.vmax, case.K, case.terrain.params["base"])
    if n == "plane-k0":
        p = case.terrain.params
        return inclined_plane_k0(case.start, case.goal, case.vmax, p["slope_x"], p["slope_y"])
    if n == "xonly-k0":
        return catenary_cylinder_k0(case.start, case.goal, case.vmax)
    if n == "zermelo-constant":
        return zermelo_constant(case.start, case.goal, case.vmax, (case.wind["u"], case.wind["v"]))
    if n == "zermelo-shear":
        shear = float(case.wind_u(0.0, 1.0) - case.wind_u(0.0, 0.0))  # u = s*y
        return zermelo_shear(case.start, case.goal, case.vmax, shear)
    if n == "sphere":
        d = sphere_distance(case.start, case.goal)
        return {"J": d, "conjugate": sphere_conjugate_point(case.start)}
    return None
