"""tfcheck's harness: the command line, and (with the engines) comparison, reports and regression checks.

``from compare import run_case`` (:func:`compare.run.run_case`) and ``from compare import
judge_path`` (:func:`compare.judging.pathjudge.judge_path`) are loaded on first use, so that
``import compare`` (the command line's entry point) stays light."""
__all__ = ["judge_path", "run_case"]


def __getattr__(name):
    if name == "run_case":
        from .run import run_case
        return run_case
    if name == "judge_path":
        from .judging.pathjudge import judge_path
        return judge_path
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
