"""The options both shooters of the indirect engine take (:class:`indirect.kernel.EulerKernel`,
:class:`indirect.reference.ReferenceShooter`), with the same names and defaults. A module of
constants only, without NumPy: the command line reads them before it imports anything heavy."""

INTEGRATORS = ("kutta-merson", "adaptive")  # the shooters' integrators (their option `scheme`)
HEADING_RATES = ("exact", "paper")
DEFAULT_STEPS = 100  # Kutta-Merson steps per T_ref = |goal - start| / vmax (the paper used ~70)
DEFAULT_RTOL = 1e-12  # adaptive scheme: relative local error per step on (x, y, chi, J)
DEFAULT_ATOL = 1e-14  # adaptive scheme: absolute local error per step on (x, y, chi, J)
