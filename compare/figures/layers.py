"""What is drawn over a terrain map besides the terrain itself: the wind (a light quiver, its
key arrow in the legend), the indirect extremals (a local minimum solid, past a conjugate point
dashed with the point marked, the global candidate heavier and labelled with its J), and the
dash phases that keep coinciding paths apart. The paths figure, the referee's figure and the
sweep's map draw them alike. Geometry is measured in inches on the sheet (the map axes are laid
out at the data's aspect, :func:`compare.figures.case.map_sheet`)."""
import math

import numpy as np

from .base import FONT, colour, direct_drawn, EXTREMAL_COLOURS, halo, undrawn_line, value

WIND_COLOUR = "#00695c"  # dark teal at WIND_ALPHA: lighter than every path, apart from the slate fan
WIND_ALPHA = 0.5
WIND_ARROW = 0.75  # the fastest wind's arrow is this share of the arrows' spacing: arrows never touch
CANDIDATE_LW = 3.2  # points: the global candidate's line (a local minimum: 2.0; past a conjugate point: 1.5)
COINCIDE_IN = 0.04  # inches (3 points): two paths closer than a line's width and its halo hide each other
COINCIDE_SHARE = 0.6  # a path with at least this share of its samples that close to another is drawn
#   in dash phases with it (paths sharing only their first leg from the start are not)
COINCIDE_SAMPLES = 32  # samples by arc length of a path tested against the others (every 0.15 in on a 4.6 in map)
DENSE_SAMPLES = 256  # points by arc length of the path the samples are measured against: 0.02 in apart on
#   a 5-inch path, so a point's distance to the nearest of them exceeds that to the curve by < 0.01 in
PHASE_DASH = 6.0  # points: each member of a coinciding group shows in turn for this long
LABEL_GAP = 7.0  # points between the global candidate's path and its J label
# Extremals drawn on a map: the cheapest this many, with the global candidate and every one a drawn
# direct solution matched (its markers take that extremal's colour); the rest are one key line (their
# count and J range; result.json has them). 46 paths over two hills (two-hills-energy) were a tangle.
MAX_DRAWN_EXTREMALS = 10


class ArrowKey:
    """A key handle (:func:`compare.figures.base.legend`): the wind's arrow, ``inches`` long."""

    def __init__(self, inches):
        self.inches = inches

    def key_artist(self, x0, x1, y, pt):
        from matplotlib.patches import FancyArrowPatch
        mid = 0.5 * (x0 + x1)
        return FancyArrowPatch((mid - 0.5 * self.inches, y), (mid + 0.5 * self.inches, y), arrowstyle="-|>",
                               mutation_scale=5.0, lw=0.9, color=WIND_COLOUR, alpha=min(1.0, 2 * WIND_ALPHA))


def _nice_below(v):
    """The largest 1, 2, 2.5 or 5 times a power of ten not above ``v`` (> 0)."""
    p = 10.0 ** math.floor(math.log10(v))
    return max(m * p for m in (1.0, 2.0, 2.5, 5.0) if m * p <= v * (1 + 1e-12))


def axes_inches(ax):
    """(width, height) of ``ax`` in inches."""
    fw, fh = ax.figure.get_size_inches()
    pos = ax.get_position()
    return pos.width * fw, pos.height * fh


def to_inches(ax, x, y):
    """Data coordinates of ``ax`` (a linear map) in inches from its lower left corner."""
    (x0, x1), (y0, y1), (w, h) = ax.get_xlim(), ax.get_ylim(), axes_inches(ax)
    return np.column_stack(((np.asarray(x, float) - x0) * w / (x1 - x0), (np.asarray(y, float) - y0) * h / (y1 - y0)))


def wind_label(result):
    """The wind's key text, or None on a case without wind (so the sheet is sized before drawing)."""
    w = (result.get("figure_data") or {}).get("wind")
    if not w:
        return None
    smax = float(np.hypot(np.asarray(w["u"], float), np.asarray(w["v"], float)).max())
    if not smax > 0:
        return None
    return f"wind Q, R (Eq. 15): arrow {value(result, 'speed', _nice_below(smax), 'g')}"


def wind_layer(ax, result):
    """The winds Q, R (Eq. 15) of ``figure_data`` as light arrows on their lattice, the fastest
    :data:`WIND_ARROW` of the spacing long; returns the key handle (:class:`ArrowKey`, the arrow
    of the speed :func:`wind_label` names), or None without wind."""
    w = (result.get("figure_data") or {}).get("wind")
    if not wind_label(result):
        return None
    x, y = np.asarray(w["x"], float), np.asarray(w["y"], float)
    U, V = np.asarray(w["u"], float), np.asarray(w["v"], float)
    speed = np.hypot(U, V)
    smax = float(speed.max())
    wi, hi = axes_inches(ax)
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    step = min(wi * (x[-1] - x[0]) / (x1 - x0) / max(x.size - 1, 1),
               hi * (y[-1] - y[0]) / (y1 - y0) / max(y.size - 1, 1)) if x.size > 1 and y.size > 1 else 0.3
    scale = smax / (WIND_ARROW * step)  # speed per inch of arrow
    X, Y = np.meshgrid(x, y, indexing="ij")
    calm = speed <= 1e-12 * smax  # no arrow (quiver would draw a dot)
    ax.quiver(X[~calm], Y[~calm], U[~calm], V[~calm], angles="uv", pivot="middle", scale=scale, scale_units="inches",
              units="inches", width=0.011, headwidth=4.0, headlength=4.5, headaxislength=4.0, color=WIND_COLOUR, alpha=WIND_ALPHA,
              zorder=1.8)
    return ArrowKey(_nice_below(smax) / scale)


# ------------------------------------------------------------------ the extremals
def global_candidate(result):
    """The index of the global candidate among the indirect extremals: the judge's
    (``comparison.global_candidate.extremal``), else the lowest-J local minimum; None if none."""
    gc = ((result.get("comparison") or {}).get("global_candidate") or {}).get("extremal")
    if gc is not None:
        return gc
    exs = (result.get("indirect") or {}).get("extremals", [])
    minima = [i for i, e in enumerate(exs) if e.get("local_min")]
    return min(minima, key=lambda i: exs[i]["J"]) if minima else None


def drawn_extremals(result):
    """Indices of the extremals a map draws (:data:`MAX_DRAWN_EXTREMALS`), ascending."""
    exs = (result.get("indirect") or {}).get("extremals", [])
    if len(exs) <= MAX_DRAWN_EXTREMALS:
        return list(range(len(exs)))
    keep = set(sorted(range(len(exs)), key=lambda i: exs[i]["J"])[:MAX_DRAWN_EXTREMALS])
    gc = global_candidate(result)
    keep |= {gc} if gc is not None else set()
    shown = {j for j, _ in direct_drawn(result)}
    keep |= {p["extremal"] for p in (result.get("comparison") or {}).get("pairs", [])
             if p.get("extremal") is not None and p.get("index") in shown}
    return sorted(keep)


def _undrawn_label(result, drawn):
    exs, shown = (result.get("indirect") or {}).get("extremals", []), set(drawn)
    return undrawn_line(result, "extremal(s)", [e["J"] for i, e in enumerate(exs) if i not in shown], " (result.json)")


def extremal_style(i, e, candidate=False):
    """(line width, line style) of extremal i: the global candidate heavy and solid, a local
    minimum solid, dashed past a conjugate point; from the 13th on (the colours repeat) long-dash
    and dash-dot instead."""
    if candidate:
        return CANDIDATE_LW, "-"
    again = i >= len(EXTREMAL_COLOURS)
    if e.get("local_min"):
        return 2.0, (0, (7, 2)) if again else "-"
    return 1.5, (0, (5, 1.5, 1, 1.5)) if again else (0, (4, 1.6))


def extremal_label(result, i, e, candidate=False):
    """Extremal i's key text; on a bounded case (the indirect section a penalty continuation) its J
    is the penalty's at the largest weight, and the key says so."""
    tag = ", global candidate" if candidate else "" if e.get("local_min") else ", conjugate pt"
    weights = (((result.get("indirect") or {}).get("continuation")) or {}).get("weights") or []
    at = f"(w = {weights[-1]:g})" if weights else ""
    return f"{'penalty ' if weights else ''}extremal {i}: J{at} = {value(result, 'cost', e['J'], '.6g')}{tag}"


def extremal_labels(result):
    """The key's texts of :func:`draw_extremals`, in its order (to size the sheet first)."""
    exs = (result.get("indirect") or {}).get("extremals", [])
    gc, drawn = global_candidate(result), drawn_extremals(result)
    labels = [extremal_label(result, i, exs[i], i == gc) for i in drawn]
    more = _undrawn_label(result, drawn)
    if more:
        labels.append(more)
    if any(exs[i].get("conjugate") for i in drawn):
        labels.append("conjugate point")
    return labels


def _resample(p, n):
    """``n`` points of the polyline ``p`` (m, 2) evenly spaced in arc length."""
    s = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))))
    if s[-1] == 0:
        return np.repeat(p[:1], n, axis=0)
    t = np.linspace(0.0, s[-1], n)
    return np.column_stack((np.interp(t, s, p[:, 0]), np.interp(t, s, p[:, 1])))


def coincident_groups(paths):
    """Groups (lists of indices, two or more) of the paths (each (m, 2), in inches) that hide each
    other: path i joins path j when at least :data:`COINCIDE_SHARE` of its samples lie within
    :data:`COINCIDE_IN` of j's polyline (linked transitively)."""
    n = len(paths)
    parent = list(range(n))

    def root(i):
        while parent[i] != i:
            i = parent[i]
        return i
    dense = [_resample(p, DENSE_SAMPLES) for p in paths]
    for i in range(n):
        pts = _resample(paths[i], COINCIDE_SAMPLES)
        lo, hi = pts.min(axis=0) - COINCIDE_IN, pts.max(axis=0) + COINCIDE_IN
        others = [j for j in range(n) if j != i and root(j) != root(i)
                  and np.all(dense[j].max(axis=0) >= lo) and np.all(dense[j].min(axis=0) <= hi)]
        if not others:  # no other path's box meets this one's: none near it
            continue
        q = np.concatenate([dense[j] for j in others])
        d2 = (pts * pts).sum(axis=1)[:, None] + (q * q).sum(axis=1)[None] - 2.0 * pts @ q.T  # one product, BLAS
        near = d2.reshape(len(pts), len(others), DENSE_SAMPLES).min(axis=2) <= COINCIDE_IN ** 2
        for j, share in zip(others, near.mean(axis=0)):
            if share >= COINCIDE_SHARE:
                parent[root(i)] = root(j)
    groups = {}
    for i in range(n):
        groups.setdefault(root(i), []).append(i)
    return [g for g in groups.values() if len(g) > 1]


def phase_style(k, n, lw):
    """The line style of member ``k`` of ``n`` coinciding paths drawn at width ``lw``: a dash of
    :data:`PHASE_DASH` points every n dashes, shifted by k dashes, so the n colours alternate along
    the shared curve (dash lengths are in line widths, so they are divided by ``lw``)."""
    d = PHASE_DASH / lw
    return (k * d, (d, (n - 1) * d))


def draw_extremals(ax, result, zorder=3):
    """The indirect extremals of :func:`drawn_extremals` on the map ``ax`` (styles of :func:`extremal_style`; members of a
    coinciding group in dash phases, :func:`phase_style`), the conjugate points (X), and the
    global candidate's J written beside its path. Returns the key handles, in the order of
    :func:`extremal_labels`."""
    from matplotlib.lines import Line2D
    every = (result.get("indirect") or {}).get("extremals", [])
    drawn = drawn_extremals(result)
    exs = [every[i] for i in drawn]  # below, k is the place in drawn and drawn[k] the extremal's index
    gc = global_candidate(result)
    gc = drawn.index(gc) if gc in drawn else None
    styles = [extremal_style(drawn[k], e, k == gc) for k, e in enumerate(exs)]
    inches = [to_inches(ax, e["path"]["x"], e["path"]["y"]) for e in exs]
    keys, grouped, lift = list(styles), set(), [0.0] * len(exs)
    for g in coincident_groups(inches):  # each group's first local minimum (the candidate, if there)
        base = next((i for i in g if i == gc), next((i for i in g if exs[i].get("local_min")), None))
        over = [i for i in g if i != base]  # keeps its solid line, under the others: heavier, it shows
        by_length = sorted(over, key=lambda i: -np.hypot(*np.diff(inches[i], axis=0).T).sum())
        n = max(len(over), 2)  # one line over the base: dashes with gaps as long, the base shows in them
        for k, i in enumerate(over):  # on both sides of the thinner dashes over it
            lw = styles[i][0]
            styles[i] = (lw, phase_style(k, n, lw))
            keys[i] = (lw, phase_style(0, n, lw))  # the key's short line shows the first dash
            grouped.add(i)  # without a white halo, which would hide the line under it
            lift[i] = 0.1 + 0.01 * by_length.index(i)  # the longest lowest: a path that winds over itself
            #   fills the others' gaps, never their dashes
    handles = []
    for i, e in enumerate(exs):
        lw, ls = styles[i]
        ax.plot(e["path"]["x"], e["path"]["y"], color=colour(drawn[i]), lw=lw, ls=ls, zorder=zorder + lift[i],
                path_effects=[] if i in grouped else halo(lw))
        handles.append(Line2D([], [], color=colour(drawn[i]), lw=keys[i][0], ls=keys[i][1]))
    if _undrawn_label(result, drawn):
        handles.append(Line2D([], [], ls="", marker=""))
    conj = [(i, e["conjugate"]) for i, e in enumerate(exs) if e.get("conjugate")]
    for i, cp in conj:
        ax.plot(cp["x"], cp["y"], "X", color=colour(drawn[i]), mec="k", mew=0.8, ms=9, zorder=zorder + 2)
    if conj:
        handles.append(Line2D([], [], ls="", marker="X", color="0.6", mec="k", mew=0.8, ms=9))
    if gc is not None:
        _label_path(ax, inches, gc, f"J = {value(result, 'cost', exs[gc]['J'], '.6g')}", colour(drawn[gc]), zorder + 3)
    return handles


def _label_path(ax, inches, i, text, col, zorder):
    """``text`` beside path i, at its point (within the middle 60 % of its length) farthest from
    the other paths, on the side of its normal with more room."""
    p = _resample(inches[i], COINCIDE_SAMPLES)
    others = [q for j, q in enumerate(inches) if j != i]
    mid = slice(COINCIDE_SAMPLES // 5, COINCIDE_SAMPLES - COINCIDE_SAMPLES // 5)
    wi, hi = axes_inches(ax)
    gap = LABEL_GAP / 72.0

    def room(pts):  # inches to the nearest other path and to the frame
        edge = np.minimum.reduce([pts[:, 0], wi - pts[:, 0], pts[:, 1], hi - pts[:, 1]])
        if not others:
            return edge
        q = np.concatenate([_resample(o, 4 * COINCIDE_SAMPLES) for o in others])
        return np.minimum(edge, np.sqrt(((pts[:, None, :] - q[None]) ** 2).sum(axis=2)).min(axis=1))
    cand = p[mid]
    tang = np.gradient(p, axis=0)[mid]
    normal = np.column_stack((-tang[:, 1], tang[:, 0])) / np.maximum(np.hypot(*tang.T), 1e-300)[:, None]
    best = None
    for side in (1.0, -1.0):
        spot = cand + side * 3 * gap * normal  # about where the text will lie
        r = room(spot)
        k = int(np.argmax(r))
        if best is None or r[k] > best[0]:
            best = (r[k], k, side)
    _, k, side = best
    nx, ny = side * normal[k]
    ha = "left" if nx > 0.4 else "right" if nx < -0.4 else "center"
    va = "bottom" if ny > 0.4 else "top" if ny < -0.4 else "center"
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    xy = (x0 + cand[k, 0] / wi * (x1 - x0), y0 + cand[k, 1] / hi * (y1 - y0))
    ax.annotate(text, xy, textcoords="offset points", xytext=(LABEL_GAP * nx, LABEL_GAP * ny), ha=ha, va=va,
                fontsize=FONT, color=col, weight="bold", zorder=zorder, path_effects=halo(0.6))
