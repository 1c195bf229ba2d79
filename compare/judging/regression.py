"""``tfcheck check``: compare runs against stored results, for users' CI.

The baseline is a JSON file ``{"schema_version": 3, "provenance": {...}, "tolerances": {...},
"cases": {name: entry}}`` (versions since :data:`ocp.provenance.BASELINE_OLDEST` are read)
where an entry is a run's summary (:func:`compare.judging.summary.summarize`) plus ``case_hash`` (the
hash of the normalised case, :func:`ocp.case.case_hash`) and ``tool_version`` (the tfcheck that
wrote it). ``--update-baseline`` creates or rewrites the entries of the cases run. A baseline of
the wrong shape, a case it does not hold and an update whose folder cannot be written are bad
input, found by :func:`preflight` before any engine runs.
"""
import json
import math
from pathlib import Path

from ocp.errors import CaseError
from ocp.io import atomic_write_json, check_writable
from ocp.options import check_options
from ocp.provenance import BASELINE_OLDEST, FORMAT_VERSION, stamp

from .summary import REGRESSION_TOL, REGRESSION_TOL_OLD_NAMES, VERDICT_KEYS, compare_summaries, summarize

# The shape of a baseline entry: field -> kind ("number", "bool", "number?" = number or null,
# "str?"); lists of solutions per engine
_SOLUTION_FIELDS = {"indirect": {"J": "number", "tf": "number", "chi0": "number", "local_min": "bool",
                                 "conjugate_time": "number?"},
                    "direct": {"J": "number", "tf": "number"}}
_ENTRY_FIELDS = {"case": "str?", "verdict": "str?", "case_hash": "str?", "tool_version": "str?"}
ENGINES_OF_ENTRY = ("indirect", "direct")  # an entry lists the engines it was recorded with


def _kind_ok(v, kind):
    if kind.endswith("?") and v is None:
        return True
    kind = kind.rstrip("?")
    if kind == "number":
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    if kind == "bool":
        return isinstance(v, bool)
    return isinstance(v, str)


_KIND_TEXT = {"number": "a finite number", "bool": "true or false", "str": "a string"}


def _shape_error(p, where, what):
    return CaseError("--baseline", f"{str(p)!r} is not a tfcheck baseline: {where}: {what}")


def _check_entry(p, name, entry):
    where = f"cases.{name}"
    if not isinstance(entry, dict):
        raise _shape_error(p, where, f"must be a table, got {type(entry).__name__}")
    for k, kind in _ENTRY_FIELDS.items():
        if k in entry and not _kind_ok(entry[k], kind):
            raise _shape_error(p, f"{where}.{k}", f"must be {_KIND_TEXT[kind.rstrip('?')]} or null")
    for eng, fields in _SOLUTION_FIELDS.items():
        if eng not in entry:
            continue
        sols = entry[eng]
        if not isinstance(sols, list):
            raise _shape_error(p, f"{where}.{eng}", f"must be a list, got {type(sols).__name__}")
        for i, s in enumerate(sols):
            if not isinstance(s, dict):
                raise _shape_error(p, f"{where}.{eng}[{i}]", f"must be a table, got {type(s).__name__}")
            for k, kind in fields.items():
                if k not in s:
                    raise _shape_error(p, f"{where}.{eng}[{i}].{k}", "missing")
                if not _kind_ok(s[k], kind):
                    got = f"{type(s[k]).__name__} {s[k]!r}"[:60]
                    raise _shape_error(p, f"{where}.{eng}[{i}].{k}",
                                       f"must be {_KIND_TEXT[kind.rstrip('?')]}, got {got}")


def read_baseline(path):
    """The baseline at ``path``, its shape checked (CaseError naming the first bad field)."""
    p = Path(path)
    try:
        data = json.loads(p.read_text())
    except FileNotFoundError:
        raise CaseError("--baseline", f"{str(p)!r} does not exist (create it with --update-baseline)") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CaseError("--baseline", f"cannot read {str(p)!r}: {exc}") from None
    version = data.get("schema_version") if isinstance(data, dict) else None
    if (isinstance(version, bool) or not isinstance(version, int) or not BASELINE_OLDEST <= version <= FORMAT_VERSION
            or "cases" not in data):
        raise CaseError("--baseline", f"{str(p)!r} is not a tfcheck baseline (schema_version "
                                      f"{BASELINE_OLDEST} to {FORMAT_VERSION})")
    if not isinstance(data["cases"], dict):
        raise _shape_error(p, "cases", f"must be a table, got {type(data['cases']).__name__}")
    tols = data.get("tolerances", {})
    if not isinstance(tols, dict):
        raise _shape_error(p, "tolerances", "must be a table")
    tols = data["tolerances"] = {REGRESSION_TOL_OLD_NAMES.get(k, k): v for k, v in tols.items()}
    check_options(tols, REGRESSION_TOL, what="tolerance", field_prefix="tolerances.",
                  error=lambda field, message: _shape_error(p, field, message))
    for k, v in tols.items():
        if not _kind_ok(v, "number") or v < 0:
            raise _shape_error(p, f"tolerances.{k}", "must be a number >= 0")
    for name, entry in data["cases"].items():
        _check_entry(p, name, entry)
        vs = entry.get("verdicts")
        if vs is not None and not (isinstance(vs, dict) and set(vs) <= set(VERDICT_KEYS)
                                   and all(isinstance(v, str) for v in vs.values())):
            raise _shape_error(p, f"cases.{name}.verdicts", f"must be a table of {', '.join(VERDICT_KEYS)} "
                                                            f"to strings")
    return data


def regression_tolerances(items):
    """``--regression-tol NAME=VALUE`` strings as {name: value} over :data:`REGRESSION_TOL`
    (CaseError naming the option)."""
    out = {}
    for item in items or ():
        if "=" not in item:
            raise CaseError("--regression-tol", f"expected NAME=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        check_options([k], REGRESSION_TOL, what="regression tolerance", error=CaseError,
                      field_prefix="--regression-tol ")
        try:
            fv = float(v)
        except ValueError:
            raise CaseError(f"--regression-tol {k}", f"must be a number, got {v!r}") from None
        if not 0 <= fv < math.inf:
            raise CaseError(f"--regression-tol {k}", f"must be a finite number >= 0, got {v!r}")
        out[k] = fv
    return out


def preflight(names, baseline_path, update=False, engines=ENGINES_OF_ENTRY):
    """Everything about the baseline that can be wrong, checked before any engine runs: its
    shape, that it holds every case ``names`` (when comparing) recorded with the same
    ``engines``, and (``update``) that its folder can be written. Returns the baseline's data
    (None when updating a file not yet there)."""
    p = Path(baseline_path)
    if update:
        folder = p.parent
        if not folder.is_dir():
            raise CaseError("--baseline", f"the folder {str(folder)!r} does not exist")
        check_writable(folder, "--baseline")
        return read_baseline(p) if p.exists() else None
    data = read_baseline(p)
    for n in names:
        if n not in data["cases"]:
            raise CaseError("--baseline", f"{str(p)!r} has no case {n!r} (add it with --update-baseline)")
        recorded = [e for e in ENGINES_OF_ENTRY if e in data["cases"][n]]
        if recorded != [e for e in ENGINES_OF_ENTRY if e in engines]:
            raise CaseError("--engines", f"the baseline's case {n!r} was recorded with {' and '.join(recorded)} "
                                         f"(run with --engines {','.join(recorded)}, or rewrite it with "
                                         f"--update-baseline)")
    return data


def entry(result, case_hash=None):
    """A baseline entry for one run: its summary, the case's hash and the tool's version."""
    from ocp import __version__
    return {**summarize(result), "case_hash": case_hash, "tool_version": __version__}


def check(results, baseline_path, update=False, tol=None, hashes=None):
    """``results``: result dicts of the runs; ``hashes``: {case name: case hash}. Returns
    ``(regressions, notes)``: lists of one-line messages; notes say what changed beside the
    numbers (the case file since the baseline was written, the tool's version). A case missing
    from the baseline is a CaseError. With ``update`` the baseline's entries for ``results`` are
    (re)written and nothing is compared."""
    hashes = hashes or {}
    p = Path(baseline_path)
    tol = {**REGRESSION_TOL, **(tol or {})} if update else dict(tol or {})
    if update:
        old = read_baseline(p)["cases"] if p.exists() else {}
        old.update({r["case"]["name"]: entry(r, hashes.get(r["case"]["name"])) for r in results})
        atomic_write_json(p, stamp({"tolerances": dict(tol), "cases": old}))
        return [], []
    base = preflight([r["case"]["name"] for r in results], p,
                     engines=[e for e in ENGINES_OF_ENTRY if all(e in r for r in results)])
    tol = {**REGRESSION_TOL, **base.get("tolerances", {}), **tol}  # the command line's over the baseline's
    bad, notes = [], []
    for r in results:
        name = r["case"]["name"]
        old = base["cases"][name]
        h_old, h_new = old.get("case_hash"), hashes.get(name)
        if h_old and h_new and h_old != h_new:
            notes.append(f"{name}: the case changed since the baseline was written "
                         f"(case hash {h_new[:12]}, baseline {h_old[:12]})")
        from ocp import __version__
        if old.get("tool_version") and old["tool_version"] != __version__:
            notes.append(f"{name}: the baseline was written by tfcheck {old['tool_version']}, this is {__version__}")
        bad += compare_summaries(summarize(r), old, tol)
    return bad, notes
