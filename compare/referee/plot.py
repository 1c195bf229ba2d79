"""The referee's figure: level sets of the value function over the elevation map, with the
geodesic to the goal and every indirect extremal (drawn from the result's JSON, the terrain map
of its ``figure_data``, and the referee's grids, which result.json does not keep)."""
import numpy as np

from compare.figures.base import DPI, FONT, colour, halo, legend, save, title
from compare.figures.case import extremal_label, extremal_style, map_sheet, terrain_axes

VALUE_LEVELS = 16  # level sets of the value function drawn (labelled)
PLOT_NODES = 401  # the value function is drawn from at most this many nodes per axis (subsampled)
REFEREE_TITLE = "global referee: value function and geodesic"


def referee_figure(result, referee, out_dir, formats=("png",), dpi=DPI):
    """Write ``out_dir/referee.<fmt>``: the elevation map (F, Eq. 4; the masking M where F is
    flat), value-function level sets J(x, y) from the start (dark, labelled; time units), the
    referee's geodesic (black dashed) and every extremal (as in the paths figure). Returns the
    file names."""
    from matplotlib.lines import Line2D
    ref = result["referee"]
    exs = (result.get("indirect") or {}).get("extremals", [])
    bar = "no error bar: not in the asymptotic range" if ref["error_bar"] is None else f"error bar {ref['error_bar']:.1g}"
    geo_label = f"referee geodesic: J = {ref['J']:.7g} ({bar})"
    labels = [extremal_label(i, e) for i, e in enumerate(exs)] + [geo_label, "value function J(x, y) from the start"]
    sheet, ax, cax, leg_x = map_sheet(result, labels)
    terrain_axes(sheet.fig, ax, cax, result, contours=False)
    g = referee.fine
    step = max(1, int(np.ceil(max(g.dims) / PLOT_NODES)))
    xs, ys = np.asarray(g.xs)[::step], np.asarray(g.ys)[::step]
    U = np.asarray(referee.values)[::step, ::step]
    finite = U[np.isfinite(U)]
    cs = ax.contour(xs, ys, U.T, levels=np.linspace(0, float(finite.max()), VALUE_LEVELS + 1)[1:],
                    colors="#3b2a5a", linewidths=0.6, zorder=1.5)
    ax.clabel(cs, fontsize=FONT - 2, fmt="%.3g")
    handles = []
    for i, e in enumerate(exs):
        lw, ls = extremal_style(i, e)
        ax.plot(e["path"]["x"], e["path"]["y"], color=colour(i), lw=lw, ls=ls, zorder=3, path_effects=halo(lw))
        handles.append(Line2D([], [], color=colour(i), lw=lw, ls=ls))
    ax.plot(ref["path"]["x"], ref["path"]["y"], color="k", lw=1.6, dashes=(3, 3), zorder=4)  # gaps show the extremal under it
    handles += [Line2D([], [], color="k", lw=1.6, dashes=(3, 3)), Line2D([], [], color="#3b2a5a", lw=0.6)]
    title(ax, f"{result['case']['name']}: value function from the start, {g.dims[0]} x {g.dims[1]} grid; "
              f"global: {ref['global']}", size=FONT + 1)
    legend(sheet, ax.get_position().y1 * sheet.h, leg_x, handles, labels)
    return save(sheet.fig, out_dir, "referee", formats, dpi)
def referee_lines(result):
    """Markdown lines of the referee's paragraph in a case's report section ([] without one)."""
    ref = result.get("referee")
    if not ref:
        return []
    if not ref.get("success"):
        return [f"Global referee: unavailable ({ref.get('message')})", ""]
    ex = (result.get("indirect") or {}).get("extremals", [])
    cand = next((i for i, e in enumerate(ex) if e.get("local_min")), None)
    Jc = ex[cand]["J"] if cand is not None else None
    conv = ref["convergence"]
    order = lambda c: "exact" if c["exact"] else ("-" if c["order"] is None else format(c["order"], ".3g"))  # noqa: E731
    L = [f"Global referee (fast marching, three grids to {ref['grid'][0]} x {ref['grid'][1]}): **{ref['global']}**; "
         f"{ref['message']}", "",
         "| grid | referee J | J_path (geodesic flown, upper bound) |", "|---|---|---|"]
    L += [f"| {g[0]} x {g[1]} | {J:.10g} | {Jp:.10g} |" for g, J, Jp in zip(ref["grids"], ref["J_grids"], ref["J_path_grids"])]
    L += ["", "| observed order (J) | error bar (GCI, rel) | extrapolated J | observed order (J_path) | geodesic follows | "
          "global candidate J | rel diff (fine grid) |", "|---|---|---|---|---|---|---|",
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
        L += [f"The direct engine started on the geodesic: {st['status']}, J = {J:.10g}"
              + (f" (solution {k})" if k is not None else " (first mesh)"), ""]
    return L


def summary_cell(result):
    """The verdicts table's referee cell: "confirmed 4e-06" (state, |J_referee - J_candidate| / J)."""
    ref = result.get("referee")
    if not ref:
        return "-"
    ex = (result.get("indirect") or {}).get("extremals", [])
    cand = next((i for i, e in enumerate(ex) if e.get("local_min")), None)
    if not ref.get("success") or cand is None:
        return ref.get("global", "unavailable")
    return f"{ref['global']} {abs(ref['J'] - ex[cand]['J']) / abs(ref['J']):.0e}"
