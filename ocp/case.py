"""Case files: one TOML file is one problem (read with :mod:`tomllib`, validated field by field).

:func:`load_case` returns a :class:`Case` holding the normalised problem and the built surfaces
(terrain F = h_c + f + P of Eq. 4, masking M, winds Q, R of Eq. 15) or raises
:class:`~ocp.errors.CaseError` whose text is one line naming the field and what is wrong.

Conventions: x downrange, y crossrange, in the case's length unit; altitudes in its altitude unit;
speeds in length units per time unit; heading chi in radians with the paper's sign (Eq. 12:
y_dot = -V sin(chi) sqrt(1+Fx^2)/sqrt(1+Fx^2+Fy^2), so a positive chi turns toward -y). The
optional [units] table names the length, altitude and time units (free text, e.g. "km", "km",
"s"); a quantity it does not name is nondimensional (None in :attr:`Case.units`).
"""
import difflib
import math
import tomllib
from dataclasses import dataclass, field as dc_field
from pathlib import Path

import numpy as np

from . import dem
from .errors import CaseError
from .expr import Expression
from .options import check_choice
from .limits import (MAX_FAN_HEADINGS, check_case_lattice, check_finite, check_lattice_size, check_magnitude,
                     check_separation, extent_diagonal, goal_edge_warnings)
from .terrain import Surface, lattice, sample_on_lattice
from .tables import check_keys, table_value
from .variants import BASE, Formulation, parse_constraints, parse_formulation

MIN_LATTICE_POINTS = 4  # a cubic spline needs at least 4 points per axis
TERRAIN_KINDS = ("gaussians", "plane", "expression", "grid", "sample")
ANALYTIC_KINDS = ("gaussians", "plane", "expression")
_TOP = {"name", "description", "K", "start", "goal", "vehicle", "terrain", "clearance", "threats",
        "wind", "fan", "masking", "tf_max", "units", "penalties", "constraints"}
_VEHICLE = {"vmax", "vmin", "speed", "energy", "gravity"}
_SURFACE = {"kind", "extent", "spacing", "exact", "base", "hills", "slope_x", "slope_y", "expr",
            "file", "origin", "scale_xy", "scale_z", "offset_z", "name", "length_unit",
            "altitude_unit", "stride", "smooth", "nodata", "nodata_value"}
NODATA_POLICIES = ("error", "fill")  # a gridded surface's cells without data: refused, or filled (ocp.dem)
_DOME = {"height", "x", "y", "sigma2"}
_WIND = {"u", "v"}
_FAN = {"headings"}
UNIT_QUANTITIES = ("length", "altitude", "time")  # the keys of [units]: free text, e.g. "km", "km", "s"
METRES = {"m": 1.0, "km": 1000.0, "ft": 0.3048, "mi": 1609.344, "nmi": 1852.0}  # the length units whose
# size is known, so that a sample DEM's length_unit and altitude_unit (in metres) can be checked against
# them; any other name is free text, not validated
UNIT_RTOL = 1e-9  # a declared unit and the DEM's agree when their sizes in metres differ by less (rounding)


def _domes(items, prefix):
    """Gaussian domes height*exp(-((x-x0)^2+(y-y0)^2)/sigma2) (hills of f, threats of P, Eq. 4)."""
    if not isinstance(items, list):
        raise CaseError(prefix.rstrip("."), "must be a list of tables {height, x, y, sigma2}")
    out = []
    for i, d in enumerate(items):
        p = f"{prefix}[{i}]."
        if not isinstance(d, dict):
            raise CaseError(p.rstrip("."), "must be a table {height, x, y, sigma2}")
        check_keys(d, _DOME, p)
        h = table_value(d, "height", p, "number", required=True)
        x0 = table_value(d, "x", p, "number", required=True)
        y0 = table_value(d, "y", p, "number", required=True)
        s2 = table_value(d, "sigma2", p, "number", required=True)
        if s2 <= 0:
            raise CaseError(f"{p}sigma2", f"must be > 0, got {s2}")
        out.append({"height": h, "x": x0, "y": y0, "sigma2": s2})
    return out


def domes_expr(domes):
    """The closed form of a sum of Gaussian domes, callable on CasADi symbols and numbers."""
    import casadi as ca

    def f(x, y):
        total = 0.0
        for d in domes:
            total = total + d["height"] * ca.exp(-((x - d["x"]) ** 2 + (y - d["y"]) ** 2) / d["sigma2"])
        return total
    return f


@dataclass
class SurfaceSpec:
    """The normalised description of a surface table ([terrain] or [masking])."""
    kind: str
    extent: tuple
    spacing: float | None
    exact: bool
    params: dict
    closed_form: object = None  # callable f(x, y) for analytic kinds
    grid: tuple | None = None  # (xg, yg, Z) for grid and sample kinds

    def to_dict(self):
        d = {"kind": self.kind, "extent": [list(r) for r in self.extent], "exact": self.exact}
        if self.spacing is not None:
            d["spacing"] = self.spacing
        if self.grid is not None:
            d["lattice"] = [int(self.grid[0].size), int(self.grid[1].size)]
        d.update(self.params)
        return d


def _surface_spec(t, prefix, base_dir, default_extent=None):
    """The :class:`SurfaceSpec` of a [terrain] or [masking] table: a closed form sampled on a
    lattice (:func:`_analytic_spec`) or a gridded DEM (:func:`_grid_spec`)."""
    check_keys(t, _SURFACE, prefix)
    kind = table_value(t, "kind", prefix, "str", required=True)
    check_choice(kind, TERRAIN_KINDS, "kind", CaseError, f"{prefix}kind")
    exact = table_value(t, "exact", prefix, "bool", default=False)
    if kind in ANALYTIC_KINDS:
        return _analytic_spec(t, prefix, kind, exact, default_extent)
    return _grid_spec(t, prefix, kind, exact, base_dir)


def _analytic_spacing(t, prefix, extent):
    """The lattice spacing of a closed form (default: 1/100 of the shorter side), checked to give
    between MIN_LATTICE_POINTS and the lattice limit of points."""
    spacing = table_value(t, "spacing", prefix, "number", required=False, default=None)
    if spacing is None:
        spacing = min(extent[0][1] - extent[0][0], extent[1][1] - extent[1][0]) / 100.0
    if spacing <= 0:
        raise CaseError(f"{prefix}spacing", f"must be > 0, got {spacing}")
    counts = []
    for axis, (a, b) in zip("xy", extent):
        n = (b - a) / spacing  # a float first: a tiny spacing must not overflow int()
        n = round(n) + 1 if n < 1e18 else math.inf
        if n < MIN_LATTICE_POINTS:
            raise CaseError(f"{prefix}spacing", f"too coarse for a cubic spline: {n} points along {axis} "
                                                f"(need at least {MIN_LATTICE_POINTS})")
        counts.append(n)
    check_lattice_size(*counts, f"{prefix}spacing")
    return float(spacing)


def _closed_form(t, prefix, kind):
    """(params, f(x, y)) of an analytic kind; a key the kind does not use is bad input."""
    if kind == "gaussians":
        base = table_value(t, "base", prefix, "number", default=0.0)
        hills = _domes(t.get("hills", []), f"{prefix}hills")
        dome = domes_expr(hills)
        params, closed = {"base": base, "hills": hills}, (lambda x, y, b=base, d=dome: b + d(x, y))
    elif kind == "plane":
        base = table_value(t, "base", prefix, "number", default=0.0)
        sx = table_value(t, "slope_x", prefix, "number", default=0.0)
        sy = table_value(t, "slope_y", prefix, "number", default=0.0)
        params = {"base": base, "slope_x": sx, "slope_y": sy}
        closed = lambda x, y, b=base, a=sx, c=sy: b + a * x + c * y  # noqa: E731
    else:
        text = table_value(t, "expr", prefix, "str", required=True)
        params, closed = {"expr": text}, Expression(text, f"{prefix}expr")
    unused = set(t) - {"kind", "extent", "spacing", "exact", "base", "hills", "slope_x", "slope_y", "expr"}
    if kind != "gaussians":
        unused |= {"hills"} & set(t)
    if kind == "expression":
        unused |= {"base", "slope_x", "slope_y"} & set(t)
    if unused:
        raise CaseError(f"{prefix}{sorted(unused)[0]}", f"not used by kind {kind!r}")
    return params, closed


def _analytic_spec(t, prefix, kind, exact, default_extent):
    extent = table_value(t, "extent", prefix, "extent", required=default_extent is None) or default_extent
    spacing = _analytic_spacing(t, prefix, extent)
    params, closed = _closed_form(t, prefix, kind)
    return SurfaceSpec(kind, extent, spacing, exact, params, closed_form=closed)


def _read_lattice(t, prefix, kind, base_dir, nodata_value):
    """(xg, yg, Z, params, field) of a gridded table as read: its grid file or sample, nodata as
    NaN; ``field`` names where the data came from (``terrain.file`` or ``terrain.name``)."""
    field_of = lambda k: f"{prefix}{k}"  # noqa: E731
    if kind == "grid":
        fname = table_value(t, "file", prefix, "str", required=True)
        path = (Path(base_dir) / fname) if base_dir is not None else Path(fname)
        origin = table_value(t, "origin", prefix, "point", default=None)
        spacing_npy = table_value(t, "spacing", prefix, "number", default=None)
        if spacing_npy is not None and spacing_npy <= 0:
            raise CaseError(field_of("spacing"), f"must be > 0, got {spacing_npy}")
        xg, yg, Z = dem.read_grid_file(path, field_of("file"), origin, spacing_npy, nodata_value)
        return xg, yg, Z, {"file": fname}, field_of("file")
    name = table_value(t, "name", prefix, "str", required=True)
    lu = table_value(t, "length_unit", prefix, "number", default=1000.0)
    au = table_value(t, "altitude_unit", prefix, "number", default=1000.0)
    for k, v in (("length_unit", lu), ("altitude_unit", au)):
        if v <= 0:
            raise CaseError(field_of(k), f"must be > 0, got {v}")
    xg, yg, Z = dem.read_sample(name, field_of("name"), lu, au)
    return xg, yg, Z, {"name": name, "length_unit_m": lu, "altitude_unit_m": au}, field_of("name")


def _window(xg, yg, t, prefix, stride):
    """The lattice indices (ix, iy) of the case's window: every ``stride``-th point along each
    axis, then those inside ``extent`` (which must lie inside the data), and that extent."""
    field_of = lambda k: f"{prefix}{k}"  # noqa: E731
    ix, iy = np.arange(0, xg.size, stride), np.arange(0, yg.size, stride)
    for axis, g in zip("xy", (ix, iy)):
        if stride > 1 and g.size < MIN_LATTICE_POINTS:
            raise CaseError(field_of("stride"), f"{stride} leaves {g.size} lattice points along {axis} "
                                                f"(a cubic spline needs {MIN_LATTICE_POINTS})")
    data_extent = ((float(xg[ix[0]]), float(xg[ix[-1]])), (float(yg[iy[0]]), float(yg[iy[-1]])))
    extent = table_value(t, "extent", prefix, "extent", default=None)
    if extent is not None:  # crop the lattice to the requested window, which must lie inside the data
        tol = 1e-9 * max(abs(v) for r in data_extent for v in r)
        for axis, (a, b), (da, db) in zip("xy", extent, data_extent):
            if a < da - tol or b > db + tol:
                raise CaseError(field_of("extent"), f"{axis} range [{a}, {b}] is outside the data [{da}, {db}]")
        ix = ix[(xg[ix] >= extent[0][0] - tol) & (xg[ix] <= extent[0][1] + tol)]
        iy = iy[(yg[iy] >= extent[1][0] - tol) & (yg[iy] <= extent[1][1] + tol)]
    for axis, g in zip("xy", (ix, iy)):
        if g.size < MIN_LATTICE_POINTS:
            raise CaseError(field_of("extent"), f"only {g.size} grid points along {axis} "
                                                f"(a cubic spline needs {MIN_LATTICE_POINTS})")
    # a lattice too large is named by what the user set to size it (else the data itself)
    size_field = next((field_of(k) for k in ("stride", "extent") if k in t), None)
    check_lattice_size(ix.size, iy.size, size_field or field_of("file" if "file" in t else "name"))
    return ix, iy, ((float(xg[ix[0]]), float(xg[ix[-1]])), (float(yg[iy[0]]), float(yg[iy[-1]])))


def _nodata(xg, yg, Z, policy, prefix, field, where):
    """Z with its nodata (NaN) cells refused or, with ``policy`` "fill", filled
    (:func:`ocp.dem.fill_nodata`); returns (Z, cells filled)."""
    if policy == "fill":
        return dem.fill_nodata(Z, field)
    msg = dem.nodata_message(xg, yg, Z, where)
    if msg:
        raise CaseError(field, f"{msg}; crop them away with {prefix}extent, or set {prefix}nodata = \"fill\" "
                               "to fill them from their neighbours (Laplace interpolation)")
    return Z, 0


def _grid_spec(t, prefix, kind, exact, base_dir):
    """A gridded surface (``grid`` or ``sample``): read, scaled, thinned by ``stride`` and cropped
    to ``extent`` first, then its nodata cells refused or filled, then smoothed. Smoothing reads
    the data within its kernel's reach around the window: on a lattice without holes the whole
    lattice is smoothed and cropped; with holes, only the window and that reach, whose cells
    without data are refused or filled first (the same values to rounding)."""
    field_of = lambda k: f"{prefix}{k}"  # noqa: E731
    if exact:
        raise CaseError(field_of("exact"), f"kind {kind!r} has no closed form; exact must be false")
    scale_xy = table_value(t, "scale_xy", prefix, "number", default=1.0)
    scale_z = table_value(t, "scale_z", prefix, "number", default=1.0)
    offset_z = table_value(t, "offset_z", prefix, "number", default=0.0)
    for k, v in (("scale_xy", scale_xy), ("scale_z", scale_z)):
        if v <= 0:
            raise CaseError(field_of(k), f"must be > 0, got {v}")
    policy = table_value(t, "nodata", prefix, "str", default="error")
    check_choice(policy, NODATA_POLICIES, "nodata policy", CaseError, field_of("nodata"))
    nodata_value = table_value(t, "nodata_value", prefix, "number", default=None)
    stride = table_value(t, "stride", prefix, "int", default=1)
    if stride < 1:
        raise CaseError(field_of("stride"), f"must be >= 1, got {stride}")
    smooth = table_value(t, "smooth", prefix, "number", default=0.0)
    if not smooth >= 0:
        raise CaseError(field_of("smooth"), f"must be >= 0 (a length), got {smooth}")
    xg, yg, Z, params, data_field = _read_lattice(t, prefix, kind, base_dir, nodata_value)
    xg, yg, Z = xg * scale_xy, yg * scale_xy, Z * scale_z + offset_z
    ix, iy, extent = _window(xg, yg, t, prefix, stride)
    if smooth > 0 and not np.isnan(Z).any():  # a Gaussian low-pass of the whole lattice, then the window
        Z, filled = dem.smooth_lattice(xg, yg, Z, smooth, field_of("smooth"))[np.ix_(ix, iy)], 0
    elif smooth > 0:  # holes: the window and the smoothing kernel's reach around it, filled, smoothed
        reach = [int(dem.SMOOTH_TRUNCATE * smooth / dem.lattice_step(g, field_of("smooth"), a) + 0.5) + 1
                 for g, a in ((xg, "x"), (yg, "y"))]
        lo = (max(int(ix[0]) - reach[0], 0), max(int(iy[0]) - reach[1], 0))
        hi = (min(int(ix[-1]) + reach[0] + 1, xg.size), min(int(iy[-1]) + reach[1] + 1, yg.size))
        sub = (slice(lo[0], hi[0]), slice(lo[1], hi[1]))
        Zs, filled = _nodata(xg[sub[0]], yg[sub[1]], Z[sub], policy, prefix, data_field,
                             "the extent and the smoothing's reach around it")
        Zs = dem.smooth_lattice(xg[sub[0]], yg[sub[1]], Zs, smooth, field_of("smooth"))
        Z = Zs[np.ix_(ix - lo[0], iy - lo[1])]
    else:
        Z, filled = _nodata(xg[ix], yg[iy], Z[np.ix_(ix, iy)], policy, prefix, data_field, "the extent")
    params.update(scale_xy=scale_xy, scale_z=scale_z, offset_z=offset_z, stride=stride, smooth=smooth)
    if nodata_value is not None:
        params["nodata_value"] = nodata_value
    if policy == "fill":  # recorded in result.json's case: how many lattice values are not data
        params.update(nodata="fill", fill_method="laplace", filled_cells=int(filled))
    return SurfaceSpec(kind, extent, None, False, params, grid=(xg[ix], yg[iy], np.ascontiguousarray(Z)))


@dataclass
class Case:
    """A validated problem. ``F`` is the composite terrain (Eq. 4), ``M`` the masking function in
    the cost (``M is F`` unless [masking] is given), ``wind_u``/``wind_v`` the winds Q, R (Eq. 15);
    ``clearance`` h_c is a number or an expression's text (``clearance_h`` its callable);
    ``formulation`` the speed law and penalties (:class:`ocp.variants.Formulation`)."""
    name: str
    K: float
    start: tuple
    goal: tuple
    vmax: float
    vmin: float
    clearance: float | str
    terrain: SurfaceSpec
    threats: list
    wind: dict
    masking: SurfaceSpec | None
    fan_headings: int | None
    tf_max: float
    description: str = ""
    source: str | None = None
    warnings: list = dc_field(default_factory=list)  # one-line notes on a usable but doubtful case
    units: dict = dc_field(default_factory=lambda: dict.fromkeys(UNIT_QUANTITIES))  # {length, altitude,
    #   time}: names, None where nondimensional (:func:`_units`)
    overrides: dict = dc_field(default_factory=dict)  # the command line's --set changes (to_dict records them)
    F: Surface = dc_field(default=None, repr=False)
    M: Surface = dc_field(default=None, repr=False)
    wind_u: Expression = dc_field(default=None, repr=False)
    wind_v: Expression = dc_field(default=None, repr=False)
    formulation: Formulation = BASE

    @property
    def max_speed(self):
        """The largest airspeed the vehicle can fly on this case: vmax, or with constant energy
        (Eq. 16) sqrt(2 g (E - min F)) over the lattice (the speed bound of the time limits)."""
        form = self.formulation
        if form.energy_speed:
            return math.sqrt(2.0 * form.gravity * (form.energy - float(self.F.Z.min())))
        return self.vmax

    @property
    def extent(self):
        return self.terrain.extent

    @property
    def diagonal(self):
        """Length of the terrain extent's diagonal: the length scale of path tolerances."""
        return extent_diagonal(self.extent)

    @property
    def hamiltonian_scale(self):
        """max((1-K) + K M) on the lattice: the size of the integrand (Eq. 17), which Hamiltonian
        residuals are measured against (H sums terms of this size, Eq. 19)."""
        return max(abs((1.0 - self.K) + self.K * float(self.M.Z.max())), 1e-300)

    @property
    def has_wind(self):
        return not (self.wind["u"] == 0.0 and self.wind["v"] == 0.0)

    def to_dict(self):
        """The normalised problem, as written into results and printed by ``tfcheck validate``."""
        d = {"name": self.name, "K": self.K, "start": list(self.start), "goal": list(self.goal),
             "vehicle": {"vmax": self.vmax, "vmin": self.vmin}, "clearance": self.clearance,
             "terrain": self.terrain.to_dict(), "threats": self.threats,
             "wind": dict(self.wind), "tf_max": self.tf_max, "units": dict(self.units),
             "surface": {"F": self.F.kind, "M": "F" if self.M is self.F else self.M.kind,
                         "lattice": [int(self.F.xg.size), int(self.F.yg.size)]}}
        if not self.formulation.is_base:
            form = self.formulation.to_dict()
            d["vehicle"].update({k: form[k] for k in ("speed", "energy", "gravity") if k in form})
            for key in ("penalties", "constraints"):
                if key in form:
                    d[key] = form[key]
        if self.masking is not None:
            d["masking"] = self.masking.to_dict()
        if self.fan_headings is not None:
            d["fan"] = {"headings": self.fan_headings}
        if self.description:
            d["description"] = self.description
        if self.overrides:
            d["overrides"] = dict(self.overrides)
        return d


def _build_surface(spec, label, field, add=None):
    """A Surface from a spec; ``add`` is a closed form added to it (h_c + P for the terrain).
    A value that is not finite on the lattice is bad input in ``field``."""
    if spec.grid is not None:
        xg, yg, Z = spec.grid
        if add is not None:
            Z = Z + sample_on_lattice(add, xg, yg)
        return Surface("spline", xg, yg, Z, label=label)  # grid values: checked finite on reading
    closed = spec.closed_form if add is None else (lambda x, y: spec.closed_form(x, y) + add(x, y))
    xg, yg = lattice(spec.extent, spec.spacing)
    with np.errstate(all="ignore"):  # reported below, with the place
        Z = np.broadcast_to(sample_on_lattice(closed, xg, yg), (xg.size, yg.size))
    check_finite(Z, xg, yg, field)
    if spec.exact:
        return Surface("exact", xg, yg, Z, expr=closed, label=label)
    return Surface("spline", xg, yg, Z, label=label)


def case_hash(case):
    """SHA-256 (hex) of the normalised problem: :meth:`Case.to_dict` and the lattice values of F
    and M (so an edited grid file changes it, not only an edited case file). Sweeps key their
    jobs by it; baselines record it."""
    import hashlib
    from .io import dumps_json
    d = case.to_dict()
    d.pop("overrides", None)  # how the problem was given, not what it is: its fields say that
    h = hashlib.sha256(dumps_json(d, compact=True).encode())
    for s in (case.F,) if case.M is case.F else (case.F, case.M):
        for a in (s.xg, s.yg, s.Z):
            h.update(np.ascontiguousarray(a, dtype="<f8").tobytes())
    return h.hexdigest()


def _inside(p, extent):
    (x0, x1), (y0, y1) = extent
    return x0 <= p[0] <= x1 and y0 <= p[1] <= y1


def _metres_name(metres):
    """The name of a length of ``metres`` metres ("km" for 1000), or "<n> m" for any other."""
    return next((k for k, v in METRES.items() if abs(v - metres) <= UNIT_RTOL * v), f"{metres:g} m")


def _units(table, terrain):
    """The case's units {length, altitude, time}: names from [units] (free text), None where not
    declared (a nondimensional quantity). A sample DEM's sizes (length_unit, altitude_unit in
    metres, divided by scale_xy, scale_z) name its length and altitude when [units] does not, and
    a declared name of known size (:data:`METRES`) must be the DEM's."""
    units = dict.fromkeys(UNIT_QUANTITIES)
    if table is not None:
        check_keys(table, set(UNIT_QUANTITIES), "units.")
        for k in UNIT_QUANTITIES:
            v = table_value(table, k, "units.", "str", default=None)
            if v is not None and not (v.strip() and v.isprintable() and len(v) <= 24):
                raise CaseError(f"units.{k}", f"must be a unit's name (1 to 24 printable characters), got {v!r}")
            units[k] = None if v is None else v.strip()
    if terrain.kind == "sample":
        p = terrain.params
        sizes = {"length": (p["length_unit_m"] / p["scale_xy"], "terrain.length_unit / terrain.scale_xy"),
                 "altitude": (p["altitude_unit_m"] / p["scale_z"], "terrain.altitude_unit / terrain.scale_z")}
        for k, (metres, source) in sizes.items():
            if units[k] is None:
                units[k] = _metres_name(metres)
            elif units[k] in METRES and abs(METRES[units[k]] - metres) > UNIT_RTOL * metres:
                raise CaseError(f"units.{k}", f"{units[k]!r} is {METRES[units[k]]:g} m, but the DEM's unit "
                                              f"({source}) is {metres:g} m")
    return units


def parse_case(data, name=None, base_dir=None, source=None):
    """Validate a case given as a dict (the parsed TOML). Raises CaseError."""
    try:
        return _parse_case(data, name, base_dir, source)
    except CaseError as err:
        raise err.with_source(source) if source and not err.source else err


def _parse_case(data, name, base_dir, source):
    """The case of ``data``, each part read and checked in turn (the first error found is raised)."""
    check_keys(data, _TOP, "")
    cname = table_value(data, "name", "", "str", default=name or "case")
    description = table_value(data, "description", "", "str", default="")
    K = table_value(data, "K", "", "number", required=True)
    if not 0.0 <= K <= 1.0:
        raise CaseError("K", f"must satisfy 0 <= K <= 1 (Eq. 18), got {K}")
    start = table_value(data, "start", "", "point", required=True)
    goal = table_value(data, "goal", "", "point", required=True)
    if tuple(goal) == tuple(start):
        raise CaseError("goal", f"{list(goal)} is the start: the problem has no flight to optimise")
    veh, vmax, vmin = _vehicle(data)
    form = parse_constraints(parse_formulation(veh, data.get("penalties")), data.get("constraints"))
    clearance, clearance_h = _clearance(data)
    terrain = _surface_spec(table_value(data, "terrain", "", "table", required=True), "terrain.", base_dir)
    extent = terrain.extent
    for key, p in (("start", start), ("goal", goal)):
        if not _inside(p, extent):
            raise CaseError(key, f"{list(p)} is outside the terrain extent {[list(r) for r in extent]}")
    check_separation(start, goal, extent)
    warnings = goal_edge_warnings(goal, extent)
    check_magnitude("vehicle.vmax", vmax)
    check_magnitude("terrain.extent", max(abs(v) for r in extent for v in r))
    threats = _domes(data.get("threats", []), "threats")
    wind, wind_expr = _wind(data)
    masking = _masking(data, base_dir, extent, start, goal)
    fan = _fan(data)
    tf_max = _tf_max(data, extent, vmax)
    F, M = _composite_surfaces(terrain, masking, threats, clearance, clearance_h)
    units = _units(table_value(data, "units", "", "table", default=None), terrain)
    case = Case(cname, K, start, goal, vmax, vmin, clearance, terrain, threats, wind, masking, fan,
                float(tf_max), description, source, warnings, units, F=F, M=M, wind_u=wind_expr["u"],
                wind_v=wind_expr["v"], formulation=form)
    check_case_lattice(case)
    return case


def _vehicle(data):
    """``(table, vmax, vmin)`` of [vehicle]: vmin the least airspeed (Eq. 7), or under Eq. (16)
    the stall speed (0 for none)."""
    veh = table_value(data, "vehicle", "", "table", required=True)
    check_keys(veh, _VEHICLE, "vehicle.")
    vmax = table_value(veh, "vmax", "vehicle.", "number", required=True)
    if vmax <= 0:
        raise CaseError("vehicle.vmax", f"must be > 0, got {vmax}")
    if veh.get("speed", "max") == "energy":  # Eq. (16): vmin, when given, is the stall speed; 0 for none
        vmin = table_value(veh, "vmin", "vehicle.", "number", default=0.0)
        if "vmin" in veh and not vmin > 0:
            raise CaseError("vehicle.vmin", f"must be > 0 (the stall speed), got {vmin}")
    else:
        vmin = table_value(veh, "vmin", "vehicle.", "number", default=vmax)
        if not 0 < vmin <= vmax:
            raise CaseError("vehicle.vmin", f"must satisfy 0 < vmin <= vmax (Eq. 7), got vmin={vmin}, vmax={vmax}")
    return veh, vmax, vmin


def _clearance(data):
    """``(clearance, h_c)``: the clearance as given (a float, or the expression's text) and h_c
    (Eq. 2), an :class:`~ocp.expr.Expression` of (x, y)."""
    value = data.get("clearance", 0.0)
    if isinstance(value, float) and not math.isfinite(value):
        raise CaseError("clearance", f"must be finite, got {value!r}")
    h_c = Expression(value, "clearance")  # a number or a function of (x, y)
    given = float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else value
    return given, h_c


def _wind(data):
    """``(wind, expressions)`` of [wind]: each component as given (a float or the expression's
    text) and as an :class:`~ocp.expr.Expression`, keyed "u" and "v"."""
    table = table_value(data, "wind", "", "table", default={})
    check_keys(table, _WIND, "wind.")
    wind, expr = {}, {}
    for k in ("u", "v"):
        v = table.get(k, 0.0)
        e = Expression(v, f"wind.{k}")
        wind[k] = float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v
        expr[k] = e
    return wind, expr


def _masking(data, base_dir, extent, start, goal):
    """The [masking] surface's spec (its extent the terrain's unless given; it must contain the
    start and the goal), or None."""
    if "masking" not in data:
        return None
    masking = _surface_spec(table_value(data, "masking", "", "table"), "masking.", base_dir, default_extent=extent)
    for key, p in (("start", start), ("goal", goal)):
        if not _inside(p, masking.extent):
            raise CaseError("masking.extent", f"does not contain the {key} {list(p)}")
    return masking


def _fan(data):
    """[fan]'s number of headings, or None."""
    table = table_value(data, "fan", "", "table", default=None)
    if table is None:
        return None
    check_keys(table, _FAN, "fan.")
    fan = table_value(table, "headings", "fan.", "int", required=True)
    if not 1 <= fan <= MAX_FAN_HEADINGS:
        raise CaseError("fan.headings", f"must be in [1, {MAX_FAN_HEADINGS}] (each fan path is kept whole in "
                                        f"result.json and drawn), got {fan}")
    return fan


def _tf_max(data, extent, vmax):
    """tf_max, by default ten times the time to fly the extent's diagonal at vmax (a fixed scale
    under Eq. 16)."""
    tf_max = table_value(data, "tf_max", "", "number", default=None)
    if tf_max is None:
        tf_max = 10.0 * extent_diagonal(extent) / vmax
    if tf_max <= 0:
        raise CaseError("tf_max", f"must be > 0, got {tf_max}")
    return tf_max


def _composite_surfaces(terrain, masking, threats, clearance, clearance_h):
    """``(F, M)``: the composite terrain F = h_c + f + P (Eq. 4), one surface, and the masking
    surface M (F itself without [masking])."""
    P = domes_expr(threats)
    h_c = (lambda x, y: clearance) if isinstance(clearance, float) else clearance_h
    add = (lambda x, y: h_c(x, y) + P(x, y)) if (threats or clearance) else None
    F = _build_surface(terrain, "F", "terrain", add)
    M = F if masking is None else _build_surface(masking, "M", "masking")
    return F, M


SHIPPED_DIR = Path(__file__).parent / "cases"


def shipped_cases():
    """Names of the cases shipped with the package (``ocp/cases/*.toml``)."""
    return sorted(p.stem for p in SHIPPED_DIR.glob("*.toml"))


def resolve_case_path(ref):
    """A path to a case file, or the name of a shipped case."""
    p = Path(ref)
    if p.is_file() or p.suffix == ".toml" or "/" in str(ref):
        return p
    q = SHIPPED_DIR / f"{ref}.toml"
    if q.is_file():
        return q
    return p


def _as_toml(value):
    """A change's value as TOML would give it: tuples become lists (at any depth)."""
    if isinstance(value, (list, tuple)):
        return [_as_toml(v) for v in value]
    if isinstance(value, dict):
        return {k: _as_toml(v) for k, v in value.items()}
    return value


def _apply_changes(data, changes, src):
    """``changes`` ({dotted key: value}) applied to the parsed TOML; a key that passes through a
    value that is not a table is a CaseError naming it (unknown keys are refused by validation)."""
    if not isinstance(changes, dict):
        raise CaseError("changes", f"must be a dict of dotted keys, got {type(changes).__name__}", src)
    for key, value in changes.items():
        if not isinstance(key, str) or not key or any(not part for part in key.split(".")):
            raise CaseError("changes", f"{key!r} is not a dotted key", src)
        *tables, leaf = key.split(".")
        table = data
        for depth, t in enumerate(tables):
            table = table.setdefault(t, {})
            if not isinstance(table, dict):
                raise CaseError(".".join(tables[:depth + 1]), f"is not a table, so {key!r} cannot be set", src)
        table[leaf] = _as_toml(value)


def load_case(ref, changes=None, source=None):
    """Read and validate a case file (a path, or the name of a shipped case). Raises CaseError.

    ``changes`` replaces fields of the file before validation, a dotted key reaching into a table
    (``{"K": 0.5, "goal": [0.6, 0.2], "terrain.exact": True}``): a variant, validated like any
    case. ``source`` names the case in error messages (default: ``ref``)."""
    path = resolve_case_path(ref)
    src = str(ref) if source is None else source
    try:
        raw = b"" if path.is_dir() else path.read_bytes()
    except OSError as exc:
        near = difflib.get_close_matches(str(ref), shipped_cases(), n=1)
        hint = f" (did you mean the shipped case {near[0]!r}?)" if near else (
            " (nor is it a shipped case: `tfcheck cases` lists them)"
            if path == Path(ref) and not path.suffix and "/" not in str(ref) else "")
        raise CaseError("case", f"cannot read {str(path)!r}: {exc.strerror}{hint}", source) from None
    if path.is_dir():
        raise CaseError("case", f"{str(path)!r} is a directory, not a case file", source)
    if not raw.strip():
        raise CaseError("case", "the file is empty (a case needs at least K, start, goal, vehicle and terrain)", src)
    try:
        data = tomllib.loads(raw.decode("utf-8-sig"))  # a byte-order mark is accepted (stripped)
    except UnicodeDecodeError:
        raise CaseError("case", "is not UTF-8 text", src) from None
    except tomllib.TOMLDecodeError as exc:
        raise CaseError("case", f"malformed TOML: {exc}", src) from None
    _apply_changes(data, changes or {}, src)
    return parse_case(data, name=path.stem, base_dir=path.parent, source=src)
