"""The engines the harness runs, by name (a light module: the command line checks names with it)."""
from ocp.errors import CaseError
from ocp.options import check_choice

ENGINES = ("indirect", "direct")
# The status of an engine's section in result.json that the harness wrote because the engine did
# not return one: negative, failures like the engines' own (-1, -2; README "Exit codes")
ENGINE_RAISED = -9  # the engine raised: its exception in ``message`` and ``traceback``
ENGINE_CRASHED = -10  # the engine's child process ended before it finished (run with a time limit)
ENGINE_TIMED_OUT = -11  # stopped at the time limit before it finished
# A run's own outcome (result.json's "success", "status", "message"), by the engines' convention:
# 0 every engine asked for returned its section (each says how it fared), negative the run stopped
RUN_COMPLETE = 0
RUN_TIMED_OUT = ENGINE_TIMED_OUT  # stopped at its time limit: the code of the sections it cut short
RUN_MESSAGES = {RUN_COMPLETE: "every engine asked for ran to its end",
                RUN_TIMED_OUT: "stopped at the time limit"}


def run_status(status, detail=""):
    """result.json's ``success``, ``status`` and ``message`` of a run whose status is ``status``
    (a key of :data:`RUN_MESSAGES`); ``detail``, if given, is the message."""
    return {"success": status == RUN_COMPLETE, "status": status, "message": detail or RUN_MESSAGES[status]}


def check_engines(engines, field="--engines"):
    """The engine names as a tuple, at least one, each one of :data:`ENGINES` once (else CaseError
    naming ``field``)."""
    if isinstance(engines, str) or not engines:
        raise CaseError(field, f"must be a non-empty list of engines from {', '.join(ENGINES)}, got {engines!r}")
    for e in engines:
        check_choice(e, ENGINES, "engine", CaseError, field)
    if len(set(engines)) < len(engines):
        raise CaseError(field, f"names an engine twice: {', '.join(engines)}")
    return tuple(engines)
