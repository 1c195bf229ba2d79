"""The harness's tolerances, in one place. Every report prints the values it used.

Lengths are relative to the terrain extent's diagonal ``L_ref``; costs and times are relative.
Override any of them with ``--tol NAME=VALUE`` or ``Tolerances(**values)``.
"""
from dataclasses import asdict, dataclass, fields, replace

from ocp.errors import CaseError
from ocp.options import check_options


@dataclass(frozen=True)
class Tolerances:
    # Agreement of a matched pair (direct minimum vs indirect extremal):
    J_rel: float = 1e-6  # |J_d - J_i| / |J_i|; both engines reach ~1e-8 on the shipped cases after refinement
    tf_rel: float = 1e-5  # |tf_d - tf_i| / tf_i; tf is flatter in the cost than J, so looser
    path: float = 1e-6  # max distance between the arc-length-resampled paths / L_ref; measured 1e-10 on
    # the closed-form cases and 1.2e-7 on two-hills (paths densified by cubic splines in t first)
    costate_rel: float = 1e-3  # max |lambda_d - lambda_i| / max |lambda_i|; multiplier estimates converge slower than states
    hamiltonian: float = 1e-5  # max |H| along either solution (H = 0 for free final time, Eq. 22), relative to max (1-K)+K M
    # Matching: a direct minimum is "the same solution" as an extremal when both hold: its path
    # is within match_path of the extremal's and its J within match_J_rel of the extremal's.
    match_path: float = 2e-2  # / L_ref: distinct extremals to one goal are separated by far more
    # J is stationary at an extremal, so one solution computed two ways differs in J at second
    # order in the path difference: measured <= 2.3e-9 relative over every shipped case, and
    # <= 2.5e-8 on the Jacksboro DEM's raw 3-arc-second lattice (direct solutions at the mesh cap).
    # There, distinct local minima lie within match_path of each other at J 3.4e-3 apart (a direct
    # minimum 1.7 % of the diagonal from an extremal); 1e-4 separates the two by over 30x each way.
    match_J_rel: float = 1e-4
    # Second-order check: a reduced Hessian eigenvalue below this is "not positive definite"
    reduced_hessian: float = 0.0

    def to_dict(self):
        return asdict(self)

    def with_overrides(self, items):
        """``items``: strings ``NAME=VALUE`` (from the command line). Raises CaseError."""
        names = {f.name for f in fields(self)}
        values = {}
        for item in items or ():
            if "=" not in item:
                raise CaseError("--tol", f"expected NAME=VALUE, got {item!r}")
            k, v = item.split("=", 1)
            check_options([k], names, what="tolerance", error=CaseError, field_prefix="--tol ")
            try:
                fv = float(v)
            except ValueError:
                raise CaseError(f"--tol {k}", f"must be a number, got {v!r}") from None
            if not fv >= 0:
                raise CaseError(f"--tol {k}", f"must be >= 0, got {v!r}")
            values[k] = fv
        return replace(self, **values)


DEFAULT = Tolerances()
