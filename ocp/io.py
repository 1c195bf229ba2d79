"""Atomic, deterministic result files: write to a temporary file beside the target, then rename."""
import json
import math
import os
import tempfile
from pathlib import Path


def atomic_write_bytes(path, data):
    """Write ``data`` to ``path`` so that readers see the old file or the whole new one, never part."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the usual permissions
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_text(path, text):
    atomic_write_bytes(path, text.encode("utf-8"))


def dumps_json(obj, compact=False):
    """JSON with sorted keys and a trailing newline (NaN/inf written as null); ``compact`` drops
    the indentation (results hold long arrays: a third of the size)."""
    if compact:
        return _compact(obj) + "\n"
    return json.dumps(_finite(obj), sort_keys=True, indent=1, allow_nan=False) + "\n"


def _compact(obj):
    """The compact JSON of ``obj``, without the newline (:func:`dumps_json` and
    :func:`encode_members` both encode this way, so that joined members are its bytes)."""
    return json.dumps(_finite(obj), sort_keys=True, separators=(",", ":"), allow_nan=False)


def atomic_write_json(path, obj, compact=False):
    atomic_write_text(path, dumps_json(obj, compact))


def encode_members(obj, keys):
    """{key: the compact JSON of ``obj[key]``} for ``keys`` of the dict ``obj`` (str keys): a
    result's large members can be encoded while something else runs, its late ones after
    (:func:`join_members`)."""
    return {k: _compact(obj[k]) for k in keys}


def join_members(members):
    """The compact JSON of the dict whose members :func:`encode_members` encoded: the bytes of
    ``dumps_json(obj, compact=True)``, keys sorted as ``sort_keys`` sorts them."""
    return "{" + ",".join(f"{json.dumps(k)}:{members[k]}" for k in sorted(members)) + "}\n"


def write_bench(out_dir, stem, data, markdown):
    """A benchmark's two files, ``OUT/<stem>.json`` (``data``) and ``OUT/<stem>.md``
    (``markdown``), each written atomically, the folder made if missing (every ``tfcheck bench``
    workload writes through this). ``data`` carries the format version and the provenance
    (:func:`ocp.provenance.stamp`), else ValueError."""
    if "schema_version" not in data or "provenance" not in data:
        raise ValueError(f"{stem}: a bench's data carries schema_version and provenance (ocp.provenance.stamp)")
    os.makedirs(out_dir, exist_ok=True)
    atomic_write_json(os.path.join(out_dir, f"{stem}.json"), data)
    atomic_write_text(os.path.join(out_dir, f"{stem}.md"), markdown)


_PLAIN = frozenset((float, int, bool))  # list items JSON writes as they are


def _finite(obj):
    """``obj`` as plain JSON data: dict keys as str, tuples and arrays as lists, NumPy scalars
    as Python numbers, NaN and inf as None. A list of plain finite numbers (the bulk of a
    result: ~140k path values in ``tfcheck run two-hills``) is returned as it is, checked in
    bulk (its items' types, then one sum: NaN or inf in a list makes its sum NaN or inf; a
    sum that overflows takes the item-by-item way), so the pass costs ~5 ms where the
    item-by-item recursion cost 60-130 ms; the data, and so the bytes written, are the same."""
    import numpy as np  # here, not at the top: the command line loads this module before NumPy
    if isinstance(obj, dict):
        return {str(k): _finite(v) for k, v in obj.items()}
    if type(obj) is list and set(map(type, obj)) <= _PLAIN:
        try:
            if math.isfinite(sum(obj)):
                return obj
        except OverflowError:  # ints beyond the float range: item by item
            pass
        return [_finite(v) for v in obj]
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _finite(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def make_output_dir(path, field="--out"):
    """Create the output folder ``path`` now, before any work, and check that it can be written:
    a folder that cannot be made or written is bad input (CaseError naming ``field``), not an
    internal error after the engines have run."""
    from .errors import CaseError
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise CaseError(field, f"cannot create the folder {str(out)!r}: {err.strerror or err}") from None
    check_writable(out, field)
    return out


def check_writable(folder, field):
    """CaseError naming ``field`` unless a file can be created in ``folder`` (tried, then removed)."""
    from .errors import CaseError
    try:
        fd, tmp = tempfile.mkstemp(prefix=".tfcheck-write-test.", dir=folder)
        os.close(fd)
        os.unlink(tmp)
    except OSError as err:
        raise CaseError(field, f"cannot write in the folder {str(folder)!r}: {err.strerror or err}") from None
