"""The engines the harness runs, by name (a light module: the command line checks names with it)."""
from ocp.errors import CaseError
from ocp.options import check_choice

ENGINES = ("indirect", "direct")


def check_engines(engines):
    """The engine names as a tuple, each one of :data:`ENGINES` (else CaseError naming --engines)."""
    for e in engines:
        check_choice(e, ENGINES, "engine", CaseError, "--engines")
    return tuple(engines)
