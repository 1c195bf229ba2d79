"""The figure of ``tfcheck judge``: the judged path over the terrain with the global optimum and
the minimum the path falls into, and the altitude F and the running cost w = (1-K) + K M
(Eq. 17: J is the area under w against t) along each, drawn with the house helpers of
:mod:`compare.figures.base` and the terrain map of :mod:`compare.figures.case`."""
import numpy as np

from compare.figures.base import FONT, colour, few_ticks, figure_data, halo, legend, legend_width, save, title, unit
from compare.figures.case import MAP_BOTTOM, MAP_TOP, map_sheet, terrain_axes

STEM = "judge"  # judge.png (and the other formats asked for)
PATH_COLOUR = "k"  # the judged path: black over the grey map, apart from every extremal colour
PROFILE_W, PROFILE_GAP = 3.6, 0.62  # inches: the profile axes' width and the room for their labels


def _curves(judgement):
    """(label, path dict with t, colour, line width, style) of each path drawn."""
    go, fi, paths = judgement.global_optimum, judgement.falls_into, judgement.paths
    out = []
    if "path" in paths:
        out.append((f"judged path: J = {judgement.J:.6g} ({judgement.verdict})", paths["path"], PATH_COLOUR, 1.6, "-"))
    if go and "global" in paths:
        out.append((f"global optimum, extremal {go['extremal']}: J = {go['J']:.6g}", paths["global"],
                    colour(go["extremal"]), 2.0, "-"))
    if fi and "falls_into" in paths and not (go and fi.get("extremal") == go["extremal"]):
        k = fi.get("extremal")
        name = f"extremal {k}" if k is not None else "direct minimum"
        how = "falls into" if fi["method"] == "solved" else "nearest stored minimum"
        out.append((f"{how}: {name}, J = {fi['J']:.6g}", paths["falls_into"], colour(k) if k is not None else "0.45",
                    1.8, (0, (4, 1.6))))
    return out


def judge_figure(case, judgement, given=None):
    """The Figure (module docstring); ``given``: the points as given (x, y), marked on the map."""
    from matplotlib.lines import Line2D
    view = {"case": case.to_dict(), "figure_data": figure_data(case, {})}
    curves = _curves(judgement)
    labels = [c[0] for c in curves] + (["the points given"] if given is not None else [])
    sheet, ax, cax, x_right = map_sheet(view, [], map_width=4.2, right=PROFILE_GAP + PROFILE_W + 0.2 + legend_width(labels))
    terrain_axes(sheet.fig, ax, cax, view)
    handles = []
    for _, p, col, lw, ls in curves:
        ax.plot(p["x"], p["y"], color=col, lw=lw, ls=ls, zorder=3, path_effects=halo(lw))
        handles.append(Line2D([], [], color=col, lw=lw, ls=ls))
    if given is not None:
        (ln,) = ax.plot(given[0], given[1], ls="", marker="o", ms=2.6, color=PATH_COLOUR, mfc="w", mew=0.6, zorder=4)
        handles.append(ln)
    title(ax, f"{case.name}: {(judgement.verdict or 'no verdict').upper()}", size=FONT + 2)
    h_total = sheet.h - MAP_BOTTOM - MAP_TOP
    gap = 0.45
    h_each = (h_total - gap) / 2
    x0 = x_right + PROFILE_GAP
    ax_alt = sheet.add(x0, MAP_BOTTOM + h_each + gap, PROFILE_W, h_each)
    ax_cost = sheet.add(x0, MAP_BOTTOM, PROFILE_W, h_each, sharex=ax_alt)
    for _, p, col, lw, ls in curves:
        x, y, t = (np.asarray(p[k], float) for k in ("x", "y", "t"))
        ax_alt.plot(t, case.F(x, y), color=col, lw=lw, ls=ls)
        ax_cost.plot(t, (1.0 - case.K) + case.K * case.M(x, y), color=col, lw=lw, ls=ls)  # Eq. (17)
    ax_alt.set_ylabel("altitude F" + unit(view, "altitude"), fontsize=FONT + 1)
    ax_cost.set_ylabel("running cost (1-K) + K M", fontsize=FONT + 1)
    ax_cost.set_xlabel("t (each path flown at vmax)", fontsize=FONT + 1)
    title(ax_alt, "altitude along the paths", size=FONT + 1)
    title(ax_cost, "running cost along the paths: J is the area under each", size=FONT + 1)
    for a in (ax_alt, ax_cost):
        a.tick_params(labelsize=FONT)
        a.grid(True, alpha=0.3)
        few_ticks(a)
    ax_alt.tick_params(labelbottom=False)
    legend(sheet, ax_alt.get_position().y1 * sheet.h, x0 + PROFILE_W + 0.2, handles, labels)
    return sheet.fig


def write_figure(case, judgement, out_dir, formats=("png",), dpi=None, given=None):
    """Draw and save the figure as ``out_dir/judge.<fmt>``; returns the file names."""
    from compare.figures.options import DPI
    return save(judge_figure(case, judgement, given), out_dir, STEM, formats, dpi or DPI)

