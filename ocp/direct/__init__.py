"""The direct engine: a direct transcription of the terrain-following problem (trapezoidal,
Hermite-Simpson, or orthogonal collocation at Legendre or Radau points), solved by IPOPT.

    from ocp.direct import solve_direct, DirectProblem

The modules, in the order the maths runs: :mod:`~ocp.direct.collocation` (the coefficients C, D,
B of one interval), :mod:`~ocp.direct.options` (option tables and tolerances, the registry of
transcriptions :data:`~ocp.direct.options.TRANSCRIPTIONS` and its one check, :func:`check_method`),
:mod:`~ocp.direct.schemes` (each transcription's per-interval data),
:mod:`~ocp.direct.guesses` (initial paths), :mod:`~ocp.direct.transcription` (the NLP,
:class:`DirectProblem`, and its module docstring: the equations, scaling and the costates),
:mod:`~ocp.direct.postprocess` (path, costates, H, defect), :mod:`~ocp.direct.second_order`
(the reduced Hessian), :mod:`~ocp.direct.result` (:class:`DirectSolution`,
:class:`DirectResult`), :mod:`~ocp.direct.driver` (:func:`solve_direct`: multi-start, merging,
refinement). :mod:`~compare.bench.direct` is its benchmark (its figures: :mod:`compare.figures.case`).

The names below are loaded on first use, so that importing ``ocp.direct.options`` (as the
command line does for its option checks) does not build CasADi functions or import NumPy.
"""
_EXPORTS = {
    "solve_direct": "driver", "same_solution": "driver",
    "DirectProblem": "transcription",
    "DirectSolution": "result", "DirectResult": "result",
    "straight_line_guess": "guesses", "bent_guess": "guesses", "multistart_guesses": "guesses",
    "DirectTolerances": "options", "RESULT_MESSAGES": "options", "TRANSCRIPTIONS": "options",
    "check_method": "options",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from . import driver, guesses, options, result, transcription
    modules = {"driver": driver, "guesses": guesses, "options": options, "result": result,
               "transcription": transcription}
    return getattr(modules[_EXPORTS[name]], name)


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
