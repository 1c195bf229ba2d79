"""The direct engine against independent values: closed forms (compare/judging/oracles.py and costates
derived here), collocation theory (quadrature exactness, convergence orders), symmetry, the
paper's V = vmax claim (Eqs. 26-28) and H = 0 (Eq. 22)."""
import json
import math

import casadi as ca
import numpy as np
import pytest

from compare.judging import oracles
from ocp.case import load_case, parse_case
from ocp.direct.collocation import Coefficients
from ocp.direct.options import WITH_DEGREE
from ocp.direct import (DirectProblem, DirectSolution, bent_guess, same_solution, solve_direct,
                        straight_line_guess)
from compare.bench.direct import plain_rk4_defect
from ocp.direct.options import SPEED_AT_BOUND_REL
from ocp.io import dumps_json

CLOSED_REL = 1e-9  # required: J and tf within this of the closed forms after refinement
COSTATE_ABS = 1e-6  # required: costates within this of the exact ones (they are O(1) here)


# ------------------------------------------------------------------ problem factories
def two_hills_exact():
    """two-hills with its closed-form terrain (smooth to all orders: the convergence-order case)."""
    return load_case("two-hills", {"terrain.exact": True})


def one_hill_symmetric():
    """One hill centred on the start-goal line, symmetric about y = 0.5: the line over the hill
    is a stationary point by symmetry (a saddle), and the two ways around are mirror minima."""
    return parse_case({"name": "one-hill", "K": 0.99, "start": [0.1, 0.5], "goal": [0.9, 0.5],
                       "vehicle": {"vmax": 1.0},
                       "terrain": {"kind": "gaussians", "extent": [[0, 1], [0, 1]], "spacing": 0.02,
                                   "base": 1.0, "exact": True,
                                   "hills": [{"height": 0.6, "x": 0.5, "y": 0.5, "sigma2": 0.03}]}})


def _closed_form(name):
    """The shipped closed-form case and its oracle (compare.judging.oracles.for_case)."""
    c = load_case(name)
    return c, oracles.for_case(c)


def _best(result):
    assert result.success, result.message
    return result.solutions[0]


def assert_closed_form(sol, o, rel=CLOSED_REL):
    """The one shared assertion: J and tf against a closed form."""
    assert sol.success and sol.status == "Solve_Succeeded"
    assert abs(sol.J - o["J"]) <= rel * o["J"], (sol.J, o["J"])
    assert abs(sol.tf - o["tf"]) <= rel * o["tf"], (sol.tf, o["tf"])


# ------------------------------------------------------------------ collocation coefficients
@pytest.mark.parametrize("scheme", WITH_DEGREE)
@pytest.mark.parametrize("d", [1, 2, 3, 4, 5])
def test_coefficients_against_casadi_and_exactness(scheme, d):
    co = Coefficients(scheme, d)
    np.testing.assert_allclose(co.tau_c, ca.collocation_points(d, scheme), atol=1e-14)
    # quadrature exact to degree 2d-1 (Gauss) / 2d-2 (Radau)
    top = 2 * d - 1 if scheme == "legendre" else 2 * d - 2
    for k in range(top + 1):
        assert abs(co.B[1:] @ co.tau_c ** k - 1.0 / (k + 1)) < 1e-13
    # C differentiates and D extrapolates every polynomial of degree <= d exactly
    for k in range(d + 1):
        vals = co.tau ** k
        np.testing.assert_allclose(vals @ co.C, k * co.tau_c ** max(k - 1, 0) if k else 0 * co.tau_c, atol=1e-11)
        assert abs(vals @ co.D - 1.0) < 1e-11


def test_spline_lookup_matches_the_model_terrain():
    """Surface.casadi_expr's binary knot search evaluates the very spline of Surface.casadi_function."""
    c = load_case("two-hills")
    x, y = ca.MX.sym("x"), ca.MX.sym("y")
    ours = ca.Function("f", [x, y], [ca.vertcat(e := c.F.casadi_expr(x, y), ca.gradient(e, ca.vertcat(x, y)))])
    ref_e = c.F.casadi_function()(x, y)
    ref = ca.Function("g", [x, y], [ca.vertcat(ref_e, ca.gradient(ref_e, ca.vertcat(x, y)))])
    pts = np.random.default_rng(0).uniform(0.0, 1.0, (2, 200))
    a, b = np.asarray(ours.map(200)(pts[0], pts[1])), np.asarray(ref.map(200)(pts[0], pts[1]))
    assert np.max(np.abs(a - b)) < 1e-13
    assert np.max(np.abs(a[0] - c.F(pts[0], pts[1]))) < 1e-13  # and scipy's spline


# ------------------------------------------------------------------ closed forms
# (J and tf after refinement on every closed form, both schemes: tests/test_closed_forms.py)


@pytest.mark.parametrize("scheme", WITH_DEGREE)
def test_costates_flat(scheme):
    """Flat terrain: lambda = -L/V * unit direction (oracles.flat), at every collocation point."""
    c, o = _closed_form("flat")
    sol = DirectProblem(c, transcription=scheme, intervals=10).solve()
    assert np.max(np.abs(sol.costates["lambda_x"] - o["lambda"][0])) < COSTATE_ABS
    assert np.max(np.abs(sol.costates["lambda_y"] - o["lambda"][1])) < COSTATE_ABS


@pytest.mark.parametrize("scheme", WITH_DEGREE)
def test_costates_constant_wind(scheme):
    """Zermelo with a constant current: with e the unit air heading, H = 1 + lambda . (V e + w)
    = 0 and H_chi = 0 give lambda = -e / (V + e . w), constant (derived here, not from ocp.model)."""
    c, o = _closed_form("zermelo-constant")
    e = np.array([math.cos(o["chi0"]), -math.sin(o["chi0"])])  # chi positive toward -y (Eq. 12)
    w = np.array([c.wind["u"], c.wind["v"]])
    lam = -e / (c.vmax + e @ w)
    sol = _best(solve_direct(c, transcription=scheme, intervals=8, guesses=[straight_line_guess(c)],
                             second_order=False))
    assert np.max(np.abs(sol.costates["lambda_x"] - lam[0])) < COSTATE_ABS
    assert np.max(np.abs(sol.costates["lambda_y"] - lam[1])) < COSTATE_ABS


def test_costates_shear_current():
    """Zermelo with u = s y (Bryson & Ho Sec. 2.7): lambda_x is constant (x does not appear in
    H), lambda_x = -cos(theta0) / (V + s y0 cos(theta0)) from H = 0 at t = 0."""
    c, o = _closed_form("zermelo-shear")
    s = float(c.wind_u(0.0, 1.0))
    th0 = -o["chi0"]
    lam_x = -math.cos(th0) / (c.vmax + s * c.start[1] * math.cos(th0))
    sol = _best(solve_direct(c, intervals=8, guesses=[straight_line_guess(c)], second_order=False))
    assert np.max(np.abs(sol.costates["lambda_x"] - lam_x)) < COSTATE_ABS
    assert sol.hamiltonian_max_abs < 1e-7 and sol.h_chi_max_abs < 1e-8


# ------------------------------------------------------------------ convergence orders
def _order(case, scheme, d, Ns, J_ref, guess=None):
    errs = []
    for N in Ns:
        s = DirectProblem(case, transcription=scheme, degree=d, intervals=N).solve(guess=guess)
        assert s.success
        errs.append(abs(s.J - J_ref) / J_ref)
    e = np.array(errs)
    return np.polyfit(np.log(Ns), np.log(e), 1)[0] * -1, e


@pytest.mark.parametrize("scheme,d,Ns,expected", [
    ("legendre", 1, (4, 8, 16), 2), ("legendre", 2, (2, 4, 8), 4),
    ("radau", 2, (4, 8, 16), 3), ("radau", 3, (2, 4, 8), 5)])
def test_convergence_order_zermelo_shear(scheme, d, Ns, expected):
    """Curved closed form: J error ~ h^(2d) for Legendre, h^(2d-1) for Radau (collocation doc)."""
    c, o = _closed_form("zermelo-shear")
    p, e = _order(c, scheme, d, Ns, o["J"])
    assert abs(p - expected) < 0.2, (p, e)


@pytest.fixture(scope="module")
def two_hills_exact_reference():
    c = two_hills_exact()
    s = DirectProblem(c, degree=4, intervals=50).solve(guess=bent_guess(c, -0.3))
    s = DirectProblem(c, degree=5, intervals=120).solve(guess=s)  # J error ~1e-13
    assert s.success
    return c, s


@pytest.mark.parametrize("scheme,d,Ns,lo,hi", [
    ("legendre", 2, (16, 32, 64), 3.5, 4.5),  # theory 2d = 4
    ("legendre", 3, (12, 24, 48), 5.5, 6.8),  # theory 2d = 6
    # Radau: theory guarantees 2d-1 (met exactly on zermelo-shear above); on two-hills the
    # fitted order over these meshes is about 2d (d=2: 4.1-4.5, d=3: 5.7-5.9) because the
    # h^(2d-1) term is small there (test_radau_two_hills_is_asymptotically_order_2d_minus_1),
    # so only ">= 2d-1" is asserted
    ("radau", 2, (16, 32, 64), 2.8, 4.8),
    ("radau", 3, (12, 24, 48), 4.8, 6.5),
])
def test_convergence_order_two_hills(two_hills_exact_reference, scheme, d, Ns, lo, hi):
    """A curved case with a smooth (closed-form) terrain: the measured order of J against N."""
    c, ref = two_hills_exact_reference
    p, e = _order(c, scheme, d, Ns, ref.J, guess=ref)
    assert lo <= p <= hi, (p, e)
    assert np.all(np.diff(e) < 0)


def test_radau_two_hills_is_asymptotically_order_2d_minus_1(two_hills_exact_reference):
    """Radau d = 2 on two-hills: the slope fitted over N = 16-64 reads about 4 = 2d, one more
    than theory's 2d-1 = 3. The errors are e(N) = a/N^4 + b/N^3 with b of the opposite sign and
    about 170 times smaller than a (measured a = -0.339, b = 0.00199): the h^3 term overtakes
    the h^4 term only near N = 170, so it is theory's order, seen before its asymptote. The model
    fitted to N = 32, 64, 128 predicts e(16) to 1% (measured 0.9%)."""
    c, ref = two_hills_exact_reference
    Ns = np.array([16, 32, 64, 128])
    e = np.array([(DirectProblem(c, transcription="radau", degree=2, intervals=int(N)).solve(guess=ref).J - ref.J)
                  / ref.J for N in Ns])
    fit = Ns[1:]
    a, b = np.linalg.lstsq(np.column_stack([fit ** -4.0, fit ** -3.0]) / e[1:, None], np.ones(3), rcond=None)[0]
    assert a < 0 < b
    assert 120 < -a / b < 240  # where b/N^3 overtakes a/N^4
    assert (a / 16 ** 4 + b / 16 ** 3) / e[0] == pytest.approx(1.0, abs=0.03)


@pytest.mark.parametrize("scheme", WITH_DEGREE)
@pytest.mark.parametrize("d", [2, 3, 4])
def test_schemes_and_degrees_converge_on_two_hills(two_hills_exact_reference, scheme, d):
    c, ref = two_hills_exact_reference
    s = DirectProblem(c, transcription=scheme, degree=d, intervals=16).solve(guess=bent_guess(c, -0.3))
    assert s.success and abs(s.J - ref.J) < 1e-4 * ref.J
    assert s.defect_max < 1e-4 and s.defect_integration_error < 0.1 * s.defect_max


def test_a_posteriori_defect_shrinks_with_the_mesh(two_hills_exact_reference):
    """Legendre d = 3: the local defect is O(h^(d+1)) at least; doubling N divides it by >= 8."""
    c, ref = two_hills_exact_reference
    d1 = DirectProblem(c, intervals=16).solve(guess=ref).defect_max
    d2 = DirectProblem(c, intervals=32).solve(guess=ref).defect_max
    assert d2 < d1 / 8


# ------------------------------------------------------------------ the paper's claims
DEFECT_LOOP_RTOL = 1e-13  # the engine's RK4 (a mapaccum of one substep over all intervals)
#   against a plain loop of the same RK4: the same function evaluations, so rounding only


@pytest.mark.parametrize("name, opts", [("two-hills", {}), ("two-hills-wind", {"transcription": "hermite-simpson"}),
                                        ("two-hills-threat", {"speed_control": True, "transcription": "radau"})])
def test_a_posteriori_defect_is_rk4_through_each_interval(name, opts):
    """The engine's defect (one RK4 substep over every interval at once, repeated by a mapaccum,
    on the velocity alone, built once per case and N) equals the plain per-substep loop of the
    same RK4 on the engine's dynamics (compare.bench.direct.plain_rk4_defect): spline terrain, winds,
    a threat with speed control, three transcriptions."""
    c = load_case(name)
    P = DirectProblem(c, intervals=12, **opts)
    s = P.solve()
    d_ref, e_ref = plain_rk4_defect(P, s, c.K)
    d, e = s.defect, s.defect_integration_error
    assert np.all(np.abs(d - d_ref) <= DEFECT_LOOP_RTOL * np.abs(d_ref).max()), np.abs(d - d_ref).max()
    assert abs(e - e_ref) <= DEFECT_LOOP_RTOL * np.abs(d_ref).max(), (e, e_ref)
    assert P.points.cache and DirectProblem(c, intervals=12, **opts).points is P.points  # built once per case


@pytest.mark.parametrize("name, opts", [("two-hills", {}), ("two-hills-threat", {"transcription": "trapezoidal"}),
                                        ("jacksboro", {"speed_control": True})])
def test_compiled_defect_is_the_mx_form_bitwise(name, opts, monkeypatch):
    """The compiled RK4 of the defect (ocp.direct.compiled: CasADi's C of the case's own
    velocity, a C loop and knot search) gives the MX form's numbers to the bit, on a threat
    with clearance and a DEM lattice too."""
    from ocp.direct import compiled, postprocess
    c = load_case(name)
    s = DirectProblem(c, intervals=20, **opts).solve()
    assert compiled.kernel(DirectProblem(c, intervals=20, **opts).points) is not None
    compiled = s.defect_of()
    monkeypatch.setattr(postprocess, "COMPILED", False)
    mx = s.defect_of()
    assert np.array_equal(compiled[0], mx[0]) and compiled[1] == mx[1]


@pytest.mark.parametrize("name, opts", [("two-hills", {}), ("jacksboro", {"speed_control": True})])
def test_compiled_point_functions_give_the_same_solve_bitwise(name, opts, monkeypatch):
    """IPOPT's derivative callbacks on the compiled point functions (ocp.direct.compiled:
    CasADi's C of dq and hq, the scaling an input) give CasADi's SX values to the bit at random
    points, and the whole solve the same iterates, multipliers and iteration count."""
    from ocp.direct import compiled, pointwise
    c = load_case(name)
    pointwise.clear_models()
    P1 = DirectProblem(c, intervals=30, **opts)
    got = compiled.point_functions(P1.points)
    assert got is not None and all(a is b for a, b in zip(P1.points.derivative_functions(), got))
    rng = np.random.default_rng(1)
    row = np.asarray(c.F.cell_table()[2][rng.integers(0, 50, 1)].T)
    z = np.r_[rng.uniform(0.2, 0.8, 2), rng.normal(), [0.9] * (P1.points.nz - 3)]
    args = [z, 1.1, c.K, 1.0, row]
    for sx, ext, extra in ((P1.points.dq, got[0], []), (P1.points.hq, got[1], [rng.normal(size=3)])):
        ins = [ca.DM(a) for a in args + extra] + [P1.points.scaling]
        for a, b in zip(sx.call(ins), ext.call(ins)):
            assert np.array_equal(np.asarray(a), np.asarray(b))
    s1 = P1.solve()
    monkeypatch.setattr(pointwise, "COMPILED", False)
    pointwise.clear_models()
    P0 = DirectProblem(c, intervals=30, **opts)
    assert all(a is b for a, b in zip(P0.points.derivative_functions(), (P0.points.dq, P0.points.hq)))
    s0 = P0.solve()
    assert np.array_equal(s0.w, s1.w) and np.array_equal(s0.lam_g, s1.lam_g) and s0.iterations == s1.iterations
    pointwise.clear_models()


def test_defect_without_a_compiler_runs_the_mx_form(tmp_path, monkeypatch):
    """No C compiler (CC names none, an empty cache): kernel() and point_functions() say None, the
    defect is the MX form's; cases not covered (a closed form, a wind) also say None."""
    from ocp.direct import compiled, pointwise
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    monkeypatch.setenv("TFCHECK_CACHE", str(tmp_path / "cache"))
    compiled.clear_libraries()
    pointwise.clear_models()
    try:
        c = load_case("two-hills")
        P = DirectProblem(c, intervals=10)
        assert compiled.kernel(P.points) is None and compiled.point_functions(P.points) is None
        d, err = P.solve().defect_of()
        ref = plain_rk4_defect(P, P.solve(), c.K)
        assert np.all(np.abs(d - ref[0]) <= DEFECT_LOOP_RTOL * np.abs(ref[0]).max()) and np.isfinite(err)
        for name in ("flat", "two-hills-wind"):  # a closed form, a wind: their expressions are code
            points = DirectProblem(load_case(name), intervals=4).points
            assert compiled.kernel(points) is None and compiled.point_functions(points) is None
    finally:  # the next tests load their libraries, and build their point models, afresh
        compiled.clear_libraries()
        pointwise.clear_models()


def test_hamiltonian_vanishes_on_two_hills():
    """Free final time: H = 0 along the extremal (Eq. 22), H_chi = 0 (Eq. 21)."""
    c = load_case("two-hills")
    sol = _best(solve_direct(c, intervals=25, guesses=[bent_guess(c, -0.3)], second_order=False))
    assert sol.refine_converged
    assert sol.hamiltonian_max_abs < 1e-5  # L ~ 1 here
    assert sol.h_chi_max_abs < 1e-8
    assert sol.mesh[-1]["hamiltonian_max_abs"] < sol.mesh[0]["hamiltonian_max_abs"]


def test_speed_control_stays_at_vmax():
    """With V a control in [vmin, vmax], the solution flies at vmax (Eqs. 26-28): the switching
    function S = dH/dV is negative everywhere, so the upper bound is active."""
    c = load_case("two-hills")
    r = solve_direct(c, intervals=20, speed_control=True, refine=False)
    assert len(r.solutions) == 3
    for s in r.solutions:
        assert s.success
        assert np.min(s.path["V"]) >= c.vmax * (1 - SPEED_AT_BOUND_REL)
        assert s.speed["S_max"] < 0
        assert s.to_json()["speed"]["at_vmax"]
    free = r.solutions[0]
    fixed = _best(solve_direct(c, intervals=20, refine=False, guesses=[free]))
    assert abs(free.J - fixed.J) < 1e-8 * fixed.J


# ------------------------------------------------------------------ minima, saddles, merging
def test_multistart_finds_mirror_minima_and_a_saddle():
    c = one_hill_symmetric()
    r = solve_direct(c, intervals=20, refine=False, bend_amounts=(0.15, 0.3), skew_peaks=())
    assert r.success and len(r.attempts) == 5 and len(r.solutions) == 3
    a, b, saddle = r.solutions
    # the two ways round are mirror images: equal J, y -> 1 - y
    assert abs(a.J - b.J) < 1e-9 * a.J
    np.testing.assert_allclose(a.path["y"], 1.0 - b.path["y"], atol=1e-6)
    assert a.is_local_min and b.is_local_min
    assert a.reduced_hessian["min_eig"] > 0 and b.reduced_hessian["min_eig"] > 0
    # the straight line over the hill: IPOPT reports success, the reduced Hessian says saddle
    assert saddle.success and saddle.guess == "straight"
    np.testing.assert_allclose(saddle.path["y"], 0.5, atol=1e-9)
    assert saddle.reduced_hessian["min_eig"] < 0 and saddle.reduced_hessian["n_negative"] == 1
    assert saddle.is_local_min is False and saddle.J > a.J
    # merging: the +/- bends of each side landed on the same solution
    idx = {x["guess"]: x["solution"] for x in r.attempts}
    assert idx["bent +0.15"] == idx["bent +0.3"] != idx["bent -0.15"] == idx["bent -0.3"]
    assert not same_solution(a, b, c)


def test_two_hills_three_minima_positive_reduced_hessian():
    """South of both hills, between them, north of both: three strict local minima; the third
    is found only from a start bulging early (skew_peaks)."""
    c = load_case("two-hills")
    r = solve_direct(c, intervals=20, refine=False)
    assert len(r.solutions) == 3 and len(r.attempts) == 11
    assert r.solutions[0].J < r.solutions[1].J < r.solutions[2].J
    for s in r.solutions:
        assert s.is_local_min and s.reduced_hessian["min_eig"] > 0
    mid = [float(np.interp(0.5, s.path["x"], s.path["y"])) for s in r.solutions]
    assert mid[0] < 0.3 and 0.5 < mid[1] < 0.7 and mid[2] > 0.75  # y at x = 0.5
    found = {x["guess"] for x in r.attempts if x.get("solution") == 2}
    assert found == {"bent +0.5 peak 0.3"}, found
    few = solve_direct(c, intervals=20, refine=False, skew_peaks=(), second_order=False)
    assert len(few.solutions) == 2


# ------------------------------------------------------------------ guesses and re-solves
def test_warm_start_and_given_path_and_heading_wrap():
    c = load_case("two-hills")
    P = DirectProblem(c, intervals=20)
    cold = P.solve(guess=bent_guess(c, -0.3))
    warm = P.solve(warm_start=cold)
    assert warm.success and warm.iterations <= 3 and abs(warm.J - cold.J) < 1e-10 * cold.J
    path = {k: cold.path[k] for k in ("t", "x", "y", "chi")}
    given = P.solve(guess=path)  # primal only (IPOPT's cold mode): the same minimum
    assert given.success and abs(given.J - cold.J) < 1e-10 and same_solution(given, cold, c)
    wrapped = P.solve(guess=dict(path, chi=path["chi"] + 6 * math.pi))
    assert abs(wrapped.J - cold.J) < 1e-10
    assert -math.pi < wrapped.path["chi"][1] <= math.pi
    assert np.max(np.abs(np.diff(wrapped.path["chi"]))) < 1.0  # unwrapped along the path
    # a solution on another mesh as the guess (multipliers interpolated)
    fine = DirectProblem(c, intervals=40).solve(guess=cold)
    assert fine.success and fine.iterations <= 6


def test_failure_is_a_result_not_an_exception():
    c = load_case("two-hills")
    r = solve_direct(c, intervals=20, max_iter=2)
    assert not r.success and r.status == -1 and "no start converged" in r.message
    assert len(r.solutions) == len(r.attempts) == 11
    for s in r.solutions:
        assert not s.success and s.status == "Maximum_Iterations_Exceeded" and s.iterations == 2
        assert s.is_local_min is False and np.isfinite(s.J)
    json.loads(dumps_json(r.to_json()))


def test_a_start_over_its_wall_time_cap_is_a_failed_attempt_with_that_status():
    """IPOPT's max_wall_time per solve: every start of a 1e-4 s cap stops at its first
    iterations (a start takes 20-40 ms here) and says so; the default cap lets them converge."""
    c = load_case("two-hills")
    r = solve_direct(c, intervals=20, max_wall_time=1e-4, refine=False)
    assert not r.success and r.status == -1
    assert {a["status"] for a in r.attempts} == {"Maximum_WallTime_Exceeded"}
    assert all(not a["success"] for a in r.attempts)
    ok = solve_direct(c, intervals=20, refine=False, second_order=False)
    assert ok.success and ok.options["max_wall_time"] == 60.0


def test_unknown_options_list_the_valid_ones():
    c = load_case("flat")
    with pytest.raises(ValueError, match="valid options:.*refine_tol.*transcription"):
        solve_direct(c, transcripton="radau")
    with pytest.raises(ValueError, match="did you mean 'transcription'"):
        DirectProblem(c, transcripton="radau")
    with pytest.raises(ValueError, match="one of trapezoidal, hermite-simpson, legendre, radau"):
        DirectProblem(c, transcription="lobatto")
    with pytest.raises(ValueError, match="warm_start"):
        DirectProblem(c, intervals=5).solve(warm_start=DirectProblem(c, intervals=6).solve())


def test_json_schema_and_sorting():
    c = load_case("two-hills")
    r = solve_direct(c, intervals=20, refine=False)
    d = json.loads(dumps_json(r.to_json()))
    keys = {"J", "tf", "success", "status", "iterations", "intervals", "degree", "reduced_hessian_min_eig",
            "hamiltonian_max_abs", "path", "costates", "mesh"}
    assert [s["J"] for s in d["solutions"]] == sorted(s["J"] for s in d["solutions"])
    for s in d["solutions"]:
        assert keys <= set(s)
        assert set(s["path"]) == {"t", "x", "y", "chi", "V"}
        assert set(s["costates"]) == {"t", "lambda_x", "lambda_y"}
        n = len(s["path"]["t"])
        assert all(len(v) == n for v in s["path"].values()) and n == 20 * 4 + 1
        assert len(s["costates"]["t"]) == 20 * 3
        assert s["path"]["x"][0] == pytest.approx(c.start[0], abs=1e-12)
        assert s["path"]["y"][-1] == pytest.approx(c.goal[1], abs=1e-12)
        assert np.all(np.diff(s["path"]["t"]) > 0)


def test_radau_path_has_no_duplicate_nodes():
    c = load_case("flat")
    s = DirectProblem(c, transcription="radau", intervals=5).solve()
    assert len(s.path["t"]) == 5 * 3 + 1 and np.all(np.diff(s.path["t"]) > 0)
    assert s.path["t"][-1] == pytest.approx(s.tf)
    assert isinstance(s, DirectSolution)


def test_figures(tmp_path):
    from compare.figures.case import plot_direct, plot_mesh_convergence
    c = load_case("two-hills")
    r = solve_direct(c, intervals=20, refine_tol=1e-6, second_order=False)
    for f, args in ((plot_direct, (c, r)), (plot_mesh_convergence, (r,))):
        p = tmp_path / f"{f.__name__}.png"
        assert f(*args, p) == p
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000


def test_refine_by_degree():
    c, o = _closed_form("zermelo-shear")
    r = solve_direct(c, intervals=4, degree=2, refine_by="degree", guesses=[straight_line_guess(c)],
                     second_order=False)
    sol = _best(r)
    assert sol.refine_converged and [m["degree"] for m in sol.mesh] == list(range(2, 2 + len(sol.mesh)))
    assert all(m["intervals"] == 4 for m in sol.mesh)
    assert_closed_form(sol, o)


def test_indirect_trajectory_as_guess():
    """An indirect ``Trajectory`` (t, x, y, chi arrays) is accepted as a guess."""
    from indirect.trajectory import Trajectory
    c = load_case("two-hills")
    ref = DirectProblem(c, intervals=20).solve(guess=bent_guess(c, -0.3))
    p = ref.path
    tr = Trajectory(chi0=float(p["chi"][0]), t=p["t"], x=p["x"], y=p["y"], chi=p["chi"],
                    J=np.zeros_like(p["t"]), status="closest")
    sol = DirectProblem(c, intervals=30).solve(guess=tr)
    assert sol.success and sol.guess == "trajectory" and same_solution(sol, ref, c)


def test_guess_with_costates_uses_them():
    """A path with costates (here a coarser solution's, as a plain dict) starts IPOPT's warm mode:
    a handful of iterations instead of a cold start's, and the same minimum."""
    c = load_case("two-hills")
    coarse = DirectProblem(c, intervals=20).solve(guess=bent_guess(c, -0.3))
    P = DirectProblem(c, intervals=40)
    path = {k: coarse.path[k] for k in ("t", "x", "y", "chi")}
    cold = P.solve(guess=path)
    warm = P.solve(guess=dict(path, costates=coarse.costates))
    assert warm.success and same_solution(warm, cold, c) and abs(warm.J - cold.J) < 1e-10
    assert warm.iterations <= 6 < cold.iterations
    with pytest.raises(ValueError, match="costates need keys"):
        P.solve(guess=dict(path, costates={"t": [0, 1]}))


def test_legendre_clebsch_h_chichi_equals_the_integrand():
    """Eq. (31): along an extremal without wind H_chichi = (1-K) + K F > 0, here evaluated from
    the multiplier costates and compared with scipy's spline at the collocation points."""
    c = load_case("two-hills")
    P = DirectProblem(c, intervals=40)
    s = P.solve(guess=bent_guess(c, -0.3))
    Xc = P.origin[:, None] + P.L_s * P.layout.unpack(s.w)["Xc"]
    L = (1 - c.K) + c.K * c.F(Xc[0], Xc[1])
    assert np.max(np.abs(s.h_chichi - L)) < 1e-4 and np.min(s.h_chichi) > 0
    assert s.to_json()["h_chichi_min"] == pytest.approx(float(np.min(s.h_chichi)))


def test_K_is_a_parameter_of_the_built_nlp():
    """One NLP, re-solved for several weights K (Eq. 17): flat terrain, J = ((1-K) + K F) |d| / V."""
    c, _ = _closed_form("flat")
    P = DirectProblem(c, intervals=6)
    for K in (0.0, 0.3, 1.0):
        o = oracles.flat(c.start, c.goal, c.vmax, K, c.terrain.params["base"])
        s = P.solve(K=K)
        assert_closed_form(s, o, rel=1e-12)
    with pytest.raises(ValueError, match="0 <= K <= 1"):
        P.solve(K=1.5)


def test_the_result_records_the_tolerances_in_effect_a_callers_override_included():
    from ocp.direct import DirectTolerances
    c = load_case("flat")
    r = solve_direct(c, guesses=[straight_line_guess(c)], refine=False, second_order=False,
                     refine_tol=1e-6, ipopt_options={"constr_viol_tol": 1e-10})
    assert r.tolerances == DirectTolerances(refine_tol=1e-6, ipopt_constr_viol_tol=1e-10)
    assert DirectTolerances().ipopt_tol == 1e-11 and r.tolerances.ipopt_tol == 1e-11  # the default held
    out = json.loads(json.dumps(r.to_json()))
    assert out["tolerances"]["refine_tol"] == 1e-6 and out["tolerances"]["ipopt_constr_viol_tol"] == 1e-10


# The assembled derivatives and CasADi's AD of the same NLP differ only in the order of the same
# floating-point operations: measured <= 2e-16 of the largest entry on the four cases below.
ASSEMBLY_RTOL = 1e-12


@pytest.mark.parametrize("name, speed_control", [("two-hills", False), ("two-hills-wind", True), ("sphere", False),
                                                 ("zermelo-shear", True)])
def test_assembled_derivatives_equal_casadi_ad_of_the_nlp(name, speed_control):
    """IPOPT's gradient, constraint Jacobian and Hessian of the Lagrangian, assembled from the
    per-point SX derivatives (ocp.direct.pointwise), equal CasADi's own AD of the same NLP
    (nlpsol's generated functions) at a perturbed point with random multipliers: spline and
    closed-form terrains, winds, a separate masking M, speed control."""
    P = DirectProblem(load_case(name), intervals=6, speed_control=speed_control)
    w, _ = P.initial_point()
    w = w + 1e-3 * np.random.default_rng(1).normal(size=w.size)
    p = np.array([P.case.K, 1.0])
    lam = np.random.default_rng(2).normal(size=P.ng)
    auto = ca.nlpsol("auto", "ipopt", P.nlp, {"ipopt": {"print_level": 0, "sb": "yes"}, "print_time": False})
    for ours, theirs, args in [(P.derivatives["grad_f"], "nlp_grad_f", (w, p)),
                               (P.derivatives["jac_g"], "nlp_jac_g", (w, p)),
                               (P.derivatives["hess_lag"], "nlp_hess_l", (w, p, 1.0, lam))]:
        a = [np.asarray(ca.densify(r)) for r in (ours(*args) if ours.n_out() > 1 else [ours(*args)])]
        b = [np.asarray(ca.densify(r)) for r in (auto.get_function(theirs)(*args) if ours.n_out() > 1
                                                 else [auto.get_function(theirs)(*args)])]
        for x, y in zip(a, b):
            assert x.shape == y.shape and np.abs(x - y).max() <= ASSEMBLY_RTOL * np.abs(y).max(), theirs


def _without_times(d):
    if isinstance(d, dict):
        return {k: _without_times(v) for k, v in d.items() if k != "solve_time"}
    if isinstance(d, list):
        return [_without_times(v) for v in d]
    return d


@pytest.mark.parametrize("name", ["zermelo-shear", pytest.param("two-hills", marks=pytest.mark.slow)])
def test_threads_change_nothing(name, monkeypatch):
    """solve_direct on two worker threads (independent starts and refinements on shared
    problems, each solve with an IPOPT solver of its own, the refinement levels built ahead by
    an idle worker) gives bitwise the result of one thread, every number of its JSON but the
    wall-clock solve times (two-hills: 11 starts, 3 minima)."""
    import json

    from ocp.direct import driver
    case = load_case(name)
    out = []
    for threads in (1, 2):
        monkeypatch.setattr(driver, "THREADS", threads)
        out.append(json.dumps(_without_times(driver.solve_direct(case).to_json()), sort_keys=True))
    assert out[0] == out[1]


def test_a_refinement_whose_hamiltonian_stalls_stops():
    """The stall rule (ocp.direct.driver._stalled, REFINE_STALL_RATIO = 2): max |H| above its
    target and not halved over two refinements stops the refinement; an extremal's |H| falling
    at order 1 (by 4 over two doublings) or a met target does not; without a |H| target, never."""
    from ocp.direct.driver import _stalled
    rows = lambda H: [{"success": True, "hamiltonian_rel": h} for h in H]  # noqa: E731
    o = {"refine_hamiltonian_tol": 1e-5}
    assert _stalled(rows([1.6, 0.84, 1.5]), o)  # a zig-zag over the hill (two-hills-flight-path-bound)
    assert not _stalled(rows([4e-3, 2e-3, 1e-3]), o)  # order 1: 4x over two doublings
    assert not _stalled(rows([1e-4, 9e-5, 9e-6]), o)
    assert not _stalled(rows([2e-5, 2e-5, 9e-6]), o)  # the target met
    assert not _stalled(rows([1.6, 1.5]), o)  # two levels: no two refinements to compare
    assert not _stalled(rows([1.6, 0.84, 1.5]), {"refine_hamiltonian_tol": None})
