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


_ORACLE_K = {"plane-k0": 0.0, "xonly-k0": 0.0, "zermelo-constant": 0.0, "zermelo-shear": 0.0, "sphere": 1.0}
# the weight K each closed form below assumes (flat's holds for every K)


def for_case(case):
    """The closed-form answer for a shipped closed-form case (by name), or None: also None when
    the case's weight K or formulation (a ``--set`` change) is not the one its closed form
    assumes (K = 0 for the ``-k0`` cases and the winds' minimum time; the base problem but for
    the two variant cases)."""
    n = case.name
    form = case.formulation
    plain_plane = (case.terrain.kind == "plane" and not case.threats and isinstance(case.clearance, float)
                   and case.M is case.F)
    if n == "brachistochrone":
        if case.K != 0 or not form.energy_speed or form.has_penalty or not plain_plane:
            return None
        p = case.terrain.params
        return brachistochrone_plane(case.start, case.goal, form.energy, form.gravity, p["base"] + case.clearance,
                                     p["slope_x"], p["slope_y"])
    if n == "flight-path-plane":
        if case.K != 0 or form.energy_speed or form.names() != ["flight_path"] or not plain_plane:
            return None
        p = case.terrain.params
        return flight_path_plane_k0(case.start, case.goal, case.vmax, p["slope_x"], p["slope_y"],
                                    form.flight_path)
    if n == "flight-path-bound-plane":
        if case.K != 0 or form.energy_speed or form.names() != ["flight_path_max"] or not plain_plane:
            return None
        p = case.terrain.params
        return flight_path_bound_plane_k0(case.start, case.goal, case.vmax, p["slope_x"], p["slope_y"],
                                          form.flight_path_max)
    if not form.is_base or _ORACLE_K.get(n, case.K) != case.K:
        return None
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


def _plane_axes(slope_x, slope_y):
    """The tilt angle theta of F = b + sx x + sy y (tan theta = |grad F|) and the unit horizontal
    vector along its contours, (-sy, sx) / |grad F| (for a level plane, theta = 0 and +x)."""
    g = math.hypot(slope_x, slope_y)
    return math.atan(g), ((-slope_y / g, slope_x / g) if g > 0 else (1.0, 0.0))


def brachistochrone_plane(start, goal, E, g, base, slope_x, slope_y):
    """K = 0 at constant specific energy (Eq. 16: V = sqrt(2 g (E - F))) on the tilted plane
    F = b + sx x + sy y: the plane unrolls isometrically to coordinates (w, z), w along its
    contours and z the distance down its fall line below the level F = E, where
    z = (E - F) / sin(theta) (tan theta = |grad F|) and V = sqrt(2 g' z) with g' = g sin(theta):
    Bernoulli's brachistochrone under gravity g'. The time-optimal path is the cycloid arc
    w = R (phi - sin phi) + c, z = R (1 - cos phi) with its cusps on z = 0, 0 < phi1 < phi2 < 2 pi,
    through both points, and tf = sqrt(R / g') (phi2 - phi1) (Bernoulli; e.g. Bryson & Ho, Sec. 2.4).
    R solves the horizontal distance by root finding on each branch of phi(z)."""
    th, (cx, cy) = _plane_axes(slope_x, slope_y)
    if th == 0:
        raise ValueError("a level plane has no fall line: the brachistochrone needs a tilt")
    gp = g * math.sin(th)
    pts = []
    for p in (start, goal):
        z = (E - (base + slope_x * p[0] + slope_y * p[1])) / math.sin(th)
        if not z > 0:
            raise ValueError("E must exceed F at both ends")
        pts.append((cx * p[0] + cy * p[1], z))
    (w1, z1), (w2, z2) = sorted(pts)
    D = w2 - w1
    if D == 0:  # straight down (or up) the fall line: the limit of the arc, a free fall
        za, zb = sorted((z1, z2))
        T = math.sqrt(2 / gp) * (math.sqrt(zb) - math.sqrt(za))
        return {"J": T, "tf": T}

    def phi(R, z, branch):
        a = math.acos(1 - z / R)
        return a if branch == 0 else 2 * math.pi - a

    best = None
    for b1 in (0, 1):
        for b2 in (0, 1):
            def gap(R):
                f1, f2 = phi(R, z1, b1), phi(R, z2, b2)
                return R * ((f2 - math.sin(f2)) - (f1 - math.sin(f1))) - D
            Rs = np.geomspace(max(z1, z2) / 2, 1e6 * (max(z1, z2) + D), 4001)
            vals = [gap(R) for R in Rs]
            for i in range(len(Rs) - 1):
                if vals[i] * vals[i + 1] < 0:
                    R = brentq(gap, Rs[i], Rs[i + 1], xtol=1e-16, rtol=1e-15, maxiter=200)
                    f1, f2 = phi(R, z1, b1), phi(R, z2, b2)
                    if f2 > f1:
                        T = math.sqrt(R / gp) * (f2 - f1)
                        if best is None or T < best["tf"]:
                            best = {"J": T, "tf": T, "R": R, "phi": (f1, f2)}
    if best is None:
        raise ValueError("no cycloid arc joins the two points")
    return best


def flight_path_plane_k0(start, goal, V, slope_x, slope_y, w):
    """K = 0 with the penalty w gamma^2 on the plane F = b + sx x + sy y: the plane unrolls, and
    a direction at angle alpha from the fall line (uphill) climbs at sin(gamma) = sin(theta)
    cos(alpha) whatever the position, so the cost of a path is the integral of the
    1-homogeneous phi(v) = |v| c(alpha) / V, c = 1 + w gamma(alpha)^2, over its unrolled velocity.
    Where phi is convex (c + c'' > 0 for every alpha, checked here on a fine grid), Jensen's
    inequality makes the straight segment optimal: J = (1 + w gamma*^2) |d| / V, |d| the
    segment's length in space and sin(gamma*) = dF / |d|."""
    th, _ = _plane_axes(slope_x, slope_y)
    a = np.linspace(-math.pi, math.pi, 20001)
    h = a[1] - a[0]
    c = 1 + w * np.arcsin(math.sin(th) * np.cos(a)) ** 2
    curv = c[1:-1] + (c[2:] - 2 * c[1:-1] + c[:-2]) / h ** 2
    if not curv.min() > 0:
        raise ValueError("the penalty's cost is not convex in the direction: the straight line is not optimal")
    dx, dy = goal[0] - start[0], goal[1] - start[1]
    dF = slope_x * dx + slope_y * dy
    d = math.sqrt(dx ** 2 + dy ** 2 + dF ** 2)
    gam = math.asin(dF / d)
    tf = d / V
    return {"J": (1 + w * gam ** 2) * tf, "tf": tf}


def flight_path_bound_plane_k0(start, goal, V, slope_x, slope_y, gamma_max):
    """K = 0 (J = tf) with the hard bound |gamma| <= gamma_max on the plane F = b + sx x + sy y:
    the plane unrolls, and the straight segment (length |d| in space) climbs at
    sin(gamma*) = dF / |d|. If |gamma*| <= gamma_max it is optimal, tf = |d| / V. Else every path
    gains dF at the rate h_dot = V sin(gamma) <= V sin(gamma_max) (Eqs. 13-14), so
    tf >= |dF| / (V sin(gamma_max)), and that time is flown by any path that climbs at exactly
    gamma_max and ends at the goal (two headings at +-alpha from the fall line,
    cos(alpha) = sin(gamma_max) / sin(theta), in any order: the optimum is not unique, J is)."""
    dx, dy = goal[0] - start[0], goal[1] - start[1]
    dF = slope_x * dx + slope_y * dy
    d = math.sqrt(dx ** 2 + dy ** 2 + dF ** 2)
    tf = max(d, abs(dF) / math.sin(gamma_max)) / V
    return {"J": tf, "tf": tf, "unique": abs(dF) / d <= math.sin(gamma_max)}
