"""Conjugate points: the rigorous D(t) test against the sphere's antipode (do Carmo: every great
circle from p refocuses at -p/|p|^2 at J = pi), none on flat terrain, D(t) from the variational
equations against finite differences, and the paper's Eq. (32) measured: its O(eps^3) scaling
and where its zeros fall compared with D's."""
import math

import numpy as np
import pytest

from ocp.case import load_case
from indirect import conjugate as cj
from compare.judging import oracles
from tests.indirect_helpers import SHOOTERS, SHOOTERS_SLOW_REFERENCE, make_shooter

LOCATION_TOL = 1e-6  # length units: conjugate point against the antipode (the engine's stated accuracy)
J_TOL = 1e-6  # J at the conjugate point against pi
# max |D_fd - D_var| / max |D_var| for central differences of step h in chi0: O(h^2) truncation
# plus rounding / h. Measured: two-hills (bicubic spline, third partials jump at knots, so the
# truncation term is large) 3e-9 at h = 1e-6 but 2e-6 at h = 1e-5; sphere (smooth, long paths)
# 7e-9 at h = 1e-5 but 2e-7 at h = 1e-6 (rounding).
FD_REL_TOL = 1e-7
EQ32_SLOPE_TOL = 0.02  # on d log|Delta| / d log eps, expected 3

# (chi0, tf): extremals from the sphere's start that pass the antipode inside the extent
SPHERE_RUNS = [(2.3, 3.5), (3.0, 4.0)]


@pytest.fixture(scope="module")
def sphere():
    return load_case("sphere")


@pytest.mark.parametrize("shooter", SHOOTERS_SLOW_REFERENCE)
@pytest.mark.parametrize("chi0,tf", SPHERE_RUNS)
def test_sphere_conjugate_point_is_the_antipode(sphere, shooter, chi0, tf):
    sh = make_shooter(sphere, shooter)
    o = oracles.sphere_conjugate_point(sphere.start)
    res = cj.conjugate_test(sh, chi0, tf)
    assert res.success and not res.local_min
    assert len(res.points) == 1  # the next refocusing (at p itself) is beyond tf
    p = res.first
    assert math.hypot(p.x - o["x"], p.y - o["y"]) < LOCATION_TOL
    s = sh.shoot(chi0, integrator="adaptive", stop_at_closest=False, t_max=p.time)
    assert abs(s.J[-1] - o["J"]) < J_TOL


@pytest.mark.parametrize("shooter", SHOOTERS)
def test_flat_terrain_has_no_conjugate_point(shooter):
    case = load_case("flat")
    o = oracles.for_case(case)
    res = cj.conjugate_test(make_shooter(case, shooter), o["chi0"], o["tf"])
    assert res.success and res.local_min and not res.points
    # D(t) = +V^2 t on flat terrain: r = r0 + V t (cos chi, -sin chi), r_chi0 = V t (-sin, -cos)
    np.testing.assert_allclose(res.D, case.vmax ** 2 * res.t, rtol=1e-9, atol=1e-13)


@pytest.mark.parametrize("shooter", SHOOTERS_SLOW_REFERENCE)
@pytest.mark.parametrize("name,chi0,tf,h", [("two-hills", 0.8081473909171316, 1.0030189357545163, 1e-6),
                                            ("two-hills", -0.7240951982779444, 1.3599247775033187, 1e-6),
                                            ("sphere", 2.3, 3.5, 1e-5)])
def test_variational_D_against_finite_differences(shooter, name, chi0, tf, h):
    sh = make_shooter(load_case(name), shooter)
    t, D_fd, D_var = cj.finite_difference_determinant(sh, chi0, tf, h)
    assert t.size > 100
    assert np.abs(D_fd - D_var).max() < FD_REL_TOL * np.abs(D_var).max()


@pytest.mark.parametrize("mode", ["heading", "costate"])
def test_eq32_scales_as_eps_cubed(sphere, mode):
    """The two runs of Eq. (32) perturb the same single parameter chi(0), so their first-order
    differences are collinear: Delta = O(eps^3). Measured slopes 3.0000 (heading) and 3.0006
    (costate) between eps = 1e-3 and 1e-4."""
    sh = make_shooter(sphere, "kernel")
    chi0, tf = SPHERE_RUNS[0]
    d3 = cj.paper_delta(sh, chi0, tf, 1e-3, mode=mode)
    d4 = cj.paper_delta(sh, chi0, tf, 1e-4, mode=mode)
    k = 200
    slope = math.log10(abs(d3.delta[k] / d4.delta[k]))
    assert abs(slope - 3.0) < EQ32_SLOPE_TOL
    # and the zeros do not move with eps: they are zeros of det[r_chi0, r_chi0chi0]
    assert d3.zeros and d3.zeros == d4.zeros


def test_eq32_zero_is_not_the_conjugate_point(sphere):
    """Measured: along chi0 = 2.3 Eq. (32) vanishes at t = 2.1737 (J = 3.0206 < pi), 0.23 time
    units before the true conjugate point (the antipode, t = 2.4047)."""
    sh = make_shooter(sphere, "kernel")
    chi0, tf = SPHERE_RUNS[0]
    pd = cj.paper_delta(sh, chi0, tf, 1e-4)
    res = cj.conjugate_test(sh, chi0, tf)
    assert len(pd.zeros) == 1 and len(res.points) == 1
    assert pd.zeros[0] == pytest.approx(2.1737, abs=0.003)  # node-interval resolution
    assert res.first.time == pytest.approx(2.4047130705, abs=1e-8)
    assert res.first.time - pd.zeros[0] > 0.2
