"""The engines the harness runs, by name (a light module: the command line checks names with it)."""
from ocp.errors import CaseError
from ocp.options import check_choice

ENGINES = ("indirect", "direct")
# The status of an engine's section in result.json that the harness wrote because the engine did
# not return one: negative, failures like the engines' own (-1, -2; README "Exit codes")
ENGINE_RAISED = -9  # the engine raised: its exception in ``message`` and ``traceback``
ENGINE_CRASHED = -10  # the engine's child process ended before it finished (run with a time limit)
ENGINE_TIMED_OUT = -11  # stopped at the time limit before it finished


def check_engines(engines):
    """The engine names as a tuple, each one of :data:`ENGINES` (else CaseError naming --engines)."""
    for e in engines:
        check_choice(e, ENGINES, "engine", CaseError, "--engines")
    return tuple(engines)
