"""``tfcheck check``: compare runs against stored results, for users' CI.

The baseline is a JSON file ``{"schema_version": 1, "tolerances": {...}, "cases": {name: summary}}``
(see :func:`compare.summary.summarize`). ``--update-baseline`` creates or rewrites it.
"""
import json
from pathlib import Path

from ocp.case import SCHEMA_VERSION
from ocp.errors import CaseError
from ocp.io import atomic_write_json

from .summary import REGRESSION_TOL, compare_summaries, summarize


def read_baseline(path):
    p = Path(path)
    try:
        data = json.loads(p.read_text())
    except FileNotFoundError:
        raise CaseError("--baseline", f"{str(p)!r} does not exist (create it with --update-baseline)") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise CaseError("--baseline", f"cannot read {str(p)!r}: {exc}") from None
    if not isinstance(data, dict) or data.get("schema_version") != SCHEMA_VERSION or "cases" not in data:
        raise CaseError("--baseline", f"{str(p)!r} is not a tfcheck baseline (schema_version {SCHEMA_VERSION})")
    return data


def check(results, baseline_path, update=False, tol=REGRESSION_TOL):
    """``results``: result dicts of the runs. Returns the list of regressions (empty: none).
    With ``update`` the baseline is (re)written from ``results`` and nothing is compared."""
    if update:
        old = {}
        if Path(baseline_path).exists():
            old = read_baseline(baseline_path)["cases"]
        old.update({r["case"]["name"]: summarize(r) for r in results})
        atomic_write_json(baseline_path, {"schema_version": SCHEMA_VERSION, "tolerances": dict(tol), "cases": old})
        return []
    base = read_baseline(baseline_path)
    tol = {**tol, **base.get("tolerances", {})}
    bad = []
    for r in results:
        name = r["case"]["name"]
        if name not in base["cases"]:
            bad.append(f"{name}: not in the baseline (add it with --update-baseline)")
            continue
        bad += compare_summaries(summarize(r), base["cases"][name], tol)
    return bad
