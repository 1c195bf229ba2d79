"""A sweep's figure (``summary.png``): over goals, a map per case and K -- the terrain, the wind,
the start, and each goal swept marked in its verdict's colour, in the shape of its first reason,
with a key of the verdicts and the reasons; over K at one goal, the best cost and its flight time
against K (the paper's time against masking trade-off, Fig. 5's spirit).

It is drawn from ``points``, one per job (dicts with ``case``, the case file; ``K``; ``goal``;
``verdict``, a verdict or a job's status; ``reason``, the first reason or None; ``J``, ``tf``: the
best indirect extremal's, or None), which :mod:`compare.sweep.summary` reads from the rows."""

from .base import DIRECT_MARKERS, FONT, Sheet, few_ticks, legend, legend_width, title, unit
from .case import CBAR_GAP, CBAR_LABELS, CBAR_W, MAP_BOTTOM, MAP_LEFT, map_box, map_sheet, terrain_axes
from .layers import wind_layer

VERDICT_COLOURS = {"agree": "tab:green", "disagree": "tab:red", "inconclusive": "gold", "timeout": "tab:orange",
                   "error": "tab:gray", "crashed": "black", "done": "tab:blue", "interrupted": "tab:purple"}
REASON_CHARS = 90  # a reason's key text is cut after this many characters (the full text is in summary.md)
MAX_PANELS = 6  # maps a figure: one per (case, K); more are left to summary.md


def _colour(verdict):
    return VERDICT_COLOURS.get(verdict, "tab:gray")


def _short(text):
    return text if len(text) <= REASON_CHARS else text[:REASON_CHARS - 1] + "\u2026"


def _case_view(case_ref):
    """The result-like dict the map is drawn from: the case and its figure data (terrain, wind)."""
    from ocp.case import load_case
    from .base import figure_data
    case = load_case(case_ref)
    return {"case": case.to_dict(), "figure_data": figure_data(case, {})}


def sweep_figure(points):
    """The Figure of a sweep's ``points`` (see the module docstring)."""
    goals = {tuple(p["goal"]) for p in points if p.get("goal")}
    Ks = sorted({p["K"] for p in points if p.get("K") is not None})
    if len(goals) <= 1 and len(Ks) >= 2:
        return _k_figure(points)
    return _map_figure(points)


def _keys(points):
    """The key's entries: each verdict present (colour), then each first reason (shape)."""
    from matplotlib.lines import Line2D
    verdicts = sorted({p["verdict"] for p in points}, key=lambda v: (list(VERDICT_COLOURS).index(v)
                                                                     if v in VERDICT_COLOURS else 99, v))
    reasons = list(dict.fromkeys(p["reason"] for p in points if p.get("reason")))
    shape = {r: DIRECT_MARKERS[(k + 1) % len(DIRECT_MARKERS)] for k, r in enumerate(reasons)}  # "o": no reason
    handles = [Line2D([], [], ls="", marker="o", mfc=_colour(v), mec="k", mew=0.6, ms=7) for v in verdicts]
    labels = list(verdicts)
    if reasons:
        handles += [Line2D([], [], ls="", marker="o", mfc="w", mec="k", mew=0.6, ms=7)]
        labels += ["(no reason given)"]
        handles += [Line2D([], [], ls="", marker=shape[r], mfc="w", mec="k", mew=0.6, ms=7) for r in reasons]
        labels += [_short(r) for r in reasons]
    return handles, labels, shape


def _map_figure(points):
    panels = list(dict.fromkeys((p["case"], p.get("K")) for p in points if p.get("goal")))[:MAX_PANELS]
    handles, labels, shape = _keys(points)
    views = {ref: _case_view(ref) for ref in dict.fromkeys(ref for ref, _ in panels)}
    first = views[panels[0][0]] if panels else None
    if first is None:  # no goal to draw: an empty sheet with the key alone
        sheet = Sheet(legend_width(labels) + 0.4, 0.4 + 0.2 * len(labels))
        legend(sheet, sheet.h - 0.2, 0.2, handles, labels)
        return sheet.fig
    n = len(panels)
    w, h = map_box(first, 3.6 if n > 1 else 4.6)
    pitch = MAP_LEFT + w + CBAR_GAP + CBAR_W + CBAR_LABELS
    sheet, ax, cax, leg_x = map_sheet(first, labels, map_width=w, right=pitch * (n - 1))
    axes = [(ax, cax)] + [(sheet.add(MAP_LEFT + k * pitch, MAP_BOTTOM, w, h), sheet.add(
        MAP_LEFT + k * pitch + w + CBAR_GAP, MAP_BOTTOM, CBAR_W, h)) for k in range(1, n)]
    for (ref, K), (a, ca) in zip(panels, axes):
        view = views[ref]
        terrain_axes(sheet.fig, a, ca, view, goal=False)
        wind_layer(a, view)
        for p in points:
            if p["case"] == ref and p.get("K") == K and p.get("goal"):
                a.plot(*p["goal"], ls="", marker=shape.get(p.get("reason"), "o"), mfc=_colour(p["verdict"]), mec="k",
                       mew=0.6, ms=7, zorder=5)
        title(a, view["case"]["name"] + (f": K = {K:g}" if K is not None else "") + "; the verdict at each goal swept",
              size=FONT + 1)
    legend(sheet, MAP_BOTTOM + h, leg_x + pitch * (n - 1), handles, labels)
    return sheet.fig


def _k_figure(points):
    """The best indirect J and its flight time tf against K (one line per case), each point in its
    verdict's colour and its first reason's shape."""
    handles, labels, shape = _keys(points)
    sheet = Sheet(0.75 + 3.4 + 0.75 + 3.4 + 0.25 + legend_width(labels), 3.6)
    a1, a2 = sheet.add(0.75, 0.5, 3.4, 2.5), sheet.add(0.75 + 3.4 + 0.75, 0.5, 3.4, 2.5)
    refs = list(dict.fromkeys(p["case"] for p in points))
    view = {"case": {"units": None}}
    for ref in refs:
        sel = sorted((p for p in points if p["case"] == ref and p.get("J") is not None), key=lambda p: p["K"])
        if not sel:
            continue
        view = _units_of(ref)
        for a, q in ((a1, "J"), (a2, "tf")):
            on = [p for p in sel if p.get(q) is not None]
            a.plot([p["K"] for p in on], [p[q] for p in on], color="0.35", lw=1.2, zorder=2)
            for p in on:
                a.plot(p["K"], p[q], ls="", marker=shape.get(p.get("reason"), "o"), mfc=_colour(p["verdict"]), mec="k",
                       mew=0.6, ms=7, zorder=3)
    for a, what, q, name in ((a1, "best J", "cost", "cost"), (a2, "its flight time tf", "time", "time")):
        a.set_xlabel("K (weight of the masking, Eq. 18)", fontsize=FONT + 1)
        a.set_ylabel(what + unit(view, q), fontsize=FONT + 1)
        a.tick_params(labelsize=FONT)
        a.grid(True, alpha=0.3)
        few_ticks(a)
        title(a, f"{name} against K")
    goal = next((p["goal"] for p in points if p.get("goal")), None)
    sheet.fig.text(0.5, 1 - 0.04 / sheet.h, "sweep over K" + (f", goal {list(goal)}{unit(view, 'length')}" if goal else "")
                   + ": verdict (colour) and first reason (shape)", ha="center", va="top",
                   fontsize=FONT + 1).set_in_layout(False)
    legend(sheet, 3.0, 0.75 + 3.4 + 0.75 + 3.4 + 0.25, handles, labels)
    return sheet.fig


def _units_of(case_ref):
    from ocp.case import load_case
    return {"case": {"units": load_case(case_ref).units}}
