"""Every figure of tfcheck, drawn from the JSON content of a result alone (its ``case``,
``indirect``, ``direct``, ``comparison`` and ``figure_data`` sections), so that a stored
``result.json`` is redrawn without solving again (``tfcheck report --from DIR``): the terrain map
and the paths over it, the altitude along them, a case's whole set (:func:`draw_case`), and
:func:`plot_indirect`, :func:`plot_direct`, :func:`plot_mesh_convergence` for an engine's result
object. :mod:`compare.figures.base` holds what the figures share (:func:`figure_data`, the one
place that evaluates the terrain for drawing, once per case), :mod:`compare.figures.checks` the
figures that check the solutions (D(t), costates and Hamiltonian, mesh).
"""
import math
from pathlib import Path

import numpy as np

from .base import (FONT, MAP_POINTS, FAN_COLOUR, THREAT_COLOUR,
                   CONTOUR_LEVELS, CONTOUR_POINTS, Sheet, case_info, colour, direct_converged, direct_drawn, direct_marker,
                   direct_matches, few_ticks, figure_data, file_names, halo, key_columns, legend, legend_width,
                   NoCollection, save, nondimensional, title, undrawn_line, unit, value, Writer)
from .options import DPI, FORMATS
from .bounds import ARC_LINE, arcs_on_path, bound_figure, bounded, cheapest_bounded, continuation_figure, penalty_family
from .checks import determinant_count, determinant_figures, mesh_figure, overlay_figure
from .layers import (axes_inches, draw_extremals, drawn_extremals, extremal_labels, extremal_style,
                     global_candidate, wind_label, wind_layer)

__all__ = ["DPI", "FORMATS", "MAP_POINTS", "figure_data", "save", "paths_figure", "law_figure", "altitude_figure",
           "determinant_figures", "overlay_figure", "mesh_figure", "draw_case", "plot_indirect", "plot_direct",
           "plot_mesh_convergence"]


# ------------------------------------------------------------------ the terrain map
def _cmap():
    """The elevation colours: matplotlib's `Greys` from 0.06 to 0.5 (near white low, mid grey
    high; lightness falls monotonically, so it reads in print and for colour-blind readers),
    under which the coloured paths keep their contrast."""
    from matplotlib.colors import ListedColormap
    import matplotlib
    return ListedColormap(matplotlib.colormaps["Greys"](np.linspace(0.06, 0.5, 256)))


def terrain_axes(fig, ax, cax, result, hillshade=True, contours=True, goal=True):
    """The elevation map under labelled-by-colour-bar contours (``contours`` False: none), start
    and goal (``goal`` False: the start alone), axes labelled with units. ``cax``: the colour
    bar's axes (None: no colour bar)."""
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import LightSource, Normalize
    from matplotlib.ticker import MaxNLocator
    c, ext, _ = case_info(result)
    m = (result.get("figure_data") or {}).get("map")
    (x0, x1), (y0, y1) = ext
    if m is not None:
        x, y, Z = np.asarray(m["x"], float), np.asarray(m["y"], float), np.asarray(m["z"], float)
        lo, hi = float(Z.min()), float(Z.max())
        if hi > lo:
            cmap, norm = _cmap(), Normalize(lo, hi)
            uniform = np.allclose(np.diff(x), x[1] - x[0]) and np.allclose(np.diff(y), y[1] - y[0])
            shade = hillshade and uniform  # a lattice with uneven steps is drawn as cells, unshaded
            if shade:
                # vertical exaggeration: the steepest slope shaded as about 1:1
                gx, gy = np.gradient(Z, x, y)
                ve = 1.0 / max(float(np.hypot(gx, gy).max()), 1e-300)
                rgba = LightSource(azdeg=315, altdeg=45).shade(
                    Z.T, cmap=cmap, norm=norm, blend_mode="soft", vert_exag=ve,
                    dx=float(x[1] - x[0]), dy=float(y[1] - y[0]), fraction=0.6)
            if uniform:
                img = np.round(255.0 * rgba).astype(np.uint8) if shade else Z.T  # 8-bit RGBA: Agg resamples
                # it without converting (the paths figure's draw 8 ms faster than from float RGBA)
                ax.imshow(img, origin="lower", extent=(x[0], x[-1], y[0], y[-1]), cmap=cmap, norm=norm,
                          interpolation="bilinear", aspect="auto", zorder=0)
            else:
                ax.pcolormesh(x, y, Z.T, cmap=cmap, norm=norm, shading="nearest", zorder=0)
            levels = MaxNLocator(CONTOUR_LEVELS).tick_values(lo, hi)
            k = max(1, math.ceil(max(x.size, y.size) / CONTOUR_POINTS))
            cs = ax.contour(x[::k], y[::k], Z[::k, ::k].T, levels=levels, colors="k", linewidths=0.35,
                            alpha=0.45, zorder=1) if contours else None
            if cax is not None:
                cb = fig.colorbar(ScalarMappable(norm, cmap), cax=cax, ticks=levels[::2])
                if cs is not None:
                    cb.add_lines(cs)
                what = "terrain F = h_c + f + P" if m["label"] == "F" else "masking M"
                cb.set_label(what + unit(result, "altitude"), fontsize=FONT + 1)
                cb.ax.tick_params(labelsize=FONT)
        elif cax is not None:
            cax.set_axis_off()
    ax.plot(*c.get("start", (np.nan, np.nan)), "o", color="k", mfc="w", mew=1.5, ms=6, zorder=6)
    ax.annotate("start", c.get("start", (0, 0)), textcoords="offset points", xytext=(-6, 6), ha="right",
                fontsize=FONT, zorder=6, path_effects=halo(0.0))
    if goal:
        ax.plot(*c.get("goal", (np.nan, np.nan)), "*", color="k", mfc="w", mew=1.2, ms=11, zorder=6)
        ax.annotate("goal", c.get("goal", (0, 0)), textcoords="offset points", xytext=(6, 6),
                    fontsize=FONT, zorder=6, path_effects=halo(0.0))
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    lu = unit(result, "length")
    ax.set_xlabel(f"x, downrange{lu}", fontsize=FONT + 1)
    ax.set_ylabel(f"y, crossrange{lu}", fontsize=FONT + 1)
    ax.tick_params(labelsize=FONT)
    few_ticks(ax)


def map_box(result, map_width):
    """Width and height (inches) of the map axes at the extent's aspect, at most 5.2 in high."""
    _, ext, _ = case_info(result)
    (x0, x1), (y0, y1) = ext
    aspect = (y1 - y0) / (x1 - x0)
    w, h = map_width, map_width * aspect
    if h > 5.2:
        h, w = 5.2, 5.2 / aspect
    return w, h


MAP_LEFT, MAP_BOTTOM, MAP_TOP = 0.62, 0.5, 0.32  # inches around the map axes
CBAR_GAP, CBAR_W, CBAR_LABELS = 0.12, 0.14, 0.72  # colour bar: gap, width, room for its labels


def map_sheet(result, legend_labels, map_width=4.6, right=0.0, bold=()):
    """A sheet with the map axes at its data aspect, a colour bar beside it and, to the right,
    ``right`` inches more plus room for a legend of ``legend_labels`` (those numbered in ``bold``
    in bold). Returns (sheet, ax, cax,
    x in inches where the room to the right starts)."""
    w, h = map_box(result, map_width)
    cb_x = MAP_LEFT + w + CBAR_GAP
    x_right = cb_x + CBAR_W + CBAR_LABELS
    ncol = key_columns(len(legend_labels), MAP_BOTTOM + h) if legend_labels else 0  # as legend() will lay it out
    key_w = ncol * (legend_width(legend_labels, bold=bold) + 0.3) - 0.3 if legend_labels else 0.0
    width = x_right + right + key_w + 0.1
    sheet = Sheet(width, MAP_BOTTOM + h + MAP_TOP)
    ax = sheet.add(MAP_LEFT, MAP_BOTTOM, w, h)
    cax = sheet.add(cb_x, MAP_BOTTOM, CBAR_W, h)
    return sheet, ax, cax, x_right


def _undrawn_direct(result):
    """The key line of the converged direct solutions :func:`direct_drawn` leaves out, or None."""
    drawn = {j for j, _ in direct_drawn(result)}
    return undrawn_line(result, "direct minima", [s["J"] for j, s in direct_converged(result) if j not in drawn])


def _path_items(result):
    """The paths figure's key texts, in the order :func:`paths_figure` draws their handles (so
    the sheet can be sized before drawing); the indices of those in bold (the global candidate)."""
    ind = result.get("indirect") or {}
    c = result.get("case") or {}
    labels = []
    if ind.get("fan"):
        labels.append(f"fan: {len(ind['fan'])} Euler solutions")
    first = len(labels)
    labels += extremal_labels(result)
    gc, drawn = global_candidate(result), drawn_extremals(result)
    bold = (first + drawn.index(gc),) if gc in drawn else ()
    ref = result.get("referee") or {}
    if ref.get("path"):
        labels.append(f"referee geodesic: J = {value(result, 'cost', ref['J'], '.6g')} ({ref.get('global')})")
    match = direct_matches(result)
    for j, s in direct_drawn(result):
        labels.append(f"direct {j}: J = {value(result, 'cost', s['J'], '.6g')}"
                      + (f" (extremal {match[j]})" if match.get(j) is not None else ""))
    if _arc_pieces(result):
        labels.append(f"on a bound: direct {cheapest_bounded(result)[0]}")
    more = _undrawn_direct(result)
    if more:
        labels.append(more)
    if c.get("threats"):
        labels.append("threat dome: P > height/e inside")
    if wind_label(result):
        labels.append(wind_label(result))
    return labels, bold


def _arc_pieces(result):
    """The pieces of the cheapest bounded direct solution's path on its bounds (flight path and heading)."""
    best = cheapest_bounded(result)
    return [] if best is None else arcs_on_path(best[1], "arcs") + arcs_on_path(best[1], "heading_arcs")


DIRECT_MARK_IN = 0.36  # inches between a direct solution's markers along its path; each solution's
#   first marker shifted by a third of that from the last's, so that markers on one path interleave


def draw_geodesic(ax, result, zorder=4):
    """The referee's geodesic (black, dashed: the gaps show the extremal under it); its handle,
    or None when the result has none."""
    from matplotlib.lines import Line2D
    ref = result.get("referee") or {}
    if not ref.get("path"):
        return None
    ax.plot(ref["path"]["x"], ref["path"]["y"], color="k", lw=1.6, dashes=(3, 3), zorder=zorder)
    return Line2D([], [], color="k", lw=1.6, dashes=(3, 3))


def paths_figure(result, hillshade=True):
    """The fan (thin, grey), every indirect extremal (coloured; solid: local minimum, dashed:
    past a conjugate point, marked x; the global candidate heavier, its J beside it; coinciding
    paths in dash phases: :mod:`compare.figures.layers`), the referee's geodesic when it ran, the
    direct solutions (black-edged markers, one shape each), the threat domes (circles where P
    falls to 1/e of its height) and the wind over the elevation map: the paper's Figs. 3, 4 and 7.
    Returns the Figure."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle
    labels, bold = _path_items(result)
    sheet, ax, cax, leg_x = map_sheet(result, labels, bold=bold)
    terrain_axes(sheet.fig, ax, cax, result, hillshade)
    c, _, windy = case_info(result)
    ind = result.get("indirect") or {}
    handles = []
    fan = ind.get("fan") or []
    if fan:  # one collection: one artist, not one per heading
        from matplotlib.collections import LineCollection
        ax.add_collection(LineCollection([np.column_stack((f["x"], f["y"])) for f in fan], colors=FAN_COLOUR,
                                         linewidths=0.6, alpha=0.6, zorder=2), autolim=False)
        handles.append(Line2D([], [], color=FAN_COLOUR, lw=0.6, alpha=0.6))
    wind = wind_layer(ax, result)
    handles += draw_extremals(ax, result)
    geo = draw_geodesic(ax, result)
    if geo is not None:
        handles.append(geo)
    match = direct_matches(result)
    diag = math.hypot(*axes_inches(ax))
    for k, (j, s) in enumerate(direct_drawn(result)):
        (ln,) = ax.plot(s["path"]["x"], s["path"]["y"], ls="", marker=direct_marker(result, j), color="k",
                        mfc="w" if match.get(j) is None else colour(match[j]), mew=0.9, ms=5.5,
                        markevery=((k % 3 + 0.5) * DIRECT_MARK_IN / 3 / diag, DIRECT_MARK_IN / diag), zorder=4)
        handles.append(ln)
    arcs = _arc_pieces(result)
    for x, y in arcs:
        ax.plot(x, y, zorder=3.5, **ARC_LINE)
    if arcs:
        handles.append(Line2D([], [], **ARC_LINE))
    if _undrawn_direct(result):
        handles.append(Line2D([], [], ls="", marker=""))
    threats = c.get("threats") or []
    for t in threats:
        ax.add_patch(Circle((t["x"], t["y"]), math.sqrt(t["sigma2"]), fc=(0.55, 0.0, 0.0, 0.05), ec=THREAT_COLOUR,
                            lw=1.2, ls="-.", hatch="//", hatch_linewidth=0.5, zorder=2.5))
        ax.plot(t["x"], t["y"], "+", color=THREAT_COLOUR, ms=8, mew=1.5, zorder=4)
    if threats:
        from matplotlib.patches import Patch
        handles.append(Patch(fc=(0.55, 0.0, 0.0, 0.05), ec=THREAT_COLOUR, lw=1.2, ls="-.", hatch="//",
                             hatch_linewidth=0.5))
    if wind is not None:
        handles.append(wind)
    title(ax, f"{c.get('name', '')}: K = {c.get('K', float('nan')):g}" + (", with wind" if windy else "")
          + (" (nondimensional)" if nondimensional(result) else ""), size=FONT + 2)
    top = ax.get_position().y1 * sheet.h
    legend(sheet, top, leg_x, handles, labels, bold=bold)
    return sheet.fig


def law_figure(result, printed):
    """The extremals of the exact heading-rate law (blue, solid) and of the printed Eq. (25)
    (red, dashed) to the same goal, one legend entry per law (the report's table pairs them).
    ``printed``: the printed law's indirect JSON section."""
    from matplotlib.lines import Line2D
    laws = (("exact law", (result.get("indirect") or {}).get("extremals", []), "tab:blue", 1.8, "-"),
            ("printed Eq. (25)", printed.get("extremals", []), "tab:red", 1.4, (0, (4, 1.6))))
    labels = [f"{name}: {len(exs)} extremal(s)" + (f", J = {min(e['J'] for e in exs):.6g} to "
                                                   f"{value(result, 'cost', max(e['J'] for e in exs), '.6g')}"
                                                   if exs else "") for name, exs, *_ in laws]
    sheet, ax, cax, leg_x = map_sheet(result, labels)
    terrain_axes(sheet.fig, ax, cax, result)
    handles = []
    for _, exs, col, lw, ls in laws:
        for e in exs:
            ax.plot(e["path"]["x"], e["path"]["y"], color=col, lw=lw, ls=ls, zorder=3, path_effects=halo(lw))
        handles.append(Line2D([], [], color=col, lw=lw, ls=ls))
    title(ax, f"{result['case']['name']}: exact heading-rate law against the printed Eq. (25)", size=FONT + 2)
    legend(sheet, ax.get_position().y1 * sheet.h, leg_x, handles, labels)
    return sheet.fig


# ------------------------------------------------------------------ along the paths
def altitude_figure(results):
    """Altitude F against time along the extremals (the paper's Fig. 6). One result: every
    extremal that is a local minimum, coloured as in the paths figure. Several results over one
    terrain (different K): the best extremal of each, beside them on the map (Fig. 5)."""
    several = len(results) > 1
    if several:
        rows = [(r, global_candidate(r), colour(k), f"K = {r['case']['K']:g}") for k, r in enumerate(results)]
    else:
        r = results[0]
        exs = (r.get("indirect") or {}).get("extremals", [])
        rows = [(r, i, colour(i), f"extremal {i}") for i, e in enumerate(exs) if e.get("local_min")]
    rows = [row for row in rows if row[1] is not None]
    labels = []
    for r, i, _, name in rows:
        e = r["indirect"]["extremals"][i]
        labels.append(f"{name}: tf = {value(r, 'time', e['tf'], '.4g')}, J = {value(r, 'cost', e['J'], '.5g')}")
    if several:
        sheet, ax_map, cax, x_alt = map_sheet(results[0], labels, map_width=3.6, right=0.6 + 4.0 + 0.15)
        terrain_axes(sheet.fig, ax_map, cax, results[0])
        title(ax_map, "best extremal per K (Fig. 5)", size=FONT + 2)
        x_alt += 0.6
        ax = sheet.add(x_alt, MAP_BOTTOM, 4.0, sheet.h - MAP_BOTTOM - MAP_TOP)
    else:
        sheet = Sheet(0.7 + 4.6 + 0.15 + legend_width(labels), 3.4)
        x_alt = 0.7
        ax = sheet.add(x_alt, 0.5, 4.6, 2.6)
    for r, i, col, _ in rows:
        e = r["indirect"]["extremals"][i]
        alt = (r.get("figure_data") or {}).get("altitude") or []
        if i < len(alt):  # one case: each extremal's line style as on its map (the colours repeat after 12)
            ax.plot(e["path"]["t"], alt[i], color=col, lw=1.8, ls="-" if several else extremal_style(i, e)[1])
        if several:
            ax_map.plot(e["path"]["x"], e["path"]["y"], color=col, lw=1.8, zorder=3, path_effects=halo(1.8))
    r0 = results[0]
    ax.set_xlabel("t" + unit(r0, "time"), fontsize=FONT + 1)
    ax.set_ylabel("altitude F = h_c + f + P" + unit(r0, "altitude"), fontsize=FONT + 1)
    ax.tick_params(labelsize=FONT)
    few_ticks(ax)
    ax.grid(True, alpha=0.3)
    title(ax, "altitude along the paths (Fig. 6)" if several else
           f"{r0['case']['name']}: altitude along the locally minimising extremals", size=FONT + 2)
    top = ax.get_position().y1 * sheet.h
    legend(sheet, top, x_alt + ax.get_position().width * sheet.w + 0.15, ax.get_lines(), labels)
    return sheet.fig


# ------------------------------------------------------------------ a case's set
def case_figures(result):
    """The figures of one case, in the order drawn: ``[(title, stem, draw)]``, ``draw()``
    making the Figure. Which figures a case has is decided from ``result`` alone, without
    matplotlib, so their file names are known before any is drawn (:func:`figure_names`)."""
    exs = (result.get("indirect") or {}).get("extremals", [])
    plan = [("paths over terrain", "paths", lambda: paths_figure(result))]
    alt = (result.get("figure_data") or {}).get("altitude") or []
    if any(e.get("local_min") for e in exs) and any(np.ptp(a) > 0 for a in alt):  # not on flat F (sphere)
        plan.append(("altitude along the extremals", "altitude", lambda: altitude_figure([result])))
    n_det = determinant_count(result)
    dets = []  # D(t) is laid out for all its figures at once (a shared scale), on the first draw

    def det(k):
        if not dets:
            dets.extend(determinant_figures(result))
        return dets[k]
    for k in range(n_det):
        plan.append(("conjugate-point determinant D(t)" + (f" ({k + 1})" if n_det > 1 else ""),
                     "determinant" + (f"-{k + 1}" if k else ""), lambda k=k: det(k)))
    if (result.get("comparison") or {}).get("pairs"):
        plan.append(("costates and Hamiltonian", "overlay", lambda: overlay_figure(result)))
    if bounded(result):
        plan.append(("flight path and heading under the bounds", "bounds", lambda: bound_figure(result)))
    fam = penalty_family(result)
    if fam is not None and len(fam["members"]) >= 2:
        plan.append(("penalty continuation against the bound", "continuation", lambda: continuation_figure(result)))
    if any(any(m.get("rel_change") for m in s.get("mesh") or []) for s in (result.get("direct") or {}).get("solutions", [])):
        plan.append(("direct mesh convergence", "mesh", lambda: mesh_figure(result)))
    return plan


def figure_names(result, formats=("png",)):
    """{title: [file names]} that :func:`draw_case` writes for ``result``, without drawing."""
    return {title: file_names(stem, formats) for title, stem, _ in case_figures(result)}


INDIRECT_STEMS = ("altitude", "determinant")  # figures drawn from the case and the indirect
#   section alone (and figure_data): the same files however much of the result is there


def draw_case(result, out_dir, formats=("png",), dpi=DPI, only=None, skip=()):
    """Every figure of one case (:func:`case_figures`) into ``out_dir``: {title: [file names]}
    (PNG first when asked); ``only``: just the figures whose file stems start with one of these;
    ``skip``: not those whose stems start with one of these. The PNGs are compressed and written on a
    :class:`~compare.figures.base.Writer`'s thread while the next figure draws; every file exists
    when this returns. The garbage collector pauses meanwhile
    (:class:`~compare.figures.base.NoCollection`)."""
    out_dir = Path(out_dir)
    plan = [p for p in case_figures(result)
            if (only is None or p[1].startswith(tuple(only))) and not p[1].startswith(tuple(skip))]
    with NoCollection(), Writer() as w:
        return {title: save(draw(), out_dir, stem, formats, dpi, w) for title, stem, draw in plan}


# ------------------------------------------------------------------ an engine's result object
def _suffix(path):
    return path.suffix.lstrip(".").lower() or "png"


def plot_indirect(case, result, path, dpi=DPI):
    """The indirect engine's figures (:class:`~indirect.engine.IndirectResult`): write ``path``
    (its suffix the format: .png, .svg or .pdf) -- the elevation map of F (of the masking M
    where F is flat) with its colour bar, the fan, the extremals (labelled with J; dashed past a
    conjugate point, which is marked), start and goal: the paper's Figs. 3, 4, 7 -- and
    ``<stem>-D<suffix>`` beside it with D(t) per extremal (Figs. 8, 9). Returns both paths."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {"case": case.to_dict(), "indirect": result.to_json()}
    data["figure_data"] = figure_data(case, data)
    save(paths_figure(data), path.parent, path.stem, (_suffix(path),), dpi)
    dets = determinant_figures(data)
    if dets:
        save(dets[0], path.parent, path.stem + "-D", (_suffix(path),), dpi)
    return path, path.with_name(f"{path.stem}-D.{_suffix(path)}")


def plot_direct(case, result, path, dpi=DPI):
    """The solutions of a :class:`~ocp.direct.DirectResult` (one marker shape each) over the
    elevation map of ``case``, start and goal marked; ``path``'s suffix is the format. Returns
    ``path``."""
    path = Path(path)
    data = {"case": case.to_dict(), "direct": result.to_json()}
    data["figure_data"] = figure_data(case, data)
    save(paths_figure(data), path.parent, path.stem, (_suffix(path),), dpi)
    return path


def plot_mesh_convergence(result, path, dpi=DPI):
    """|J_N - J_prev| / |J_N| against the number of intervals (or the degree) for each
    solution's refinement table of a :class:`~ocp.direct.DirectResult`, on log-log axes, with
    the refine_tol line. Returns ``path``."""
    path = Path(path)
    save(mesh_figure({"direct": result.to_json()}), path.parent, path.stem, (_suffix(path),), dpi)
    return path
