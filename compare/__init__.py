"""tfcheck's harness: it runs the two engines (:mod:`indirect`, :mod:`ocp.direct`) on a case,
judges whether their answers agree, draws the figures and writes the reports; its entry point is
the command line, :mod:`compare.cli` (``tfcheck``).

The map of the harness, in layers, lowest first. A module imports only from its own layer or a
lower one, never upward, and no two modules import each other, even behind a function-level
import (``tests/test_layout.py`` reads this map and checks the code against it). A folder is a
wing (a subpackage with one job; its ``__init__.py`` imports nothing, so that the command line
can load one option table of a wing before NumPy); the rest are the top-level modules every
wing shares.

0. engines, tolerances, outdir, timed: the engines' names and failure statuses, the agreement
   tolerances, the files of an output folder, the engines run under a time limit.
1. judging, figures: judging/ matches the engines' solutions, gives the verdict and holds the
   closed-form oracles and the regression baselines; figures/ draws the case figures and the
   checks' figures (what they share, and the worker process that draws them beside the engines).
2. referee: the global referee (fast marching on the terrain's metric), its options, solve and figure.
3. report, options: a case's report.md and a batch's, and the redrawing of stored results; the
   options of a run (which engines and theirs, the report's figures, the referee), checked whole.
4. run: one case end to end (run_case): both engines, the judge, the referee, result.json, the report.
5. sweep, study, paths: sweep/ runs batches over cases, K and goals (the spec, the jobs and
   their executors, the summary); study/ measures accuracy against cost of the transcriptions
   and integrators, and writes its report; paths/ judges anyone's path against the optimum
   (tfcheck judge, the pytest helper) and writes the published reference optima.
6. bench, batch: bench/ holds every benchmark of the project (the whole check, the engines, the
   figures, the referee) and the timing helpers; batch reports the shipped cases (demo, report).
7. cli, compare: the command line (argparse subcommands and a dispatch table) and this package.

``from compare import run_case`` (:func:`compare.run.run_case`), its options
(``EngineOptions``, ``ReportOptions``, ``RefereeOptions``: :mod:`compare.options`) and ``from
compare import judge_path`` (:func:`compare.paths.judge.judge_path`) are loaded on first use, so
that ``import compare`` (the command line's entry point) stays light."""
__all__ = ["EngineOptions", "RefereeOptions", "ReportOptions", "judge_path", "run_case"]


def __getattr__(name):
    if name == "run_case":
        from .run import run_case
        return run_case
    if name in ("EngineOptions", "RefereeOptions", "ReportOptions"):
        from . import options
        return getattr(options, name)
    if name == "judge_path":
        from .paths.judge import judge_path
        return judge_path
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
