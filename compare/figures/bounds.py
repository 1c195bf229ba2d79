"""The figures of a case with hard bounds (``[constraints]``), drawn from a result's JSON: the
flight-path angle gamma(t) (Eq. 14) of the direct solutions and of the indirect engine's penalty
solutions with the bound drawn and the arcs on it shaded, the heading chi(t) under its bounds when
the case has them, and the penalty continuation: J_pen(w) against 1/w with its extrapolation to
J_con, the gap to J_con and the penalty paths' largest violation of the bound."""
import numpy as np

from .base import (FONT, Sheet, direct_drawn, direct_matches, few_ticks, legend, legend_width, title, undrawn_line, unit,
                   value)

ARC_SHADE = (0.0, 0.0, 0.0, 0.07)  # the arcs on a bound: light grey bands under the lines
ARC_LINE = {"color": "#f2c14e", "lw": 6.0, "alpha": 0.75, "solid_capstyle": "butt"}  # a path's arcs on a
#   bound on the map: a broad amber band under the paths' markers, apart from every extremal colour
BOUND_STYLE = {"color": "k", "lw": 1.0, "ls": (0, (5, 2.5))}  # a bound's value: black, long dashes


def bounded(result):
    """(index, solution) of the drawn direct solutions that report their bounds."""
    return [(j, s) for j, s in direct_drawn(result) if s.get("bounds")]


def cheapest_bounded(result):
    """(index, solution) of the cheapest of :func:`bounded` (whose arcs the figures mark), or None."""
    rows = bounded(result)
    return min(rows, key=lambda js: js[1]["J"]) if rows else None


def _shade_arcs(ax, arcs):
    for a in arcs:
        ax.axvspan(a["t_start"], a["t_end"], color=ARC_SHADE, lw=0, zorder=0)


def penalty_family(result):
    """The continuation's best family (the members the verdict extrapolates), or None."""
    con = ((result.get("indirect") or {}).get("continuation")) or {}
    fams, best = con.get("families") or [], con.get("best_family")
    return next((f for f in fams if f["index"] == best), None) if best is not None else None


def _weight_colours(n):
    """n blues from light (the smallest weight) to dark (the largest): the order reads at a glance."""
    import matplotlib
    return [matplotlib.colormaps["Blues"](v) for v in np.linspace(0.35, 0.95, max(n, 1))]


def bound_figure(result):
    """gamma(t) of the cheapest direct solution (a broad grey band; a key line names the other
    minima) and of the continuation's best family at each weight (blues, darker for larger
    weights) between the bounds +-gamma_max (dashed), the direct solution's arcs on a bound shaded;
    below it chi(t) with the heading bounds when the case has them. Returns the Figure."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    every = bounded(result)
    match = direct_matches(result)
    con = (result.get("case") or {}).get("constraints") or {}
    gmax, heading = con.get("flight_path_max"), con.get("heading")
    panels = [p for p, on in (("gamma", gmax is not None), ("chi", heading is not None)) if on]
    best = cheapest_bounded(result)
    rows = [best] if best else []  # the cheapest alone: minima of other durations would crowd its time axis
    labels = [f"direct {j}: J = {value(result, 'cost', s['J'], '.8g')}"
              + (f" (extremal {match[j]})" if match.get(j) is not None else "") for j, s in rows]
    more = undrawn_line(result, "direct minima", [s["J"] for j, s in every if best and j != best[0]])
    fam = penalty_family(result) if gmax is not None else None
    members = [m for m in (fam or {}).get("members", []) if m.get("flight_path")]
    labels += [f"penalty w = {m['weight']:g}: J = {value(result, 'cost', m['J'], '.8g')}" for m in members]
    labels += ["bound", f"on a bound (direct {best[0]})" if best else "on a bound"] + ([more] if more else [])
    ph, gap = 2.2, 0.45
    sheet = Sheet(0.8 + 4.6 + 0.2 + legend_width(labels), 0.5 + len(panels) * ph + (len(panels) - 1) * gap + 0.35)
    axes = {}
    for k, p in enumerate(reversed(panels)):
        axes[p] = sheet.add(0.8, 0.5 + k * (ph + gap), 4.6, ph)
    handles = []
    for j, s in rows:  # a broad light band, under the penalty solutions that converge onto it
        st = {"color": "0.72", "lw": 4.5, "solid_capstyle": "butt", "zorder": 1}
        b = s["bounds"]
        if "gamma" in axes and b.get("flight_path"):
            axes["gamma"].plot(b["flight_path"]["t"], b["flight_path"]["gamma"], **st)
        if "chi" in axes:
            axes["chi"].plot(s["path"]["t"], s["path"]["chi"], **st)
        handles.append(Line2D([], [], **st))
    for m, col in zip(members, _weight_colours(len(members))):
        axes["gamma"].plot(m["flight_path"]["t"], m["flight_path"]["gamma"], color=col, lw=1.0, zorder=2)
        handles.append(Line2D([], [], color=col, lw=1.0))
    tu = unit(result, "time")
    if "gamma" in axes:
        ax = axes["gamma"]
        for v in (gmax, -gmax):
            ax.axhline(v, **BOUND_STYLE)
        if best:
            _shade_arcs(ax, best[1]["bounds"].get("arcs", []))
        ax.set_ylabel("flight-path angle gamma (rad)", fontsize=FONT + 1)
    if "chi" in axes:
        ax = axes["chi"]
        for v in heading:
            ax.axhline(v, **BOUND_STYLE)
        if best:
            _shade_arcs(ax, best[1]["bounds"].get("heading_arcs", []))
        ax.set_ylabel("heading chi (rad)", fontsize=FONT + 1)
    for p, ax in axes.items():
        ax.set_xlabel("t" + tu, fontsize=FONT + 1)
        ax.tick_params(labelsize=FONT)
        ax.grid(True, alpha=0.3)
        few_ticks(ax)
    top_ax = axes[panels[0]]
    what = " and ".join(([f"|gamma| <= {gmax:g} rad"] if gmax is not None else [])
                        + ([f"chi in [{heading[0]:g}, {heading[1]:g}] rad"] if heading else []))
    name = (result.get("case") or {}).get("name", "")
    title(top_ax, f"{name}: under {what}")
    handles += [Line2D([], [], **BOUND_STYLE), Patch(fc=ARC_SHADE, ec="none")]
    if more:
        handles.append(Line2D([], [], ls="", marker=""))
    top = top_ax.get_position().y1 * sheet.h
    legend(sheet, top, 0.8 + 4.6 + 0.2, handles, labels)
    return sheet.fig


def arcs_on_path(s, key="arcs"):
    """The pieces of a direct solution's path (x, y lists) on its arcs of ``key``."""
    t = np.asarray(s["path"]["t"], float)
    out = []
    for a in (s.get("bounds") or {}).get(key, []):
        on = (t >= a["t_start"]) & (t <= a["t_end"])
        if on.sum() >= 2:
            out.append((np.asarray(s["path"]["x"])[on], np.asarray(s["path"]["y"])[on]))
    return out


def continuation_figure(result):
    """The penalty continuation of the best family (:func:`penalty_family`), three panels over 1/w:
    J_pen(w) with the Richardson estimate of J_con (dashed, its error bar shaded) and the direct
    engine's best bounded J; the gaps J_con - J_pen(w) to both on log-log axes with a slope-1
    line (the gap falls as 1/w); the penalty paths' largest |gamma| - gamma_max, log-log, with a
    slope-1 line. Returns the Figure."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    fam = penalty_family(result)
    mem = fam["members"]
    ex = fam.get("extrapolation") or {}
    inv = np.array([1.0 / m["weight"] for m in mem])
    J = np.array([m["J"] for m in mem])
    sols = [s for s in (result.get("direct") or {}).get("solutions", []) if s.get("success")]
    J_d = min((s["J"] for s in sols), default=None)
    est, err = ex.get("estimate"), ex.get("error")
    labels = ["J_pen(w), the best family"]
    labels += [f"J_con extrapolated: {est:.10g} +- {err:.1g}"] if est is not None else []
    labels += [f"direct, bounded: J = {J_d:.10g}"] if J_d is not None else []
    labels += ["slope 1"]
    sheet = Sheet(0.75 + 3 * 2.6 + 2 * 0.75 + 0.2 + legend_width(labels), 3.2)
    axes = [sheet.add(0.75 + k * (2.6 + 0.75), 0.55, 2.6, 2.3) for k in range(3)]
    pen = {"color": "tab:blue", "marker": "o", "ms": 4, "lw": 1.2}
    d_style = {"color": "k", "lw": 1.2}
    con_style = {"color": "tab:blue", "lw": 1.0, "ls": (0, (4, 2))}
    a = axes[0]
    a.plot(inv, J, **pen)
    if est is not None:
        a.axhline(est, **con_style)
        a.axhspan(est - err, est + err, color="tab:blue", alpha=0.15, lw=0)
    if J_d is not None:
        a.axhline(J_d, **d_style)
    a.set_xscale("log")
    a.set_xlabel("1/w", fontsize=FONT + 1)
    a.set_ylabel("J" + unit(result, "cost"), fontsize=FONT + 1)
    title(a, "J_pen(w) rises to J_con")
    a = axes[1]
    ref = J_d if J_d is not None else est
    if est is not None:
        a.plot(inv, est - J, **dict(pen, ls=(0, (4, 2))))
    if J_d is not None:
        a.plot(inv, J_d - J, ls="", marker="s", mfc="none", mec="k", ms=5)
    a.plot(inv, (ref - J[0]) * inv / inv[0], color="0.5", lw=0.8, ls=":")
    a.set_xscale("log")
    a.set_yscale("log")
    a.set_xlabel("1/w", fontsize=FONT + 1)
    a.set_ylabel("J_con - J_pen(w)", fontsize=FONT + 1)
    title(a, "the gap (dashed: to the estimate; squares: to the direct J)", size=FONT)
    a = axes[2]
    viol = np.array([m["max_violation"] for m in mem])
    a.plot(inv, viol, color="tab:red", marker="^", ms=4, lw=1.2)
    a.plot(inv, viol[0] * inv / inv[0], color="0.5", lw=0.8, ls=":")
    a.set_xscale("log")
    a.set_yscale("log")
    a.set_xlabel("1/w", fontsize=FONT + 1)
    a.set_ylabel("max |gamma| - gamma_max (rad)", fontsize=FONT + 1)
    title(a, "the penalty paths' largest violation")
    for a in axes:
        a.tick_params(labelsize=FONT)
        a.grid(True, which="both", alpha=0.3)
    handles = [Line2D([], [], **pen)]
    if est is not None:
        handles.append(Patch(fc=(0.12, 0.47, 0.71, 0.15), ec="tab:blue", ls=(0, (4, 2))))
    if J_d is not None:
        handles.append(Line2D([], [], **d_style))
    handles.append(Line2D([], [], color="0.5", lw=0.8, ls=":"))
    legend(sheet, axes[0].get_position().y1 * sheet.h, 0.75 + 3 * 2.6 + 2 * 0.75 + 0.2, handles, labels)
    return sheet.fig
