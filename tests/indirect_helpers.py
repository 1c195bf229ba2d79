"""Shared helpers of the indirect-engine tests: shooter factories and constructed cases."""

import pytest

from ocp.case import load_case
from indirect.reference import ReferenceShooter

SHOOTERS = ("kernel", "reference")
# the same, with the reference variant in the slow tier: for tests that take seconds on the
# reference shooter (scipy per shot); the kernel variant proves the same numbers in the default tier
SHOOTERS_SLOW_REFERENCE = ("kernel", pytest.param("reference", marks=pytest.mark.slow))


def make_shooter(case, name, heading_rate="exact"):
    """The compiled kernel (skipped if it cannot build here) or the reference shooter."""
    if name == "reference":
        return ReferenceShooter(case, heading_rate)
    try:
        from indirect.kernel import EulerKernel
        return EulerKernel(case, heading_rate=heading_rate)
    except Exception as exc:  # noqa: BLE001 -- no compiler: the kernel variant is skipped
        pytest.skip(f"kernel unavailable: {exc}")


def modified_case(name, **changes):
    """A shipped case with top-level fields replaced (e.g. goal, tf_max)."""
    return load_case(name, changes)


# The sphere case with its goal near the antipode -p/|p|^2 = (-1.6, -0.8) of the start p: both
# arcs of the great circle through p and the goal stay inside the extent, so exactly two
# extremals reach the goal: the short arc (J = d, no conjugate point) and the long arc
# (J = 2 pi - d, through the antipode, its conjugate point).
SPHERE_NEAR_ANTIPODE_GOAL = [-1.5, -0.9]
