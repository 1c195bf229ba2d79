"""The referee's figure: level sets of the value function over the elevation map, with the
geodesic to the goal and every indirect extremal (drawn from the result's JSON, the terrain map
of its ``figure_data``, and the referee's grids, which result.json does not keep)."""
import numpy as np

from compare.figures.base import FONT, legend, save, title, unit, value
from compare.figures.options import DPI
from compare.figures.case import draw_geodesic, map_sheet, terrain_axes
from compare.figures.layers import (axes_inches, draw_extremals, extremal_labels, global_candidate, to_inches, wind_label,
                                    wind_layer)

VALUE_LEVELS = 16  # level sets of the value function drawn (labelled)
PLOT_NODES = 401  # the value function is drawn from at most this many nodes per axis (subsampled)
REFEREE_TITLE = "global referee: value function and geodesic"


def referee_figure(result, referee, out_dir, formats=("png",), dpi=DPI):
    """Write ``out_dir/referee.<fmt>``: the elevation map (F, Eq. 4; the masking M where F is
    flat), value-function level sets J(x, y) from the start (dark, labelled; time units), the
    referee's geodesic (black dashed), every extremal (as in the paths figure: the global
    candidate heavier, labelled with its J) and the wind. Returns the file names."""
    from matplotlib.lines import Line2D
    ref = result["referee"]
    bar = "no error bar: not in the asymptotic range" if ref["error_bar"] is None else f"error bar {ref['error_bar']:.1g}"
    geo_label = f"referee geodesic: J = {value(result, 'cost', ref['J'], '.7g')} ({bar})"
    labels = extremal_labels(result) + [geo_label, "value function J(x, y) from the start" + unit(result, "cost")]
    labels += [wind_label(result)] if wind_label(result) else []
    gc = global_candidate(result)
    bold = (gc,) if gc is not None else ()
    sheet, ax, cax, leg_x = map_sheet(result, labels, bold=bold)
    terrain_axes(sheet.fig, ax, cax, result, contours=False)
    g = referee.fine
    step = max(1, int(np.ceil(max(g.dims) / PLOT_NODES)))
    xs, ys = np.asarray(g.xs)[::step], np.asarray(g.ys)[::step]
    U = np.asarray(referee.values)[::step, ::step]
    finite = U[np.isfinite(U)]
    cs = ax.contour(xs, ys, U.T, levels=np.linspace(0, float(finite.max()), VALUE_LEVELS + 1)[1:],
                    colors="#3b2a5a", linewidths=0.6, zorder=1.5)
    wind = wind_layer(ax, result)
    _label_levels(ax, cs, result)
    handles = draw_extremals(ax, result)
    handles += [draw_geodesic(ax, result), Line2D([], [], color="#3b2a5a", lw=0.6)]
    if wind is not None:
        handles.append(wind)
    title(ax, f"{result['case']['name']}: value function from the start, {g.dims[0]} x {g.dims[1]} grid; "
              f"global: {ref['global']}", size=FONT + 1)
    legend(sheet, ax.get_position().y1 * sheet.h, leg_x, handles, labels, bold=bold)
    return save(sheet.fig, out_dir, "referee", formats, dpi)


LABEL_CLEAR_IN = 0.15  # inches: a level's label is placed where its contour is farthest from every path, and
#   left out where no point of it is this far (a label must not hide a path)


def _label_levels(ax, cs, result):
    """Every other level of the value function labelled at the point of its contour farthest from
    the paths drawn (the extremals, the geodesic) and from the frame."""
    paths = [e["path"] for e in (result.get("indirect") or {}).get("extremals", [])]
    paths += [result["referee"]["path"]] if (result.get("referee") or {}).get("path") else []
    pts = np.concatenate([to_inches(ax, p["x"], p["y"]) for p in paths]) if paths else np.empty((0, 2))
    w, h = axes_inches(ax)
    spots = []
    for segs in cs.allsegs[1::2]:
        xy = np.concatenate([sg for sg in segs if len(sg)]) if any(len(sg) for sg in segs) else None
        if xy is None:
            continue
        q = to_inches(ax, xy[:, 0], xy[:, 1])
        room = np.minimum.reduce([q[:, 0], w - q[:, 0], q[:, 1], h - q[:, 1]])
        if len(pts):
            room = np.minimum(room, np.sqrt(((q[:, None, :] - pts[None, ::4]) ** 2).sum(axis=2)).min(axis=1))
        k = int(np.argmax(room))
        if room[k] >= LABEL_CLEAR_IN:
            spots.append(tuple(xy[k]))
    if spots:
        ax.clabel(cs, cs.levels[1::2], fontsize=FONT - 2, fmt="%.3g", manual=spots)


def referee_lines(result):
    """Markdown lines of the referee's paragraph in a case's report section ([] without one)."""
    ref = result.get("referee")
    if not ref:
        return []
    if not ref.get("success"):
        return [f"Global referee: unavailable ({ref.get('message')})", ""]
    ex = (result.get("indirect") or {}).get("extremals", [])
    cand = global_candidate(result)
    u = unit(result, "cost")
    Jc = ex[cand]["J"] if cand is not None else None
    conv = ref["convergence"]
    order = lambda c: "exact" if c["exact"] else ("-" if c["order"] is None else format(c["order"], ".3g"))  # noqa: E731
    L = [f"Global referee (fast marching, three grids to {ref['grid'][0]} x {ref['grid'][1]}): **{ref['global']}**; "
         f"{ref['message']}", "",
         f"| grid | referee J{u} | J_path{u} (geodesic flown, upper bound) |", "|---|---|---|"]
    L += [f"| {g[0]} x {g[1]} | {J:.10g} | {Jp:.10g} |" for g, J, Jp in zip(ref["grids"], ref["J_grids"], ref["J_path_grids"])]
    L += ["", "| observed order (J) | error bar (GCI, rel) | extrapolated J | observed order (J_path) | geodesic follows | "
          f"global candidate J{u} | rel diff (fine grid) |", "|---|---|---|---|---|---|---|",
          f"| {order(conv)} | {'-' if ref['error_bar'] is None else format(ref['error_bar'], '.1e')} | "
          f"{'-' if conv['extrapolated'] is None else format(conv['extrapolated'], '.10g')} | {order(conv['path'])} | "
          f"{'-' if ref.get('extremal') is None else 'extremal ' + str(ref['extremal'])} | "
          f"{'-' if Jc is None else format(Jc, '.10g')} | "
          f"{'-' if Jc is None else format(abs(ref['J'] - Jc) / abs(ref['J']), '.1e')} |", ""]
    if ref.get("seeded"):
        L += ["The indirect engine's scan was seeded with the referee's heading (--referee-seed); the global candidate "
              + ("was found only with the seed." if ref.get("candidate_needs_seed") else
                 "is found without it too."), ""]
    else:
        L += ["The indirect engine's search ran without the referee's seed: the candidate was found independently.", ""]
    st = (result.get("direct") or {}).get("referee_start")
    if st:
        k = st.get("solution_index")
        J = result["direct"]["solutions"][k]["J"] if k is not None else st["J"]  # refined, if it converged
        L += [f"The direct engine started on the geodesic: {st['status']}, J = {value(result, 'cost', J, '.10g')}"
              + (f" (solution {k})" if k is not None else " (first mesh)"), ""]
    return L


def summary_cell(result):
    """The verdicts table's referee cell: "confirmed 4e-06" (state, |J_referee - J_candidate| / J)."""
    ref = result.get("referee")
    if not ref:
        return "-"
    ex = (result.get("indirect") or {}).get("extremals", [])
    cand = global_candidate(result)
    if not ref.get("success") or cand is None:
        return ref.get("global", "unavailable")
    return f"{ref['global']} {abs(ref['J'] - ex[cand]['J']) / abs(ref['J']):.0e}"
