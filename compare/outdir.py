"""The output folder of one run: whose files it holds, and removing an earlier run's stale ones.

A run's files are ``result.json``, ``report.md`` and the figures its ``result.json`` lists under
``figures`` ({title: [file names]}; a schema-1 result lists one name per title). Rerunning a case
into its own folder removes the files of the earlier run that the new one does not write (a
figure that no longer applies, a format no longer asked for); a folder holding the run of another
case is refused before any engine runs, naming the case and its files. Other files are never
touched.
"""
import json
from pathlib import Path

from ocp.errors import CaseError



def _read(out_dir):
    p = Path(out_dir) / "result.json"
    if not p.is_file():
        return None
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return {}
    return data if isinstance(data, dict) else {}


def run_files(result):
    """The file names a stored result says its run wrote: ``result.json``, and ``report.md`` with
    the figures when it drew them (not with ``--no-report``)."""
    names = {"result.json"}
    for v in (result.get("figures") or {}).values():
        names.update(["report.md"] + ([v] if isinstance(v, str) else list(v)))
    return {n for n in names if isinstance(n, str) and "/" not in n and n not in ("", ".", "..")}


def check_out_dir(out_dir, case_name):
    """Raise CaseError (field ``--out``) if ``out_dir`` holds the run of a case other than
    ``case_name`` (or a ``result.json`` that is not a tfcheck result). Returns the files of an
    earlier run of ``case_name`` there (:func:`previous_files`; read once: a result.json of
    two-hills takes 30 ms to parse)."""
    old = _read(out_dir)
    if old is None:
        return set()
    other = (old.get("case") or {}).get("name") if old else None
    if other == case_name:
        return run_files(old)
    present = sorted(n for n in run_files(old) if (Path(out_dir) / n).exists()) if old else ["result.json"]
    what = f"the run of case {other!r}" if other else "a result.json that is not a tfcheck result"
    raise CaseError("--out", f"{str(out_dir)!r} holds {what} ({', '.join(present)}): give another folder, "
                             "or remove those files first")


def previous_files(out_dir, case_name):
    """The files of an earlier run of ``case_name`` in ``out_dir`` (empty if there is none)."""
    old = _read(out_dir)
    if not old or (old.get("case") or {}).get("name") != case_name:
        return set()
    return run_files(old)


def remove_stale(out_dir, before, result):
    """Remove the files in ``before`` (an earlier run's) that ``result``'s run did not write.
    Returns the names removed."""
    gone = sorted(before - run_files(result))
    for n in gone:
        try:
            (Path(out_dir) / n).unlink()
        except FileNotFoundError:
            pass
    return gone
