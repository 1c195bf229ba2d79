"""What a case may hold: the limits a problem must stay within to be solved, checked on its
lattice after it is built (each failure a :class:`~ocp.errors.CaseError` naming the field).

Every check here is bad input that would otherwise reach the engines: an integrand that is not positive
(Eq. 31), winds as fast as the vehicle, surfaces that are not finite, magnitudes that overflow
the model, lattices too large to build, goals on the terrain's edge.
"""
import math

import numpy as np

from .errors import CaseError
from .model import sin_flight_path

# The positivity of (1-K) + K*M (Eq. 31: H_chichi = that integrand) and the wind bound
# |w| < vmax are checked on the lattice; values within this margin of the bound are rejected too.
POSITIVITY_MARGIN = 1e-12
# The largest lattice accepted: 1001 x 1001 points. What a lattice costs before the first solve is
# the direct engine's cell table (ocp.terrain: 20 numbers a lattice cell, built in NumPy) and the
# CasADi lookup table that holds it, both growing with the cells. Measured (two-hills, DirectProblem
# at N = 50 in a fresh process, on 2 cores under a load average of 9-11): 0.67 s and 80 MB peak at
# 201 x 201; 1.65 s (the cell table 0.73 s, CasADi's table of it 1.05 s) and 150 MB at 401 x 401;
# 24.5 s and 0.43 GB at 801 x 801; at this limit 31.6 s and 0.64 GB (loading the case 3.4 s, the
# indirect kernel 1.0 s of it).
MAX_LATTICE_POINTS = 1001 * 1001
_COST_REF_POINTS, _COST_REF_SECONDS, _COST_REF_GB = 1001 * 1001, 32.0, 0.64  # the measurement at the limit
# Magnitudes the model can hold: heights, slopes on the lattice, speeds and coordinates up to
# this size. The exact heading-rate law and the costates (Eqs. 20-25) multiply up to three such
# factors (e.g. (1 + Fx^2 + Fy^2)^(3/2), V^2 Fxx), which stay below 1e300 < 1.8e308; beyond it
# the engines would overflow to inf with pages of warnings instead of answers.
MAX_MAGNITUDE = 1e100
# A goal on the terrain's edge is refused, and one closer to it than this fraction of the extent's
# diagonal is warned about (Case.warnings; `tfcheck validate` and `run` print them): the indirect
# engine's paths stop at the edge, before their closest approach to such a goal, so its extremals
# may not be found (measured on two-hills' unit square: a goal 1e-7 inside the edge finds no
# bracket and the run ends "disagree"; 1e-3 inside, 0.07 % of the diagonal, it agrees).
GOAL_EDGE_FRACTION = 0.01
# Start and goal closer than this fraction of the extent's diagonal are refused: the indirect
# engine's Kutta-Merson step is T_ref / steps with T_ref = |goal - start| / vmax, so a
# trajectory to the default tf_max (10 diagonals' flight) takes 100 * 10 / fraction steps at the
# default 100 steps per T_ref: 1e6 at this fraction, the kernel's step budget
# (indirect.kernel.MAX_STEPS); closer goals would end every scan at the budget.
MIN_SEPARATION_FRACTION = 1e-3
# fan.headings above this are refused: each fan path is kept whole in result.json and drawn
# (two-hills: 36 paths are 0.34 MB of result.json, so 3600, a tenth of a degree apart, are ~34 MB).
MAX_FAN_HEADINGS = 3600


def extent_diagonal(extent):
    """Length of the diagonal of ``extent`` = ((xmin, xmax), (ymin, ymax))."""
    (x0, x1), (y0, y1) = extent
    return math.hypot(x1 - x0, y1 - y0)


def check_lattice_size(nx, ny, field):
    """CaseError naming ``field`` when an nx x ny lattice is above :data:`MAX_LATTICE_POINTS`,
    with what it would cost."""
    n = nx * ny
    if n <= MAX_LATTICE_POINTS:
        return
    scale = n / _COST_REF_POINTS
    cost = (f"it would take about {scale * _COST_REF_SECONDS:.3g} s and {scale * _COST_REF_GB:.3g} GB to build "
            f"the direct engine's terrain cell table (measured {_COST_REF_SECONDS:g} s, {_COST_REF_GB} GB at 1001 x 1001)"
            if math.isfinite(n) and scale < 1e12 else "it cannot be held in memory")
    size = f"{nx} x {ny} = {n:.4g}" if math.isfinite(n) else "an unbounded number of"
    raise CaseError(field, f"the lattice would have {size} points, above the limit of {MAX_LATTICE_POINTS} "
                           f"(1001 x 1001): {cost}; use a coarser spacing or stride, or a smaller extent")


def check_finite(Z, xg, yg, field):
    """CaseError naming ``field`` when a lattice value is not finite, with the first place."""
    bad = ~np.isfinite(Z)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise CaseError(field, f"the surface is {Z[i, j]} at (x, y) = ({xg[i]:.6g}, {yg[j]:.6g}), "
                               f"not finite ({int(bad.sum())} of its {Z.size} lattice points are not)")


def goal_edge_warnings(goal, extent):
    """A goal on the edge is a CaseError; within GOAL_EDGE_FRACTION of the diagonal, a warning."""
    (x0, x1), (y0, y1) = extent
    dist = {f"x = {x0:g}": goal[0] - x0, f"x = {x1:g}": x1 - goal[0],
            f"y = {y0:g}": goal[1] - y0, f"y = {y1:g}": y1 - goal[1]}
    edge, d = min(dist.items(), key=lambda kv: kv[1])
    why = ("the indirect engine's paths stop at the edge before their closest approach to it; move the goal "
           "inward or enlarge the extent")
    if d <= 0:
        raise CaseError("goal", f"{list(goal)} is on the terrain's edge {edge}: {why}")
    limit = GOAL_EDGE_FRACTION * extent_diagonal(extent)
    if d < limit:
        return [f"goal: {list(goal)} is {d:.3g} from the terrain's edge {edge}, closer than "
                f"{GOAL_EDGE_FRACTION:.0%} of the diagonal ({limit:.3g}): extremals passing it on the "
                f"outer side may not be found, as {why}"]
    return []


def check_separation(start, goal, extent):
    """CaseError (field ``goal``) when the goal is closer to the start than
    :data:`MIN_SEPARATION_FRACTION` of the extent's diagonal."""
    d, limit = math.dist(start, goal), MIN_SEPARATION_FRACTION * extent_diagonal(extent)
    if d < limit:
        raise CaseError("goal", f"{list(goal)} is {d:.3g} from the start {list(start)}, closer than "
                                f"{MIN_SEPARATION_FRACTION:g} of the extent's diagonal ({limit:.3g}): the indirect "
                                "engine's steps (a fraction of |goal - start| / vmax) would be too small to reach "
                                "tf_max; move the goal or use a smaller extent")


def check_tf_max(case, max_wind):
    """CaseError (field ``tf_max``) when ``tf_max`` is below the shortest possible flight time
    |goal - start| / (vmax + the largest wind speed on the lattice): the ground speed of
    Eqs. (11), (12), (15) is at most V + |w| <= vmax + max |w|, so no path arrives sooner (under
    Eq. 16, V <= :attr:`~ocp.case.Case.max_speed` replaces vmax)."""
    d = math.dist(case.start, case.goal)
    bound = d / (case.max_speed + max_wind)
    if case.tf_max < bound:
        wind = f" + the largest wind speed {max_wind:.6g}" if max_wind > 0 else ""
        vname = "the largest airspeed of Eq. (16)" if case.formulation.energy_speed else "vmax"
        raise CaseError("tf_max", f"{case.tf_max:.6g} is below the shortest possible flight time "
                                  f"{bound:.6g} = |goal - start| / ({vname}{wind}) = {d:.6g} / "
                                  f"{case.max_speed + max_wind:.6g}: no path reaches the goal in time")


def check_magnitude(field, value, where=""):
    if not abs(value) <= MAX_MAGNITUDE:
        raise CaseError(field, f"{value:.3g}{where} is beyond {MAX_MAGNITUDE:.0e}, where the model's products "
                               f"of heights, slopes and speeds overflow double precision; choose other units")


def check_surface_magnitudes(S, field):
    """Heights and lattice slopes of a surface within :data:`MAX_MAGNITUDE`."""
    Z = S.Z
    i, j = np.unravel_index(np.argmax(np.abs(Z)), Z.shape)
    check_magnitude(field, float(Z[i, j]), f" (the surface at (x, y) = ({S.xg[i]:.6g}, {S.yg[j]:.6g}))")
    with np.errstate(all="ignore"):
        for axis, slope in (("x", np.diff(Z, axis=0) / np.diff(S.xg)[:, None]),
                            ("y", np.diff(Z, axis=1) / np.diff(S.yg)[None, :])):
            a = np.abs(slope)
            k = np.unravel_index(np.argmax(np.where(np.isfinite(a), a, np.inf)), a.shape)
            check_magnitude(field, float(slope[k]), f" (the slope along {axis} near (x, y) = "
                                                     f"({S.xg[k[0]]:.6g}, {S.yg[k[1]]:.6g}))")


def airspeed_on_lattice(case):
    """The airspeed V at the terrain's lattice points (an array of F.Z's shape): vmax, or
    sqrt(2 g (E - F)) under constant energy (Eq. 16), NaN where E <= F."""
    form = case.formulation
    if not form.energy_speed:
        return np.full(case.F.Z.shape, case.vmax)
    with np.errstate(invalid="ignore"):
        return np.sqrt(2.0 * form.gravity * (form.energy - case.F.Z))


def check_energy(case):
    """Constant energy (Eq. 16): E - F > 0 on the whole lattice (else V is not real: the vehicle
    cannot reach that height), and E - F >= vmin^2 / 2g where the stall speed vmin is given."""
    form = case.formulation
    if not form.energy_speed:
        return
    F = case.F
    i, j = np.unravel_index(np.argmax(F.Z), F.Z.shape)
    where = f"(x, y) = ({F.xg[i]:.6g}, {F.yg[j]:.6g})"
    head = form.energy - float(F.Z[i, j])  # the smallest E - F = V^2 / 2g
    if head <= POSITIVITY_MARGIN * max(1.0, abs(form.energy)):
        raise CaseError("vehicle.energy", f"E = {form.energy:g} must exceed the surface height F everywhere "
                                          f"(Eq. 16: V = sqrt(2 g (E - F))), but F reaches {F.Z[i, j]:.6g} at {where}")
    if case.vmin > 0 and head < case.vmin ** 2 / (2.0 * form.gravity):
        raise CaseError("vehicle.vmin", f"the vehicle would stall: V = sqrt(2 g (E - F)) = "
                                        f"{math.sqrt(2.0 * form.gravity * head):.6g} < vmin = {case.vmin:g} at {where}")


def feasible_headings(Fx, Fy, gamma_max):
    """The headings chi in [0, 2 pi) with |gamma| <= gamma_max at a point of slope (Fx, Fy), as a
    list of closed arcs (start, end), start < end, possibly running past 2 pi. With
    sin(gamma) = A cos(chi) + B sin(chi) = R cos(chi - phi) (Eq. 14, as
    :func:`ocp.model.sin_flight_path`: A = Fx / sqrt(1+Fx^2), B = -Fy / sqrt((1+Fx^2)(1+Fx^2+Fy^2))),
    R = hypot(A, B) the sine of the steepest slope's angle: every heading when R <= sin(gamma_max),
    else |cos(chi - phi)| <= sin(gamma_max) / R, the two arcs phi + [a, pi - a] + k pi,
    a = acos(sin(gamma_max) / R), about the two level headings phi +- pi/2."""
    A, B = (float(v) for v in sin_flight_path(Fx, Fy, 0.0))  # (sin gamma, its chi-derivative) at chi = 0
    R, phi = math.hypot(A, B), math.atan2(B, A)
    if R <= math.sin(gamma_max):
        return [(0.0, 2 * math.pi)]
    a = math.acos(math.sin(gamma_max) / R)
    first = (phi + a) % (2 * math.pi)
    return [(first + k * math.pi, first + k * math.pi + math.pi - 2 * a) for k in (0, 1)]


def _meets(arcs, lo, hi):
    """Whether [lo, hi] meets one of the arcs (taken modulo 2 pi)."""
    for a, b in arcs:
        k = math.floor((lo - b) / (2 * math.pi))  # the first shift of the arc that could end at or after lo
        while a + 2 * math.pi * k <= hi:
            if b + 2 * math.pi * k >= lo:
                return True
            k += 1
    return False


def check_bounds(case):
    """The hard bounds of ``[constraints]`` (:func:`ocp.variants.parse_constraints`): at the start
    and at the goal some heading in the heading interval keeps |gamma| <= flight_path_max (the
    path leaves the start and reaches the goal with such a heading), else CaseError naming the
    point, its slope and the headings that would."""
    form = case.formulation
    if form.flight_path_max is None or form.heading_bounds is None:
        return  # with one bound alone, a level heading or any heading keeps it everywhere
    lo, hi = form.heading_bounds
    for key, p in (("start", case.start), ("goal", case.goal)):
        jet = case.F.jet(p[0], p[1])
        arcs = feasible_headings(float(jet[1]), float(jet[2]), form.flight_path_max)
        if not _meets(arcs, lo, hi):
            shown = ", ".join(f"[{a:.4g}, {b:.4g}]" for a, b in arcs)
            raise CaseError("constraints.heading",
                            f"no heading in [{lo:g}, {hi:g}] keeps |gamma| <= {form.flight_path_max:g} at the {key} "
                            f"({p[0]:g}, {p[1]:g}), where the slope is (Fx, Fy) = ({float(jet[1]):.4g}, "
                            f"{float(jet[2]):.4g}): the headings that do are {shown} (mod 2 pi)")


def check_case_lattice(case):
    """Integrand (1-K) + K*M > 0 (Eq. 17; it is H_chichi, Eq. 31), the energy of Eq. (16)
    (:func:`check_energy`) and |wind| < V on the lattice."""
    M = case.M
    check_surface_magnitudes(case.F, "terrain")
    if M is not case.F:
        check_surface_magnitudes(M, "masking")
    check_energy(case)
    check_bounds(case)
    L = (1.0 - case.K) + case.K * M.Z
    i, j = np.unravel_index(np.argmin(L), L.shape)
    if L[i, j] <= POSITIVITY_MARGIN:
        fld = "masking" if case.masking is not None else "terrain"
        raise CaseError(fld, f"integrand (1-K) + K*M must be > 0 everywhere (Eq. 17), but its minimum on the "
                             f"lattice is {L[i, j]:.6g} at (x, y) = ({M.xg[i]:.6g}, {M.yg[j]:.6g})")
    max_wind = 0.0
    if case.has_wind:
        X, Y = np.meshgrid(case.F.xg, case.F.yg, indexing="ij")
        speed = np.hypot(case.wind_u(X, Y), case.wind_v(X, Y))
        i, j = np.unravel_index(np.argmax(speed), speed.shape)
        if not np.isfinite(speed[i, j]):
            raise CaseError("wind", f"wind is not finite at (x, y) = ({X[i, j]:.6g}, {Y[i, j]:.6g})")
        V = airspeed_on_lattice(case)
        ratio = speed / V
        i, j = np.unravel_index(np.argmax(ratio), ratio.shape)
        if ratio[i, j] >= 1.0 - POSITIVITY_MARGIN:
            vname = "vmax" if not case.formulation.energy_speed else "the airspeed of Eq. (16)"
            raise CaseError("wind", f"wind speed must stay below {vname} = {V[i, j]:g}, but reaches "
                                    f"{speed[i, j]:.6g} at (x, y) = ({X[i, j]:.6g}, {Y[i, j]:.6g})")
        max_wind = float(speed.max())
    check_tf_max(case, max_wind)
