"""Figures of the direct engine's results (:class:`~ocp.direct.DirectResult`): the solutions over
labelled terrain contours, and the mesh-refinement convergence. Drawn by :mod:`ocp.plotting`
from the result's JSON, as the harness's report draws them; each returns the PNG's path."""
from pathlib import Path

from . import plotting


def plot_direct(case, result, path_png):
    """The solutions of ``result`` over the terrain F of ``case`` (contours labelled with F in
    the case's altitude unit), start and goal marked. Returns ``path_png``."""
    plotting.paths_figure(case, {"direct": result.to_json()}, Path(path_png))
    return path_png


def plot_mesh_convergence(result, path_png):
    """|J_N - J_prev| / |J_N| against the number of intervals (or the degree) for each
    solution's refinement table, on log-log axes, with the refine_tol line. Returns ``path_png``."""
    plotting.mesh_figure(None, {"direct": result.to_json()}, Path(path_png))
    return path_png
