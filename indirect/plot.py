"""Figures of the indirect engine (:class:`~indirect.engine.IndirectResult`): the fan and the
extremals over terrain contours (the paper's Figs. 3, 4, 7), and D(t) along each extremal with
its conjugate point (Figs. 8, 9). Drawn by :mod:`ocp.plotting` from the result's JSON, as the
harness's report draws them."""
from pathlib import Path

from ocp import plotting


def plot_indirect(case, result, path):
    """Write ``path`` (PNG): contours of F (of the masking M where F is flat), the fan (thin),
    the extremals (thick, labelled with J; dashed when not a local minimum, conjugate points
    marked x), start and goal; and ``<stem>-D.png`` beside it with D(t) per extremal. Returns
    both paths."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {"indirect": result.to_json()}
    dpath = path.with_name(path.stem + "-D.png")
    plotting.paths_figure(case, data, path)
    plotting.determinant_figure(case, data, dpath)
    return path, dpath
