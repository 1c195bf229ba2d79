"""The result of one Euler solution (one integration of Eqs. 11, 12 and the heading-rate law from
a chosen chi(0)), shared by every integrator of the indirect engine.

Events (all located inside a step by dense output and root finding, not at step ends):

* ``"closest"``: closest approach to the goal, where g(t) = (r - goal) . r_dot crosses zero from
  below. Every closest approach before termination is recorded in ``approaches``; with
  ``stop_at_closest=True`` the first one terminates the run.
* ``"left-terrain"``: x or y leaves the terrain extent (terminal; the path ends on the boundary).
* ``"time-limit"``: t reached ``t_max`` (terminal).

Signed miss distance at a closest approach: the component of (goal - r) across the path,
``miss = (v_x (g_y - y) - v_y (g_x - x)) / |v|`` -- positive when the goal lies to the left of
the direction of travel (counter-clockwise in the x-y plane). Because a positive chi turns
toward -y (Eq. 12), increasing chi(0) swings the path clockwise, leaving the goal further to
its left: it raises the miss (flat terrain: miss = d sin(chi0 - chi_goal)).
"""
from dataclasses import InitVar, dataclass, field

import numpy as np

from .options import DEFAULT_ATOL, DEFAULT_RTOL, DEFAULT_STEPS, HEADING_RATES, INTEGRATORS  # noqa: F401 -- the shooters' options

STATUSES = ("closest", "left-terrain", "time-limit", "failed")
LEGENDRE_FAILS = ("the path reached H_chichi = 0, where Legendre-Clebsch (Eq. 31) fails and the heading "
                  "rate is singular (a heading-dependent penalty too heavy for the terrain)")  # why a shooter
#   stopped a path of a case whose running cost depends on the heading: no extremal continues there
LEGENDRE_MARGIN = 1e-6  # a path stops where H_chichi < LEGENDRE_MARGIN * L (L the running cost there):
#   chi_dot divides by H_chichi, so it is a million times its size elsewhere; the approach to
#   H_chichi = 0 goes as chi_dot ~ (t* - t)^(-1/2), and the adaptive step underflows near
#   H_chichi ~ 1e-7 L (measured on two-hills, w = 2), so the margin stops it before that


@dataclass
class Approach:
    """One closest approach to the goal: time, position, signed miss, cost so far."""
    t: float
    x: float
    y: float
    miss: float
    J: float


@dataclass
class Trajectory:
    """One Euler solution from ``chi0``.

    Arrays have one entry per output node (the step ends, plus the terminal event point):
    ``t``, ``x``, ``y``, ``chi`` and the running cost ``J`` (Eq. 17). ``dxy_dchi0`` (shape (n, 2))
    holds d(x, y)/d chi(0) from the variational equations when they were requested, else None.
    ``status`` is one of :data:`STATUSES`; ``message`` says what happened in words. ``shooter``
    is the shooter that integrated it: :meth:`conditions` evaluates the costates (Eqs. 23-24) and
    the necessary conditions along the path with it, on first use.
    """
    chi0: float
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    chi: np.ndarray
    J: np.ndarray
    status: str
    message: str = ""
    approaches: list = field(default_factory=list)
    dxy_dchi0: np.ndarray | None = None
    dchi_dchi0: np.ndarray | None = None
    nfev: int = 0
    shooter: InitVar[object] = None  # kept as an attribute, not a field (asdict, ==, repr skip it)

    def __post_init__(self, shooter):
        self.shooter = shooter
        self._conditions = None

    def __repr__(self):
        return (f"Trajectory(chi0={self.chi0:.10g}, status={self.status!r}, tf={self.tf:.10g}, "
                f"J_final={self.J_final:.10g},\n           {self.t.size} nodes, "
                f"{len(self.approaches)} closest approach(es), nfev={self.nfev})")

    def conditions(self):
        """The necessary conditions along this Euler solution, a dict (see
        :func:`indirect.conditions.path_checks`): ``costates`` {t, lambda_x, lambda_y} of
        Eqs. (23)-(24), ``H`` and ``H_chi`` at every node (Eqs. 19, 21; 0 to rounding, since the
        costates solve H = 0 and H_chi = 0), ``euler_lagrange_max_abs`` (Eq. 20), ``H_chichi_min``
        (Eq. 31), ``S_min``/``S_max`` (Eq. 27) and the printed Eq. (28). Computed on first use
        (about 1 ms for a few hundred nodes) and kept."""
        if self._conditions is None:
            if self.shooter is None:
                raise ValueError("this Trajectory was not made by a shooter: no case to evaluate "
                                 "its conditions on (use indirect.conditions.path_checks)")
            from .conditions import path_checks  # the model's CasADi functions: loaded on demand
            self._conditions = path_checks(self.shooter.case, self.shooter, self)
        return self._conditions

    @property
    def tf(self):
        return float(self.t[-1])

    @property
    def J_final(self):
        return float(self.J[-1])

    @property
    def first_approach(self):
        return self.approaches[0] if self.approaches else None


def stop_count(stop_at_closest, stop_after, largest=64):
    """The closest approach at which a path run ends (0: none) for the shooters' ``shoot`` and
    ``fan``: ``stop_after`` (an int j >= 1, checked) overrides ``stop_at_closest`` (1 or 0)."""
    if stop_after is None:
        return int(bool(stop_at_closest))
    s = check_stop_after(stop_after, 1, largest)
    if s.ndim:
        raise ValueError(f"stop_after of a path run must be one int, got {stop_after!r}")
    return int(s)


def check_stop_after(stop_after, n, largest=64):
    """``stop_after`` of the shooters' ``misses``: an int j, or one per heading (shape (n,)), each
    in [1, ``largest``]. Returns it as an int array (0-d for one j); ValueError naming what is
    wrong otherwise."""
    s = np.asarray(stop_after)
    if s.ndim > 1 or (s.ndim == 1 and s.size != n):
        raise ValueError(f"stop_after must be an int or one per heading ({n}), got shape {s.shape}")
    if s.dtype.kind not in "iu" and not (s.dtype.kind == "f" and np.all(s == np.round(s))):
        raise ValueError(f"stop_after must be integers, got {stop_after!r}")
    s = s.astype(np.int64)
    if s.size and not (s.min() >= 1 and s.max() <= largest):
        raise ValueError(f"stop_after must be in [1, {largest}], got {stop_after!r}")
    return s


def compute_conditions(trajectories):
    """Compute :meth:`Trajectory.conditions` of every trajectory in ``trajectories`` not computed
    yet, those of one shooter in one evaluation (:func:`indirect.conditions.path_checks_many`):
    each gets the dict its own ``conditions()`` would compute, bitwise (tested), for a fraction
    of the per-path work (the fields' jet and the compiled loop are called once)."""
    groups = {}
    for tr in trajectories:
        if tr._conditions is None and tr.shooter is not None:
            groups.setdefault(id(tr.shooter), []).append(tr)
    if not groups:
        return
    from .conditions import path_checks_many  # the model's CasADi functions: loaded on demand
    for todo in groups.values():
        sh = todo[0].shooter
        for tr, c in zip(todo, path_checks_many(sh.case, sh, todo)):
            tr._conditions = c
