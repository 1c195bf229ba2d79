"""Checking names against a table, once for the whole project: option names
(:func:`check_options`) and choices among names (:func:`check_choice`), each answering an unknown
name with the valid ones and the nearest ("did you mean", :mod:`difflib`).

Both raise ``error``: ValueError by default (library options), or
:class:`~ocp.errors.CaseError` with ``field`` where the input is a case file, a spec or the
command line (the CLI turns that into one line and exit code 2)."""
import difflib


def did_you_mean(name, valid):
    """``"did you mean 'x'?"`` for the nearest of ``valid`` to ``name``, or "" if none is near."""
    near = difflib.get_close_matches(str(name), sorted(str(v) for v in valid), n=1)
    return f"did you mean {near[0]!r}?" if near else ""


def _raise(error, field, message):
    raise (error(message) if field is None else error(field, message))


def check_choice(value, valid, what, error=ValueError, field=None):
    """``value`` if it is one of ``valid``; else ``error`` with "unknown <what> <value> (one of
    ...; did you mean ...?)" (``error(field, message)`` when ``field`` is given)."""
    if value in valid:
        return value
    hint = did_you_mean(value, valid)
    _raise(error, field, f"unknown {what} {value!r} (one of {', '.join(map(str, valid))}"
                         + (f"; {hint})" if hint else ")"))


def check_options(given, valid, where=None, what="option", error=ValueError, field_prefix=None):
    """Every name of ``given`` (a dict or names) is one of ``valid``; else ``error`` naming the
    first unknown one, the nearest and the valid ones ("unknown <what> 'x' (did you mean 'y'?);
    valid <what>s: ..."), prefixed with ``where`` ("solve_direct: ..."). With ``field_prefix``
    the error is ``error(field_prefix + name, message)`` (CaseError: the field is the key)."""
    for k in given:
        if k not in valid:
            hint = did_you_mean(k, valid)
            msg = (f"unknown {what} {k!r}" + (f" ({hint})" if hint else "")
                   + f"; valid {what}s: {', '.join(sorted(valid))}")
            if field_prefix is not None:
                _raise(error, f"{field_prefix}{k}", msg)
            _raise(error, None, f"{where}: {msg}" if where else msg)
