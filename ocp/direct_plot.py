"""Figures of the direct engine's results: the solutions over labelled terrain contours, and the
mesh-refinement convergence table. Both write a PNG atomically (:mod:`ocp.io`) and return its
path; matplotlib's Agg backend is used, so no display is needed."""
import io as _io

import numpy as np

from .io import atomic_write_bytes

CONTOUR_LEVELS = 14  # terrain contour levels drawn (labelled every other one)


def _figure(figsize):
    from matplotlib.figure import Figure
    return Figure(figsize=figsize, dpi=110)


def _save(fig, path_png):
    buf = _io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight")
    atomic_write_bytes(path_png, buf.getvalue())
    return path_png


def _label(i, s):
    kind = {True: "local min", False: "saddle" if s.success else "failed", None: "unchecked"}[s.is_local_min]
    return f"#{i}: J = {s.J:.8g}, tf = {s.tf:.6g} ({kind}, N={s.intervals}, d={s.degree})"


def plot_direct(case, result, path_png):
    """The solutions of ``result`` (a :class:`~ocp.direct.DirectResult`) over the terrain F of
    ``case`` (contours labelled with F in the case's altitude unit), start and goal marked;
    the lowest-J solution drawn thickest. Returns ``path_png``."""
    fig = _figure((7.2, 6.4))
    ax = fig.add_subplot(1, 1, 1)
    F = case.F
    X, Y = np.meshgrid(F.xg, F.yg, indexing="ij")
    cs = ax.contour(X, Y, F.Z, levels=CONTOUR_LEVELS, colors="0.55", linewidths=0.7)
    ax.clabel(cs, cs.levels[::2], inline=True, fontsize=7, fmt="%.3g")
    colors = ["tab:red", "tab:blue", "tab:green", "tab:purple", "tab:orange", "tab:brown"]
    for i, s in enumerate(result.solutions):
        ls = "-" if s.success and s.is_local_min is not False else "--"
        ax.plot(s.path["x"], s.path["y"], ls, color=colors[i % len(colors)],
                lw=2.4 if i == 0 else 1.5, label=_label(i, s))
    ax.plot(*case.start, "ko", ms=6)
    ax.plot(*case.goal, "k*", ms=10)
    ax.annotate("start", case.start, textcoords="offset points", xytext=(5, 5), fontsize=8)
    ax.annotate("goal", case.goal, textcoords="offset points", xytext=(5, 5), fontsize=8)
    (x0, x1), (y0, y1) = case.extent
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (downrange)")
    ax.set_ylabel("y (crossrange)")
    opts = result.options
    ax.set_title(f"{case.name}: direct collocation ({opts['collocation']}, K = {case.K:g}); "
                 f"terrain F contours", fontsize=9)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), fontsize=7, frameon=False)
    return _save(fig, path_png)


def plot_mesh_convergence(result, path_png):
    """|J_N - J_{N/2}| / |J_N| against the number of intervals (or the degree) for each
    solution's refinement table, on log-log axes, with the refine_tol line. Returns ``path_png``."""
    fig = _figure((6.4, 4.4))
    ax = fig.add_subplot(1, 1, 1)
    by_degree = result.options.get("refine_by") == "degree"
    for i, s in enumerate(result.solutions):
        rows = [m for m in s.mesh if m["rel_change"] is not None and m["rel_change"] > 0]
        if not rows:
            continue
        xs = [m["degree"] if by_degree else m["intervals"] for m in rows]
        ax.plot(xs, [m["rel_change"] for m in rows], "o-", label=f"#{i}: J = {s.J:.10g}")
    ax.axhline(result.options["refine_tol"], color="k", ls=":", lw=1, label="refine_tol")
    ax.set_yscale("log")
    if not by_degree:
        ax.set_xscale("log", base=2)
        ticks = sorted({m["intervals"] for s in result.solutions for m in s.mesh})
        ax.set_xticks(ticks, [str(t) for t in ticks])
        ax.minorticks_off()
    ax.set_xlabel("degree d" if by_degree else "intervals N")
    ax.set_ylabel("|J_N - J_prev| / |J_N|")
    ax.set_title(f"mesh refinement ({result.options['collocation']}, "
                 f"{'N = ' + str(result.options['intervals']) if by_degree else 'd = ' + str(result.options['degree'])})",
                 fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path_png)
