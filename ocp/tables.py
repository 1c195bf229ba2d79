"""Typed reads of a case file's TOML tables: each value checked for its kind, a bad one a
:class:`~ocp.errors.CaseError` naming its field (``vehicle.vmax``) in one line."""
import math

from .errors import CaseError
from .options import check_options


def check_keys(table, allowed, prefix):
    """CaseError naming the first key of ``table`` not in ``allowed`` (with a "did you mean")."""
    check_options(table, allowed, what="key", error=CaseError, field_prefix=prefix)


def table_value(table, key, prefix, kind, required=False, default=None):
    """``table[key]`` checked as ``kind`` (number, int, bool, str, point, table, extent): CaseError
    naming the field ``prefix + key`` when it is missing (``required``), of the wrong type or not
    finite; ``default`` when absent."""
    fq = f"{prefix}{key}"
    if key not in table:
        if required:
            raise CaseError(fq, "missing required field")
        return default
    v = table[key]
    if isinstance(v, float) and not math.isfinite(v):  # TOML's inf and nan, wherever they are given
        raise CaseError(fq, f"must be finite, got {v!r}")
    if kind == "number":
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise CaseError(fq, f"must be a number, got {type(v).__name__} {v!r}")
        if not math.isfinite(v):
            raise CaseError(fq, f"must be finite, got {v!r}")
        return float(v)
    if kind == "int":
        if isinstance(v, bool) or not isinstance(v, int):
            raise CaseError(fq, f"must be an integer, got {type(v).__name__} {v!r}")
        return v
    if kind == "bool":
        if not isinstance(v, bool):
            raise CaseError(fq, f"must be true or false, got {type(v).__name__} {v!r}")
        return v
    if kind == "str":
        if not isinstance(v, str):
            raise CaseError(fq, f"must be a string, got {type(v).__name__} {v!r}")
        return v
    if kind == "point":
        if (not isinstance(v, list) or len(v) != 2
                or any(isinstance(a, bool) or not isinstance(a, (int, float)) for a in v)):
            raise CaseError(fq, f"must be a pair of numbers [x, y], got {v!r}")
        if not all(math.isfinite(a) for a in v):
            raise CaseError(fq, f"must be finite, got {v!r}")
        return (float(v[0]), float(v[1]))
    if kind == "table":
        if not isinstance(v, dict):
            raise CaseError(fq, f"must be a table, got {type(v).__name__}")
        return v
    if kind == "extent":
        if (not isinstance(v, list) or len(v) != 2
                or any(not isinstance(r, list) or len(r) != 2 for r in v)
                or any(isinstance(a, bool) or not isinstance(a, (int, float)) for r in v for a in r)):
            raise CaseError(fq, f"must be [[xmin, xmax], [ymin, ymax]], got {v!r}")
        (x0, x1), (y0, y1) = v
        if not all(math.isfinite(a) for a in (x0, x1, y0, y1)):
            raise CaseError(fq, "must be finite")
        if not x1 > x0:
            raise CaseError(fq, f"x range is reversed or empty ([{x0}, {x1}])")
        if not y1 > y0:
            raise CaseError(fq, f"y range is reversed or empty ([{y0}, {y1}])")
        return ((float(x0), float(x1)), (float(y0), float(y1)))
    raise AssertionError(kind)
