"""``study.md`` and its figures, drawn from the JSON content of a study (so a stored study.json
can be redrawn): the rows, the fitted orders beside theory, error against N and error against
solve time (one line per transcription, log axes), and the indirect integrators' side."""
from pathlib import Path

import numpy as np

from ocp.io import atomic_write_bytes, atomic_write_text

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
        ok = [r["success"] and r["same_minimum"] for r in rows]
        o = fitted.get((t, d), {})
        for ax, key, q in zip(axes, ("J_error", "path_error"), ("J", "path")):
            label = f"{_label(t, d)}: {_fmt(o.get(q + '_order'), '.2f')} (theory {o.get(q + '_theory')})"
            _plot_group(ax, N, [r[key] for r in rows], ok, colour, marker, ls, label)
    for ax, key, title in zip(axes, ("J_error", "path_error"),
                              ("J error |J - J*| / J*", "path error max |r - r*| / diagonal")):
        _floor(ax, study["floors"][key], "floor: rounding or the truth's error")
        ax.set_xlabel("intervals N")
        ax.set_ylabel(title)
        ax.set_title(f"{title.split(' error')[0]} error against N")
        ax.grid(True, which="major", alpha=0.3)
    from matplotlib.ticker import NullFormatter, ScalarFormatter
    for ax in axes:
        ax.set_xticks(study["options"]["intervals"])
        ax.xaxis.set_major_formatter(ScalarFormatter())
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2,
                  title="fitted order (theory)", title_fontsize=7)
    other = any(not (r["success"] and r["same_minimum"]) for r in study["rows"])
    fig.suptitle(f"{study['case']['name']}: direct transcriptions against the indirect truth"
                 + (" (hollow red: another minimum, not fitted)" if other else ""), fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def work_precision_figure(study, path):
    """J error against solve time: one line per transcription, beside the indirect integrators
    (Kutta-Merson at fixed steps, the adaptive scheme at several tolerances) refining the same
    extremal; and J error against shots for the indirect side."""
    fig, axes = _figure(11.0, 4.6, nrows=1, ncols=2, gridspec_kw={"width_ratios": [1.35, 1]})
    ax = axes[0]
    for t, d, rows, colour, marker, ls in _groups(study):
        ok = [r["success"] and r["same_minimum"] for r in rows]
        _plot_group(ax, [r["solve_time"] for r in rows], [r["J_error"] for r in rows], ok, colour, marker, ls,
                    "direct " + _label(t, d))
    ind = study["indirect"]["rows"]
    for scheme, colour, marker in (("kutta-merson", "0.25", "D"), ("adaptive", "tab:red", "P")):
        sel = [r for r in ind if r["scheme"] == scheme]
        _plot_group(ax, [r["time"] for r in sel], [r["J_error"] for r in sel], [r["success"] for r in sel],
                    colour, marker, "--", f"indirect {scheme}")
        _plot_group(axes[1], [r["rhs_evaluations"] or np.nan for r in sel], [r["J_error"] for r in sel],
                    [r["success"] for r in sel], colour, marker, "--", f"indirect {scheme}")
        for i, r in enumerate(sel):  # the setting and the shot count beside each point
            if r["success"] and np.isfinite(r["J_error"]) and r["J_error"] > 0:
                txt = (f"{r['steps']}" if scheme == "kutta-merson" else f"{r['rtol']:.0e}") + f" ({r['shots']})"
                side = (4, 2) if scheme == "kutta-merson" else ((-6, 3 - 9 * (i % 2)))  # alternate: no overlap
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
         "## The truth", "",
         f"The indirect engine's global candidate (extremal {tr['extremal']} of {tr['extremals_found']}, the "
         f"cheapest without a conjugate point): J* = {tr['J']:.15g}, tf* = {tr['tf']:.15g}, chi(0) = "
         f"{tr['chi0']:.15g} rad, refined by the adaptive scheme at rtol {tr['rtol']:g} to |miss| = "
         f"{abs(tr['miss']):.2g}. Its path and costates (Eqs. 23-24) are re-integrated with "
         f"{tr['truth_steps']} Kutta-Merson steps per T_ref and read at the direct nodes' t / tf by cubic splines.",
         "", "Its own convergence check: J changes by "
         f"{_fmt(ch['J_rel_change_at_rtol_1e-14'])} (relative) re-solved at rtol 1e-14; the fine path by "
         f"{_fmt(ch['path_change_at_2x_steps'])} of the diagonal at twice the steps (its J differs by "
         f"{_fmt(ch['J_fine_path_rel'])})"
         + (f"; the closed form differs by {_fmt(ch['closed_form_J_rel'])}." if ch.get("closed_form_J_rel")
            is not None else "; the case has no closed form."), "",
         "## Direct transcriptions", "",
         "Each row is one solve on a fixed mesh of N intervals, from the straight line; a row whose path "
         f"ends further than {study['options']['match_path']:g} of the diagonal from the truth's (the judge's "
         "`match_path`) is solved again from the truth's path (column *guess*), and a row that still lands on "
         "another minimum is marked **other** and left out of the fits. Times are medians of "
         f"{study['options']['time_repeats']} identical solves (IPOPT only; the NLP construction is the "
         "*build* column). Errors: J and tf relative; path: largest distance over the direct path's nodes to "
         "the truth's point at the same t / tf, over the diagonal; costates: largest difference over the "
         "largest truth costate.", "",
         "| transcription | d | N | variables | J | J error | tf error | path error | costate error | max abs H "
         "| iterations | solve s | build s | status | minimum | guess |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in study["rows"]:
        L.append(f"| {r['transcription']} | {r['degree'] if r['degree'] is not None else '-'} | {r['intervals']} | "
                 f"{r['variables']} | {_fmt(r['J'], '.12g')} | {_fmt(r['J_error'])} | {_fmt(r['tf_error'])} | "
                 f"{_fmt(r['path_error'])} | {_fmt(r['costate_error'])} | {_fmt(r['hamiltonian_max_abs'])} | "
                 f"{r['iterations']} | {_fmt(r['solve_time'], '.3f')} | {_fmt(r['build_time'], '.3f')} | "
                 f"{r['status']} | {'same' if r['same_minimum'] else '**other**'} | {r['guess']} |")
    fl = study["floors"]
    L += ["", "## Orders", "",
          "Least-squares slopes of -log(error) against log(N) over the rows on the truth's minimum whose "
          f"error is above its floor (J error {fl['J_error']:.2g}, path error {fl['path_error']:.2g}: the "
          "solvers' rounding, or ten times the truth's own error where that is larger; costate error "
          f"{fl['costate_error_per_interval']:g} N: the multipliers' rounding is divided by h). "
          "Theory (h = 1/N): trapezoidal 2 and 2; Hermite-Simpson 4 and 4; Legendre degree d: J 2d, path d + 1; "
          "Radau: J 2d - 1, path d + 1 (the path error is taken at every node, where the collocation "
          "polynomial between mesh points is order d + 1).", "",
          "| transcription | d | J order | theory | N range | path order | theory | N range | costate order "
          "| N range | rows excluded |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for o in study["orders"]:
        rng = lambda v: "-" if v is None else f"{v[0]}-{v[1]}"  # noqa: E731
        L.append(f"| {o['transcription']} | {o['degree'] if o['degree'] is not None else '-'} | "
                 f"{_fmt(o['J_order'], '.2f')} | {o['J_theory']} | {rng(o['J_N_range'])} | "
                 f"{_fmt(o['path_order'], '.2f')} | {o['path_theory']} | {rng(o['path_N_range'])} | "
                 f"{_fmt(o['costate_order'], '.2f')} | {rng(o['costate_N_range'])} | {o['rows_excluded']} |")
    if any(o[k] is None for o in study["orders"] for k in ("J_order", "path_order")):
        L += ["", "A '-' order: fewer than two rows above the floor (the transcription is at its floor on "
              "nearly every mesh of this study)."]
    ter = study.get("terrain") or {}
    if ter.get("spline"):
        L += ["", f"**This case's terrain is a bicubic spline** (knots {ter['knot_spacing']:.3g} apart at the "
              "closest): its third derivative jumps at every knot line and the dynamics use its gradient, so "
              "the solution is only piecewise smooth and the orders above 2 that the transcriptions have on "
              "smooth problems hold only within a knot cell. The fitted orders here measure the terrain's "
              "smoothness as much as the transcriptions; the same case with `terrain.exact = true` (the "
              "closed-form surface) shows theory's orders (README, Studies)."]
    L += ["", f"![error against N]({figs['error_vs_N']})", "",
          "## The indirect integrators", "",
          "The truth's extremal refined by Brent's method from its scan bracket "
          f"[{study['indirect']['bracket'][0]:.6g}, {study['indirect']['bracket'][1]:.6g}] rad to |miss| < 1e-10, "
          "with each integrator: Kutta-Merson at fixed steps per T_ref and the adaptive Dormand-Prince 5(4) at "
          "several relative tolerances. Shots are integrations of the path (Brent takes about the same number "
          "whatever the integrator, so the work is in the right-hand-side evaluations, summed over the shots); "
          f"times are medians of {study['options']['time_repeats']} runs.", "",
          "| scheme | steps | rtol | J | J error | chi(0) error (rad) | shots | evaluations | time s |",
          "|---|---|---|---|---|---|---|---|---|"]
    for r in study["indirect"]["rows"]:
        L.append(f"| {r['scheme']} | {r['steps'] or '-'} | {_fmt(r['rtol'], 'g') if r['rtol'] else '-'} | "
                 f"{_fmt(r['J'], '.12g')} | {_fmt(r['J_error'])} | {_fmt(r['chi0_error'])} | {r['shots']} | "
                 f"{r['rhs_evaluations'] or '-'} | {_fmt(r['time'], '.4f')} |")
    io_ = study["indirect"]["order"]
    L += ["", f"Kutta-Merson's fitted order of the J error in the steps: {_fmt(io_['J_order'], '.2f')} "
          f"(theory 4, Merson's method; steps {io_['steps_range'][0] if io_['steps_range'] else '-'}-"
          f"{io_['steps_range'][1] if io_['steps_range'] else '-'}; on a spline terrain the order is erratic, "
          "the third derivative jumping at every knot line).", "",
          f"![work-precision]({figs['work_precision']})", "",
          f"Study time {study['seconds']:.1f} s; tfcheck {study['provenance']['tool_version']}, "
          f"{study['provenance']['date']}.", ""]
    atomic_write_text(out_dir / "study.md", "\n".join(L))
    return figs
