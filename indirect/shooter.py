"""The interface both shooters implement: the compiled kernel (:class:`indirect.kernel.EulerKernel`)
and the reference (:class:`indirect.reference.ReferenceShooter`). The search, the conjugate-point
tests and the path checks use a shooter only through these four methods, so they never import a
shooter's module.

States are (x, y, chi, J): x, y in the case's length unit, chi in rad (chi = 0 flies toward +x, a
positive chi turns toward -y, Eq. 12), J in time units; one state is a column, so ``rhs`` takes
and returns arrays of shape (4,) or (4, n) (with ``variational``, on the kernel, (8, ...): the
state and d(x, y, chi, J)/d chi0).
"""
from typing import Protocol, runtime_checkable

import numpy as np

from .trajectory import DEFAULT_ATOL, DEFAULT_RTOL, DEFAULT_STEPS, Trajectory


@runtime_checkable
class Shooter(Protocol):
    """Euler solutions of one case from its start, flown at V = vmax (see :mod:`indirect.trajectory`
    for the events, statuses and the signed miss). ``case`` is the :class:`ocp.case.Case`."""

    case: object

    def shoot(self, chi0: float, integrator: str = "kutta-merson", steps: int = DEFAULT_STEPS,
              stop_at_closest: bool = True, variational: bool = False, t_max: float | None = None,
              rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL,
              stop_after: int | None = None) -> Trajectory:
        """One Euler solution from chi(0) = ``chi0`` (rad)."""
        ...

    def fan(self, chi0s, integrator: str = "kutta-merson", steps: int = DEFAULT_STEPS,
            stop_at_closest: bool = True, variational: bool = False, t_max: float | None = None,
            rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL,
            stop_after: int | None = None) -> list:
        """One Trajectory per heading of ``chi0s`` (shape (n,)), as :meth:`shoot` gives them."""
        ...

    def misses(self, chi0s, integrator: str = "kutta-merson", steps: int = DEFAULT_STEPS,
               stop_at_closest: bool = True, t_max: float | None = None, rtol: float = DEFAULT_RTOL,
               atol: float = DEFAULT_ATOL, approaches: int = 1, stop_after=None) -> dict:
        """The signed miss at the closest approaches for every heading, without paths: a dict of
        arrays of shape (n,) (``miss``, ``t``, ``J``, ``x``, ``y``, ``status``,
        ``n_approaches``; with ``approaches`` = k > 1 also ``approach_*`` of shape (n, k))."""
        ...

    def rhs(self, states) -> np.ndarray:
        """(x_dot, y_dot, chi_dot, J_dot) at ``states`` of shape (4,) or (4, n), the same shape
        back: Eqs. (11), (12), the heading-rate law and Eq. (17)."""
        ...
