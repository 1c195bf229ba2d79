"""The options both shooters of the indirect engine take (:class:`indirect.kernel.EulerKernel`,
:class:`indirect.reference.ReferenceShooter`), with the same names and defaults. A module of
constants only, without NumPy: the command line reads them before it imports anything heavy,
and the one table of the indirect engine's renamed options (:func:`renamed`)."""
import warnings

INTEGRATORS = ("kutta-merson", "adaptive")  # the shooters' integrators (their option `integrator`)
HEADING_RATES = ("exact", "paper")  # the heading-rate law: the exact one, or Eq. (25) as printed
DEFAULT_HEADING_RATE = "exact"
DEFAULT_STEPS = 100  # Kutta-Merson steps per T_ref = |goal - start| / vmax (the paper used ~70)
DEFAULT_RTOL = 1e-12  # adaptive integrator: relative local error per step on (x, y, chi, J)
DEFAULT_ATOL = 1e-14  # adaptive integrator: absolute local error per step on (x, y, chi, J)
# The indirect engine's options that have a new name: old name -> the name that replaced it.
# The old names are still accepted, with a one-line warning (:func:`renamed`).
RENAMED = {"scheme": "integrator", "scan_scheme": "scan_integrator"}


class RenamedOptionWarning(FutureWarning):
    """An option given by the name :data:`RENAMED` says was replaced (shown by default, as a
    FutureWarning is to the users of a library)."""


def renamed(options, where):
    """``options`` (a dict) with each old name of :data:`RENAMED` replaced by its new one, a
    :class:`RenamedOptionWarning` saying which name replaced it, prefixed with ``where``
    ("solve_indirect", "sweep.options"); ValueError when both names are given."""
    out = dict(options)
    for old, new in RENAMED.items():
        if old in out:
            if new in out:
                raise ValueError(f"{where}: {old!r} and {new!r} are one option (renamed {new!r}): give one")
            warnings.warn(f"{where}: option {old!r} is renamed {new!r} (the old name still works)",
                          RenamedOptionWarning, stacklevel=3)
            out[new] = out.pop(old)
    return out
