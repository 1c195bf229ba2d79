"""The compiled Euler-solution kernel (indirect/kernel.py + kernel.c), each claim against an
independent value: scipy's evaluation of the same spline, the CasADi model functions, closed-form
straight-line answers, the oracles of compare/judging/oracles.py, an adaptive reference solution, and
finite differences of whole trajectories."""
import ctypes
import math

import numpy as np
import pytest
from scipy.interpolate import NdBSpline

from compare.judging import oracles
from indirect import kernel as kmod
from indirect.kernel import CompilerNotFoundError, EulerKernel
from indirect.reference import ReferenceShooter
from ocp import model, paper
from ocp.case import load_case

EPS = np.finfo(float).eps
# The C evaluator and scipy's FITPACK sum the same B-spline series in different orders: the
# difference in a k-th partial is rounding of the coefficients amplified by 1/h^k (h the knot
# spacing); this many ulps of max|c| / h^k bound it.
SPLINE_ROUNDING_ULPS = 256
# Compiled right-hand side vs the CasADi function on the same jet: the same expression graph, so
# only rounding of a few hundred operations (relative to each component's scale).
RHS_CODEGEN_TOL = 1e-14
# ... and on the jet from scipy (fields_jet): adds the spline rounding above through the second
# partials in chi_dot (relative to each component's scale).
RHS_SPLINE_TOL = 2e-12
RHS_EXACT_TOL = 1e-13  # closed-form surfaces: both jets by CasADi AD
STRAIGHT_TOL = 1e-13  # straight lines on flat terrain: every integrator is exact up to rounding
EVENT_TOL = 1e-12  # event times and positions on straight lines (the brief's bound)
ORDER_BAND = (3.7, 4.3)  # observed Kutta-Merson order on a smooth (closed-form) surface
VARIATIONAL_FD_STEP = 1e-6  # central-difference step in chi0 (rad)
VARIATIONAL_FD_TOL = 1e-7  # relative to max |d(x, y)/d chi0|: FD truncation O(eps^2) + rounding / eps
JACOBIAN_FD_STEP = 1e-7  # central-difference step on the state for the variational rhs
JACOBIAN_FD_TOL = 1e-5  # relative to max |A dz|: FD truncation (step^2 x third derivatives) + rounding / step
# paths with and without the variational equations: the variational code computes f from its own
# expression graph, so they may differ by rounding (they agree bitwise here)
VAR_PLAIN_TOL = 1e-14
ADAPTIVE_SELF_TOL = 1e-12  # J and end point, rtol 1e-12 against rtol 1e-13 on the spline

# two-hills with a separate spline masking and a spatially varying wind: every field path of
# the kernel
MASKED = {"wind": {"u": "0.05 + 0.1*y", "v": "-0.05*sin(3*x)"},
          "masking": {"kind": "gaussians", "spacing": 0.02, "base": 1.0,
                      "hills": [{"height": 0.5, "x": 0.6, "y": 0.3, "sigma2": 0.04}]}}


@pytest.fixture(scope="module")
def hills():
    return load_case("two-hills")


def random_points(case, n, rng):
    (x0, x1), (y0, y1) = case.extent
    x, y = rng.uniform(x0, x1, n), rng.uniform(y0, y1, n)
    # the edges and the knots themselves
    x[:6] = [x0, x1, x0 + 1e-12, x1 - 1e-12, case.F.xg[3], x0]
    y[:6] = [y0, y1, y1 - 1e-12, y0 + 1e-12, case.F.yg[7], y1]
    return x, y


# ------------------------------------------------------------------ the spline evaluator
@pytest.mark.parametrize("which", ["F", "M"])
def test_spline_evaluator_matches_scipy(which):
    case = load_case("two-hills", MASKED)
    surf = case.F if which == "F" else case.M
    k = EulerKernel(case)
    x, y = random_points(case, 400, np.random.default_rng(1))
    ours = k.spline_jet(x, y, which)
    # scipy's evaluator of the same knots and coefficients (the independent reference): value,
    # first, second and third partials
    nd = NdBSpline((surf.tx, surf.ty), surf.c, 3)
    xy = np.column_stack([x, y])
    ref = np.column_stack([nd(xy, nu=nu) for nu in ((0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2))])
    ref3 = np.column_stack([nd(xy, nu=nu) for nu in ((3, 0), (2, 1), (1, 2), (0, 3))])
    h = min(np.diff(np.unique(surf.tx)).min(), np.diff(np.unique(surf.ty)).min())
    scale = SPLINE_ROUNDING_ULPS * EPS * np.abs(surf.c).max()
    orders = [0, 1, 1, 2, 2, 2]
    for col, order in enumerate(orders):
        np.testing.assert_allclose(ours[:, col], ref[:, col], rtol=0, atol=scale / h ** order)
    np.testing.assert_allclose(ours[:, 6:], ref3, rtol=0, atol=scale / h ** 3)
    # and the third partials really are the derivatives of the second (not zeros)
    assert np.abs(ours[:, 6:]).max() > 1.0


# ------------------------------------------------------------------ right-hand side
RHS_CASES = ["two-hills", "two-hills-wind", "masked", "sphere", "xonly-k0", "zermelo-shear"]


def _case(name):
    return load_case("two-hills", MASKED) if name == "masked" else load_case(name)


def _states(case, n, rng):
    x, y = random_points(case, n, rng)
    return np.column_stack([x, y, rng.uniform(-math.pi, math.pi, n), rng.uniform(0, 2, n)])


@pytest.mark.parametrize("law", ["exact", "paper"])
@pytest.mark.parametrize("name", RHS_CASES)
def test_compiled_rhs_matches_casadi_model(name, law):
    case = _case(name)
    k = EulerKernel(case, heading_rate=law)
    fun = model.euler_rhs_function() if law == "exact" else paper.paper_rhs_function()
    st = _states(case, 200, np.random.default_rng(2))
    ours = k.rhs(st.T).T
    jet_ref = model.fields_jet(case, st[:, 0], st[:, 1])
    # the kernel's own jet (the 15 entries of JET_NAMES out of its 28-entry JET3 jet)
    pick = [model.JET3_NAMES.index(nm) for nm in model.JET_NAMES]
    jet_ours = k.fields(st[:, 0], st[:, 1])[:, pick]
    f = fun.map(st.shape[0])
    on_ours = np.asarray(f(st[:, :3].T, jet_ours.T, case.K, case.vmax)).T
    on_ref = np.asarray(f(st[:, :3].T, jet_ref.T, case.K, case.vmax)).T
    scale = np.maximum(np.abs(on_ref).max(axis=0), 1.0)
    assert np.all(np.abs(ours - on_ours) <= RHS_CODEGEN_TOL * scale)
    tol = RHS_SPLINE_TOL if case.F.kind == "spline" or case.M.kind == "spline" else RHS_EXACT_TOL
    assert np.all(np.abs(ours - on_ref) <= tol * scale)


@pytest.mark.parametrize("name", RHS_CASES)
def test_compiled_fields_match_fields_jet(name):
    case = _case(name)
    k = EulerKernel(case)
    x, y = random_points(case, 200, np.random.default_rng(3))
    pick = [model.JET3_NAMES.index(nm) for nm in model.JET_NAMES]
    ours = k.fields(x, y)[:, pick]
    ref = model.fields_jet(case, x, y)
    scale = np.maximum(np.abs(ref).max(axis=0), 1.0)
    tol = RHS_SPLINE_TOL if case.F.kind == "spline" else RHS_EXACT_TOL
    assert np.all(np.abs(ours - ref) <= tol * scale)


def test_variational_rhs_is_the_jacobian(hills):
    """The compiled variational system against central differences of the compiled right-hand
    side in (x, y, chi) (the spline is cubic between knots; steps stay inside one interval)."""
    k = EulerKernel(hills)
    rng = np.random.default_rng(4)
    st = _states(hills, 50, rng)
    dz = rng.normal(size=(50, 3))
    full = k.rhs(np.column_stack([st, dz, np.zeros(50)]).T, variational=True).T
    np.testing.assert_array_equal(full[:, :4], k.rhs(st.T).T)  # same f with or without variations
    step = JACOBIAN_FD_STEP
    fd = (k.rhs((st + step * np.column_stack([dz, np.zeros(50)])).T)
          - k.rhs((st - step * np.column_stack([dz, np.zeros(50)])).T)).T / (2 * step)
    np.testing.assert_allclose(full[:, 4:], fd, rtol=0, atol=JACOBIAN_FD_TOL * np.abs(fd).max())


# ------------------------------------------------------------------ straight lines, events
SCHEMES = ["kutta-merson", "adaptive"]


@pytest.mark.parametrize("integrator", SCHEMES)
def test_flat_terrain_straight_line_to_the_goal(integrator):
    case = load_case("flat")
    exact = oracles.for_case(case)
    tr = EulerKernel(case).shoot(exact["chi0"], integrator=integrator)
    assert tr.status == "closest"
    assert tr.tf == pytest.approx(exact["tf"], rel=STRAIGHT_TOL)
    assert tr.J_final == pytest.approx(exact["J"], rel=STRAIGHT_TOL)
    assert abs(tr.first_approach.miss) < EVENT_TOL
    assert np.all(np.abs(tr.chi - exact["chi0"]) < STRAIGHT_TOL)


@pytest.mark.parametrize("delta", [0.1, -0.25])
@pytest.mark.parametrize("integrator", SCHEMES)
def test_flat_terrain_closest_approach_and_miss_sign(integrator, delta):
    """chi0 = chi_goal + delta: the line passes the goal at distance d |sin delta| at time
    d cos(delta) / V. delta > 0 turns the path clockwise (Eq. 12), so the goal lies to the left
    and the signed miss is +d sin(delta) (indirect.trajectory's convention)."""
    case = load_case("flat")
    exact = oracles.for_case(case)
    d = math.dist(case.start, case.goal)
    tr = EulerKernel(case).shoot(exact["chi0"] + delta, integrator=integrator)
    a = tr.first_approach
    assert tr.status == "closest" and len(tr.approaches) == 1
    assert a.t == pytest.approx(d * math.cos(delta) / case.vmax, abs=EVENT_TOL)
    assert a.miss == pytest.approx(d * math.sin(delta), abs=EVENT_TOL)
    assert math.copysign(1, a.miss) == math.copysign(1, delta)
    # the approach point is the foot of the perpendicular from the goal
    th = -(exact["chi0"] + delta)
    foot = np.add(case.start, d * math.cos(delta) * np.array([math.cos(th), math.sin(th)]))
    assert math.dist((a.x, a.y), foot) < EVENT_TOL
    assert a.J == pytest.approx(((1 - case.K) + case.K * 1.2) * a.t, abs=EVENT_TOL)


@pytest.mark.parametrize("integrator", SCHEMES)
def test_flat_terrain_leaves_the_extent_and_hits_time_limit(integrator):
    case = load_case("flat")  # start (0.1, 0.2), goal (0.8, 0.7), extent [0, 1]^2
    k = EulerKernel(case)
    tr = k.shoot(0.0, integrator=integrator, stop_at_closest=False)  # due +x: passes x = 0.8, exits x = 1
    assert tr.status == "left-terrain"
    assert tr.tf == pytest.approx(0.9, abs=EVENT_TOL)
    assert tr.x[-1] == pytest.approx(1.0, abs=EVENT_TOL) and tr.y[-1] == pytest.approx(0.2, abs=EVENT_TOL)
    assert len(tr.approaches) == 1
    assert tr.approaches[0].t == pytest.approx(0.7, abs=EVENT_TOL)
    assert tr.approaches[0].miss == pytest.approx(0.5, abs=EVENT_TOL)  # goal to the left (+y)
    tr = k.shoot(math.pi / 2, integrator=integrator)  # due -y: exits y = 0 at t = 0.2, no approach
    assert tr.status == "left-terrain" and not tr.approaches
    assert tr.tf == pytest.approx(0.2, abs=EVENT_TOL) and abs(tr.y[-1]) < EVENT_TOL
    tr = k.shoot(0.0, integrator=integrator, t_max=0.3)
    assert tr.status == "time-limit" and tr.tf == 0.3
    assert tr.x[-1] == pytest.approx(0.4, abs=STRAIGHT_TOL)


# ------------------------------------------------------------------ accuracy
# (the adaptive integrator against every closed form, through the search: tests/test_closed_forms.py)


def test_kutta_merson_is_fourth_order():
    """Convergence table on a curved extremal over the two hills (closed-form surface: the rhs is
    smooth; on the bicubic spline it is only Lipschitz at knot lines, see compare.bench.indirect)."""
    case = load_case("two-hills", {"terrain.exact": True})
    k = EulerKernel(case)
    opts = dict(stop_at_closest=False, t_max=0.8)
    ref = k.shoot(0.3, integrator="adaptive", rtol=1e-13, atol=1e-15, **opts)
    assert ref.status == "time-limit" and abs(ref.chi[-1] - ref.chi[0]) > 1.0  # curved
    errs = []
    for steps in (50, 100, 200, 400):
        tr = k.shoot(0.3, steps=steps, **opts)
        # J and y: x and chi converge faster here (Merson's method is 5th order on linear
        # constant-coefficient problems, and their 4th-order error terms happen to be small)
        errs.append([abs(tr.y[-1] - ref.y[-1]), abs(tr.J[-1] - ref.J[-1])])
    errs = np.array(errs)
    orders = np.log2(errs[:-1] / errs[1:])
    assert np.all((orders > ORDER_BAND[0]) & (orders < ORDER_BAND[1])), orders


# The adaptive integrator's variational states against central differences of the kernel's own end
# states (tolerances 1e-13: their noise over the FD step 1e-6 is ~1e-7 of the scale) and against
# the reference shooter's (scipy's DOP853 on NdBSpline's exact partials: an independent integration).
ADAPTIVE_VAR_TOL = 1e-6  # relative to max |d(x, y, chi)/d chi0| at the end (measured: 3e-10 .. 1.2e-7)
JUMPS = [("two-hills", {}),  # spline: the matrix A jumps at every knot line crossed
         ("two-hills-flight-path-excess", {}),  # spline and the exterior penalty's band edges
         ("two-hills-flight-path-excess", {"terrain.exact": True})]  # the band edges alone


def _adaptive_end_sensitivity(shooter, chi0, t_end, **opts):
    tr = shooter.shoot(chi0, variational=True, integrator="adaptive", stop_at_closest=False, t_max=t_end, **opts)
    assert tr.status == "time-limit"
    return tr, np.array([tr.dxy_dchi0[-1, 0], tr.dxy_dchi0[-1, 1], tr.dchi_dchi0[-1]])


@pytest.mark.parametrize("name, over", JUMPS)
def test_adaptive_variational_equations_across_knot_lines_and_the_band(name, over):
    """d(x, y, chi)/d chi0 of the adaptive integrator where the right-hand side's Jacobian jumps
    (third partials of the spline at knot lines) or the right-hand side itself does (chi_dot at
    the exterior penalty's band edge, where the states take the saltation jump)."""
    case = load_case(name, over)
    k = EulerKernel(case)
    opts = dict(integrator="adaptive", stop_at_closest=False, t_max=0.9, rtol=1e-13, atol=1e-13)
    chi0, d = -0.05, VARIATIONAL_FD_STEP
    tr, var = _adaptive_end_sensitivity(k, chi0, 0.9, rtol=1e-13, atol=1e-13)
    p, m = k.shoot(chi0 + d, **opts), k.shoot(chi0 - d, **opts)
    fd = np.array([p.x[-1] - m.x[-1], p.y[-1] - m.y[-1], p.chi[-1] - m.chi[-1]]) / (2 * d)
    np.testing.assert_allclose(var, fd, rtol=0, atol=ADAPTIVE_VAR_TOL * np.abs(fd).max())
    if case.formulation.has_kink:  # the path does cross the band's edge
        band = model.band_edge_function(case.formulation)
        jets = model.fields_jet(case, tr.x, tr.y)
        sg = np.array([float(band(np.array([x, y, c]), j, case.K, case.vmax)[0])
                       for x, y, c, j in zip(tr.x, tr.y, tr.chi, jets)])
        outside = np.abs(sg) > np.sin(case.formulation.excess_max)
        assert np.count_nonzero(np.diff(outside.astype(int))) >= 1


@pytest.mark.slow
@pytest.mark.parametrize("name, over", JUMPS)
def test_adaptive_variational_equations_meet_the_reference_shooters(name, over):
    """The same sensitivities from the reference shooter (which steps piece by piece across the
    band and takes the same jump, integrated by scipy)."""
    case = load_case(name, over)
    _, var = _adaptive_end_sensitivity(EulerKernel(case), -0.05, 0.5, rtol=1e-13, atol=1e-13)
    _, ref = _adaptive_end_sensitivity(ReferenceShooter(case), -0.05, 0.5)
    np.testing.assert_allclose(var, ref, rtol=0, atol=ADAPTIVE_VAR_TOL * np.abs(ref).max())


@pytest.mark.parametrize("law", ["exact", "paper"])
@pytest.mark.parametrize("name", ["two-hills", "two-hills-wind"])
def test_variational_equations_match_finite_differences(name, law):
    """d(x, y, chi)/d chi0 on the fixed Kutta-Merson grid (node times i*dt do not depend on
    chi0) against central differences of whole trajectories."""
    case = load_case(name)
    k = EulerKernel(case, heading_rate=law)
    opts = dict(stop_at_closest=False, t_max=0.8)
    tr = k.shoot(0.3, variational=True, **opts)
    plain = k.shoot(0.3, **opts)
    np.testing.assert_allclose(tr.x, plain.x, rtol=0, atol=VAR_PLAIN_TOL)
    h = VARIATIONAL_FD_STEP
    p, m = k.shoot(0.3 + h, **opts), k.shoot(0.3 - h, **opts)
    assert tr.t.size == p.t.size == m.t.size
    fd = np.column_stack([(p.x - m.x) / (2 * h), (p.y - m.y) / (2 * h)])
    scale = np.abs(fd).max()
    assert scale > 0.1
    np.testing.assert_allclose(tr.dxy_dchi0, fd, rtol=0, atol=VARIATIONAL_FD_TOL * scale)
    np.testing.assert_allclose(tr.dchi_dchi0, (p.chi - m.chi) / (2 * h), rtol=0,
                               atol=VARIATIONAL_FD_TOL * np.abs(tr.dchi_dchi0).max())
    assert tr.dxy_dchi0[0].tolist() == [0.0, 0.0] and tr.dchi_dchi0[0] == 1.0


# ------------------------------------------------------------------ batching
@pytest.mark.parametrize("integrator", SCHEMES)
def test_fan_and_misses_equal_repeated_shoot(hills, integrator):
    k = EulerKernel(hills)
    chis = np.linspace(-math.pi, math.pi, 23)
    fan = k.fan(chis, integrator=integrator)
    m = k.misses(chis, integrator=integrator)
    for i, c in enumerate(chis):
        one = k.shoot(c, integrator=integrator)
        for f in ("t", "x", "y", "chi", "J"):
            np.testing.assert_array_equal(getattr(fan[i], f), getattr(one, f))
        assert fan[i].status == one.status
        assert m["status"][i] == kmod.STATUSES.index(one.status)
        if one.approaches:
            a = one.first_approach
            assert (m["miss"][i], m["t"][i], m["x"][i], m["y"][i], m["J"][i]) == (a.miss, a.t, a.x, a.y, a.J)
        else:  # no approach: the miss is undefined, t, x, y, J are those at termination
            assert np.isnan(m["miss"][i])
            assert (m["t"][i], m["x"][i], m["y"][i], m["J"][i]) == (one.tf, one.x[-1], one.y[-1], one.J_final)
    assert {"closest", "left-terrain"} <= {t.status for t in fan}


def test_misses_counts_every_approach():
    """stop_at_closest=False: the run goes on to the boundary and counts the approaches (flat
    terrain: due +x passes the goal once, due -y never)."""
    k = EulerKernel(load_case("flat"))
    m = k.misses([0.0, math.pi / 2], stop_at_closest=False)
    assert m["n_approaches"].tolist() == [1, 0]
    assert m["status"].tolist() == [1, 1]


def test_misses_reports_later_approaches(hills):
    """approaches=k: the first k closest approaches of each heading, as the fan records them."""
    k = EulerKernel(hills)
    chis = np.linspace(-math.pi, math.pi, 40, endpoint=False)
    m = k.misses(chis, stop_at_closest=False, approaches=3)
    fan = k.fan(chis, stop_at_closest=False)
    assert max(len(t.approaches) for t in fan) >= 2  # some paths pass the goal twice
    for i, tr in enumerate(fan):
        for j in range(3):
            if j < len(tr.approaches):
                a = tr.approaches[j]
                assert (m["approach_miss"][i, j], m["approach_t"][i, j], m["approach_J"][i, j]) == (a.miss, a.t, a.J)
            else:
                assert np.isnan(m["approach_miss"][i, j])
    # stopping at the third approach gives the same first three, and ends there
    s = k.misses(chis, approaches=3, stop_after=3)
    for key in ("approach_miss", "approach_t", "approach_J"):
        np.testing.assert_array_equal(s[key], m[key])
    three = m["n_approaches"] >= 3
    assert three.any()
    assert np.all(s["status"][three] == 0) and np.all(s["t_end"][three] == m["approach_t"][three, 2])


def test_bad_options_list_the_valid_ones(hills):
    with pytest.raises(ValueError, match="exact, paper"):
        EulerKernel(hills, heading_rate="printed")
    k = EulerKernel(hills)
    with pytest.raises(ValueError, match="kutta-merson, adaptive"):
        k.shoot(0.0, integrator="rk4")


def test_missing_compiler_is_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.setenv("CC", "no-such-cc-for-tfcheck")
    monkeypatch.setenv("TFCHECK_CACHE", str(tmp_path))  # nothing cached: it must compile
    with pytest.raises(CompilerNotFoundError, match="no-such-cc-for-tfcheck"):
        EulerKernel(load_case("flat"))


# ------------------------------------------------------------------ spline knot lines
ADAPTIVE_SMOOTH_TOL = 1e-11  # length: residual of the miss from its tangent over +-1e-7 rad


def test_adaptive_miss_is_smooth_across_spline_knots(hills):
    """The bicubic spline's third partials jump at knot lines, so the right-hand side has kinks
    there; the adaptive integrator ends its steps on knot lines. Without that, the miss of the
    adaptive integrator at rtol 1e-12 is noisy at ~5e-9 in chi0 (measured), too rough for a 1e-10
    search; with it the miss is smooth to rounding."""
    k = EulerKernel(hills)
    d = np.linspace(-1e-7, 1e-7, 11)
    m = k.misses(0.808 + d, integrator="adaptive")["miss"]
    assert np.all(np.isfinite(m))
    fit = np.polyfit(d, m, 1)
    assert abs(fit[0]) > 1.0  # the miss does depend on chi0
    assert np.abs(m - np.polyval(fit, d)).max() < ADAPTIVE_SMOOTH_TOL


def test_adaptive_converges_with_tolerance_on_spline(hills):
    """rtol 1e-12 against rtol 1e-13 on the spline terrain: J and the end point agree to ~1e-13."""
    k = EulerKernel(hills)
    opts = dict(stop_at_closest=False, t_max=0.8, integrator="adaptive")
    a = k.shoot(0.3, **opts)
    b = k.shoot(0.3, rtol=1e-13, atol=1e-15, **opts)
    assert abs(a.J_final - b.J_final) < ADAPTIVE_SELF_TOL
    assert math.hypot(a.x[-1] - b.x[-1], a.y[-1] - b.y[-1]) < ADAPTIVE_SELF_TOL


ADAPTIVE_KNOT_NFEV = 8000  # right-hand sides for the path below at rtol 1e-12 (measured 5065)


def test_adaptive_cuts_trial_steps_at_knot_lines_before_judging_them(hills):
    """A trial step across a knot line is cut at the line before its error is judged: the kink
    inside the uncut step inflates the estimate (judged uncut, the steps were rejected 8.8 times
    per crossing and this path took 12559 evaluations). The same solution as at rtol 1e-14, to
    1e-12 in J and 1e-10 in the miss."""
    k = EulerKernel(hills)
    a = k.shoot(0.808, integrator="adaptive")
    b = k.shoot(0.808, integrator="adaptive", rtol=1e-14, atol=1e-14)
    assert a.nfev < ADAPTIVE_KNOT_NFEV
    assert abs(a.approaches[0].J - b.approaches[0].J) < 1e-12
    assert abs(a.approaches[0].miss - b.approaches[0].miss) < 1e-10


def test_fan_survives_a_full_path_buffer(hills, monkeypatch):
    """A path buffer too small for the fan (or even for one path) is resumed and regrown: the
    same numbers as one call."""
    k = EulerKernel(hills)
    chis = np.linspace(-1.0, 1.0, 9)
    whole = k.fan(chis)
    monkeypatch.setattr(kmod, "PATH_ROWS_MAX", 40)  # fewer rows than one path (~100 nodes)
    parts = k.fan(chis)
    assert [t.status for t in parts] == [t.status for t in whole]
    for a, b in zip(parts, whole):
        np.testing.assert_array_equal(a.x, b.x)
        np.testing.assert_array_equal(a.J, b.J)


def test_miss_sign_convention_on_flat_terrain():
    """Increasing chi(0) raises the signed miss: on flat terrain miss = d sin(chi0 - chi_goal)."""
    c = load_case("flat")
    k = EulerKernel(c)
    d = np.hypot(c.goal[0] - c.start[0], c.goal[1] - c.start[1])
    chi_goal = -np.arctan2(c.goal[1] - c.start[1], c.goal[0] - c.start[0])
    delta = np.array([-0.01, 0.0, 0.02])
    m = k.misses(chi_goal + delta)["miss"]
    np.testing.assert_allclose(m, d * np.sin(delta), atol=1e-13)


def test_threaded_batches_are_bitwise_single_threaded(monkeypatch):
    """Scans run on several threads; each heading is computed by the same code, so every output
    equals the one-thread run bit for bit."""
    k = EulerKernel(load_case("two-hills"))
    chis = np.linspace(-np.pi, np.pi, 101)[1:]
    monkeypatch.setattr(kmod, "THREADS", 1)
    a = k.misses(chis, stop_at_closest=False, approaches=3, stop_after=3)
    monkeypatch.setattr(kmod, "THREADS", 3)
    b = k.misses(chis, stop_at_closest=False, approaches=3, stop_after=3)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_stop_after_per_heading_equals_separate_batches(hills):
    """stop_after given per heading: each heading's approaches, status and end equal (bit for bit)
    those of a batch run with that heading's stop_after, so brackets of different approaches can
    share one batched call."""
    k = EulerKernel(hills)
    chis = np.linspace(-math.pi, math.pi, 30, endpoint=False)
    each = np.arange(chis.size) % 3 + 1
    mixed = k.misses(chis, stop_at_closest=False, approaches=3, stop_after=each)
    for j in (1, 2, 3):
        sel = each == j
        alone = k.misses(chis[sel], stop_at_closest=False, approaches=3, stop_after=j)
        for key in ("approach_miss", "approach_t", "status", "n_approaches", "t_end", "nfev"):
            np.testing.assert_array_equal(mixed[key][sel], alone[key], err_msg=f"{key}, stop_after={j}")
    # stop_after=1 is stop_at_closest
    first = k.misses(chis)
    np.testing.assert_array_equal(k.misses(chis, stop_at_closest=False, stop_after=np.ones(30, int))["miss"],
                                  first["miss"])


@pytest.mark.parametrize("bad, match", [([1, 2], r"one per heading \(3\)"), (0, r"in \[1, 64\]"),
                                        ([1, 2, 99], r"in \[1, 64\]"), (1.5, "integers")])
def test_bad_stop_after_is_a_clear_error(hills, bad, match):
    k = EulerKernel(hills)
    with pytest.raises(ValueError, match=match):
        k.misses([0.0, 0.1, 0.2], stop_at_closest=False, approaches=2, stop_after=bad)


def test_both_shooters_share_one_interface_and_one_rhs_shape(hills):
    """The kernel and the reference shooter are both :class:`indirect.shooter.Shooter`s, and
    their ``rhs`` takes states one per column -- shape (4, n) or (4,) -- and returns that shape
    with the same numbers (the kernel's spline evaluator against scipy's, as above)."""
    from indirect.reference import ReferenceShooter
    from indirect.shooter import Shooter
    k, ref = EulerKernel(hills), ReferenceShooter(hills)
    assert isinstance(k, Shooter) and isinstance(ref, Shooter)
    Z = _states(hills, 30, np.random.default_rng(5)).T  # (4, 30)
    a, b = k.rhs(Z), ref.rhs(Z)
    assert a.shape == b.shape == (4, 30)
    scale = np.maximum(np.abs(b).max(axis=1, keepdims=True), 1.0)
    assert np.all(np.abs(a - b) <= RHS_SPLINE_TOL * scale)
    assert k.rhs(Z[:, 0]).shape == ref.rhs(Z[:, 0]).shape == (4,)
    np.testing.assert_array_equal(k.rhs(Z[:, 0]), a[:, 0])  # one state: the same numbers


def test_every_exported_c_function_has_its_ctypes_signature_declared():
    import re
    src = kmod.KERNEL_C.read_text()
    exported = set(re.findall(r"^(?:int|void|long|double) (tf_\w+)\(", src, re.M))  # not static
    assert exported == set(kmod.SIGNATURES)
    for name, (_, argtypes) in kmod.SIGNATURES.items():  # one ctypes type per C parameter
        params = re.search(rf"^(?:int|void|long|double) {name}\(([^)]*)\)", src, re.M).group(1)
        assert len(argtypes) == params.count(",") + 1, name


def test_a_struct_whose_size_differs_from_the_c_side_is_refused_at_load(hills):
    """load_library checks the mirrors (check_struct_sizes); two of them swapped differ."""
    k = EulerKernel(hills)
    lib = kmod.load_library(k.library_path)  # the mirrors agree with kernel.c
    spline_t, model_t, options_t = kmod.STRUCTS
    assert ctypes.sizeof(spline_t) != ctypes.sizeof(model_t)  # so the swap below is a mismatch
    with pytest.raises(RuntimeError, match="the C structure of _Model has .* bytes, its ctypes mirror"):
        kmod.check_struct_sizes(lib, k.library_path, (model_t, spline_t, options_t))
