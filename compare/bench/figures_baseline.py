"""The figure path as it was before issue 10 (commit 0d6102f's ``ocp/plotting.py``, later ``compare/figures/case.py``),
kept only as
the baseline of ``tfcheck bench --engine figures``: pyplot, ``tight_layout`` and
``bbox_inches="tight"`` (each a full extra layout pass), labelled contours (``clabel``) on the
case's own lattice redrawn in every figure that shows the terrain, one D(t) panel per
extremal in a single column, RGBA PNGs at 110 dpi. Not used to draw anything else."""
import io
from pathlib import Path

import numpy as np

from ocp.io import atomic_write_bytes

CONTOUR_LEVELS = 14  # terrain contour levels drawn (labelled)

EXTREMAL_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink",
                    "tab:olive", "tab:cyan", "tab:red", "tab:gray", "gold", "navy")  # as they were


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def save(fig, path):
    plt = _plt()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")  # "tight": legends outside the axes fit
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
    return Path(path).name


def terrain_axes(ax, case, levels=CONTOUR_LEVELS):
    """Labelled contours of the composite terrain F (Eq. 4) -- or of the masking M where F is
    flat (the `sphere` case) -- with start and goal marked and the paper's axes."""
    S, label = case.F, "F"
    if np.ptp(S.Z) == 0 and case.M is not case.F:
        S, label = case.M, "M"
    if np.ptp(S.Z) > 0:
        cs = ax.contour(S.xg, S.yg, S.Z.T, levels=levels, colors="0.55", linewidths=0.6)
        ax.clabel(cs, fontsize=6, fmt="%.3g")
        ax.text(0.01, 0.01, f"contours: {label}", transform=ax.transAxes, fontsize=7, color="0.4")
    ax.plot(*case.start, "ko", ms=5)
    ax.annotate("start", case.start, textcoords="offset points", xytext=(4, 4), fontsize=8)
    ax.plot(*case.goal, "k*", ms=9)
    ax.annotate("goal", case.goal, textcoords="offset points", xytext=(4, 4), fontsize=8)
    (x0, x1), (y0, y1) = case.extent
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (downrange)")
    ax.set_ylabel("y (crossrange)")


def paths_figure(case, result, path):
    """Terrain contours with the fan, every indirect extremal (conjugate points marked) and the
    direct solutions (the paper's Figs. 3, 4 and 7 where the case asks for a fan)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9.0, 6.0))
    terrain_axes(ax, case)
    ind = result.get("indirect") or {}
    for f in ind.get("fan", []) or []:
        ax.plot(f["x"], f["y"], color="0.35", lw=0.5, alpha=0.7)
    for i, ex in enumerate(ind.get("extremals", [])):
        c = EXTREMAL_COLOURS[i % len(EXTREMAL_COLOURS)]
        style = "-" if ex.get("local_min") else "--"
        ax.plot(ex["path"]["x"], ex["path"]["y"], style, color=c, lw=2.2,
                label=f"extremal {i}: J = {ex['J']:.6g}" + ("" if ex.get("local_min") else " (conjugate pt)"))
        if ex.get("conjugate"):
            ax.plot(ex["conjugate"]["x"], ex["conjugate"]["y"], "x", color=c, ms=10, mew=2.5)
    for j, s in enumerate((result.get("direct") or {}).get("solutions", [])):
        if s.get("success") and s.get("path"):
            ax.plot(s["path"]["x"], s["path"]["y"], ":", color="k", lw=1.4,
                    label=f"direct {j}: J = {s['J']:.6g}")
    ax.set_title(f"{case.name}: K = {case.K:g}" + (", wind" if case.has_wind else ""))
    _legend_outside(ax)
    fig.tight_layout()
    return save(fig, path)


def _legend_outside(ax):
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)


def altitude_figure(case_results, path):
    """Altitude F along each case's best extremal against time (the paper's Fig. 6); with the
    paths over contours beside it (Fig. 5). ``case_results``: list of (case, result)."""
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.6))
    terrain_axes(a1, case_results[0][0])
    for k, (case, res) in enumerate(case_results):
        exs = (res.get("indirect") or {}).get("extremals", [])
        best = next((e for e in exs if e.get("local_min")), exs[0] if exs else None)
        if best is None:
            continue
        p = best["path"]
        c = EXTREMAL_COLOURS[k % len(EXTREMAL_COLOURS)]
        lab = f"K = {case.K:g}: tf = {best['tf']:.4g}, J = {best['J']:.5g}"
        a1.plot(p["x"], p["y"], color=c, lw=2, label=lab)
        h = case.F(np.asarray(p["x"]), np.asarray(p["y"]))
        a2.plot(p["t"], h, color=c, lw=2, label=lab)
    several = len({c.K for c, _ in case_results}) > 1
    a1.set_title("minimum time vs maximum masking (Fig. 5)" if several else "the best extremal")
    a1.legend(fontsize=7)
    a2.set_xlabel("t")
    a2.set_ylabel("altitude F = h_c + f + P")
    a2.set_title("altitude along the paths (Fig. 6)" if several else "altitude along it")
    a2.legend(fontsize=7)
    fig.tight_layout()
    return save(fig, path)


def determinant_figure(case, result, path):
    """D(t) = det[d(x,y)/d chi0, (x_dot, y_dot)] along each extremal, one panel each, with the
    conjugate point marked (the paper's Figs. 8 and 9)."""
    plt = _plt()
    exs = [e for e in (result.get("indirect") or {}).get("extremals", [])
           if (e.get("checks") or {}).get("D") or e.get("D")]
    n = max(len(exs), 1)
    fig, axes = plt.subplots(n, 1, figsize=(6.4, 1.9 * n + 0.6), squeeze=False, sharex=True)
    for i, ex in enumerate(exs):
        ax = axes[i, 0]
        D = (ex.get("checks") or {}).get("D") or ex.get("D")
        c = EXTREMAL_COLOURS[i % len(EXTREMAL_COLOURS)]
        ax.plot(D["t"], D["D"], color=c)
        ax.axhline(0.0, color="k", lw=0.6)
        if ex.get("conjugate"):
            ax.plot(ex["conjugate"]["time"], 0.0, "x", color="k", ms=10, mew=2)
        ax.set_ylabel("D(t)")
        ax.set_title(f"extremal {i}: J = {ex['J']:.8g}, tf = {ex['tf']:.6g}, " + (
            f"conjugate point at t = {ex['conjugate']['time']:.6g}" if ex.get("conjugate") else "no conjugate point"),
            fontsize=9)
    axes[-1, 0].set_xlabel("t")
    fig.tight_layout()
    return save(fig, path)


def overlay_figure(case, result, path):
    """For each matched pair: the costates of both engines against t/tf, and the Hamiltonian."""
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    exs = (result.get("indirect") or {}).get("extremals", [])
    sols = (result.get("direct") or {}).get("solutions", [])
    pairs = [(p["index"], p["extremal"]) for p in (result.get("comparison") or {}).get("pairs", [])
             if p["extremal"] is not None]
    for k, (j, i) in enumerate(pairs):
        c = EXTREMAL_COLOURS[i % len(EXTREMAL_COLOURS)]
        ex, sol = exs[i], sols[j]
        ic = ex.get("costates") or (ex.get("checks") or {}).get("costates")
        if ic:
            t = np.asarray(ic.get("t", ex["path"]["t"])) / ex["tf"]
            a1.plot(t, ic["lambda_x"], "-", color=c, lw=1.8, label=f"extremal {i}: lambda_x")
            a1.plot(t, ic["lambda_y"], "--", color=c, lw=1.8, label=f"extremal {i}: lambda_y")
        dc = sol.get("costates")
        if dc:
            t = np.asarray(dc["t"]) / sol["tf"]
            step = max(1, t.size // 30)  # every few collocation points, so the lines stay visible
            a1.plot(t[::step], np.asarray(dc["lambda_x"])[::step], "o", color="k", mfc="none", ms=4,
                    label="direct: lambda_x" if k == 0 else None)
            a1.plot(t[::step], np.asarray(dc["lambda_y"])[::step], "s", color="k", mfc="none", ms=3.5,
                    label="direct: lambda_y" if k == 0 else None)
        H = sol.get("hamiltonian")  # at the collocation points, where the costates are
        if H and dc:
            a2.semilogy(np.asarray(dc["t"]) / sol["tf"], np.maximum(np.abs(H), 1e-17), color=c,
                        label=f"direct {j}: |H|")
        Hi = (ex.get("checks") or {}).get("H")
        if Hi:
            a2.semilogy(np.asarray(ex["path"]["t"]) / ex["tf"], np.maximum(np.abs(Hi), 1e-17), "--", color=c,
                        label=f"indirect {i}: |H|")
    a1.set_xlabel("t / tf")
    a1.set_title("costates: Eqs. 23-24 (lines), collocation multipliers (markers)")
    a2.set_xlabel("t / tf")
    a2.set_title("Hamiltonian residual (H = 0, Eq. 22)")
    for a in (a1, a2):
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=6)
    fig.tight_layout()
    return save(fig, path)


def mesh_figure(case, result, path):
    """The direct engine's mesh refinement: |J_N - J_prev| / |J_N| against N (or the degree) for
    each solution's refinement table, log-log, with the refinement tolerance."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.0, 4.2))
    d = result.get("direct") or {}
    opts = d.get("options") or {}
    by_degree = opts.get("refine_by") == "degree"
    ticks = set()
    for j, s in enumerate(d.get("solutions", [])):
        rows = [m for m in s.get("mesh") or [] if m.get("rel_change")]
        if not rows:
            continue
        xs = [m["degree"] if by_degree else m["intervals"] for m in rows]
        ticks.update(xs)
        ax.plot(xs, [m["rel_change"] for m in rows], "o-", label=f"direct {j}: J = {s['J']:.10g}")
    if opts.get("refine_tol"):
        ax.axhline(opts["refine_tol"], color="k", ls=":", lw=1, label="refine_tol")
    ax.set_yscale("log")
    if not by_degree and ticks:
        ax.set_xscale("log", base=2)
        ax.set_xticks(sorted(ticks), [str(t) for t in sorted(ticks)])
        ax.minorticks_off()
    ax.set_xlabel("degree d" if by_degree else "intervals N")
    ax.set_ylabel("|J_N - J_prev| / |J_N|")
    name = f"{case.name}: " if case is not None else ""
    ax.set_title(f"{name}direct mesh refinement ({opts.get('collocation', '')})", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    fig.tight_layout()
    return save(fig, path)


def draw_case(case, result, out_dir):
    """The case's figure set as ``compare.report.write_report`` drew it before issue 10."""
    out_dir = Path(out_dir)
    names = [paths_figure(case, result, out_dir / "paths.png")]
    exs = (result.get("indirect") or {}).get("extremals", [])
    if exs:
        names.append(altitude_figure([(case, result)], out_dir / "altitude.png"))
        if any((e.get("checks") or {}).get("D") or e.get("D") for e in exs):
            names.append(determinant_figure(case, result, out_dir / "determinant.png"))
    if result.get("comparison"):
        names.append(overlay_figure(case, result, out_dir / "overlay.png"))
    if any(any(m.get("rel_change") for m in s.get("mesh") or []) for s in (result.get("direct") or {}).get("solutions", [])):
        names.append(mesh_figure(case, result, out_dir / "mesh.png"))
    return names
