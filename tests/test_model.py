"""The model equations: identities (H = 0, H_chi = 0, H_chichi, S) at random states, straight-line
kinematics without terrain gradient, the four routes to the exact heading rate, and the measured
gaps between the transcript's printed formulas and our derivation."""
import casadi as ca
import numpy as np
import pytest

from ocp import model, paper

J = {n: i for i, n in enumerate(model.JET_NAMES)}
IDENTITY_TOL = 1e-12  # H and H_chi are zero by construction; this bounds the rounding


def random_jet(rng, wind=True, gradient_scale=0.8):
    j = np.zeros(len(model.JET_NAMES))
    j[J["F"]] = 1.0 + rng.uniform(0, 1)
    j[[J["Fx"], J["Fy"]]] = rng.normal(size=2) * gradient_scale
    j[[J["Fxx"], J["Fxy"], J["Fyy"]]] = rng.normal(size=3)
    j[J["M"]] = 1.0 + rng.uniform(0, 1)
    j[[J["Mx"], J["My"]]] = rng.normal(size=2)
    if wind:
        j[[J["u"], J["v"]]] = rng.uniform(-0.3, 0.3, size=2)
        j[[J["ux"], J["uy"], J["vx"], J["vy"]]] = rng.normal(size=4) * 0.2
    return j


@pytest.mark.parametrize("wind", [False, True])
def test_costates_satisfy_H_and_H_chi(wind):
    rng = np.random.default_rng(10)
    diag = model.diagnostics_function()
    for _ in range(500):
        jet = random_jet(rng, wind)
        K, V = rng.uniform(0, 1), rng.uniform(0.2, 2.0)
        st = np.array([rng.normal(), rng.normal(), rng.uniform(-np.pi, np.pi)])
        d = diag.call({"state": st, "jet": jet, "K": K, "V": V})
        L = (1 - K) + K * jet[J["M"]]
        assert abs(float(d["H"])) < IDENTITY_TOL * max(1.0, L)
        assert abs(float(d["H_chi"])) < IDENTITY_TOL * max(1.0, L)
        # Eq. (31) without wind; with wind H_chichi = L + lambda . w
        lam = np.array([float(d["lam_x"]), float(d["lam_y"])])
        w = jet[[J["u"], J["v"]]]
        assert float(d["H_chichi"]) == pytest.approx(L + lam @ w, rel=1e-12)
        # S = dH/dV = -(L + lambda . w)/V: negative, so V = vmax (Eq. 26)
        assert float(d["S"]) == pytest.approx(-(L + lam @ w) / V, rel=1e-12)


def test_costates_match_printed_eqs_23_24():
    rng = np.random.default_rng(11)
    for _ in range(200):
        F, Fx, Fy, K, V, chi = 1 + rng.uniform(), *rng.normal(size=2), rng.uniform(), rng.uniform(0.3, 2), rng.uniform(-3, 3)
        ours = [float(v) for v in model.costates(K, F, Fx, Fy, chi, V)]
        printed = [float(v) for v in paper.costates_printed(K, F, Fx, Fy, chi, V)]
        np.testing.assert_allclose(ours, printed, rtol=1e-13, atol=1e-14)


def test_velocity_chi_is_the_heading_derivative_of_the_velocity():
    """model.velocity_chi (used by the costates) is d(velocity)/d chi by AD, to rounding, at
    random slopes and headings."""
    Fx, Fy, chi, V = (ca.SX.sym(n) for n in ("Fx", "Fy", "chi", "V"))
    ad = ca.Function("ad", [Fx, Fy, chi, V], [ca.jacobian(ca.vertcat(*model.velocity(Fx, Fy, chi, V)), chi)])
    ours = ca.Function("ours", [Fx, Fy, chi, V], [ca.vertcat(*model.velocity_chi(Fx, Fy, chi, V))])
    rng = np.random.default_rng(3)
    for _ in range(50):
        args = (*rng.normal(size=2), rng.uniform(-np.pi, np.pi), rng.uniform(0.5, 2.0))
        np.testing.assert_allclose(ours(*args).full().ravel(), ad(*args).full().ravel(), rtol=0,
                                   atol=IDENTITY_TOL)


def test_flat_terrain_is_straight_line_kinematics():
    rng = np.random.default_rng(12)
    rhs = model.euler_rhs_function()
    for _ in range(50):
        jet = np.zeros(len(model.JET_NAMES))
        jet[J["F"]] = jet[J["M"]] = 1.7
        chi, V, K = rng.uniform(-3, 3), rng.uniform(0.1, 3), rng.uniform()
        out = np.array(rhs(np.array([0.3, 0.4, chi]), jet, K, V)).ravel()
        np.testing.assert_allclose(out, [V * np.cos(chi), -V * np.sin(chi), 0.0, (1 - K) + K * 1.7],
                                   rtol=1e-15, atol=1e-15)


def test_speed_on_surface_is_V():
    """t1, t2 of Eqs. (8)-(9) are unit vectors: |(x_dot, y_dot, h_dot)| = V without wind."""
    rng = np.random.default_rng(13)
    for _ in range(100):
        Fx, Fy, chi, V = *rng.normal(size=2) * 2, rng.uniform(-3, 3), rng.uniform(0.1, 2)
        xd, yd = (float(v) for v in model.velocity(Fx, Fy, chi, V))
        hd = float(model.climb_rate(Fx, Fy, xd, yd))
        assert np.sqrt(xd ** 2 + yd ** 2 + hd ** 2) == pytest.approx(V, rel=1e-14)


def test_heading_rate_routes_agree():
    """d(lambda_x)/dt and d(lambda_y)/dt give the same chi_dot (and so do the least-squares and
    d(H_chi)/dt routes), with winds; away from where a single route is singular."""
    rng = np.random.default_rng(14)
    funs = {r: model.euler_rhs_function(r) for r in model.HEADING_RATE_ROUTES}
    for _ in range(300):
        jet = random_jet(rng, wind=True)
        chi = rng.uniform(-np.pi, np.pi)
        if min(abs(np.sin(chi)), abs(np.cos(chi))) < 0.05:
            continue
        st, K, V = np.array([0.0, 0.0, chi]), rng.uniform(), rng.uniform(0.5, 2)
        vals = [float(funs[r](st, jet, K, V)[2]) for r in model.HEADING_RATE_ROUTES]
        np.testing.assert_allclose(vals, vals[0], rtol=1e-9, atol=1e-12)


def test_heading_rate_against_finite_difference_of_costates():
    """Independent of AD: integrate one tiny step along the flow on an analytic terrain and check
    d lambda/dt = -H_x (Eq. 20) with the costates of Eqs. (23)-(24) evaluated by finite differences."""
    xs, ys = ca.SX.sym("x"), ca.SX.sym("y")
    F = 1 + 0.3 * ca.sin(2 * xs + ys) + 0.2 * xs * ys ** 2
    fields = model.Fields(lambda X, Y: ca.substitute(F, ca.vertcat(xs, ys), ca.vertcat(X, Y)),
                          lambda X, Y: ca.substitute(F, ca.vertcat(xs, ys), ca.vertcat(X, Y)),
                          lambda X, Y: 0.1 + 0.05 * Y, lambda X, Y: -0.05 * X)
    chi, K, V = ca.SX.sym("chi"), 0.7, 1.0
    chid = model.heading_rate(fields, xs, ys, chi, V, K)
    Fx, Fy = ca.gradient(F, xs), ca.gradient(F, ys)
    xd, yd = model.velocity(Fx, Fy, chi, V, 0.1 + 0.05 * ys, -0.05 * xs)
    lam = ca.vertcat(*model.costates(K, F, Fx, Fy, chi, V, 0.1 + 0.05 * ys, -0.05 * xs))
    lx_s, ly_s = ca.SX.sym("lx"), ca.SX.sym("ly")
    H = model.hamiltonian(lx_s, ly_s, K, F, Fx, Fy, chi, V, 0.1 + 0.05 * ys, -0.05 * xs)
    el = ca.substitute(-ca.gradient(H, ca.vertcat(xs, ys)), ca.vertcat(lx_s, ly_s), lam)
    f = ca.Function("f", [xs, ys, chi], [ca.vertcat(xd, yd, chid), lam, el])
    z = np.array([0.3, 0.6, 0.9])
    dt = 1e-6
    rate, lam0, el0 = (np.array(v).ravel() for v in f(*z))
    zp, zm = z + dt * rate, z - dt * rate
    dlam = (np.array(f(*zp)[1]).ravel() - np.array(f(*zm)[1]).ravel()) / (2 * dt)
    np.testing.assert_allclose(dlam, el0, rtol=1e-7, atol=1e-9)


# ----------------------------------------------------------------- the transcript as printed
def test_printed_eq11_differs_when_fx_ne_fy():
    """Eq. (11) as OCR'd has sqrt(1+Fy^2) and (1+Fy^2+Fy^2); Eq. (19) and Eqs. (8)-(10) give
    sqrt(1+Fx^2) and (1+Fx^2+Fy^2). They differ unless |Fx| = |Fy|."""
    ours = [float(v) for v in model.velocity(0.8, 0.1, 0.3, 1.0)]
    printed = [float(v) for v in paper.velocity_printed(0.8, 0.1, 0.3, 1.0)]
    c, sn = np.cos(0.3), np.sin(0.3)
    assert ours[0] == pytest.approx(c / np.sqrt(1.64) + 0.08 * sn / np.sqrt(1.64 * 1.65), rel=1e-15)
    assert printed[0] == pytest.approx(c / np.sqrt(1.01) + 0.08 * sn / np.sqrt(1.01 * 1.02), rel=1e-15)
    assert printed[0] / ours[0] > 1.28  # the printed x_dot is 28% too fast here
    assert printed[1] == ours[1]
    # with |Fx| = |Fy| the typos cancel: sqrt(1+Fy^2) = sqrt(1+Fx^2), 1+2Fy^2 = 1+Fx^2+Fy^2
    assert float(paper.velocity_printed(0.4, -0.4, 0.3, 1.0)[0]) == pytest.approx(
        float(model.velocity(0.4, -0.4, 0.3, 1.0)[0]), rel=1e-15)


def test_printed_eq21_is_wrong_and_ours_holds():
    rng = np.random.default_rng(15)
    for _ in range(100):
        Fx, Fy, chi, K = *rng.normal(size=2), rng.uniform(-1.4, 1.4), rng.uniform()
        lx, ly = (float(v) for v in model.costates(K, 1.5, Fx, Fy, chi, 1.0))
        s1, g = np.sqrt(1 + Fx ** 2), np.sqrt(1 + Fx ** 2 + Fy ** 2)
        ours = (lx * Fx * Fy - ly * s1 ** 2) / (lx * g)  # H_chi = 0 solved for tan(chi)
        assert ours == pytest.approx(np.tan(chi), rel=1e-10)
    # printed: with no gradient it says tan(chi) = -1 whatever the costates
    assert float(paper.tan_chi_printed(0.3, 0.7, 0.0, 0.0)) == -1.0


def test_printed_eq28_has_the_opposite_sign():
    d = model.diagnostics_function()
    jet = np.zeros(len(model.JET_NAMES))
    jet[J["F"]] = jet[J["M"]] = 1.4
    jet[[J["Fx"], J["Fy"]]] = [0.3, -0.5]
    out = d.call({"state": np.array([0, 0, 0.7]), "jet": jet, "K": 0.6, "V": 2.0})
    L = 0.4 + 0.6 * 1.4
    assert float(out["S"]) == pytest.approx(-L / 2.0, rel=1e-14)
    assert float(paper.switching_printed(0.6, 1.4, 2.0)) == pytest.approx(+L / 2.0, rel=1e-14)
    assert float(out["H_chichi"]) == pytest.approx(float(paper.h_chichi_printed(0.6, 1.4)), rel=1e-14)


# Measured gap between the printed Eq. (25) and the exact law (relative to |chi_dot| + 1e-3),
# 300 random states per row; the printed law has no Fyy term.
EQ25_AGREES = 1e-12
EQ25_ROWS = [
    # terrain class, K, jet entries that are random (others zero), agrees?
    ("x only", 0.0, ("Fx", "Fxx"), True),
    ("x only", 0.99, ("Fx", "Fxx"), True),
    ("y only", 0.0, ("Fy", "Fyy"), True),
    ("y only", 0.99, ("Fy", "Fyy"), False),
    ("saddle", 0.0, ("Fx", "Fy", "saddle"), False),
    ("bowl", 0.5, ("Fx", "Fy", "bowl"), False),
    ("general", 0.99, ("Fx", "Fy", "Fxx", "Fxy", "Fyy"), False),
    ("flat", 0.99, (), True),
]


@pytest.mark.parametrize("label, K, entries, agrees", EQ25_ROWS, ids=[f"{r[0]}-K{r[1]}" for r in EQ25_ROWS])
def test_printed_eq25_against_exact_law(label, K, entries, agrees):
    rng = np.random.default_rng(16)
    exact, printed = model.euler_rhs_function(), paper.paper_rhs_function()
    worst = 0.0
    for _ in range(300):
        jet = np.zeros(len(model.JET_NAMES))
        jet[J["F"]] = 1.0 + rng.uniform()
        for e in entries:
            if e == "saddle":
                jet[J["Fxx"]], jet[J["Fyy"]] = 1.0, -1.0
            elif e == "bowl":
                jet[J["Fxx"]], jet[J["Fyy"]] = 1.0, 1.0
            else:
                jet[J[e]] = rng.normal() * 0.6
        jet[J["M"]], jet[J["Mx"]], jet[J["My"]] = jet[J["F"]], jet[J["Fx"]], jet[J["Fy"]]
        st = np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi)])
        a, b = float(exact(st, jet, K, 1.0)[2]), float(printed(st, jet, K, 1.0)[2])
        worst = max(worst, abs(a - b) / (abs(a) + 1e-3))
    if agrees:
        assert worst < EQ25_AGREES
    else:
        assert worst > 0.1  # a gross disagreement, not rounding
