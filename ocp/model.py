"""The model of Menon, Kim & Cheng, written once as CasADi expressions and used by both engines.

Symbols follow the paper: state (x, y), heading chi (rad), speed V, weight K (Eq. 18), terrain
F(x, y) = h_c + f + P (Eq. 4) with partials Fx, Fy, ..., masking M (M = F in the paper), winds
u = Q(x, y), v = R(x, y) (Eq. 15), costates lambda_x, lambda_y.

Sign convention (the paper's): chi = 0 flies toward +x; a positive chi turns toward -y, because
y_dot = -V sin(chi) sqrt(1+Fx^2)/sqrt(1+Fx^2+Fy^2) (Eq. 12).

Every function here accepts CasADi SX/MX expressions or floats and only uses CasADi operations,
so the direct engine calls them on MX (spline terrain) and the indirect engine on SX (a local
Taylor jet of the terrain, see :func:`jet_fields`). Where our derivation differs from the
transcript as printed, the printed form lives in :mod:`ocp.paper` and the tests measure the gap.
"""
import functools

import casadi as ca

from .options import check_choice
from .terrain import closed_form_jet
from .variants import BASE

# Order of the jet vector fed to the jet functions: terrain F to second order, masking M and
# winds to first order -- all that the exact heading-rate law needs (it differentiates the
# velocity, which holds Fx and Fy, once in x and y).
JET_NAMES = ("F", "Fx", "Fy", "Fxx", "Fxy", "Fyy", "M", "Mx", "My",
             "u", "ux", "uy", "v", "vx", "vy")
HEADING_RATE_ROUTES = ("projected", "lambda_x", "lambda_y", "H_chi")


def tangent_basis(Fx, Fy):
    """The x and y components of the tangent-plane axes t1, t2 (Eqs. 8-10).

    Returns (a, b, c) with t1.I = a, t2.I = b, t2.J = -c, so that the still-air velocity is
    (V (a cos chi + b sin chi), -V c sin chi). The denominators are those of the Hamiltonian
    (Eq. 19): the transcript's Eq. (11) prints sqrt(1+Fy^2) where Eqs. (8)-(10) give sqrt(1+Fx^2).
    """
    s = 1 + Fx ** 2
    g = 1 + Fx ** 2 + Fy ** 2
    a = 1 / ca.sqrt(s)
    b = Fx * Fy / ca.sqrt(s * g)
    c = ca.sqrt(s) / ca.sqrt(g)
    return a, b, c


def velocity(Fx, Fy, chi, V, u=0.0, v=0.0):
    """Ground velocity (x_dot, y_dot): Eqs. (11)-(12) with Eq. (19)'s denominators, plus winds (Eq. 15)."""
    a, b, c = tangent_basis(Fx, Fy)
    xdot = V * (a * ca.cos(chi) + b * ca.sin(chi)) + u  # Eq. (11) + Q
    ydot = -V * c * ca.sin(chi) + v  # Eq. (12) + R
    return xdot, ydot


def velocity_chi(Fx, Fy, chi, V):
    """d(velocity)/d chi: the still-air velocity of Eqs. (11)-(12) differentiated by the heading
    (the velocity at chi + pi/2, written with sin and cos of chi itself: no rounding of the shifted
    angle, and the trigonometry is shared with the velocity's)."""
    a, b, c = tangent_basis(Fx, Fy)
    return V * (b * ca.cos(chi) - a * ca.sin(chi)), -V * c * ca.cos(chi)


def climb_rate(Fx, Fy, xdot, ydot):
    """h_dot = Fx x_dot + Fy y_dot = V sin(gamma) (Eqs. 13-14)."""
    return Fx * xdot + Fy * ydot


def integrand(K, M):
    """The cost rate (1 - K) + K M (Eq. 17); M = F in the paper."""
    return (1 - K) + K * M


def speed(form, F, vmax):
    """The airspeed V: vmax (optimal by Eqs. 26-28) or, with constant specific energy
    E = h + V^2 / 2g, V = sqrt(2 g (E - F)) (Eq. 16; the vehicle flies on the surface, h = F)."""
    if form.energy_speed:
        return ca.sqrt(2 * form.gravity * (form.energy - F))  # Eq. (16)
    return vmax


def sin_flight_path(Fx, Fy, chi):
    """sin(gamma) of the still-air velocity, gamma the flight-path angle of Eqs. (13)-(14):
    h_dot = V sin(gamma) = Fx x_dot + Fy y_dot with the velocity of Eqs. (11)-(12), so
    sin(gamma) = A cos(chi) + B sin(chi), A = Fx / sqrt(1+Fx^2),
    B = -Fy / sqrt((1+Fx^2)(1+Fx^2+Fy^2)) (a, b, c of :func:`tangent_basis`: A = Fx a,
    B = Fx b - Fy c). Returns (sin gamma, d sin gamma / d chi)."""
    a, b, c = tangent_basis(Fx, Fy)
    A, B = Fx * a, Fx * b - Fy * c
    return A * ca.cos(chi) + B * ca.sin(chi), B * ca.cos(chi) - A * ca.sin(chi)


def running_cost(K, M, Fx, Fy, chi, form=BASE):
    """(L, L_chi, L_chichi): the running cost of Eq. (17) with the penalties of ``form``
    (:class:`ocp.variants.Formulation`) and its first two heading derivatives, written out.

    L = (1-K) + K M + w_g gamma^2 + w_e max(0, |gamma| - gamma_max)^2 + w_h (chi - chi_ref)^2.
    With s = sin(gamma) (:func:`sin_flight_path`), s_chi = B cos(chi) - A sin(chi) and
    s_chichi = -s, the angle's derivatives are gamma_chi = s_chi / sqrt(1 - s^2) and
    gamma_chichi = s (s_chi^2 - 1 + s^2) / (1 - s^2)^(3/2). Then
    (w gamma^2)_chi = 2 w gamma gamma_chi, (w gamma^2)_chichi = 2 w (gamma_chi^2 + gamma gamma_chichi);
    with e = max(0, |gamma| - gamma_max) (zero inside the band),
    (w e^2)_chi = 2 w e sign(gamma) gamma_chi and
    (w e^2)_chichi = 2 w ([e > 0] gamma_chi^2 + e sign(gamma) gamma_chichi), which jumps at
    |gamma| = gamma_max (L is C^1 there, not C^2). ``form.excess_mode`` 0 or +-1 takes one
    smooth piece instead (no term; e = +-gamma - gamma_max with sign(gamma) = +-1 and no max).
    The heading term gives 2 w_h (chi - chi_ref) and 2 w_h. For the base problem (no penalty) L_chi = L_chichi = 0."""
    L = integrand(K, M)
    if not form.has_penalty:
        return L, 0.0, 0.0
    L_chi, L_cc = 0.0, 0.0
    if form.flight_path > 0 or form.excess_weight > 0:
        s, s_chi = sin_flight_path(Fx, Fy, chi)
        c2 = 1 - s ** 2
        gam = ca.asin(s)
        g_chi = s_chi / ca.sqrt(c2)
        g_cc = s * (s_chi ** 2 - c2) / c2 ** 1.5
        if form.flight_path > 0:
            w = form.flight_path
            L = L + w * gam ** 2
            L_chi = L_chi + 2 * w * gam * g_chi
            L_cc = L_cc + 2 * w * (g_chi ** 2 + gam * g_cc)
        if form.excess_weight > 0 and form.excess_mode is None:
            w = form.excess_weight
            e = ca.fmax(0, ca.fabs(gam) - form.excess_max)
            sg = ca.sign(gam)
            L = L + w * e ** 2
            L_chi = L_chi + 2 * w * e * sg * g_chi
            L_cc = L_cc + 2 * w * (ca.if_else(e > 0, g_chi ** 2, 0) + e * sg * g_cc)
        elif form.excess_weight > 0 and form.excess_mode != 0:  # one smooth piece beyond the band
            w, sg = form.excess_weight, float(form.excess_mode)
            e = sg * gam - form.excess_max
            L = L + w * e ** 2
            L_chi = L_chi + 2 * w * e * sg * g_chi
            L_cc = L_cc + 2 * w * (g_chi ** 2 + e * sg * g_cc)
    if form.heading_weight > 0:
        w = form.heading_weight
        d = chi - form.heading_ref
        L = L + w * d ** 2
        L_chi = L_chi + 2 * w * d
        L_cc = L_cc + 2 * w
    return L, L_chi, L_cc


def hamiltonian(lam_x, lam_y, K, M, Fx, Fy, chi, V, u=0.0, v=0.0, form=BASE):
    """H = L + lambda_x x_dot + lambda_y y_dot (Eq. 19, winds added; L of :func:`running_cost`)."""
    xdot, ydot = velocity(Fx, Fy, chi, V, u, v)
    return running_cost(K, M, Fx, Fy, chi, form)[0] + lam_x * xdot + lam_y * ydot


def costates(K, M, Fx, Fy, chi, V, u=0.0, v=0.0, form=BASE):
    """(lambda_x, lambda_y) from H = 0 (Eq. 22) and H_chi = 0 (Eq. 21), generalised to winds
    and to a running cost L(x, y, chi).

    H is linear in lambda: [p; q] lambda = [-L; -L_chi] with p the ground velocity and
    q = d(velocity)/d chi (:func:`velocity_chi`; winds do not depend on chi), so by Cramer's
    rule lambda_x = (-L q_y + L_chi p_y) / det, lambda_y = (L q_x - L_chi p_x) / det,
    det = p_x q_y - p_y q_x. Without wind and penalty this is Eq. (23)
    lambda_x = -L sqrt(1+Fx^2) cos(chi)/V and Eq. (24)
    lambda_y = L [sqrt(1+Fx^2+Fy^2) sin(chi) - Fx Fy cos(chi)] / (V sqrt(1+Fx^2)).
    """
    L, L_chi, _ = running_cost(K, M, Fx, Fy, chi, form)
    px, py = velocity(Fx, Fy, chi, V, u, v)
    qx, qy = velocity_chi(Fx, Fy, chi, V)
    det = px * qy - py * qx
    if not form.has_penalty:
        return -L * qy / det, L * qx / det
    return (-L * qy + L_chi * py) / det, (L * qx - L_chi * px) / det


def switching_function(lam_x, lam_y, Fx, Fy, chi):
    """S = dH/dV (Eq. 27): V enters H linearly through the still-air velocity.

    Along an extremal without wind, S = -((1-K) + K F)/V < 0, so V = V_max by Eq. (26); the
    transcript's Eq. (28) prints S = +((1-K) + K F)/V (see :mod:`ocp.paper`)."""
    ex, ey = velocity(Fx, Fy, chi, 1.0)
    return lam_x * ex + lam_y * ey


def h_chichi(lam_x, lam_y, Fx, Fy, chi, V, L_chichi=0.0):
    """H_chichi (Eq. 30): the still-air velocity is linear in (cos chi, sin chi), so its second
    chi-derivative is minus itself and H_chichi = L_chichi - lambda . v_air. On an extremal
    without wind this is L + L_chichi ((1-K) + K M for the base problem, Eq. 31); with wind
    it adds lambda . (u, v). ``L_chichi`` from :func:`running_cost`."""
    ex, ey = velocity(Fx, Fy, chi, V)
    air = lam_x * ex + lam_y * ey
    return -air if isinstance(L_chichi, float) and L_chichi == 0.0 else L_chichi - air


# --------------------------------------------------------------------------- fields and jets
class Fields:
    """The spatial fields the model needs, as CasADi expressions of (x, y):
    ``F(x, y)``, ``M(x, y)``, ``u(x, y)``, ``v(x, y)``. Derivatives come from AD."""

    def __init__(self, F, M, u, v):
        self.F, self.M, self.u, self.v = F, M, u, v


def case_fields(case):
    """Fields of a :class:`~ocp.case.Case`: its terrain and masking surfaces (spline surfaces need
    MX arguments) and its wind expressions."""
    return Fields(case.F.casadi, case.M.casadi, case.wind_u, case.wind_v)


def jet_fields(jet):
    """Fields defined by a jet vector (:data:`JET_NAMES`) about the origin of local coordinates:
    F to second order, M, u, v to first order. Differentiating these by AD at (0, 0) gives the
    same first and second partials as differentiating the true fields at the jet's point."""
    F, Fx, Fy, Fxx, Fxy, Fyy, M, Mx, My, u, ux, uy, v, vx, vy = (jet[i] for i in range(len(JET_NAMES)))
    return Fields(
        lambda X, Y: F + Fx * X + Fy * Y + 0.5 * Fxx * X ** 2 + Fxy * X * Y + 0.5 * Fyy * Y ** 2,
        lambda X, Y: M + Mx * X + My * Y,
        lambda X, Y: u + ux * X + uy * Y,
        lambda X, Y: v + vx * X + vy * Y)


def _terrain_gradient(fields, X, Y):
    F = fields.F(X, Y)
    g = ca.gradient(F, ca.vertcat(X, Y))
    return g[0], g[1]


def heading_rate(fields, X, Y, chi, V, K, route="projected", form=BASE):
    """chi_dot of the exact law: the costates of Eqs. (23)-(24) (wind- and penalty-generalised,
    see :func:`costates`) differentiated along the flow and equated with the Euler-Lagrange
    equations lambda_dot = -dH/d(x, y) (Eq. 20), all by CasADi AD on :func:`velocity` and
    :func:`running_cost`. ``V`` is vmax; the airspeed is :func:`speed` of ``form`` (with Eq. 16
    it depends on (x, y) through F, and AD carries that into Eq. 20).

    ``route`` picks which costate equation is solved for chi_dot: ``"lambda_x"`` (singular where
    d lambda_x/d chi = 0, i.e. sin chi = 0), ``"lambda_y"``, ``"projected"`` (the least-squares
    solution of both, never singular: d lambda/d chi = 0 would need L = 0), or ``"H_chi"``
    (d/dt H_chi = 0, divided by H_chichi). All four agree on exact arithmetic; the tests check it.
    X and Y must be symbols (SX or MX) the fields are expressions of.
    """
    check_choice(route, HEADING_RATE_ROUTES, "heading-rate route")
    pos = ca.vertcat(X, Y)
    Fx, Fy = _terrain_gradient(fields, X, Y)
    M, u, v = fields.M(X, Y), fields.u(X, Y), fields.v(X, Y)
    Va = speed(form, fields.F(X, Y), V)  # Eq. (16) or vmax
    xdot, ydot = velocity(Fx, Fy, chi, Va, u, v)
    vel = ca.vertcat(xdot, ydot)
    Sym = type(X)
    lx_s, ly_s = Sym.sym("lam_x"), Sym.sym("lam_y")
    H = hamiltonian(lx_s, ly_s, K, M, Fx, Fy, chi, Va, u, v, form)
    lam = ca.vertcat(*costates(K, M, Fx, Fy, chi, Va, u, v, form))
    # Euler-Lagrange right-hand side (Eq. 20), with the costates of Eqs. (23)-(24) substituted
    lam_dot_el = ca.substitute(-ca.gradient(H, pos), ca.vertcat(lx_s, ly_s), lam)
    if route == "H_chi":
        H_chi = ca.jacobian(H, chi)
        num = ca.jacobian(H_chi, pos) @ vel + ca.jacobian(H_chi, ca.vertcat(lx_s, ly_s)) @ ca.vertcat(
            *[lam_dot_el[i] for i in range(2)])
        num = ca.substitute(num, ca.vertcat(lx_s, ly_s), lam)
        den = ca.substitute(ca.jacobian(H_chi, chi), ca.vertcat(lx_s, ly_s), lam)
        return -num / den
    dlam_dpos = ca.jacobian(lam, pos)
    dlam_dchi = ca.jacobian(lam, chi)
    rhs = lam_dot_el - dlam_dpos @ vel  # = dlam_dchi * chi_dot
    if route == "lambda_x":
        return rhs[0] / dlam_dchi[0]
    if route == "lambda_y":
        return rhs[1] / dlam_dchi[1]
    return ca.dot(dlam_dchi, rhs) / ca.dot(dlam_dchi, dlam_dchi)


def _jet_symbols():
    x, y, chi = ca.SX.sym("x"), ca.SX.sym("y"), ca.SX.sym("chi")
    jet = ca.SX.sym("jet", len(JET_NAMES))
    K, V = ca.SX.sym("K"), ca.SX.sym("V")
    X, Y = ca.SX.sym("X"), ca.SX.sym("Y")  # local coordinates about (x, y); evaluated at 0
    return x, y, chi, jet, K, V, X, Y


def _at_point(exprs, X, Y):
    return [ca.substitute(e, ca.vertcat(X, Y), ca.DM.zeros(2)) for e in exprs]


def euler_rhs_function(route="projected", form=BASE):
    """``casadi.Function('euler_rhs', [state, jet, K, V], [rhs])``: the Euler solution's right-hand
    side (x_dot, y_dot, chi_dot, J_dot) for state (x, y, chi), from the jet of the fields at (x, y)
    -- Eqs. (11), (12), the exact chi_dot, and Eq. (17) with ``form``'s penalties; V is vmax,
    the airspeed :func:`speed` of ``form``. SX, cheap, and C-generatable."""
    x, y, chi, jet, K, V, X, Y = _jet_symbols()
    fields = jet_fields(jet)
    Fx, Fy = _terrain_gradient(fields, X, Y)
    Va = speed(form, fields.F(X, Y), V)  # Eq. (16) or vmax
    xdot, ydot = velocity(Fx, Fy, chi, Va, fields.u(X, Y), fields.v(X, Y))
    chid = heading_rate(fields, X, Y, chi, V, K, route, form)
    Ldot = running_cost(K, fields.M(X, Y), Fx, Fy, chi, form)[0]
    out = ca.vertcat(*_at_point([xdot, ydot, chid, Ldot], X, Y))
    state = ca.vertcat(x, y, chi)
    return ca.Function("euler_rhs", [state, jet, K, V], [out], ["state", "jet", "K", "V"], ["rhs"])


DIAGNOSTICS_INPUTS = ("state", "jet", "K", "V")
DIAGNOSTICS_OUTPUTS = ("lam_x", "lam_y", "H", "H_chi", "H_chichi", "S", "lam_x_dot", "lam_y_dot")  # in order


@functools.cache  # built once per process and formulation (about 8 ms): every extremal's checks call it
def diagnostics_function(form=BASE):
    """``casadi.Function('diagnostics', [state, jet, K, V], [...])`` along an Euler solution:
    costates (Eqs. 23-24), H (Eq. 19; should be 0), H_chi (should be 0), H_chichi (Eqs. 30-31),
    the switching function S (Eq. 27) and the Euler-Lagrange costate rates (Eq. 20), for the
    running cost and speed law of ``form`` (V is vmax; S is dH/dV at the airspeed, whose sign
    decides V only where V is a control, not under Eq. 16)."""
    x, y, chi, jet, K, V, X, Y = _jet_symbols()
    fields = jet_fields(jet)
    Fx, Fy = _terrain_gradient(fields, X, Y)
    M, u, v = fields.M(X, Y), fields.u(X, Y), fields.v(X, Y)
    Va = speed(form, fields.F(X, Y), V)  # Eq. (16) or vmax
    lam_x, lam_y = costates(K, M, Fx, Fy, chi, Va, u, v, form)
    H = hamiltonian(lam_x, lam_y, K, M, Fx, Fy, chi, Va, u, v, form)
    # H_chi and the Euler-Lagrange rates are partials with lambda held fixed
    lx_s, ly_s = ca.SX.sym("lx"), ca.SX.sym("ly")
    Hs = hamiltonian(lx_s, ly_s, K, M, Fx, Fy, chi, Va, u, v, form)
    H_chi = ca.substitute(ca.jacobian(Hs, chi), ca.vertcat(lx_s, ly_s), ca.vertcat(lam_x, lam_y))
    lam_dot = ca.substitute(-ca.gradient(Hs, ca.vertcat(X, Y)), ca.vertcat(lx_s, ly_s),
                            ca.vertcat(lam_x, lam_y))
    Hcc = h_chichi(lam_x, lam_y, Fx, Fy, chi, Va, running_cost(K, M, Fx, Fy, chi, form)[2])
    S = switching_function(lam_x, lam_y, Fx, Fy, chi)
    outs = _at_point([lam_x, lam_y, H, H_chi, Hcc, S, lam_dot[0], lam_dot[1]], X, Y)
    state = ca.vertcat(x, y, chi)
    return ca.Function("diagnostics", [state, jet, K, V], outs, list(DIAGNOSTICS_INPUTS), list(DIAGNOSTICS_OUTPUTS))


def band_edge_function(form):
    """``casadi.Function('band', [state, jet, K, V], [s, grad])`` for the exterior penalty of
    ``form``: s = sin(gamma) (:func:`sin_flight_path`), whose levels +-sin(gamma_max) bound the band
    |gamma| < gamma_max where the penalty is zero, and its gradient in (x, y, chi) through the
    fields' jet (the terrain's second partials). K and V are unused: the layout of
    :func:`diagnostics_function`, for the kernel's calls."""
    x, y, chi, jet, K, V, X, Y = _jet_symbols()
    fields = jet_fields(jet)
    Fx, Fy = _terrain_gradient(fields, X, Y)
    s, _ = sin_flight_path(Fx, Fy, chi)
    grad = ca.vertcat(ca.jacobian(s, X), ca.jacobian(s, Y), ca.jacobian(s, chi))
    s0, grad0 = _at_point([s, grad], X, Y)
    return ca.Function("band", [ca.vertcat(x, y, chi), jet, K, V], [s0, grad0], list(DIAGNOSTICS_INPUTS), ["s", "grad"])


def fields_jet(case, x, y):
    """The jet vector (:data:`JET_NAMES`) of a case's fields at points (NumPy): shape (..., 15)."""
    import numpy as np
    Fj = case.F.jet(x, y)
    Mj = Fj[..., :3] if case.M is case.F else case.M.jet(x, y)[..., :3]
    if case.has_wind:
        u = closed_form_jet(case.wind_u, x, y, order=1)
        v = closed_form_jet(case.wind_v, x, y, order=1)
    else:  # no wind: its jet is exactly zero (what the closed form 0 gives, without its CasADi map)
        u = v = np.zeros(Fj.shape[:-1] + (3,))
    return np.concatenate([Fj, Mj, u, v], axis=-1)


# --------------------------------------------------------------------------- variational equations
# The jet one order higher, for the variational equations of the Euler solution: the right-hand
# side holds F to second order (through Fx, Fy in Eqs. 11-12 and Fxx.. in chi_dot), so its
# Jacobian with respect to (x, y) needs F to third order and M, u, v to second order.
JET3_NAMES = ("F", "Fx", "Fy", "Fxx", "Fxy", "Fyy", "Fxxx", "Fxxy", "Fxyy", "Fyyy",
              "M", "Mx", "My", "Mxx", "Mxy", "Myy",
              "u", "ux", "uy", "uxx", "uxy", "uyy",
              "v", "vx", "vy", "vxx", "vxy", "vyy")


def _taylor(c, X, Y):
    """The Taylor polynomial about the local origin with partials ``c`` = (S, Sx, Sy, Sxx, Sxy,
    Syy[, Sxxx, Sxxy, Sxyy, Syyy]) (quadratic or cubic)."""
    p = c[0] + c[1] * X + c[2] * Y + 0.5 * c[3] * X ** 2 + c[4] * X * Y + 0.5 * c[5] * Y ** 2
    if len(c) == 10:
        p = p + (c[6] * X ** 3 / 6 + 0.5 * c[7] * X ** 2 * Y + 0.5 * c[8] * X * Y ** 2
                 + c[9] * Y ** 3 / 6)
    return p


def local_jet(jet3, X, Y):
    """The :data:`JET_NAMES` jet (15 entries) at the local point (X, Y) of the fields whose
    :data:`JET3_NAMES` jet at the local origin is ``jet3``: F as its cubic Taylor polynomial,
    M, u, v as quadratic ones, all partials by CasADi AD. At (0, 0) it is a selection of
    ``jet3``; its derivatives in (X, Y) at (0, 0) are the exact derivatives of the true jet."""
    n = {k: i for i, k in enumerate(JET3_NAMES)}
    pos = ca.vertcat(X, Y)

    def block(name, count):
        return [jet3[n[name] + i] for i in range(count)]

    out = []
    PF = _taylor(block("F", 10), X, Y)
    gF = ca.gradient(PF, pos)
    hF = ca.jacobian(gF, pos)
    out += [PF, gF[0], gF[1], hF[0, 0], hF[0, 1], hF[1, 1]]
    for name in ("M", "u", "v"):
        P = _taylor(block(name, 6), X, Y)
        g = ca.gradient(P, pos)
        out += [P, g[0], g[1]]
    return ca.vertcat(*out)


def variational_rhs_function(rhs_function):
    """``casadi.Function('variational_rhs', [state, jet3, K, V], [rhs, A])`` for a right-hand side
    in the layout of :func:`euler_rhs_function` (the exact law) or
    :func:`ocp.paper.paper_rhs_function` (Eq. 25 as printed).

    ``jet3`` is the :data:`JET3_NAMES` jet of the fields at (x, y) (28 entries); ``rhs`` is
    (x_dot, y_dot, chi_dot, J_dot) (Eqs. 11, 12, the heading-rate law, Eq. 17) and ``A`` (4 x 3)
    its Jacobian with respect to (x, y, chi), obtained by AD through the terrain: the right-hand
    side is evaluated on :func:`local_jet` at the local point (X, Y) and differentiated there.
    The variational equations of an Euler solution are then
    d/dt [dx, dy, dchi, dJ]/d chi0 = A [dx, dy, dchi]/d chi0 (J does not feed back)."""
    state = ca.SX.sym("state", 3)
    jet3 = ca.SX.sym("jet3", len(JET3_NAMES))
    K, V = ca.SX.sym("K"), ca.SX.sym("V")
    X, Y = ca.SX.sym("X"), ca.SX.sym("Y")
    moved = ca.vertcat(state[0] + X, state[1] + Y, state[2])
    f = rhs_function(moved, local_jet(jet3, X, Y), K, V)
    A = ca.horzcat(ca.jacobian(f, X), ca.jacobian(f, Y), ca.jacobian(f, state[2]))
    f0, A0 = _at_point([f, A], X, Y)
    return ca.Function("variational_rhs", [state, jet3, K, V], [f0, A0],
                       ["state", "jet3", "K", "V"], ["rhs", "A"])
