"""The figures that check the solutions, drawn from a result's JSON: the conjugate-point
determinant D(t) in one strip per extremal (the paper's Figs. 8-9), the costates and the
Hamiltonian residual of each matched pair, and the direct engine's mesh refinement."""
import math

import numpy as np

from .base import (DET_PANELS, FONT, KEY_ROW, ROUNDING_ULPS, Sheet, colour, direct_marker, direct_matches, few_ticks,
                   legend, legend_width, log_axis, title, unit, value)


def symlog_floor(exs):
    """The linear band of the D(t) panels: a decade below the smallest swing of D/max|D|
    before a sign change, so that every zero crossing shows (within [1e-8, 1e-2])."""
    swings = []
    for e in exs:
        d = np.asarray(e["checks"]["D"]["D"], float)
        d = d / max(float(np.abs(d).max()), 1e-300)
        s = np.sign(d[1:])
        cross = np.nonzero(s[1:] * s[:-1] < 0)[0]
        start = 0
        for c in cross:
            swings.append(float(np.abs(d[1 + start:c + 2]).max()))
            start = c + 1
    if not swings:
        return 1e-3
    return float(np.clip(10.0 ** (math.floor(math.log10(max(min(swings), 1e-300))) - 1), 1e-8, 1e-2))


STRIP = 0.42  # half-height of a D(t) strip, in rows (0.5 would let neighbours touch)


def symlog(v, floor):
    """v in [-1, 1] mapped onto [-1, 1] on a symmetric-log scale: linear for |v| < floor (a band
    one decade wide), log10 beyond, so +-floor -> +-1/n and +-1 -> +-1 with n = decades + 1."""
    n = math.log10(1.0 / floor) + 1.0
    a = np.abs(v)
    return np.sign(v) * np.where(a < floor, a / floor, np.log10(np.maximum(a, floor) / floor) + 1.0) / n


def _with_determinant(result):
    """[(i, extremal i)] for the extremals whose checks hold D(t)."""
    return [(i, e) for i, e in enumerate((result.get("indirect") or {}).get("extremals", []))
            if (e.get("checks") or {}).get("D")]


def determinant_count(result):
    """How many figures :func:`determinant_figures` makes: one per DET_PANELS strips."""
    return -(-len(_with_determinant(result)) // DET_PANELS)


def determinant_figures(result):
    """D(t) = det[d(x,y)/d chi0, (x_dot, y_dot)] along each extremal (the paper's Figs. 8-9),
    one strip per extremal over a shared t axis, each D normalised by its largest |D| on a
    symmetric-log scale (linear within the band drawn grey), so every zero crossing shows however
    small D is there; conjugate points marked. One axes for all strips (each axes of a panel grid
    costs its own ticks and labels), at most :data:`DET_PANELS` strips a figure. Returns the Figures."""
    from matplotlib.collections import LineCollection, PolyCollection
    from matplotlib.ticker import FixedLocator
    exs = _with_determinant(result)
    floor = symlog_floor([e for _, e in exs])
    decades = int(round(-math.log10(floor)))
    mid = 10.0 ** -(decades // 2)  # a faint guide line at +-mid in every strip
    tmax = max((e["tf"] for _, e in exs), default=1.0)
    figs = []
    for start in range(0, len(exs), DET_PANELS):
        chunk = exs[start:start + DET_PANELS]
        n = len(chunk)
        row_h, left, bottom, top = 0.62, 1.05, 0.5, 0.72
        sheet = Sheet(left + 6.2 + 1.75, bottom + n * row_h + top)
        ax = sheet.add(left, bottom, 6.2, n * row_h)
        band = float(symlog(np.array([floor]), floor)[0]) * STRIP
        guide = float(symlog(np.array([mid]), floor)[0]) * STRIP
        rows = np.arange(n, dtype=float)  # each strip's grey band, dotted guides and zero line: three
        # collections across the axes, not four artists a strip (two-hills: the figure built in 15 ms instead of 31)
        across = ax.get_yaxis_transform()  # x in axes fractions, y in data
        ax.add_collection(PolyCollection([[(0, y - band), (1, y - band), (1, y + band), (0, y + band)] for y in rows],
                                         facecolors="0.9", linewidths=0, zorder=0, transform=across), autolim=False)
        ax.add_collection(LineCollection([[(0, y + g), (1, y + g)] for y in rows for g in (-guide, guide)],
                                         colors="0.75", linewidths=0.4, linestyles=":", zorder=0, transform=across),
                          autolim=False)
        ax.add_collection(LineCollection([[(0, y), (1, y)] for y in rows], colors="k", linewidths=0.6, zorder=1,
                                         transform=across), autolim=False)
        for k, (i, e) in enumerate(chunk):
            y0 = n - 1 - k  # the first extremal on top
            D = e["checks"]["D"]
            d = np.asarray(D["D"], float)
            ax.plot(D["t"], y0 + STRIP * symlog(d / max(float(np.abs(d).max()), 1e-300), floor),
                    color=colour(i), lw=1.5, zorder=2)
            cp = e.get("conjugate")
            if cp:
                ax.plot(cp["time"], y0, "X", color=colour(i), mec="k", mew=0.8, ms=8, zorder=3)
            ax.text(1.01, (y0 + 0.5) / n, f"t = {value(result, 'time', cp['time'], '.4g')}" if cp else "none",
                    transform=ax.transAxes, va="center", ha="left", fontsize=FONT)
        apart = (1.0 - float(symlog(np.array([mid]), floor)[0])) * STRIP * row_h  # inches from +-mid to +-1
        scale = (1.0, mid, -mid, -1.0) if apart >= 1.25 * (FONT - 2) / 72.0 else (1.0, -1.0)  # closer: they overlap
        for v in scale:  # the scale, once, beside the top strip, left of the axes: over no data
            ax.text(-0.004, n - 1 + STRIP * float(symlog(np.array([v]), floor)[0]), _tick(v), ha="right",
                    va="center", fontsize=FONT - 2, color="0.35", transform=ax.get_yaxis_transform())
        ax.set_ylim(-0.5, n - 0.5)
        ax.set_xlim(0.0, tmax * 1.02)
        ax.yaxis.set_major_locator(FixedLocator(list(range(n))))
        ax.set_yticklabels([f"extremal {i}" for i, _ in reversed(chunk)])
        for lab, (i, _) in zip(ax.get_yticklabels(), reversed(chunk)):
            lab.set_color(colour(i))
        ax.tick_params(labelsize=FONT, length=0, axis="y")
        ax.tick_params(labelsize=FONT, axis="x")
        few_ticks(ax, which="x")
        ax.grid(True, axis="x", alpha=0.3)
        ax.set_xlabel("t" + unit(result, "time"), fontsize=FONT + 1)
        ax.text(1.01, 1.0 + 0.04 / (n * row_h), "conjugate point", transform=ax.transAxes, va="bottom", ha="left",
                fontsize=FONT, weight="bold")
        part = f" ({start // DET_PANELS + 1} of {math.ceil(len(exs) / DET_PANELS)})" if len(exs) > DET_PANELS else ""
        sheet.fig.text(0.5, 1 - 0.08 / sheet.h, f"{result['case']['name']}: conjugate-point determinant D(t){part}",
                       ha="center", va="top", fontsize=FONT + 2)
        sheet.fig.text(0.5, 1 - 0.32 / sheet.h, f"each strip: D / max|D| from -1 to +1 on a symmetric-log scale, "
                       f"linear in the grey band |D| < {floor:.0e} max|D|; dotted: +-{mid:.0e} (scale beside the top strip)",
                       ha="center", va="top", fontsize=FONT)
        figs.append(sheet.fig)
    return figs


def _tick(v):
    if v == 0:
        return "0"
    if abs(v) == 1:
        return f"{v:+.0f}"
    return f"{'-' if v < 0 else '+'}1e{int(round(math.log10(abs(v))))}"


def overlay_figure(result):
    """For each matched pair: the costates of both engines against t/tf (lines: Eqs. 23-24
    along the extremal; markers: the collocation multipliers), and |H| / max((1-K)+KM) with
    the judge's tolerance and the rounding floor :data:`ROUNDING_ULPS` eps (values below it
    are drawn on it: rounding, not residual). Returns the Figure."""
    from matplotlib.lines import Line2D
    exs = (result.get("indirect") or {}).get("extremals", [])
    sols = (result.get("direct") or {}).get("solutions", [])
    pairs = [(p["index"], p["extremal"]) for p in (result.get("comparison") or {}).get("pairs", [])
             if p["extremal"] is not None]
    c = result["case"]
    H_scale = (result.get("figure_data") or {}).get("H_scale", 1.0)
    floor = ROUNDING_ULPS * np.finfo(float).eps
    tol = (result.get("tolerances") or {}).get("hamiltonian")
    rows = math.ceil((len(pairs) + 4 + 1 + bool(tol)) / 3)  # legend rows below the panels (3 columns)
    bottom = 0.62 + 0.16 * rows
    sheet = Sheet(9.2, bottom + 2.45 + 0.35)
    a1 = sheet.add(0.7, bottom, 3.75, 2.45)
    a2 = sheet.add(5.3, bottom, 3.75, 2.45)
    handles, labels = [], []
    ind_max = 0.0
    for j, i in pairs:
        col = colour(i)
        ex, sol = exs[i], sols[j]
        ic = ex.get("costates")
        if ic:
            t = np.asarray(ic.get("t", ex["path"]["t"])) / ex["tf"]
            a1.plot(t, ic["lambda_x"], "-", color=col, lw=1.6)
            a1.plot(t, ic["lambda_y"], "--", color=col, lw=1.6)
        dc = sol.get("costates")
        if dc:
            t = np.asarray(dc["t"]) / sol["tf"]
            step = max(1, t.size // 25)  # every few collocation points, so the lines stay visible
            a1.plot(t[::step], np.asarray(dc["lambda_x"])[::step], "o", color="k", mfc="none", ms=4, mew=0.8)
            a1.plot(t[::step], np.asarray(dc["lambda_y"])[::step], "s", color="k", mfc="none", ms=3.5, mew=0.8)
        H = sol.get("hamiltonian")  # at the collocation points, where the costates are
        if H and dc:
            a2.semilogy(np.asarray(dc["t"]) / sol["tf"], np.maximum(np.abs(H) / H_scale, floor), color=col, lw=1.1)
        Hi = (ex.get("checks") or {}).get("H")
        if Hi:
            hi = np.abs(np.asarray(Hi, float)) / H_scale
            ind_max = max(ind_max, float(hi.max()))
            if hi.max() > floor:  # above rounding somewhere: drawn; else it is the floor line
                a2.semilogy(np.asarray(ex["path"]["t"]) / ex["tf"], np.maximum(hi, floor), ls="--", color=col, lw=1.1)
        handles.append(Line2D([], [], color=col, lw=1.6))
        labels.append(f"extremal {i} = direct {j}")
    for h_, l_ in ((Line2D([], [], color="k", lw=1.4), "indirect lambda_x (Eqs. 23-24)"),
                   (Line2D([], [], color="k", lw=1.4, ls="--"), "indirect lambda_y (Eqs. 23-24)"),
                   (Line2D([], [], color="k", ls="", marker="o", mfc="none", ms=4), "direct lambda_x (multipliers)"),
                   (Line2D([], [], color="k", ls="", marker="s", mfc="none", ms=3.5), "direct lambda_y (multipliers)")):
        handles.append(h_)
        labels.append(l_)
    a2.axhspan(floor / 10, floor, color="0.88", lw=0, zorder=0)
    a2.axhline(floor, color="0.4", lw=0.9, zorder=1)
    handles.append(Line2D([], [], color="0.4", lw=0.9))  # the lines' names in the key: no text over the data
    labels.append(f"rounding floor, {ROUNDING_ULPS} eps" + (
        f" (indirect |H| below: max {ind_max / np.finfo(float).eps:.1f} eps)" if pairs and ind_max <= floor else ""))
    if tol:
        a2.axhline(tol, color="tab:red", lw=0.9, ls=":")
        handles.append(Line2D([], [], color="tab:red", lw=0.9, ls=":"))
        labels.append(f"judge's tolerance `hamiltonian` = {tol:g}")
    a2.set_yscale("log")
    a2.set_ylim(floor / 10, max(1.0, 10 * (tol or 0)))
    log_axis(a2.yaxis)
    a1.set_xlabel("t / tf", fontsize=FONT + 1)
    a1.set_ylabel("costates dJ/dx, dJ/dy" + unit(result, "costate"), fontsize=FONT + 1)
    title(a1, f"{c['name']}: costates of the matched pairs")
    a2.set_xlabel("t / tf", fontsize=FONT + 1)
    a2.set_ylabel("|H| / max((1-K) + K M)", fontsize=FONT + 1)
    title(a2, "Hamiltonian residual |H| (H = 0, Eq. 22)")
    for a in (a1, a2):
        a.tick_params(labelsize=FONT)
        a.grid(True, alpha=0.3)
    few_ticks(a1)
    few_ticks(a2, which="x")
    cols = [labels[c * rows:(c + 1) * rows] for c in range(3)]
    width = sum(legend_width(col) for col in cols if col) + 0.3 * (sum(1 for col in cols if col) - 1)
    legend(sheet, 0.06 + rows * KEY_ROW * FONT / 72.0, max(0.05, 0.5 * (sheet.w - width)), handles, labels, ncol=3)
    return sheet.fig


def mesh_figure(result):
    """The direct engine's mesh refinement: |J_N - J_prev| / |J_N| against N (or the degree) for
    each solution's refinement table, log-log, with the refinement tolerance. Returns the Figure."""
    d = result.get("direct") or {}
    opts = d.get("options") or {}
    by_degree = opts.get("refine_by") == "degree"
    rows = []
    for j, s in enumerate(d.get("solutions", [])):
        mesh = [m for m in s.get("mesh") or [] if m.get("rel_change")]
        if mesh:
            rows.append((j, s, mesh))
    match = direct_matches(result)
    labels = [f"direct {j}: J = {value(result, 'cost', s['J'], '.10g')}"
              + (f" (extremal {match[j]})" if match.get(j) is not None else "")
              for j, s, _ in rows] + (["refine_tol"] if opts.get("refine_tol") else [])
    sheet = Sheet(0.8 + 4.0 + 0.2 + legend_width(labels), 3.3)
    ax = sheet.add(0.8, 0.5, 4.0, 2.5)
    ticks = set()
    match = direct_matches(result)
    for j, s, mesh in rows:  # colour of the matched extremal, marker of the paths figure
        xs = [m["degree"] if by_degree else m["intervals"] for m in mesh]
        ticks.update(xs)
        ax.plot(xs, [m["rel_change"] for m in mesh], marker=direct_marker(result, j), ls="-",
                color=colour(match[j]) if match.get(j) is not None else "k", mec="k", mew=0.7, ms=5.5)
    if opts.get("refine_tol"):
        ax.axhline(opts["refine_tol"], color="k", ls=":", lw=1)
    ax.set_yscale("log")
    log_axis(ax.yaxis)
    changes = [m["rel_change"] for _, _, mesh in rows for m in mesh if m["rel_change"] > 0] + (
        [opts["refine_tol"]] if opts.get("refine_tol") else [])
    if changes:  # whole decades around the data when it spans less than two: a log axis needs two labels
        lo, hi = math.log10(min(changes)), math.log10(max(changes))
        if math.floor(hi) - math.ceil(lo) < 1:
            ax.set_ylim(10.0 ** math.floor(lo - 0.05), 10.0 ** math.ceil(hi + 0.05))
    if not by_degree and ticks:
        ax.set_xscale("log", base=2)
        ax.set_xticks(sorted(ticks), [str(t) for t in sorted(ticks)])
        ax.minorticks_off()
    ax.set_xlabel("degree d" if by_degree else "intervals N", fontsize=FONT + 1)
    ax.set_ylabel("|J_N - J_prev| / |J_N|", fontsize=FONT + 1)
    name = result.get("case", {}).get("name")
    title(ax, f"{name + ': ' if name else ''}direct mesh refinement ({opts.get('transcription', '')})")
    ax.tick_params(labelsize=FONT)
    ax.grid(True, which="both", alpha=0.3)
    legend(sheet, 3.0, 5.0, ax.get_lines(), labels)
    return sheet.fig


