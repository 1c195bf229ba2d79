"""A path to judge, read from what a planner wrote: a CSV, a JSON of arrays, or another tfcheck run.

* CSV: a header naming the columns ``x``, ``y`` and optionally ``t`` (any order, any case), then
  one point a line in the case's units (length units, time units); blank lines and lines starting
  with ``#`` are skipped.
* JSON: ``{"x": [...], "y": [...]}`` or ``{"t": [...], "x": [...], "y": [...]}``.
* A ``result.json`` of ``tfcheck run``: its best converged direct solution, else its global
  candidate (the cheapest extremal without a conjugate point), with that path's times.

Or, in Python, a dict of arrays like the JSON. Every defect is a :class:`~ocp.errors.CaseError`
naming the line and column (or the JSON field) and what is wrong, found before anything runs:
no header, an unknown or repeated column, a row of the wrong length, a value that is not a
number or not finite, fewer than 2 points, t not increasing strictly.
"""
import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path

from ocp.errors import CaseError

from .runs import run_sections

COLUMNS = ("t", "x", "y")
MIN_POINTS = 2  # a start and a goal


@dataclass(frozen=True)
class GivenPath:
    """The points of a path as given (lists of floats, in the case's units; ``t`` None when the
    planner gave no times) and where they came from (``source``: a file name and, for a tfcheck
    run, which of its paths)."""
    x: list
    y: list
    t: list | None
    source: str


def _number(text, field, source):
    try:
        v = float(text)
    except (TypeError, ValueError):
        raise CaseError(field, f"not a number ({text!r})", source) from None
    if not math.isfinite(v):
        raise CaseError(field, f"not finite ({text!r})", source)
    return v


def _check(x, y, t, source, where):
    """At least MIN_POINTS points; t increasing strictly. ``where(k, column)``: the field of
    point k's column, for the message."""
    if len(x) < MIN_POINTS:
        what = "no points" if not x else "one point"
        raise CaseError("PATH", f"{what}: a path needs at least {MIN_POINTS} (from the start to the goal)", source)
    if t is not None:
        for k in range(1, len(t)):
            if not t[k] > t[k - 1]:
                how = "repeated" if t[k] == t[k - 1] else "decreasing"
                raise CaseError(where(k, "t"), f"{how} ({t[k]!r} after {t[k - 1]!r}): t must increase strictly",
                                source)
    return GivenPath(x, y, t, source)


def read_csv(path):
    """:class:`GivenPath` of a CSV file (module docstring)."""
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as err:
        raise CaseError("PATH", f"cannot read {source!r}: {getattr(err, 'strerror', None) or err}") from None
    rows = [(n, r) for n, r in enumerate(csv.reader(text.splitlines()), start=1)
            if r and any(c.strip() for c in r) and not r[0].lstrip().startswith("#")]
    if not rows:
        raise CaseError("PATH", "no header and no points: the first line names the columns (x,y or t,x,y)", source)
    n0, header = rows[0]
    names = [h.strip().lower() for h in header]
    if all(_is_number(h) for h in names):
        raise CaseError(f"PATH line {n0}", "no header: the first line must name the columns (x,y or t,x,y), "
                                           f"got the numbers {','.join(header)}", source)
    for i, h in enumerate(names):
        if h not in COLUMNS:
            raise CaseError(f"PATH line {n0}", f"unknown column {header[i].strip()!r} (the columns are x, y and "
                                               "optionally t)", source)
        if names.index(h) != i:
            raise CaseError(f"PATH line {n0}", f"column {h!r} named twice", source)
    missing = [c for c in ("x", "y") if c not in names]
    if missing:
        raise CaseError(f"PATH line {n0}", f"no column {' or '.join(map(repr, missing))} (the columns are x, y and "
                                           "optionally t)", source)
    cols = {h: [] for h in names}
    lines = []
    for n, r in rows[1:]:
        if len(r) != len(names):
            raise CaseError(f"PATH line {n}", f"{len(r)} values, the header names {len(names)}", source)
        for h, v in zip(names, r):
            cols[h].append(_number(v.strip(), f"PATH line {n}, column {h}", source))
        lines.append(n)
    return _check(cols["x"], cols["y"], cols.get("t"), source,
                  lambda k, c: f"PATH line {lines[k]}, column {c}")


def _is_number(text):
    try:
        float(text)
    except ValueError:
        return False
    return True


def from_arrays(data, source):
    """:class:`GivenPath` of ``{"x": [...], "y": [...][, "t": [...]]}`` (lists or arrays)."""
    if not isinstance(data, dict):
        raise CaseError("PATH", f"expected an object with arrays x, y and optionally t, got {type(data).__name__}",
                        source)
    unknown = sorted(set(data) - set(COLUMNS))
    if unknown:
        raise CaseError(f"PATH field {unknown[0]}", "unknown (the fields are x, y and optionally t)", source)
    cols = {}
    for k in COLUMNS:
        if k not in data or (k == "t" and data[k] is None):
            if k != "t":
                raise CaseError(f"PATH field {k}", "missing", source)
            continue
        v = data[k]
        if isinstance(v, (str, bytes, dict)) or not hasattr(v, "__len__"):
            raise CaseError(f"PATH field {k}", f"must be an array of numbers, got {type(v).__name__}", source)
        cols[k] = [_number(item, f"PATH field {k}[{i}]", source) for i, item in enumerate(v)]
    lengths = {k: len(v) for k, v in cols.items()}
    if len(set(lengths.values())) > 1:
        raise CaseError("PATH", "arrays of different lengths (" + ", ".join(f"{k}: {n}" for k, n in lengths.items())
                        + ")", source)
    return _check(cols["x"], cols["y"], cols.get("t"), source, lambda k, c: f"PATH field {c}[{k}]")


def from_run(result, source):
    """:class:`GivenPath` of a tfcheck run's answer: its best converged direct solution, else its
    global candidate; CaseError when it has neither."""
    run = run_sections(result)
    sols = [(j, s) for j, s in enumerate((run.direct or {}).get("solutions", [])) if s.get("success") and s.get("path")]
    if sols:
        j, s = min(sols, key=lambda js: js[1]["J"])
        p, which = s["path"], f"direct solution {j} (J = {s['J']:.10g})"
    else:
        exs = (run.indirect or {}).get("extremals", [])
        k = next((i for i, e in enumerate(exs) if e.get("local_min")), None)
        if k is None:
            raise CaseError("PATH", "a tfcheck result with no converged direct solution and no extremal without a "
                                    "conjugate point: no path to judge", source)
        p, which = exs[k]["path"], f"extremal {k} (J = {exs[k]['J']:.10g})"
    got = from_arrays({c: p[c] for c in COLUMNS}, source)
    return GivenPath(got.x, got.y, got.t, f"{source}: {which}")


def is_run_result(data):
    """Whether a JSON object is a tfcheck run's result (rather than a path of arrays)."""
    return isinstance(data, dict) and "schema_version" in data and ("indirect" in data or "direct" in data)


def read_path(ref):
    """A :class:`GivenPath` from ``ref``: a file name (``.csv`` or ``.json``, module docstring), a
    dict of arrays, or a tfcheck run's result (a dict or an object with ``to_json()``)."""
    if isinstance(ref, GivenPath):
        return ref
    if hasattr(ref, "to_json") or is_run_result(ref):
        return from_run(ref, "the run given")
    if isinstance(ref, dict):
        return from_arrays(ref, None)
    path = Path(ref)
    suffix = path.suffix.lower()
    if suffix == ".csv":
        return read_csv(path)
    if suffix != ".json":
        raise CaseError("PATH", f"{str(path)!r}: give a .csv or .json file (see `tfcheck judge --help`)")
    try:
        data = json.loads(path.read_text(encoding="utf-8-sig"))
    except OSError as err:
        raise CaseError("PATH", f"cannot read {str(path)!r}: {err.strerror or err}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise CaseError("PATH", f"not valid JSON ({err})", str(path)) from None
    return from_run(data, str(path)) if is_run_result(data) else from_arrays(data, str(path))
