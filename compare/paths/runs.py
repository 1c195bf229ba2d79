"""How ``tfcheck judge`` and ``tfcheck references`` read a ``tfcheck run`` result: one function,
:func:`run_sections`, for a stored ``result.json`` and for what :func:`compare.run.run_case`
returns alike, and :func:`read_run_folder` for ``--from DIR``."""
import json
from dataclasses import dataclass
from pathlib import Path

from ocp.errors import CaseError

from compare.engines import RUN_COMPLETE, RUN_TIMED_OUT


@dataclass(frozen=True)
class RunSections:
    """The parts of a run's result that are read here (JSON dicts as in ``result.json``; None
    where the run has no such section): ``case`` (normalised), ``indirect``, ``direct``,
    ``comparison``, ``verdict``, ``reasons``, ``referee``, ``status``, ``provenance``,
    ``tolerances``; ``source`` the folder it was read from (None: a result in memory)."""
    case: dict
    indirect: dict | None
    direct: dict | None
    comparison: dict | None
    verdict: str | None
    reasons: list
    referee: dict | None
    status: int | None
    provenance: dict | None
    tolerances: dict | None
    source: str | None = None


def run_sections(result, source=None):
    """:class:`RunSections` of a run's result: a ``result.json`` dict, or the object
    :func:`~compare.run.run_case` returns (read through its ``to_json()`` when it has one, else
    as the dict it is)."""
    data = result.to_json() if hasattr(result, "to_json") else result
    return RunSections(case=data.get("case") or {}, indirect=data.get("indirect"), direct=data.get("direct"),
                       comparison=data.get("comparison"), verdict=data.get("verdict"),
                       reasons=list(data.get("reasons") or []), referee=data.get("referee"),
                       status=data.get("status"), provenance=data.get("provenance"),
                       tolerances=data.get("tolerances"), source=source)


def run_tolerances(run):
    """The harness's :class:`~compare.tolerances.Tolerances` the run was judged with (its stored
    ``tolerances``; the defaults for names it does not hold)."""
    from compare.tolerances import Tolerances
    names = Tolerances.__dataclass_fields__
    return Tolerances(**{k: float(v) for k, v in (run.tolerances or {}).items() if k in names})


def read_run_folder(folder, case, field="--from"):
    """The :class:`RunSections` of ``folder/result.json``, a complete run of both engines on
    ``case`` (its normalised form equal to the stored one). Anything else is a CaseError naming
    ``field``: no such file, not a tfcheck result, another case or another version of it, a run
    that timed out or ran one engine."""
    p = Path(folder) / "result.json"
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise CaseError(field, f"{str(folder)!r} holds no result.json (give the --out folder of a tfcheck run)") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise CaseError(field, f"{str(p)!r} cannot be read as JSON ({err})") from None
    if not isinstance(data, dict) or "schema_version" not in data or "case" not in data:
        raise CaseError(field, f"{str(p)!r} is not the result of a tfcheck run")
    from compare.report import upgrade_result
    run = run_sections(upgrade_result(data), str(folder))
    name = run.case.get("name")
    if name != case.name:
        raise CaseError(field, f"{str(p)!r} is the run of case {name!r}, not {case.name!r}")
    now = json.loads(json.dumps(case.to_dict()))  # as the stored one went through JSON
    changed = sorted(k for k in set(now) | set(run.case) if now.get(k) != run.case.get(k))
    if changed:
        raise CaseError(field, f"{str(p)!r} is a run of another version of case {name!r} (it differs in "
                               f"{', '.join(changed)}): run it again")
    if run.status != RUN_COMPLETE or run.indirect is None or run.direct is None:
        why = "timed out" if run.status == RUN_TIMED_OUT else "ran one engine"
        raise CaseError(field, f"{str(p)!r} is a run that {why}: the judge needs both engines' complete results")
    return run
