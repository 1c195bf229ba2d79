"""tfcheck's harness: the command line, and (with the engines) comparison, reports and regression checks.

``from compare import run_case`` (:func:`compare.run.run_case`) is loaded on first use, so that
``import compare`` (the command line's entry point) stays light."""
__all__ = ["run_case"]


def __getattr__(name):
    if name == "run_case":
        from .run import run_case
        return run_case
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
