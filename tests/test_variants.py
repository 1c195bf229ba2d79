"""The paper's named variants (ocp.variants, ocp.model): constant specific energy (Eq. 16), a
clearance function h_c(x, y), and the flight-path and heading penalties in the integrand of Eq. (17).

Each piece of the maths against an independent value: the running cost's heading derivatives
against central differences of L itself, the generalised costates against H = 0 and H_chi = 0
by AD of H, sin(gamma) against the climb rate of Eqs. (13)-(14) over the speed, the four
heading-rate routes against each other, Legendre-Clebsch H_chichi = L + L_chichi on the
costates, and the energy E = F + V^2 / 2g along an extremal from its path's own finite-difference
speed. The closed forms (the brachistochrone, the penalty on a plane) are in
tests/test_closed_forms.py; both engines on two-hills in tests/test_direct_vs_indirect.py."""
import math
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

from conftest import BASE_CASE, ROOT
from compare.judging.oracles import for_case
from indirect.engine import check_case_options
from ocp import model
from ocp.case import load_case
from ocp.direct import DirectProblem
from ocp.errors import CaseError
from ocp.variants import BASE, Formulation

PENALISED = [Formulation(flight_path=0.3), Formulation(excess_weight=50.0, excess_max=0.05),
             Formulation(heading_weight=0.4, heading_ref=0.2),
             Formulation("energy", 2.0, 1.5, flight_path=0.2, heading_weight=0.1)]
FD_STEP = 1e-5  # rad: central differences of L, truncation ~ h^2 L''' ~ 1e-10, rounding ~ 1e-16 / h
FD_TOL = 1e-8   # above both, for L of order 1


def _points(n=40, seed=3):
    rng = np.random.default_rng(seed)
    return rng.uniform(-0.8, 0.8, n), rng.uniform(-0.8, 0.8, n), rng.uniform(-math.pi, math.pi, n)


def _L_function(form):
    K, M, Fx, Fy, chi = (ca.SX.sym(n) for n in ("K", "M", "Fx", "Fy", "chi"))
    return ca.Function("L", [K, M, Fx, Fy, chi], list(model.running_cost(K, M, Fx, Fy, chi, form)))


@pytest.mark.parametrize("form", PENALISED, ids=lambda f: "+".join(f.names()))
def test_running_cost_derivatives_are_central_differences_of_L(form):
    L = _L_function(form)
    fx, fy, chi = _points()
    h = FD_STEP
    checked = 0
    for a, b, c in zip(fx, fy, chi):
        if form.has_kink:  # away from the kink |gamma| = max, where L_chichi jumps
            s = float(ca.evalf(model.sin_flight_path(a, b, c)[0]))
            if abs(abs(math.asin(s)) - form.excess_max) < 10 * h:
                continue
        l0, l1, l2 = (float(v) for v in L(0.7, 1.2, a, b, c))
        lp, lm = float(L(0.7, 1.2, a, b, c + h)[0]), float(L(0.7, 1.2, a, b, c - h)[0])
        assert abs((lp - lm) / (2 * h) - l1) < FD_TOL * max(1, abs(l1))
        assert abs((lp - 2 * l0 + lm) / h ** 2 - l2) < 1e-4 * max(1, abs(l2))  # h^2 rounding: 1e-16/1e-10
        checked += 1
    assert checked > 20


def test_the_exterior_penalty_is_zero_inside_the_band_and_quadratic_outside():
    form = Formulation(excess_weight=10.0, excess_max=0.1)
    L = _L_function(form)
    for gamma in (0.05, -0.08, 0.25, -0.3):  # on F = tan(theta) x, heading 0 climbs at theta
        th = gamma
        l0 = float(L(0.0, 0.0, math.tan(th), 0.0, 0.0)[0])
        assert l0 == pytest.approx(1 + 10.0 * max(0.0, abs(gamma) - 0.1) ** 2, rel=1e-14, abs=1e-15)


def test_sin_gamma_is_the_climb_rate_over_the_speed():
    fx, fy, chi = _points()
    for a, b, c in zip(fx, fy, chi):
        xd, yd = (float(v) for v in model.velocity(a, b, c, 1.7))
        s, _ = model.sin_flight_path(a, b, c)
        hdot = a * xd + b * yd  # Eq. (13)
        assert float(s) == pytest.approx(hdot / 1.7, rel=1e-13, abs=1e-15)  # Eq. (14): h_dot = V sin(gamma)
        assert math.sqrt(xd ** 2 + yd ** 2 + hdot ** 2) == pytest.approx(1.7, rel=1e-14)  # on the surface


@pytest.mark.parametrize("form", PENALISED, ids=lambda f: "+".join(f.names()))
def test_costates_make_H_and_H_chi_vanish(form):
    lx, ly, K, M, Fx, Fy, chi, V, u, v = (ca.SX.sym(n) for n in ("lx", "ly", "K", "M", "Fx", "Fy", "chi", "V", "u", "v"))
    H = model.hamiltonian(lx, ly, K, M, Fx, Fy, chi, V, u, v, form)
    lam = ca.vertcat(*model.costates(K, M, Fx, Fy, chi, V, u, v, form))
    f = ca.Function("f", [K, M, Fx, Fy, chi, V, u, v],
                    [ca.substitute(ca.vertcat(H, ca.jacobian(H, chi)), ca.vertcat(lx, ly), lam), lam])
    fx, fy, c = _points()
    for a, b, ch in zip(fx, fy, c):
        res, lam_v = f(0.9, 1.1, a, b, ch, 1.3, 0.2, -0.1)
        assert np.abs(np.asarray(res)).max() < 1e-12 * max(1.0, float(np.abs(np.asarray(lam_v)).max()))


@pytest.mark.parametrize("form", PENALISED[:1] + PENALISED[2:], ids=lambda f: "+".join(f.names()))
def test_the_four_heading_rate_routes_agree(form):
    """d/dt H_chi = 0 and the costate equations, each solved for chi_dot (model.heading_rate)."""
    X, Y, chi = ca.SX.sym("X"), ca.SX.sym("Y"), ca.SX.sym("chi")
    fields = model.Fields(lambda x, y: 1.0 + 0.3 * ca.exp(-((x - 0.2) ** 2 + (y + 0.1) ** 2) / 0.1) + 0.1 * x,
                          lambda x, y: 1.0 + 0.3 * ca.exp(-((x - 0.2) ** 2 + (y + 0.1) ** 2) / 0.1) + 0.1 * x,
                          lambda x, y: 0.0 * x, lambda x, y: 0.0 * y)
    rates = [ca.Function(r, [X, Y, chi], [model.heading_rate(fields, X, Y, chi, 1.0, 0.8, r, form)])
             for r in model.HEADING_RATE_ROUTES]
    xs, ys, cs = _points(25)
    for a, b, c in zip(xs * 0.6, ys * 0.6, cs):
        vals = [float(f(a, b, c)) for f in rates]
        if abs(math.sin(c)) < 1e-3:  # the lambda_x route is singular there
            vals.pop(1)
        assert max(vals) - min(vals) < 1e-9 * max(1.0, max(abs(v) for v in vals)), vals


def test_legendre_clebsch_is_L_plus_L_chichi_on_the_costates():
    form = Formulation(flight_path=0.3, heading_weight=0.2)
    diag = model.diagnostics_function(form)
    L = _L_function(form)
    rng = np.random.default_rng(5)
    for _ in range(20):
        jet = np.zeros(len(model.JET_NAMES))
        jet[:6] = rng.uniform(-0.5, 0.5, 6)
        jet[0] = jet[6] = 1.0 + rng.uniform(0, 0.5)  # F = M
        jet[7:9] = jet[1:3]
        chi = rng.uniform(-math.pi, math.pi)
        d = diag.call({"state": ca.DM([0.0, 0.0, chi]), "jet": ca.DM(jet), "K": 0.6, "V": 1.0})
        l0, _, l2 = (float(v) for v in L(0.6, jet[6], jet[1], jet[2], chi))
        assert float(d["H_chichi"]) == pytest.approx(l0 + l2, rel=1e-12)  # Eq. (31) generalised
        assert abs(float(d["H"])) < 1e-13 and abs(float(d["H_chi"])) < 1e-13


def test_the_energy_is_constant_along_an_extremal():
    """E = F + V^2 / 2g with V the path's own speed in space, by differences of its nodes."""
    from indirect.engine import solve_indirect
    case = load_case("two-hills", {"vehicle.speed": "energy", "vehicle.energy": 2.1, "vehicle.gravity": 1.0,
                                   "vehicle.vmin": 0.5})
    res = solve_indirect(case, n_scan=36, conjugate=False, paper_delta=False, approaches=1, fan=False)
    assert res.success, res.message
    tr = res.extremals[0].path
    t, x, y = np.asarray(tr["t"]), np.asarray(tr["x"]), np.asarray(tr["y"])
    h = np.asarray(case.F(x, y), float)
    mid = slice(1, -1)
    speed = np.sqrt(sum(((a[2:] - a[:-2]) / (t[2:] - t[:-2])) ** 2 for a in (x, y, h)))
    E = h[mid] + speed ** 2 / 2.0
    dt = np.diff(t).max()
    assert np.abs(E - 2.1).max() < 50 * dt ** 2, np.abs(E - 2.1).max()  # central differences: O(dt^2)


def test_base_is_the_default_and_names_nothing():
    case = load_case("two-hills")
    assert case.formulation == BASE and case.formulation.is_base and BASE.names() == []
    assert "penalties" not in case.to_dict() and set(case.to_dict()["vehicle"]) == {"vmax", "vmin"}
    assert case.max_speed == case.vmax


def test_a_clearance_function_adds_to_the_terrain():
    flat = load_case("flat")
    lifted = load_case("flat", {"clearance": "0.05 + 0.02*x"})
    x, y = np.array([0.1, 0.5, 0.9]), np.array([0.3, 0.5, 0.7])
    assert np.allclose(np.asarray(lifted.F(x, y)) - np.asarray(flat.F(x, y)), 0.05 + 0.02 * x, rtol=0, atol=1e-14)
    assert lifted.to_dict()["clearance"] == "0.05 + 0.02*x"


def test_closed_forms_are_withheld_from_a_changed_formulation():
    assert for_case(load_case("plane-k0")) is not None
    assert for_case(load_case("plane-k0", {"penalties": {"flight_path": 0.1}})) is None
    assert for_case(load_case("plane-k0", {"K": 0.5})) is None
    assert for_case(load_case("brachistochrone", {"vehicle.energy": 1.7}))["J"] > 0
    assert for_case(load_case("brachistochrone", {"penalties": {"heading": {"weight": 0.1}}})) is None


def test_the_printed_law_and_speed_control_refuse_a_variant():
    case = load_case("brachistochrone")
    with pytest.raises(ValueError, match="Eq. 25 as printed.*energy"):
        check_case_options(case, "paper")
    check_case_options(case, "exact")
    with pytest.raises(ValueError, match="speed_control"):
        DirectProblem(case, speed_control=True)


ENERGY = BASE_CASE.replace("vmax = 1.0", 'vmax = 1.0\nspeed = "energy"\nenergy = 2.0\ngravity = 1.0')
BAD = [
    ("energy below the terrain", ENERGY.replace("energy = 2.0", "energy = 1.5"), "vehicle.energy",
     "must exceed the surface height F everywhere"),
    ("a stall", ENERGY.replace("vmax = 1.0", "vmax = 1.0\nvmin = 1.0"), "vehicle.vmin", "the vehicle would stall"),
    ("energy without gravity", ENERGY.replace("gravity = 1.0", ""), "vehicle.gravity", "missing required field"),
    ("gravity not positive", ENERGY.replace("gravity = 1.0", "gravity = 0"), "vehicle.gravity", "must be > 0"),
    ("energy without the energy law", BASE_CASE.replace("vmax = 1.0", "vmax = 1.0\nenergy = 2.0"), "vehicle.energy",
     'applies only with speed = "energy"'),
    ("an unknown speed law", BASE_CASE.replace("vmax = 1.0", 'vmax = 1.0\nspeed = "fast"'), "vehicle.speed",
     "'fast'"),
    ("a negative weight", BASE_CASE + "[penalties]\nflight_path = -1.0\n", "penalties.flight_path", "must be >= 0"),
    ("an excess band of zero", BASE_CASE + "[penalties]\nflight_path_excess = { weight = 1.0, max = 0.0 }\n",
     "penalties.flight_path_excess.max", "must be in (0, pi/2)"),
    ("an excess without max", BASE_CASE + "[penalties]\nflight_path_excess = { weight = 1.0 }\n",
     "penalties.flight_path_excess.max", "missing required field"),
    ("an unknown penalty", BASE_CASE + "[penalties]\nbank = 1.0\n", "penalties.bank", "unknown"),
    ("a heading penalty not a table", BASE_CASE + "[penalties]\nheading = 1.0\n", "penalties.heading",
     "must be a table"),
    ("a clearance that is no expression", BASE_CASE.replace("K = 0.5", 'K = 0.5\nclearance = "x +"'), "clearance",
     "cannot parse"),
]


@pytest.mark.parametrize("label, text, fld, needle", BAD, ids=[b[0] for b in BAD])
def test_bad_variant_input(write_case, label, text, fld, needle):
    with pytest.raises(CaseError) as err:
        load_case(write_case(text))
    assert err.value.field == fld, str(err.value)
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_cli_bad_variant_exits_2_with_one_line(write_case, tmp_path):
    p = write_case(BAD[0][1])
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "compare.cli", "run", str(p), "--out", str(out)],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert "vehicle.energy: " in r.stderr and not out.exists()


@pytest.mark.parametrize("chi0", [-3.002, -2.897])
def test_both_shooters_stop_where_legendre_clebsch_fails(chi0):
    """w = 2 on two-hills (H_chichi > 0 for every heading needs w < about 0.23): from (0.25, 0.6)
    these headings reach H_chichi = 0 within 0.05 time units. Both shooters stop there, at the
    same time, and report why; the adaptive paths end close to H_chichi = 0."""
    from indirect.kernel import EulerKernel
    from indirect.reference import ReferenceShooter
    from indirect.trajectory import LEGENDRE_FAILS
    case = load_case("two-hills", {"penalties": {"flight_path": 2.0}, "start": [0.25, 0.6]})
    ends = []
    for shooter in (EulerKernel(case), ReferenceShooter(case)):
        tr = shooter.shoot(chi0, integrator="adaptive", stop_at_closest=False)
        assert tr.status == "failed" and LEGENDRE_FAILS in tr.message
        assert 0 < tr.conditions()["H_chichi_min"] < 1e-3
        ends.append(tr.tf)
    assert 0 < ends[0] < 0.05 and abs(ends[0] - ends[1]) < 1e-9


def test_a_path_clear_of_the_region_runs_to_its_closest_approach():
    from indirect.kernel import EulerKernel
    case = load_case("two-hills", {"penalties": {"flight_path": 2.0}, "start": [0.25, 0.6]})
    tr = EulerKernel(case).shoot(1.2, integrator="adaptive")
    assert tr.status == "closest" and tr.conditions()["H_chichi_min"] > 0.1


def test_the_judge_refuses_a_variant_it_cannot_price():
    from compare.paths.judge import judge_path
    with pytest.raises(CaseError) as err:
        judge_path(load_case("brachistochrone"), {"x": [0.8, 0.8], "y": [0.1, 0.9]})
    assert err.value.field == "case" and "energy variant is not priced" in str(err.value)
