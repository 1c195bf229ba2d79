"""``study.md`` and its figures for the study of a bounded case (:mod:`compare.study.bounded`),
drawn from its JSON content: the reference and what it can certify, the rows with their
junction times, the orders beside theory and the plain statement of the orders with junctions,
J error against N, and each junction's time error against N."""
from pathlib import Path

import numpy as np

from ocp.io import atomic_write_text

from .orders import counted
from .report import _figure, _floor, _fmt, _groups, _label, _plot_group, _range, _save

THEORY_LINE_STYLE = {"lw": 0.9, "ls": (0, (4, 3)), "alpha": 0.7}  # theory slopes: thin dashes in the line's colour


def _log_ticks(ax, study):
    from matplotlib.ticker import NullFormatter, ScalarFormatter
    ax.set_xticks(sorted({n for Ns in study["options"]["intervals"].values() for n in Ns}))
    ax.xaxis.set_major_formatter(ScalarFormatter())
    ax.xaxis.set_minor_formatter(NullFormatter())


def _theory_slope(ax, N, err, ok, p, colour, floor):
    """A line of slope -p through the finest counted point at least FLOOR_MARGIN x above the floor
    (theory's order), drawn back to the coarsest mesh."""
    from .orders import FLOOR_MARGIN
    pts = [(n, e) for n, e, c in zip(N, err, ok) if c and np.isfinite(e) and e >= FLOOR_MARGIN * floor]
    if not pts or not p:
        return
    n0, e0 = pts[-1]
    n = np.array([min(N), n0], float)
    ax.loglog(n, e0 * (n / n0) ** (-p), color=colour, **THEORY_LINE_STYLE)


def J_error_figure(study, path):
    """J error against N, one line per transcription, each with its theory slope (dashed)."""
    fig, ax = _figure(7.2, 5.4)
    fitted = {(o["transcription"], o["degree"]): o for o in study["orders"]}
    for t, d, rows, colour, marker, ls in _groups(study):
        N, err, ok = [r["intervals"] for r in rows], [r["J_error"] for r in rows], [counted(r) for r in rows]
        o = fitted[(t, d)]
        fit = "no asymptotic range" if o["J_order"] is None else f"fitted {o['J_order']:.2f}"
        _plot_group(ax, N, err, ok, colour, marker, ls, f"{_label(t, d)}: {fit} (theory {o['J_theory']}, dashed)")
        _theory_slope(ax, N, err, ok, o["J_theory"], colour, study["floors"]["J_error"])
    ref = study["reference"]
    _floor(ax, 10 * study["floors"]["J_error"],
           f"floor: {10:g} x the reference's error bar {study['floors']['J_error']:.2g} (below: not certified)")
    ax.set_xlabel("intervals N")
    ax.set_ylabel("J error |J - J_ref| / J_ref")
    ax.set_title(f"{study['case']['name']}: J error against N\nreference: the direct engine's own "
                 f"{_label(ref['transcription'], ref['degree'])} at N = {ref['intervals']}", fontsize=9)
    ax.grid(True, which="major", alpha=0.3)
    _log_ticks(ax, study)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=1,
              title="order over the asymptotic range; theory's slope dashed, through the finest point above the floor\n"
                    "(hollow red: another minimum or not solved, not fitted)",
              title_fontsize=7)
    fig.tight_layout()
    return _save(fig, path)


def junction_error_figure(study, path):
    """Each junction's time error |t_j - t_j,ref| / tf_ref against N: one panel per junction, a
    line per transcription, the reference's error bar dotted; one legend for all panels, below
    them (a legend inside a panel hid its points); the orders fitted over an asymptotic range in
    the panel's title."""
    junctions = study["reference"]["junctions"]
    if not junctions:
        return None
    ncols = 2 if len(junctions) > 1 else 1
    nrows = (len(junctions) + ncols - 1) // ncols
    fig, axes = _figure(5.0 * ncols, 3.4 * nrows + 1.0, nrows=nrows, ncols=ncols, squeeze=False)
    flat = axes.ravel()
    fitted = {(o["transcription"], o["degree"]): o for o in study["orders"]}
    for k, j in enumerate(junctions):
        ax = flat[k]
        orders = []
        for t, d, rows, colour, marker, ls in _groups(study):
            N = [r["intervals"] for r in rows]
            err = [r["junctions"][k]["error"] if r["junctions"] else np.nan for r in rows]
            _plot_group(ax, N, err, [counted(r) for r in rows], colour, marker, ls, _label(t, d))
            o = fitted[(t, d)]["junctions"][k]
            if o["order"] is not None:
                orders.append(f"{_label(t, d)} {o['order']:.2f}")
        ax.axhline(j["error_bar"], color="0.6", lw=0.8, ls=":",
                   label="the reference's error bar (its change from N / 2; fits use errors 10x above it)")
        ax.set_title(f"{j['name']}, t_ref = {j['t']:.5f}, error bar {j['error_bar']:.1e}\nfitted order: "
                     + (", ".join(orders) if orders else "no asymptotic range"), fontsize=8)
        ax.set_xlabel("intervals N")
        ax.set_ylabel("|t_j - t_j,ref| / tf_ref")
        ax.grid(True, which="major", alpha=0.3)
        _log_ticks(ax, study)
    for ax in flat[len(junctions):]:
        ax.set_visible(False)
    handles, labels = flat[0].get_legend_handles_labels()
    fig.suptitle(f"{study['case']['name']}: junction times against N (each where the slack of the first two "
                 "points off the arc, extrapolated linearly, reaches 0)", fontsize=9)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=7,
               title="hollow red: another minimum or not solved, not fitted", title_fontsize=7)
    return _save(fig, path)


def _statement(study):
    """The plain statement of the measured orders with junctions (one sentence per transcription)."""
    parts = []
    for o in study["orders"]:
        name = _label(o["transcription"], o["degree"])
        fit = (f"J order {o['J_order']:.2f} over N = {_range(o['J_N_range'])}" if o["J_order"] is not None else
               "no asymptotic range for J")
        diff = o["difference"]
        succ = ", ".join(_fmt(p, ".2f") for p in diff["successive"])
        eff = o["J_effective_order"]
        fit += "" if o["J_order"] is not None or eff is None else \
            f", a least-squares slope of {eff:.2f} through the rows above the floor"
        parts.append(f"{name}: {fit} (theory {o['J_theory']} on a smooth problem); the successive differences of J, "
                     f"no reference needed, give orders {succ or '-'}"
                     + (f" (fitted {diff['order']:.2f})" if diff["order"] is not None else "") + ".")
    return parts


def _junction_statement(study):
    """The junction times' errors in one sentence: their range on each transcription's finest
    counted mesh and their least-squares slopes."""
    parts = []
    for o in study["orders"]:
        rows = sorted((r for r in study["rows"] if (r["transcription"], r["degree"]) == (o["transcription"], o["degree"])
                       and counted(r) and r["junctions"]), key=lambda r: r["intervals"])
        if not rows:
            continue
        errs = [j["error"] for j in rows[-1]["junctions"]]
        slopes = ", ".join(_fmt(j["effective_order"], ".2f") for j in o["junctions"])
        parts.append(f"{_label(o['transcription'], o['degree'])} {min(errs):.1e}-{max(errs):.1e} at N = "
                     f"{rows[-1]['intervals']} (slopes {slopes})")
    if not parts:
        return ""
    return ("The junction times' errors (over tf_ref) on the finest mesh, and the least-squares slopes of each "
            "junction's error through the rows above its floor: " + "; ".join(parts) + ".")


def write_bounded_markdown(study, out_dir):
    """Write the figures and ``study.md`` of a bounded study; returns the figure names."""
    out_dir = Path(out_dir)
    figs = {"J_error_vs_N": J_error_figure(study, out_dir / "study-error-vs-N.png"),
            "junction_error_vs_N": junction_error_figure(study, out_dir / "study-junctions-vs-N.png")}
    ref, fl, rule = study["reference"], study["floors"], study["asymptotic_rule"]
    form = study["formulation"]
    L = [f"# Study: {study['case']['name']} (hard bounds)", "",
         form["problem"] or "", "",
         "Accuracy of the direct transcriptions on a problem whose solution has arcs on a bound, against the "
         "direct engine's own solution on a much finer mesh.", "",
         "## The reference", "",
         f"**The reference is the direct engine's own**: {_label(ref['transcription'], ref['degree'])} on N = "
         f"{ref['intervals']} intervals (at least {study['options']['reference_finer']}x finer than any row), from "
         f"the same start as the rows. It is not an independent truth: the indirect engine takes a bound only as a "
         f"penalty. J_ref = {ref['J']:.15g}, tf_ref = {ref['tf']:.15g}; IPOPT: {ref['status']} (N = "
         f"{ref['coarse_intervals']}: {ref['coarse_status']}).", "",
         f"Its error bar is its last refinement step, from N = {ref['coarse_intervals']}: J "
         f"{ref['J_error_bar']:.2g}, tf {ref['tf_error_bar']:.2g} (relative). Errors within {rule['floor_margin']:g}x "
         f"of it (J below {rule['floor_margin'] * fl['J_error']:.2g}, tf below {rule['floor_margin'] * fl['tf_error']:.2g}) "
         "are below the floor: the reference cannot certify them, and they stay out of the fits.", ""]
    if not ref["solved"]:
        L += ["**The reference was not solved to IPOPT's tolerance** (only its acceptable level): its error bar "
              "understates its error.", ""]
    L += [f"Arcs on the bound (|gamma| = {study['case'].get('constraints', {}).get('flight_path_max', '-')} rad; "
          "+1 climb, -1 descent; a point is on an arc when gamma_max - |gamma| < "
          f"{study['options']['arc_slack']:g} rad, and each junction is where the slack of the first two points off "
          "the arc, extrapolated linearly, reaches 0, between the two points in brackets):", "",
          "| arc | side | t_start | between points | t_end | between points | points on the bound |",
          "|---|---|---|---|---|---|---|"]
    br = lambda b: "-" if b is None else f"{b[0]:.6f}-{b[1]:.6f}"  # noqa: E731
    for k, a in enumerate(ref["arcs"]):
        L.append(f"| {k + 1} | {a['side']:+d} | {a['t_start']:.6f} | {br(a['bracket_start'])} | {a['t_end']:.6f} | "
                 f"{br(a['bracket_end'])} | {a['points']} |")
    L += ["", "Junctions (an arc's end inside (0, tf)), with the reference's error bar: its change from "
          f"N = {ref['coarse_intervals']}, over tf_ref:", "",
          "| junction | t_ref | t at N / 2 | error bar |", "|---|---|---|---|"]
    for j in ref["junctions"]:
        L.append(f"| {j['name']} | {j['t']:.6f} | {_fmt(j['t_coarse'], '.6f')} | {j['error_bar']:.2g} |")
    junction_heads = " | ".join(f"{j['name']} error" for j in ref["junctions"])
    L += ["", "## Rows", "",
          f"Each row is one solve on N intervals from the best minimum's path and costates ({study['options']['start']['label']}"
          + (f", J = {study['options']['start']['J']:.12g} on N = {study['options']['start']['intervals']}"
             if study["options"]["start"]["J"] is not None else "")
          + f"); a row whose path is more than {study['options']['match_path']:g} of the diagonal from the reference's "
          "is on **another** minimum and not fitted, as is one IPOPT did not solve to its tolerance. The junction "
          "errors are over tf_ref; *excess* is the largest |gamma| - gamma_max between the control points (rad).", "",
          "| transcription | d | N | J | (J - J_ref) / J_ref | tf error | " + junction_heads
          + " | arcs | excess | iterations | solve s | IPOPT | minimum |",
          "|---|---|---|---|---|---|" + "---|" * len(ref["junctions"]) + "---|---|---|---|---|---|"]
    for r in study["rows"]:
        js = " | ".join(_fmt(j["error"], ".2e") for j in r["junctions"]) if r["junctions"] else \
            " | ".join("-" for _ in ref["junctions"])
        L.append(f"| {r['transcription']} | {r['degree'] if r['degree'] is not None else '-'} | {r['intervals']} | "
                 f"{_fmt(r['J'], '.13g')} | {_fmt(r['J_difference'], '.3e')} | {_fmt(r['tf_error'], '.2e')} | {js} | "
                 f"{len(r['arcs'])} | {_fmt(r['max_violation_between_points'], '.2g')} | {r['iterations']} | "
                 f"{_fmt(r['solve_time'], '.3f')} | "
                 f"{r['ipopt'] if r['ipopt'] == 'solved' else '**' + r['ipopt'] + '**'} | "
                 f"{'same' if r['same_minimum'] else '**other**'} |")
    L += ["", "## Orders", "",
          f"Fitted only over an asymptotic range: at least {rule['min_meshes']} successive meshes solved to IPOPT's "
          f"tolerance on the reference's minimum, each error at least {rule['floor_margin']:g}x above its floor, "
          f"successive orders positive and within {rule['order_band']:g} (compare.study.orders). Theory (smooth "
          "problems, h = 1/N): J and tf trapezoidal 2, Hermite-Simpson 4, Legendre 2d, Radau 2d - 1 (tf: none known "
          "for Radau).", "",
          "| transcription | d | J order (N) | theory | J below the floor at N | tf order (N) | theory | "
          + " | ".join(f"{j['name']} order" for j in ref["junctions"]) + " | difference order (N) |",
          "|---|---|---|---|---|---|---|" + "---|" * len(ref["junctions"]) + "---|"]
    for o in study["orders"]:
        cell = lambda v, rng: "none" if v is None else f"{v:.2f} ({_range(rng)})"  # noqa: E731
        L.append(f"| {o['transcription']} | {o['degree'] if o['degree'] is not None else '-'} | "
                 f"{cell(o['J_order'], o['J_N_range'])} | {o['J_theory']} | "
                 f"{', '.join(map(str, o['J_below_floor'])) or '-'} | {cell(o['tf_order'], o['tf_N_range'])} | "
                 f"{o['tf_theory'] or 'none known'} | "
                 + " | ".join(cell(j["order"], j["N_range"]) for j in o["junctions"])
                 + f" | {cell(o['difference']['order'], o['difference']['N_range'])} |")
    L += ["", "**Measured with junctions.** " + " ".join(_statement(study)), "",
          "The junctions, where chi's derivative jumps at points no uniform mesh is aligned with, bound the "
          "orders: theory's orders assume a smooth solution. " + _junction_statement(study), "",
          "No asymptotic range:", ""]
    for o in study["orders"]:
        name = _label(o["transcription"], o["degree"])
        for q in ("J", "tf"):
            if o[q + "_order_reason"]:
                L.append(f"- {name}, {q}: {o[q + '_order_reason']}")
        for j, jo in zip(ref["junctions"], o["junctions"]):
            if jo["reason"]:
                L.append(f"- {name}, {j['name']}: {jo['reason']}")
        if o["difference"]["reason"]:
            L.append(f"- {name}, successive differences: {o['difference']['reason']}")
    L += ["", "Successive orders, log(e_k / e_k+1) / log(N_k+1 / N_k):", "",
          "| transcription | d | meshes | J | tf | " + " | ".join(j["name"] for j in ref["junctions"]) + " |",
          "|---|---|---|---|---|" + "---|" * len(ref["junctions"])]
    for o in study["orders"]:
        for k, pair in enumerate(o["successive"]):
            L.append(f"| {o['transcription']} | {o['degree'] if o['degree'] is not None else '-'} | "
                     f"{pair['N'][0]}-{pair['N'][1]} | {_fmt(pair['J'], '.2f')} | {_fmt(pair['tf'], '.2f')} | "
                     + " | ".join(_fmt(jo["successive"][k], ".2f") for jo in o["junctions"]) + " |")
    L += ["", "Successive differences D_k = |J_k+1 - J_k| / J_k+1 (no reference) and their successive orders:", "",
          "| transcription | d | N_k | D_k | order to the next |", "|---|---|---|---|---|"]
    for o in study["orders"]:
        dd = o["difference"]
        for k, (n, D) in enumerate(zip(dd["N"], dd["D"])):
            p = dd["successive"][k] if k < len(dd["successive"]) else None
            L.append(f"| {o['transcription']} | {o['degree'] if o['degree'] is not None else '-'} | {n} | "
                     f"{D:.3e} | {_fmt(p, '.2f')} |")
    L += ["", f"![J error against N]({figs['J_error_vs_N']})", ""]
    if figs["junction_error_vs_N"]:
        L += [f"![junction times against N]({figs['junction_error_vs_N']})", ""]
    L += [f"Study time {study['seconds']:.1f} s; tfcheck {study['provenance']['tool_version']}, "
          f"{study['provenance']['date']}.", ""]
    atomic_write_text(out_dir / "study.md", "\n".join(L))
    return figs
