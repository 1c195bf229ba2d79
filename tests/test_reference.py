"""The reference shooter: events located precisely against closed forms on flat terrain, the
variational matrix against finite differences, the MX case-field right-hand side against the
jet form, and the reference against the compiled kernel."""
import math

import numpy as np
import pytest

from ocp import model
from ocp.case import load_case
from indirect.options import INTEGRATORS
from indirect.reference import ReferenceShooter
from compare.judging import oracles
from tests.indirect_helpers import make_shooter, modified_case

EVENT_TOL = 1e-12  # event times/positions on flat terrain: rounding of the located root
FD_STEP = 1e-6  # central-difference step for the variational matrix A
FD_TOL = 1e-8  # |A - A_fd|: O(FD_STEP^2) truncation and rounding/FD_STEP
KERNEL_AGREE = 1e-9  # relative J between the reference (DOP853) and kernel (DP5(4)) at rtol 1e-12


@pytest.fixture(scope="module")
def flat():
    return load_case("flat")


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_closest_approach_at_the_goal_on_flat_terrain(flat, integrator):
    o = oracles.for_case(flat)
    tr = ReferenceShooter(flat).shoot(o["chi0"], integrator=integrator)
    a = tr.first_approach
    assert tr.status == "closest"
    assert abs(a.t - o["tf"]) < EVENT_TOL and abs(tr.tf - o["tf"]) < EVENT_TOL
    assert abs(a.J - o["J"]) < EVENT_TOL * 10
    assert math.hypot(a.x - flat.goal[0], a.y - flat.goal[1]) < EVENT_TOL
    assert abs(a.miss) < EVENT_TOL


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_signed_miss_and_leaving_the_terrain(flat, integrator):
    """A heading 0.1 rad above the goal's (chi lower = counter-clockwise): the goal is on the
    right, so the miss is negative and equals -|d| sin(0.1); the path then leaves at x = 1."""
    o = oracles.for_case(flat)
    d = math.hypot(flat.goal[0] - flat.start[0], flat.goal[1] - flat.start[1])
    sh = ReferenceShooter(flat)
    tr = sh.shoot(o["chi0"] - 0.1, integrator=integrator, stop_at_closest=False)
    assert tr.approaches[0].miss == pytest.approx(-d * math.sin(0.1), abs=EVENT_TOL)
    assert tr.status == "left-terrain"
    # the straight line from start at textbook angle theta hits the first boundary
    th = -(o["chi0"] - 0.1)
    s = min((1.0 - flat.start[0]) / math.cos(th), (1.0 - flat.start[1]) / math.sin(th))
    assert tr.x[-1] == pytest.approx(flat.start[0] + s * math.cos(th), abs=EVENT_TOL)
    assert tr.y[-1] == pytest.approx(flat.start[1] + s * math.sin(th), abs=EVENT_TOL)
    assert tr.tf == pytest.approx(s / flat.vmax, abs=EVENT_TOL)


def test_time_limit(flat):
    tr = ReferenceShooter(flat).shoot(2.0, integrator="adaptive", t_max=0.05)
    assert tr.status == "time-limit" and tr.tf == 0.05


@pytest.mark.parametrize("name", ["two-hills", "two-hills-wind", "sphere", "zermelo-shear"])
@pytest.mark.parametrize("law", ["exact", "paper"])
def test_variational_matrix_against_finite_differences(name, law):
    sh = ReferenceShooter(load_case(name), law)
    rng = np.random.default_rng(3)
    for _ in range(5):
        z = np.array([rng.uniform(0.05, 0.95), rng.uniform(0.05, 0.95), rng.uniform(-3, 3), 0.0])
        A = sh.jacobian(z)[0]
        Afd = np.zeros((3, 3))
        for k in range(3):
            dz = np.zeros(4)
            dz[k] = FD_STEP
            Afd[:, k] = (sh.rhs(z + dz) - sh.rhs(z - dz))[:3] / (2 * FD_STEP)
        assert np.abs(A - Afd).max() < FD_TOL * max(1.0, np.abs(A).max())


def test_case_field_rhs_matches_jet_rhs():
    """The MX right-hand side through casadi.bspline equals the jet form of ocp.model."""
    case = load_case("two-hills-wind")
    sh = ReferenceShooter(case)
    rhs = model.euler_rhs_function()
    rng = np.random.default_rng(4)
    for _ in range(20):
        z = np.array([rng.uniform(0.05, 0.95), rng.uniform(0.05, 0.95), rng.uniform(-3, 3), 0.0])
        jet = model.fields_jet(case, np.array(z[0]), np.array(z[1]))
        ref = np.asarray(rhs(z[:3], jet, case.K, case.vmax), float).ravel()
        np.testing.assert_allclose(sh.rhs(z), ref, rtol=1e-12, atol=1e-12)


def test_reference_agrees_with_kernel_on_two_hills():
    case = load_case("two-hills")
    ref, ker = ReferenceShooter(case), make_shooter(case, "kernel")
    chi0 = 0.8081473909171316  # the cheapest extremal's heading (see test_search)
    a = ref.shoot(chi0, integrator="adaptive").first_approach
    b = ker.shoot(chi0, integrator="adaptive").first_approach
    assert abs(a.J - b.J) < KERNEL_AGREE * a.J
    assert math.hypot(a.x - b.x, a.y - b.y) < 1e-8
    # the fixed-step integrator: same method and steps, so the step-end nodes agree to rounding; the
    # event points come from different in-step interpolants (cubic Hermite here), O(h^4) apart
    ta, tb = ref.shoot(chi0, steps=100), ker.shoot(chi0, steps=100)
    n = min(ta.t.size, tb.t.size) - 1
    assert np.abs(ta.t[:n] - tb.t[:n]).max() < 1e-13
    assert np.abs(ta.x[:n] - tb.x[:n]).max() < 1e-12 and np.abs(ta.J[:n] - tb.J[:n]).max() < 1e-12
    a, b = ta.first_approach, tb.first_approach
    assert abs(a.J - b.J) < 1e-9 and math.hypot(a.x - b.x, a.y - b.y) < 1e-9


def test_batched_misses_equal_single_shots():
    case = modified_case("sphere", goal=[-0.2, 1.0])
    sh = ReferenceShooter(case)
    chis = np.array([-2.0, 0.3, 1.1, 2.9])
    m = sh.misses(chis, steps=50)
    for i, c in enumerate(chis):
        a = sh.shoot(c, steps=50).first_approach
        if a is None:
            assert np.isnan(m["miss"][i])
        else:
            assert m["miss"][i] == a.miss and m["J"][i] == a.J


def test_later_approaches_match_the_kernel():
    """misses(..., stop_at_closest=False, approaches=3): the same first three closest approaches
    as the kernel on the sphere (Kutta-Merson; the in-step interpolants differ at O(h^4))."""
    case = modified_case("sphere", goal=[-1.5, -0.9])
    chis = np.array([-1.77, 1.37, 2.5])
    a = ReferenceShooter(case).misses(chis, steps=100, stop_at_closest=False, approaches=3, t_max=25.0)
    b = make_shooter(case, "kernel").misses(chis, steps=100, stop_at_closest=False, approaches=3, t_max=25.0)
    assert np.array_equal(np.isnan(a["approach_miss"]), np.isnan(b["approach_miss"]))
    assert np.isfinite(a["approach_miss"]).sum() >= 6
    np.testing.assert_allclose(a["approach_miss"], b["approach_miss"], atol=1e-8, equal_nan=True)
    np.testing.assert_allclose(a["approach_J"], b["approach_J"], atol=1e-8, equal_nan=True)


def test_per_heading_stop_after_matches_the_kernel():
    """stop_after one per heading: the reference cuts each run at its own j-th approach (later
    ones are NaN) as the kernel does, within the integrators' interpolation difference."""
    case = modified_case("sphere", goal=[-1.5, -0.9])
    chis = np.array([-1.77, 1.37, 2.5, -1.77])
    each = np.array([1, 2, 3, 2])
    kw = dict(steps=100, stop_at_closest=False, approaches=3, t_max=25.0, stop_after=each)
    a = ReferenceShooter(case).misses(chis, **kw)
    b = make_shooter(case, "kernel").misses(chis, **kw)
    assert np.array_equal(np.isnan(a["approach_miss"]), np.isnan(b["approach_miss"]))
    assert np.isnan(a["approach_miss"][0, 1:]).all() and np.isnan(a["approach_miss"][3, 2])
    full = ReferenceShooter(case).misses(chis, steps=100, stop_at_closest=False, approaches=3, t_max=25.0)
    expected = np.minimum(full["n_approaches"], each).tolist()
    assert expected == [1, 2, 1, 2]  # the third heading passes the goal once before t_max
    assert a["n_approaches"].tolist() == b["n_approaches"].tolist() == expected
    np.testing.assert_allclose(a["approach_miss"], b["approach_miss"], atol=1e-8, equal_nan=True)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_path_runs_stop_at_their_jth_approach(integrator):
    """shoot(..., stop_after=j), both shooters: the path ends at the j-th closest approach (status
    "closest", j approaches recorded, the last node is that approach), which is the j-th approach
    of the run that does not stop; the shooters agree within their integrators' difference. A j that
    is not one positive int is refused."""
    case = modified_case("sphere", goal=[-1.5, -0.9])
    for name in ("reference", "kernel"):
        sh = make_shooter(case, name)
        full = sh.shoot(-1.77, integrator=integrator, stop_at_closest=False, t_max=25.0)
        assert len(full.approaches) >= 2
        tr = sh.shoot(-1.77, integrator=integrator, stop_after=2, t_max=25.0)
        a = tr.approaches[-1]
        assert tr.status == "closest" and len(tr.approaches) == 2
        assert (tr.t[-1], tr.x[-1], tr.y[-1], tr.J[-1]) == pytest.approx((a.t, a.x, a.y, a.J), abs=EVENT_TOL)
        assert (a.t, a.x, a.y, a.miss) == pytest.approx(
            (full.approaches[1].t, full.approaches[1].x, full.approaches[1].y, full.approaches[1].miss),
            abs=EVENT_TOL)
        if name == "reference":
            ref = a
    assert (a.t, a.miss, a.J) == pytest.approx((ref.t, ref.miss, ref.J), abs=1e-8)
    for bad in (0, [1, 2], 1.5):
        with pytest.raises(ValueError, match="stop_after"):
            make_shooter(case, "kernel").shoot(-1.77, stop_after=bad)


def test_kutta_merson_is_fourth_order():
    """Merson's method is order 4 (the paper's "fifth-order" holds for linear problems only): the
    state at a fixed time on zermelo-shear (chi varies) against the adaptive solution; measured
    orders 4.0001 and 3.996 for 10 -> 20 -> 40 steps per T_ref."""
    case = load_case("zermelo-shear")
    sh = ReferenceShooter(case)
    ref = sh.shoot(-0.8, integrator="adaptive", stop_at_closest=False, t_max=0.6)
    errs = []
    for steps in (10, 20, 40):
        tr = sh.shoot(-0.8, steps=steps, stop_at_closest=False, t_max=0.6)
        errs.append(math.hypot(tr.x[-1] - ref.x[-1], tr.y[-1] - ref.y[-1]) + abs(tr.chi[-1] - ref.chi[-1]))
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    assert all(3.7 < p < 4.3 for p in orders), orders
