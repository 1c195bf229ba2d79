"""The referee's figure: level sets of the value function over the terrain, with the geodesic to
the goal and every indirect extremal (drawn from the result's JSON and the referee's grids)."""
import numpy as np

from . import figures

VALUE_LEVELS = 16  # level sets of the value function drawn (labelled)
PLOT_NODES = 401  # the value function is drawn from at most this many nodes per axis (subsampled)


def referee_figure(case, result, referee, path):
    """Write the figure to ``path``: filled terrain F (Eq. 4; the masking M where F is flat),
    value-function level sets J(x, y) from the start (grey, labelled; time units), the referee's
    geodesic (black dashed) and every extremal (solid: no conjugate point, dashed: with one).
    Returns the file name."""
    plt = figures._plt()
    fig, ax = plt.subplots(figsize=(9.0, 6.0))
    g = referee.fine
    step = max(1, int(np.ceil(max(g.dims) / PLOT_NODES)))
    xs, ys = g.xs[::step], g.ys[::step]
    F, label = case.F.grid_jet(xs, ys, order=0)[..., 0], "terrain F (altitude units)"
    if np.ptp(F) == 0 and case.M is not case.F:  # flat terrain: the masking M carries the cost (sphere)
        F, label = case.M.grid_jet(xs, ys, order=0)[..., 0], "masking M (altitude units)"
    if np.ptp(F) > 0:
        cf = ax.contourf(xs, ys, F.T, levels=12, cmap="YlOrBr", alpha=0.45)
        fig.colorbar(cf, ax=ax, shrink=0.8, pad=0.02, label=label)
    U = np.asarray(referee.values)[::step, ::step]
    finite = U[np.isfinite(U)]
    cs = ax.contour(xs, ys, U.T, levels=np.linspace(0, float(finite.max()), VALUE_LEVELS + 1)[1:],
                    colors="0.3", linewidths=0.6)
    ax.clabel(cs, fontsize=6, fmt="%.3g")
    for i, ex in enumerate((result.get("indirect") or {}).get("extremals", [])):
        c = figures.EXTREMAL_COLOURS[i % len(figures.EXTREMAL_COLOURS)]
        ax.plot(ex["path"]["x"], ex["path"]["y"], "-" if ex.get("local_min") else "--", color=c, lw=2.6,
                label=f"extremal {i}: J = {ex['J']:.7g}" + ("" if ex.get("local_min") else " (conjugate pt)"))
    ref = result["referee"]
    ax.plot(ref["path"]["x"], ref["path"]["y"], "--", color="k", lw=1.6, dashes=(3, 3),  # gaps show the extremal under it
            label=f"referee geodesic: J = {ref['J']:.7g} (rel. error est. {ref['error_estimate']:.1g})")
    figures.terrain_axes(ax, case, contours=False)
    ax.set_title(f"{case.name}: value function from the start (grey level sets, time units), "
                 f"{g.dims[0]} x {g.dims[1]} grid; global: {ref['global']}", fontsize=9)
    ax.legend(loc="upper left", bbox_to_anchor=(1.18, 1.0), fontsize=7, frameon=False)
    fig.tight_layout()
    return figures.save(fig, path)


def referee_lines(result):
    """Markdown lines of the referee's paragraph in a case's report section ([] without one)."""
    ref = result.get("referee")
    if not ref:
        return []
    if not ref.get("available"):
        return [f"Global referee: unavailable ({ref.get('message')})", ""]
    gc = (result.get("comparison") or {}).get("global_candidate") or {}
    ex = (result.get("indirect") or {}).get("extremals", [])
    cand = next((i for i, e in enumerate(ex) if e.get("local_min")), gc.get("extremal"))
    Jc = ex[cand]["J"] if cand is not None else None
    L = [f"Global referee (fast marching, {ref['grid'][0]} x {ref['grid'][1]}): **{ref['global']}**; "
         f"{ref['message']}", "",
         "| referee J | error estimate (rel) | J_path (geodesic flown, upper bound) | geodesic follows | "
         "global candidate J | rel diff |", "|---|---|---|---|---|---|",
         f"| {ref['J']:.10g} | {ref['error_estimate']:.1e} | {ref['J_path']:.10g} | "
         f"{'-' if ref.get('extremal') is None else 'extremal ' + str(ref['extremal'])} | "
         f"{'-' if Jc is None else format(Jc, '.10g')} | "
         f"{'-' if Jc is None else format(abs(ref['J'] - Jc) / abs(ref['J']), '.1e')} |", ""]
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
    if not ref.get("available") or cand is None:
        return ref.get("global", "unavailable")
    return f"{ref['global']} {abs(ref['J'] - ex[cand]['J']) / abs(ref['J']):.0e}"
