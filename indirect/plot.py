"""Figures of the indirect engine: the fan and the extremals over terrain contours (the paper's
Figs. 3, 4, 7), and D(t) along each extremal with its conjugate points (Figs. 8, 9)."""
from pathlib import Path

import numpy as np

CONTOUR_LEVELS = 12
COLOURS = ("tab:blue", "tab:red", "tab:green", "tab:purple", "tab:orange", "tab:brown", "tab:pink",
           "tab:olive", "tab:cyan", "tab:gray")


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plot_indirect(case, result, path):
    """Write ``path`` (PNG): contours of F (labelled; of the masking M where F is flat), the fan
    (thin), the extremals (thick,
    labelled with J; dashed when not a local minimum, conjugate points marked x), start (o) and
    goal (*); and ``<stem>-D.png`` beside it with D(t) per extremal. Returns both paths."""
    plt = _plt()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    (x0, x1), (y0, y1) = case.extent
    X, Y = np.meshgrid(np.linspace(x0, x1, 161), np.linspace(y0, y1, 161), indexing="ij")
    Z, label = case.F(X, Y), "F"
    if np.ptp(Z) == 0 and case.M is not case.F:  # flat terrain: show the masking M instead
        Z, label = case.M(X, Y), "M"
    fig, ax = plt.subplots(figsize=(6.6, 6.0))
    if np.ptp(Z) > 0:
        cs = ax.contour(X, Y, Z, levels=CONTOUR_LEVELS, colors="0.6", linewidths=0.7)
        ax.clabel(cs, fontsize=7, fmt="%.3g")
        ax.text(0.01, 0.01, f"contours: {label}", transform=ax.transAxes, fontsize=7, color="0.4")
    for f in result.fan:
        ax.plot(f["x"], f["y"], color="0.3", lw=0.5, alpha=0.8)
    for i, e in enumerate(result.extremals):
        c = COLOURS[i % len(COLOURS)]
        lab = f"{i}: J = {e.J:.8g}" + ("" if e.local_min else " (conjugate point)")
        ax.plot(e.path["x"], e.path["y"], "-" if e.local_min else "--", color=c, lw=2.4, label=lab)
        if e.conjugate is not None:
            ax.plot(e.conjugate.x, e.conjugate.y, "x", color=c, ms=11, mew=2.5)
    ax.plot(*case.start, "ko", ms=7, label="start")
    ax.plot(*case.goal, "k*", ms=12, label="goal")
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (downrange)")
    ax.set_ylabel("y (crossrange)")
    ax.set_title(f"{case.name}: K = {case.K:g}, heading rate {result.heading_rate}, {result.shooter}")
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)

    dpath = path.with_name(path.stem + "-D.png")
    n = max(len(result.extremals), 1)
    fig, axes = plt.subplots(n, 1, figsize=(6.4, 2.3 * n), squeeze=False)
    for i, e in enumerate(result.extremals):
        ax = axes[i, 0]
        c = COLOURS[i % len(COLOURS)]
        D = e.checks.get("D")
        if D:
            ax.plot(D["t"], D["D"], color=c)
        ax.axhline(0.0, color="k", lw=0.6)
        if e.conjugate_test is not None:
            for p in e.conjugate_test.points:
                ax.plot(p.time, 0.0, "x", color="k", ms=10, mew=2)
        ax.set_ylabel("D(t)")
        ax.set_title(f"extremal {i}: J = {e.J:.8g}, tf = {e.tf:.6g}, "
                     + ("local minimum" if e.local_min else "conjugate point"), fontsize=9)
    axes[-1, 0].set_xlabel("t")
    fig.tight_layout()
    fig.savefig(dpath, dpi=110)
    plt.close(fig)
    return path, dpath
