"""The figures' file formats and resolution, in a module without NumPy: the command line reads
them for ``--figure-format`` and ``--dpi`` (their help, their checks) before it imports anything
heavy, and :class:`compare.options.ReportOptions` checks with them."""
from ocp.errors import CaseError

DPI = 150  # default PNG resolution (--dpi)
DPI_RANGE = (20, 1200)  # the resolutions accepted: below, text is unreadable; above, a figure is hundreds of MB
FORMATS = ("png", "svg", "pdf")  # --figure-format choices


def check_formats(formats, field):
    """``formats`` (names, in any case, repeats allowed) as a tuple of :data:`FORMATS`, PNG first
    when present; CaseError naming ``field`` for none or an unknown one."""
    fmts = [str(f).strip().lower() for f in ([formats] if isinstance(formats, str) else formats)]
    bad = [f for f in fmts if f not in FORMATS]
    if bad or not fmts:
        what = f"unknown format {bad[0]!r}" if bad else "no format given"
        raise CaseError(field, f"{what}: give one or more of {', '.join(FORMATS)}")
    return tuple(sorted(dict.fromkeys(fmts), key=lambda f: f != "png"))


def check_dpi(dpi, field):
    """``dpi`` (an integer in :data:`DPI_RANGE`, or None for :data:`DPI`) as given; CaseError naming
    ``field`` otherwise."""
    lo, hi = DPI_RANGE
    if dpi is not None and (isinstance(dpi, bool) or not isinstance(dpi, int) or not lo <= dpi <= hi):
        raise CaseError(field, f"must be an integer in [{lo}, {hi}], got {dpi!r}")
    return dpi
