"""The global referee's grid sizes (:mod:`compare.referee.solve`), in a module without NumPy: the
command line checks ``--referee-grid`` with them before it imports anything heavy."""
import numbers

from ocp.errors import CaseError

DEFAULT_GRID = 881  # points on the longer axis of the fine grid: at 801 the error estimate was 2e-7
# (two-hills-k0), 4.9e-6 (two-hills), 6.7e-6 (-wind) and 1.06e-5 (-threat); at 881 all four are
# below the 1e-5 asked (tests/test_referee.py, slow tier; timings in reports/bench-referee.md)
MIN_GRID = 41  # the coarsest of the three grids then has 11 points per axis: fewer cannot resolve any terrain
REPORT_CHOICES = ("auto", "on", "off")  # tfcheck report --referee: auto = on when agd/hfmpy are installed


def check_points(points, field="--referee-grid"):
    """``points`` (fine-grid nodes on the longer axis) as an int, at least :data:`MIN_GRID`
    (CaseError naming ``field`` otherwise); whether memory holds them is
    :func:`compare.referee.solve.check_grid`'s to say."""
    if isinstance(points, bool) or not isinstance(points, numbers.Integral) or points < MIN_GRID:
        raise CaseError(field, f"must be an integer >= {MIN_GRID}, got {points!r}")
    return int(points)
