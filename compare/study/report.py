"""``study.md`` and its figures, drawn from the JSON content of a study (so a stored study.json
can be redrawn): the rows, the successive orders, the orders fitted over each asymptotic range
beside theory (or why there is none), error against N and error against solve time (one line per
transcription, log axes), the cold starts, and the indirect integrators' side."""
from pathlib import Path

import numpy as np

from ocp.io import atomic_write_bytes, atomic_write_text

from .orders import counted

# one colour and marker per transcription, the same in every figure
STYLE = {"trapezoidal": ("tab:blue", "o"), "hermite-simpson": ("tab:orange", "s"),
         "legendre": ("tab:green", "^"), "radau": ("tab:purple", "v")}
DEGREE_SHADES = ("-", "--", ":", "-.")  # line styles per degree of one collocation family


FIGURE_DPI = 110


def _figure(width, height, **kw):
    """A matplotlib Figure and its axes, without pyplot (no global state, no display)."""
    from matplotlib.figure import Figure
    fig = Figure(figsize=(width, height))
    return fig, fig.subplots(**kw)


def _save(fig, path):
    """Write ``fig`` as a PNG atomically; returns the file name."""
    import io
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=FIGURE_DPI, bbox_inches="tight")  # legends below the axes fit
    atomic_write_bytes(path, buf.getvalue())
    return Path(path).name


def _label(t, d):
    return t if d is None else f"{t} d={d}"


def _fmt(v, spec=".3g"):
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "-"
    return format(v, spec)


def _groups(study):
    keys = list(dict.fromkeys((r["transcription"], r["degree"]) for r in study["rows"]))
    degrees = sorted({d for _, d in keys if d is not None})
    for t, d in keys:
        rows = [r for r in study["rows"] if (r["transcription"], r["degree"]) == (t, d)]
        colour, marker = STYLE.get(t, ("k", "x"))
        ls = DEGREE_SHADES[degrees.index(d) % len(DEGREE_SHADES)] if d is not None else "-"
        yield t, d, rows, colour, marker, ls


def _plot_group(ax, x, y, ok, colour, marker, ls, label):
    x, y, ok = np.asarray(x, float), np.asarray(y, float), np.asarray(ok, bool)
    good = ok & np.isfinite(y) & (y > 0)
    ax.loglog(x[good], y[good], ls=ls, marker=marker, color=colour, label=label, ms=5, lw=1.4)
    bad = ~ok & np.isfinite(y) & (y > 0)
    if bad.any():  # rows on another minimum: hollow markers, not joined
        ax.loglog(x[bad], y[bad], ls="none", marker=marker, mfc="none", mec="red", ms=8, mew=1.5)


def _floor(ax, value, text):
    """The floor line, named in the legend (a text on the line lay over the data and the point labels)."""
    ax.axhline(value, color="0.6", lw=0.8, ls=":", label=text)


def error_vs_N_figure(study, path):
    """J error and path error against N, one line per transcription (and degree), with each
    line's theory slope drawn through its finest point on the truth's minimum."""
    fig, axes = _figure(11.0, 4.6, nrows=1, ncols=2)
    fitted = {(o["transcription"], o["degree"]): o for o in study["orders"]}
    for t, d, rows, colour, marker, ls in _groups(study):
        N = [r["intervals"] for r in rows]
        ok = [counted(r) for r in rows]
        o = fitted.get((t, d), {})
        for ax, key, q in zip(axes, ("J_error", "path_geometric_error"), ("J", "path_geometric")):
            fit = "no asymptotic range" if o.get(q + "_order") is None else f"{o[q + '_order']:.2f}"
            label = f"{_label(t, d)}: {fit} (theory {o.get(q + '_theory')})"
            _plot_group(ax, N, [r[key] for r in rows], ok, colour, marker, ls, label)
    for ax, key, title in zip(axes, ("J_error", "path_geometric_error"),
                              ("J error |J - J*| / J*", "path error: distance to the truth's curve / diagonal")):
        _floor(ax, study["floors"][key], "floor: rounding or the truth's error")
        ax.set_xlabel("intervals N")
        ax.set_ylabel(title)
        ax.set_title(f"{title.split(' error')[0]} error against N (fitted: asymptotic range only)")
        ax.grid(True, which="major", alpha=0.3)
    from matplotlib.ticker import NullFormatter, ScalarFormatter
    for ax in axes:
        ax.set_xticks(sorted({n for Ns in study["options"]["intervals"].values() for n in Ns}))
        ax.xaxis.set_major_formatter(ScalarFormatter())
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2,
                  title="fitted order (theory)", title_fontsize=7)
    other = any(not counted(r) for r in study["rows"])
    fig.suptitle(f"{study['case']['name']}: direct transcriptions against the indirect truth"
                 + (" (hollow red: another minimum or not solved to tolerance, not fitted)" if other else ""),
                 fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def work_precision_figure(study, path):
    """J error against solve time: one line per transcription, beside the indirect integrators
    (Kutta-Merson at fixed steps, the adaptive integrator at several tolerances) refining the same
    extremal; and J error against shots for the indirect side."""
    fig, axes = _figure(11.0, 4.6, nrows=1, ncols=2, gridspec_kw={"width_ratios": [1.35, 1]})
    ax = axes[0]
    for t, d, rows, colour, marker, ls in _groups(study):
        ok = [counted(r) for r in rows]
        _plot_group(ax, [r["solve_time"] for r in rows], [r["J_error"] for r in rows], ok, colour, marker, ls,
                    "direct " + _label(t, d))
    ind = study["indirect"]["rows"]
    for integrator, colour, marker in (("kutta-merson", "0.25", "D"), ("adaptive", "tab:red", "P")):
        sel = [r for r in ind if r["integrator"] == integrator]
        _plot_group(ax, [r["time"] for r in sel], [r["J_error"] for r in sel], [r["success"] for r in sel],
                    colour, marker, "--", f"indirect {integrator}")
        _plot_group(axes[1], [r["rhs_evaluations"] or np.nan for r in sel], [r["J_error"] for r in sel],
                    [r["success"] for r in sel], colour, marker, "--", f"indirect {integrator}")
        for i, r in enumerate(sel):  # the setting and the shot count beside each point
            if r["success"] and np.isfinite(r["J_error"]) and r["J_error"] > 0:
                txt = (f"{r['steps']}" if integrator == "kutta-merson" else f"{r['rtol']:.0e}") + f" ({r['shots']})"
                side = (4, 2) if integrator == "kutta-merson" else ((-6, 3 - 9 * (i % 2)))  # alternate: no overlap
                axes[1].annotate(txt, (r["rhs_evaluations"], r["J_error"]), textcoords="offset points",
                                 xytext=side, fontsize=6, color=colour, ha="left" if side[0] > 0 else "right")
    for a in axes:
        _floor(a, study["floors"]["J_error"], "floor: rounding or the truth's error")
        a.grid(True, which="major", alpha=0.3)
        a.set_ylabel("J error |J - J*| / J*")
    ax.set_xlabel("solve time (s, median of repeats; NLP construction excluded)")
    ax.set_title("work-precision: J error against solve time")
    axes[1].set_xlabel("right-hand-side evaluations, all shots of Brent from the scan bracket")
    axes[1].set_title("indirect integrators: J error against work\n(labels: steps per T_ref or rtol, (shots))")
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.17), ncol=3)
    axes[1].legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.17), ncol=2)
    fig.tight_layout()
    return _save(fig, path)


_QUANTITIES = (("J", "J"), ("tf", "tf"), ("path", "path (t / tf)"), ("path_geometric", "path (sets)"),
               ("costate", "costates"))


def _range(v):
    return "-" if v is None else f"{v[0]}-{v[1]}"


def _order_cell(o, q):
    """"5.96 (16-32)" or "none" for a quantity's fitted order."""
    return "none" if o[q + "_order"] is None else f"{o[q + '_order']:.2f} ({_range(o[q + '_N_range'])})"


def _order_lines(study):
    """The orders section: the rule, the fitted orders beside theory, the reasons, the successive orders."""
    fl, rule = study["floors"], study["asymptotic_rule"]
    L = ["", "## Orders", "",
         "**The asymptotic range.** An order is fitted (least squares of -log(error) on log(N)) only over a run "
         f"of at least {rule['min_meshes']} successive meshes that IPOPT solved to its tolerance on the truth's "
         f"minimum, each error at least {rule['floor_margin']:g}x above its floor, whose successive orders are "
         f"positive and agree within {rule['order_band']:g} (largest minus smallest); of several runs the longest, "
         "then the finest. Otherwise there is no order, and the reason is given. Floors: J and tf error "
         f"{fl['J_error']:.2g}, path errors {fl['path_error']:.2g} (the solvers' rounding, or ten times the truth's "
         f"own error where that is larger), costate error {fl['costate_error_per_interval']:g} N (the multipliers' "
         "rounding is divided by h).", "",
         "Theory (h = 1/N): J and tf: trapezoidal 2, Hermite-Simpson 4, Legendre 2d, Radau 2d - 1 (J; tf: none "
         "known); path (at every node, where the collocation polynomial is order d + 1): 2, 4, d + 1, d + 1; "
         "costates: 2, 4, d + 1, none known for Radau. Sources per row in study.json (`tf_theory_source`, "
         "`costate_theory_source`): Hager, Numer. Math. 87 (2000); Bonnans & Laurent-Varin, Numer. Math. 103 "
         "(2006); Hairer, Norsett & Wanner I, Thm. II.7.10; Hairer, Lubich & Wanner, GNI Sec. II.2, VI.4.", "",
         "| transcription | d | " + " | ".join(f"{label} order (N) | theory" for _, label in _QUANTITIES)
         + " | rows excluded |", "|---|---|" + "---|---|" * len(_QUANTITIES) + "---|"]
    for o in study["orders"]:
        L.append(f"| {o['transcription']} | {o['degree'] if o['degree'] is not None else '-'} | "
                 + " | ".join(f"{_order_cell(o, q)} | {_fmt(o[q + '_theory'], 'd') if o[q + '_theory'] else 'none known'}"
                              for q, _ in _QUANTITIES) + f" | {o['rows_excluded']} |")
    reasons = [(o, q, label) for o in study["orders"] for q, label in _QUANTITIES if o[q + "_order_reason"]]
    if reasons:
        L += ["", "No asymptotic range:", ""]
        L += [f"- {o['transcription']}{'' if o['degree'] is None else ' d=' + str(o['degree'])}, {label}: "
              f"{o[q + '_order_reason']}" for o, q, label in reasons]
    L += ["", "Successive orders, log(e_k / e_k+1) / log(N_k+1 / N_k), between every pair of meshes:", "",
          "| transcription | d | meshes | " + " | ".join(label for _, label in _QUANTITIES) + " |",
          "|---|---|---|" + "---|" * len(_QUANTITIES)]
    for o in study["orders"]:
        for pair in o["successive"]:
            L.append(f"| {o['transcription']} | {o['degree'] if o['degree'] is not None else '-'} | "
                     f"{pair['N'][0]}-{pair['N'][1]} | " + " | ".join(_fmt(pair[q], '.2f') for q, _ in _QUANTITIES) + " |")
    ter = study.get("terrain") or {}
    if ter.get("spline"):
        L += ["", f"**This case's terrain is a bicubic spline** (knots {ter['knot_spacing']:.3g} apart at the "
              "closest): its third derivative jumps at every knot line and the dynamics use its gradient, so the "
              "solution is only piecewise smooth: the errors of the higher-order transcriptions rise and fall "
              "from mesh to mesh as nodes move across knot lines, and a slope through them is no convergence "
              "order. " + ter["oscillation"], "", "Remedy: " + ter["remedy"]]
    return L


def _formulation_lines(form):
    """The problem solved: its Problem line (the base problem's none), and the kink's note; []
    for a study.json written before the formulation was recorded."""
    if not form:
        return []
    L = [form["problem"] or "Problem: the paper's base problem (V = V_max, L = (1-K) + K M).", ""]
    return L + ([f"**The running cost is only C^1.** {form['kink']}", ""] if form["kink"] else [])


def _cold_lines(cold):
    """The cold-start section (compare.study.cold), [] when the study ran without it."""
    if not cold:
        return []
    ind = cold["indirect"]
    L = ["## Cold starts", "",
         f"Each transcription on its middle study mesh, solved from each of the direct engine's {len(cold['starts'])} "
         f"own starts ({', '.join(cold['starts'])}): how often it finds the global minimum (the truth's, path within "
         f"{cold['match_path']:g} of the diagonal), at what cost; *other* and *failed* are the robustness counts. "
         f"Beside it, the indirect engine's search that found the truth: {ind['scan_headings']} scan headings, "
         f"{ind['shots']} shots, {ind['extremals']} extremals in {ind['time']:.2f} s ({ind['note']}).", "",
         "| transcription | d | N | global / starts | other minimum | failed | time s (all starts) | s per start "
         "| iterations (all) | per start | best J error |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in cold["rows"]:
        L.append(f"| {r['transcription']} | {r['degree'] if r['degree'] is not None else '-'} | {r['intervals']} | "
                 f"{r['global']} / {r['starts']} | {r['other_minimum']} | {r['failed']} | {r['time']:.3f} | "
                 f"{r['time_per_start']:.4f} | {r['iterations']} | {r['iterations_per_start']:g} | "
                 f"{_fmt(r['best_J_error'])} |")
    return L + [""]


def write_markdown(study, out_dir):
    """Write the figures and ``study.md``; returns the figure names."""
    out_dir = Path(out_dir)
    figs = {"error_vs_N": error_vs_N_figure(study, out_dir / "study-error-vs-N.png"),
            "work_precision": work_precision_figure(study, out_dir / "study-work-precision.png")}
    tr = study["truth"]
    ch = tr["checks"]
    L = [f"# Study: {study['case']['name']}", "",
         "Accuracy against cost of the direct transcriptions, measured against the indirect engine's "
         "extremal (the truth), and of the indirect integrators on the same extremal.", "",
         *_formulation_lines(study.get("formulation")),
         "## The truth", "",
         f"The indirect engine's global candidate (extremal {tr['extremal']} of {tr['extremals_found']}, the "
         f"cheapest without a conjugate point): J* = {tr['J']:.15g}, tf* = {tr['tf']:.15g}, chi(0) = "
         f"{tr['chi0']:.15g} rad, refined by the adaptive integrator at rtol {tr['rtol']:g} to |miss| = "
         f"{abs(tr['miss']):.2g}. Its path and costates (Eqs. 23-24) are re-integrated "
         + (f"with {tr['truth_steps']} Kutta-Merson steps per T_ref" if tr.get("truth_steps") else
            f"by the adaptive integrator at rtol {tr['fine_path']['rtol']:g} (fixed steps lose their order "
            "across the penalty's kink)") + " and read at the direct nodes' t / tf by cubic splines.",
         "", "Its own convergence check: J changes by "
         f"{_fmt(ch['J_rel_change_at_rtol_1e-14'])} (relative) re-solved at rtol 1e-14; the fine path by "
         + (f"{_fmt(ch['path_change_at_2x_steps'])} of the diagonal at twice the steps" if "path_change_at_2x_steps"
            in ch else f"{_fmt(ch['path_change_at_rtol_1e-14'])} of the diagonal at rtol 1e-14") + " (its J differs by "
         f"{_fmt(ch['J_fine_path_rel'])})"
         + (f"; the closed form differs by {_fmt(ch['closed_form_J_rel'])}." if ch.get("closed_form_J_rel")
            is not None else "; the case has no closed form."), "",
         "## Direct transcriptions", "",
         "Each row is one solve on a fixed mesh of N intervals, from the straight line; a row whose path "
         f"ends further than {study['options']['match_path']:g} of the diagonal from the truth's (the judge's "
         "`match_path`) is solved again from the truth's path and costates (column *guess*; IPOPT's warm start: "
         "from the path alone, with zero multipliers, it can leave the truth's basin in its first iterations), "
         "and a row that still lands on another minimum is marked **other** and left out of the fits, as is a row "
         "IPOPT solved only to its *acceptable* level or not at all (column *IPOPT*). Times are medians of "
         f"{study['options']['time_repeats']} identical solves (IPOPT only; the NLP construction is the "
         "*build* column). Errors: J (signed: J - J*, over J*) and tf relative; path at equal t / tf: largest "
         "distance over the direct path's nodes to the truth's point at the same t / tf; path as sets: largest "
         "distance of a node from the truth's curve (the timing, hence tf's error, does not enter); both over "
         "the diagonal; costates: largest difference over the largest truth costate.", "",
         "| transcription | d | N | variables | J | (J - J*) / J* | tf error | path error (t / tf) | path error "
         "(sets) | costate error | max abs H | iterations | solve s | build s | IPOPT | minimum | guess |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in study["rows"]:
        L.append(f"| {r['transcription']} | {r['degree'] if r['degree'] is not None else '-'} | {r['intervals']} | "
                 f"{r['variables']} | {_fmt(r['J'], '.12g')} | {_fmt(r['J_difference'], '.3e')} | "
                 f"{_fmt(r['tf_error'])} | {_fmt(r['path_error'])} | {_fmt(r['path_geometric_error'])} | "
                 f"{_fmt(r['costate_error'])} | {_fmt(r['hamiltonian_max_abs'])} | "
                 f"{r['iterations']} | {_fmt(r['solve_time'], '.3f')} | {_fmt(r['build_time'], '.3f')} | "
                 f"{r['ipopt'] if r['ipopt'] == 'solved' else '**' + r['ipopt'] + '**'} | "
                 f"{'same' if r['same_minimum'] else '**other**'} | {r['guess']} |")
    L += _order_lines(study)
    L += ["", f"![error against N]({figs['error_vs_N']})", "",
          "## The indirect integrators", "",
          "The truth's extremal refined by Brent's method from its scan bracket "
          f"[{study['indirect']['bracket'][0]:.6g}, {study['indirect']['bracket'][1]:.6g}] rad to |miss| < 1e-10, "
          "with each integrator: Kutta-Merson at fixed steps per T_ref and the adaptive Dormand-Prince 5(4) at "
          "several relative tolerances. Shots are integrations of the path (Brent takes about the same number "
          "whatever the integrator, so the work is in the right-hand-side evaluations, summed over the shots); "
          f"times are medians of {study['options']['time_repeats']} runs.", "",
          "| integrator | steps | rtol | J | J error | chi(0) error (rad) | shots | evaluations | time s |",
          "|---|---|---|---|---|---|---|---|---|"]
    for r in study["indirect"]["rows"]:
        L.append(f"| {r['integrator']} | {r['steps'] or '-'} | {_fmt(r['rtol'], 'g') if r['rtol'] else '-'} | "
                 f"{_fmt(r['J'], '.12g')} | {_fmt(r['J_error'])} | {_fmt(r['chi0_error'])} | {r['shots']} | "
                 f"{r['rhs_evaluations'] or '-'} | {_fmt(r['time'], '.4f')} |")
    io_ = study["indirect"]["order"]
    km = ("none: " + io_["J_order_reason"]) if io_["J_order"] is None else \
        f"{io_['J_order']:.2f} over steps {_range(io_['steps_range'])}"
    L += ["", f"Kutta-Merson's order of the J error in the steps, over its asymptotic range (the rule above): {km} "
          "(theory 4, Merson's method; on a spline terrain its steps cross knot lines and the order is erratic). "
          "Successive orders: " + ", ".join(f"{p['steps'][0]}-{p['steps'][1]}: {_fmt(p['J'], '.2f')}"
                                            for p in io_["successive"]) + ".", "",
          f"![work-precision]({figs['work_precision']})", ""]
    L += _cold_lines(study.get("cold_starts"))
    L += [
          f"Study time {study['seconds']:.1f} s; tfcheck {study['provenance']['tool_version']}, "
          f"{study['provenance']['date']}.", ""]
    atomic_write_text(out_dir / "study.md", "\n".join(L))
    return figs
