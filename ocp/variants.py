"""The paper's named variants of the problem: the speed law and the running cost's penalties.

The base formulation flies at V = V_max (optimal by Eqs. 26-28) and minimises the integrand
(1-K) + K M of Eq. (17). The paper names, and leaves unpursued, two generalisations:

* **constant specific energy** (Eq. 16): E = h + V^2 / 2g is held, so the airspeed follows the
  terrain, V(x, y) = sqrt(2 g (E - F(x, y))), and is not a control;
* **penalties** added to the integrand of Eq. (17) for "heading angle and flight-path angle
  constraints": w gamma^2 on the flight-path angle gamma of Eq. (14), its exterior form
  w max(0, |gamma| - gamma_max)^2 (zero inside the band, C^1 at its edges), and
  w (chi - chi_ref)^2 on the heading (chi as it is along the path, not wrapped to (-pi, pi]).

and, as the paper's alternative, "direct state-control variable constraints": hard bounds
|gamma| <= gamma_max and chi in [chi_lo, chi_hi] (the case file's ``[constraints]``,
:func:`parse_constraints`), which the direct engine takes as they are and the indirect engine
only through the exterior penalty at growing weights (:meth:`Formulation.penalty_form`).

A :class:`Formulation` holds which of them a case uses; :mod:`ocp.model` writes the speed law
and the running cost L(x, y, chi) from it, once, for both engines. The case file's keys are
``vehicle.speed``, ``vehicle.energy``, ``vehicle.gravity``, the table ``[penalties]``
(:func:`parse_formulation`) and the table ``[constraints]`` (:func:`parse_constraints`).

Units: E in the case's altitude unit, g in (length unit / time unit)^2 per altitude unit (so
2 g (E - F) is a squared speed), angles in radians, weights in cost units per time unit (per
rad^2 for the angle penalties).
"""
import math
from dataclasses import dataclass, replace

from .errors import CaseError
from .options import check_choice
from .tables import check_keys, table_value

SPEED_LAWS = ("max", "energy")  # V = vmax (Eqs. 26-28) | V = sqrt(2 g (E - F)) (Eq. 16)
_PENALTIES = {"flight_path", "flight_path_excess", "heading"}
_EXCESS = {"weight", "max"}
_HEADING = {"weight", "ref"}
_CONSTRAINTS = {"flight_path_max", "heading"}


# Formulation.excess_mode's smooth pieces of the exterior penalty and a name for each
EXCESS_PIECES = {0: "in", 1: "pos", -1: "neg"}


@dataclass(frozen=True)
class Formulation:
    """Which variant of the problem a case poses (the defaults are the paper's base problem).

    ``speed``: "max" or "energy" (:data:`SPEED_LAWS`); ``energy`` E and ``gravity`` g for
    "energy". ``flight_path``: the weight of gamma^2; ``excess_weight``, ``excess_max``: the
    exterior penalty w max(0, |gamma| - gamma_max)^2; ``heading_weight``, ``heading_ref``:
    w (chi - chi_ref)^2. A weight of 0 is no penalty.

    ``excess_mode`` is not a case key: None (the case's own) writes the exterior penalty with its
    max; 0, +1 and -1 are its smooth pieces, for an integrator that steps mode by mode between
    band events (0 inside the band |gamma| < gamma_max, where the term is zero; +1 and -1 beyond
    +gamma_max and below -gamma_max, where it is w (+-gamma - gamma_max)^2 with no max).

    Hard bounds (the case file's ``[constraints]``): ``flight_path_max`` |gamma| <= it (rad, None:
    no bound); ``heading_bounds`` (chi_lo, chi_hi) in rad with chi_lo < chi_hi, chi as it is along
    the path (not wrapped), or None."""
    speed: str = "max"
    energy: float | None = None
    gravity: float | None = None
    flight_path: float = 0.0
    excess_weight: float = 0.0
    excess_max: float | None = None
    heading_weight: float = 0.0
    heading_ref: float = 0.0
    excess_mode: int | None = None
    flight_path_max: float | None = None
    heading_bounds: tuple | None = None

    @property
    def energy_speed(self):
        """True when V follows Eq. (16)."""
        return self.speed == "energy"

    @property
    def has_penalty(self):
        """True when the running cost depends on the heading (some penalty has a weight)."""
        return self.flight_path > 0 or self.excess_weight > 0 or self.heading_weight > 0

    @property
    def has_kink(self):
        """True when the running cost is only C^1 in the heading (the exterior penalty)."""
        return self.excess_weight > 0

    @property
    def has_bounds(self):
        """True when the problem has a hard bound (on gamma or on chi)."""
        return self.flight_path_max is not None or self.heading_bounds is not None

    @property
    def is_base(self):
        """True for the paper's base problem: V = vmax, L = (1-K) + K M, no bound."""
        return not self.energy_speed and not self.has_penalty and not self.has_bounds

    def penalty_form(self, weight):
        """The problem with the bound |gamma| <= flight_path_max replaced by the exterior penalty
        ``weight`` max(0, |gamma| - flight_path_max)^2 (the paper's "quadratic penalties in the
        integrand of Eq. (17)"; its minima approach the bounded one's as the weight grows); the
        heading bounds, if any, are kept."""
        if self.flight_path_max is None:
            raise ValueError("penalty_form: the problem has no flight-path bound")
        if not weight > 0:
            raise ValueError(f"penalty_form: the weight must be > 0, got {weight!r}")
        return replace(self, excess_weight=float(weight), excess_max=self.flight_path_max, flight_path_max=None)

    def names(self):
        """Short names of the variants in use, e.g. ``["energy", "flight_path"]`` (empty for the base)."""
        out = ["energy"] if self.energy_speed else []
        out += [n for n, w in (("flight_path", self.flight_path), ("flight_path_excess", self.excess_weight),
                               ("heading", self.heading_weight)) if w > 0]
        out += [n for n, b in (("flight_path_max", self.flight_path_max), ("heading_bounds", self.heading_bounds))
                if b is not None]
        return out

    def to_dict(self):
        """The case file's own keys (only those in use), for result.json and ``tfcheck validate``."""
        d = {"speed": self.speed}
        if self.energy_speed:
            d.update(energy=self.energy, gravity=self.gravity)
        pen = {}
        if self.flight_path > 0:
            pen["flight_path"] = self.flight_path
        if self.excess_weight > 0:
            pen["flight_path_excess"] = {"weight": self.excess_weight, "max": self.excess_max}
        if self.heading_weight > 0:
            pen["heading"] = {"weight": self.heading_weight, "ref": self.heading_ref}
        if pen:
            d["penalties"] = pen
        con = {}
        if self.flight_path_max is not None:
            con["flight_path_max"] = self.flight_path_max
        if self.heading_bounds is not None:
            con["heading"] = list(self.heading_bounds)
        if con:
            d["constraints"] = con
        return d


BASE = Formulation()


def _weight(table, key, prefix):
    w = table_value(table, key, prefix, "number", default=0.0)
    if w < 0:
        raise CaseError(f"{prefix}{key}", f"must be >= 0 (a penalty's weight), got {w:g}")
    return w


def _subtable(penalties, name, allowed, form):
    """The table ``penalties.<name>`` with its keys checked (None when absent)."""
    if name not in penalties:
        return None
    t = penalties[name]
    if not isinstance(t, dict):
        raise CaseError(f"penalties.{name}", f"must be a table {form}")
    check_keys(t, allowed, f"penalties.{name}.")
    return t


def parse_formulation(vehicle, penalties):
    """The :class:`Formulation` of a case file's ``[vehicle]`` table (its keys ``speed``,
    ``energy``, ``gravity``; the caller checks the others) and ``[penalties]`` table (or None).
    CaseError naming the field on bad input; the checks that need the terrain (E > F on the
    extent) are :func:`ocp.limits.check_case_lattice`'s."""
    speed = vehicle.get("speed", "max")
    if not isinstance(speed, str):
        raise CaseError("vehicle.speed", f"must be a string, got {type(speed).__name__} {speed!r}")
    check_choice(speed, SPEED_LAWS, "speed law", error=CaseError, field="vehicle.speed")
    energy = gravity = None
    if speed == "energy":
        energy = table_value(vehicle, "energy", "vehicle.", "number", required=True)
        gravity = table_value(vehicle, "gravity", "vehicle.", "number", required=True)
        if gravity <= 0:
            raise CaseError("vehicle.gravity", f"must be > 0, got {gravity:g}")
    else:
        for key in ("energy", "gravity"):
            if key in vehicle:
                raise CaseError(f"vehicle.{key}", 'applies only with speed = "energy" (Eq. 16)')
    if penalties is None:
        return Formulation(speed, energy, gravity)
    if not isinstance(penalties, dict):
        raise CaseError("penalties", f"must be a table, got {type(penalties).__name__}")
    check_keys(penalties, _PENALTIES, "penalties.")
    flight_path = _weight(penalties, "flight_path", "penalties.")
    excess_w, excess_max, heading_w, heading_ref = 0.0, None, 0.0, 0.0
    t = _subtable(penalties, "flight_path_excess", _EXCESS, "{ weight = ..., max = ... }")
    if t is not None:
        excess_w = _weight(t, "weight", "penalties.flight_path_excess.")
        excess_max = table_value(t, "max", "penalties.flight_path_excess.", "number", required=True)
        if not 0 < excess_max < math.pi / 2:
            raise CaseError("penalties.flight_path_excess.max",
                            f"must be in (0, pi/2) rad (a flight-path angle), got {excess_max:g}")
    t = _subtable(penalties, "heading", _HEADING, "{ weight = ..., ref = ... }")
    if t is not None:
        heading_w = _weight(t, "weight", "penalties.heading.")
        heading_ref = table_value(t, "ref", "penalties.heading.", "number", default=0.0)
    return Formulation(speed, energy, gravity, flight_path, excess_w, excess_max, heading_w, heading_ref)


def parse_constraints(form, constraints):
    """``form`` with the hard bounds of a case file's ``[constraints]`` table (None: none):
    ``flight_path_max`` in (0, pi/2) rad and ``heading = [lo, hi]`` with lo < hi. CaseError naming
    the field on bad input; whether a heading at the start and goal keeps both bounds needs the
    terrain (:func:`ocp.limits.check_bounds`)."""
    if constraints is None:
        return form
    if not isinstance(constraints, dict):
        raise CaseError("constraints", f"must be a table, got {type(constraints).__name__}")
    check_keys(constraints, _CONSTRAINTS, "constraints.")
    if not constraints:
        raise CaseError("constraints", "is empty: give flight_path_max, heading or both (or leave the table out)")
    gmax = table_value(constraints, "flight_path_max", "constraints.", "number", default=None)
    if gmax is not None:
        if not 0 < gmax < math.pi / 2:
            raise CaseError("constraints.flight_path_max",
                            f"must be in (0, pi/2) rad (a bound on |gamma|), got {gmax:g}")
        if form.excess_weight > 0:
            raise CaseError("constraints.flight_path_max", "a case takes the flight-path bound as a constraint or "
                            "as penalties.flight_path_excess, not both")
    bounds = None
    if "heading" in constraints:
        v = constraints["heading"]
        if (not isinstance(v, list) or len(v) != 2
                or any(isinstance(a, bool) or not isinstance(a, (int, float)) for a in v)):
            raise CaseError("constraints.heading", f"must be a pair of numbers [lo, hi] (rad), got {v!r}")
        lo, hi = float(v[0]), float(v[1])
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise CaseError("constraints.heading", f"must be finite, got {v!r}")
        if not lo < hi:
            raise CaseError("constraints.heading", f"[{lo:g}, {hi:g}] is empty: it needs lo < hi")
        bounds = (lo, hi)
    return replace(form, flight_path_max=gmax, heading_bounds=bounds)
