"""The figures of a case with hard bounds (``[constraints]``), drawn from a result's JSON: the
flight-path angle gamma(t) (Eq. 14) of the direct solutions with the bound drawn and the arcs on
it shaded, the heading chi(t) under its bounds when the case has them."""
import numpy as np

from .base import (FONT, Sheet, colour, direct_drawn, direct_marker, direct_matches, few_ticks, legend, legend_width,
                   title, unit, value)

ARC_SHADE = (0.0, 0.0, 0.0, 0.07)  # the arcs on a bound: light grey bands under the lines
ARC_LINE = {"color": "#f2c14e", "lw": 6.0, "alpha": 0.75, "solid_capstyle": "butt"}  # a path's arcs on a
#   bound on the map: a broad amber band under the paths' markers, apart from every extremal colour
BOUND_STYLE = {"color": "k", "lw": 1.0, "ls": (0, (5, 2.5))}  # a bound's value: black, long dashes


def bounded(result):
    """(index, solution) of the drawn direct solutions that report their bounds."""
    return [(j, s) for j, s in direct_drawn(result) if s.get("bounds")]


def _style(result, j, match):
    col = colour(match[j]) if match.get(j) is not None else "k"
    return {"color": col, "marker": direct_marker(result, j), "mec": "k", "mew": 0.6, "ms": 3.5, "lw": 1.3}


def _shade_arcs(ax, arcs):
    for a in arcs:
        ax.axvspan(a["t_start"], a["t_end"], color=ARC_SHADE, lw=0, zorder=0)


def bound_figure(result):
    """gamma(t) of every drawn direct solution (its colour and marker as on the map) between the
    bounds +-gamma_max (dashed), the arcs of the cheapest one on a bound shaded; below it chi(t)
    with the heading bounds when the case has them. Returns the Figure."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    rows = bounded(result)
    match = direct_matches(result)
    con = (result.get("case") or {}).get("constraints") or {}
    gmax, heading = con.get("flight_path_max"), con.get("heading")
    panels = [p for p, on in (("gamma", gmax is not None), ("chi", heading is not None)) if on]
    best = min(rows, key=lambda js: js[1]["J"]) if rows else None
    labels = [f"direct {j}: J = {value(result, 'cost', s['J'], '.8g')}"
              + (f" (extremal {match[j]})" if match.get(j) is not None else "") for j, s in rows]
    labels += ["bound", f"on a bound (direct {best[0]})" if best else "on a bound"]
    ph, gap = 2.2, 0.45
    sheet = Sheet(0.8 + 4.6 + 0.2 + legend_width(labels), 0.5 + len(panels) * ph + (len(panels) - 1) * gap + 0.35)
    axes = {}
    for k, p in enumerate(reversed(panels)):
        axes[p] = sheet.add(0.8, 0.5 + k * (ph + gap), 4.6, ph)
    handles = []
    for j, s in rows:
        st = _style(result, j, match)
        b = s["bounds"]
        if "gamma" in axes and b.get("flight_path"):
            axes["gamma"].plot(b["flight_path"]["t"], b["flight_path"]["gamma"], markevery=0.08, **st)
        if "chi" in axes:
            axes["chi"].plot(s["path"]["t"], s["path"]["chi"], markevery=0.08, **st)
        handles.append(Line2D([], [], **st))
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
    title(top_ax, f"{name}: the direct solutions under the bounds {what}")
    handles += [Line2D([], [], **BOUND_STYLE), Patch(fc=ARC_SHADE, ec="none")]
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
