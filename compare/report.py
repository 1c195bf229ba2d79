"""The validation report: ``report.md`` with PNG figures beside it, readable without the paper.

:func:`write_report` writes one case's figures and ``report.md`` into its folder;
:func:`write_batch_report` writes ``OUT/report.md`` over cases already run (by
:mod:`compare.batch`, each into ``OUT/<case>/``): the verdicts and a summary table first, then
the closed-form checks, the minimum-time against maximum-masking comparison (Figs. 5-6) where a
terrain has both K values, the printed Eq. (25) against the exact law, and each case's section.
It renders only: it runs no engine.
"""
from pathlib import Path

import numpy as np

from ocp.io import atomic_write_text

from . import figures
from .oracles import for_case
from .referee_plot import referee_figure, referee_lines, summary_cell
from .tolerances import DEFAULT

EXPLAIN = """\
**How to read this.** Each case is solved twice: by the *indirect* engine (the paper's method:
integrate the state and heading from a chosen initial heading chi(0) with the heading-rate law,
search chi(0) until the path reaches the goal, and test each such *extremal* for conjugate
points, past which it is no longer a minimum) and by the *direct* engine (collocation of the same
cost with IPOPT, started from several guesses and from every extremal). The verdict is "agree"
when the direct engine's best solution is the cheapest extremal without a conjugate point, every
direct minimum has an indirect counterpart, and every matched pair agrees within the tolerances
below. Costs J = integral of (1-K) + K F dt (Eq. 17): time when K = 0, altitude-weighted when K
is near 1.
"""


def _fmt(v, spec=".6g"):
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    return format(v, spec)


def case_summary_row(case, result):
    exs = (result.get("indirect") or {}).get("extremals", [])
    sols = [s for s in (result.get("direct") or {}).get("solutions", []) if s.get("success")]
    gc = (result.get("comparison") or {}).get("global_candidate") or {}
    pair = next((p for p in (result.get("comparison") or {}).get("pairs", [])
                 if p.get("extremal") == gc.get("extremal") and p.get("differences")), None)
    d = (pair or {}).get("differences", {})
    return (f"| {case.name} | {case.K:g} | {len(exs)} | {sum(1 for e in exs if e.get('conjugate'))} | "
            f"{len(sols)} | {_fmt(gc.get('J'), '.10g')} | {_fmt(gc.get('direct_best_J'), '.10g')} | "
            f"{_fmt(d.get('J_rel'), '.1e')} | {_fmt(d.get('path'), '.1e')} | {summary_cell(result)} | "
            f"**{result.get('verdict') or '-'}** |")


SUMMARY_HEADER = ("| case | K | extremals | with conjugate pt | direct minima | J global candidate | "
                  "J direct best | dJ rel | path dist / L | global (referee, dJ rel) | verdict |\n"
                  "|---|---|---|---|---|---|---|---|---|---|---|")


def case_section(case, result, figs, level="##", link_prefix=""):
    """Markdown of one case: its verdict, reasons, warnings, tables and figures."""
    L = [f"{level} {case.name}", ""]
    if case.description:
        L += [case.description, ""]
    L += [f"Verdict: **{result.get('verdict') or 'single engine'}**", ""]
    for r in result.get("reasons", []):
        L.append(f"- reason: {r}")
    for w in result.get("warnings", []):
        L.append(f"- warning: {w}")
    if result.get("reasons") or result.get("warnings"):
        L.append("")
    ind = result.get("indirect")
    if ind is not None:
        L += [f"Indirect engine (heading rate `{ind.get('heading_rate')}`): "
              f"{ind.get('message', '') or 'ok'}", "",
              "| extremal | chi(0) rad | J | tf | miss | local min | conjugate point (t; x, y) |",
              "|---|---|---|---|---|---|---|"]
        for i, e in enumerate(ind.get("extremals", [])):
            c = e.get("conjugate")
            cs = f"{c['time']:.6g}; ({c['x']:.5g}, {c['y']:.5g})" if c else "none"
            L.append(f"| {i} | {e['chi0']:.10g} | {e['J']:.12g} | {e['tf']:.12g} | {e['miss']:.1e} | "
                     f"{_fmt(e.get('local_min'))} | {cs} |")
        L.append("")
    dr = result.get("direct")
    if dr is not None:
        L += [f"Direct engine: {dr.get('message', '') or 'ok'}", "",
              "| solution | J | tf | IPOPT status | iterations | reduced Hessian min eig | max abs H |",
              "|---|---|---|---|---|---|---|"]
        for j, s in enumerate(dr.get("solutions", [])):
            L.append(f"| {j} | {s['J']:.12g} | {s['tf']:.12g} | {s.get('status')} | {s.get('iterations')} | "
                     f"{_fmt(s.get('reduced_hessian_min_eig'), '.3g')} | {_fmt(s.get('hamiltonian_max_abs'), '.2e')} |")
        L.append("")
    pairs = (result.get("comparison") or {}).get("pairs", [])
    if pairs:
        L += ["| direct (origin, index) | matched extremal | dJ rel | dtf rel | path dist / L | costate rel | within tol |",
              "|---|---|---|---|---|---|---|"]
        for p in pairs:
            d = p.get("differences") or {}
            L.append(f"| {p['origin']} {p['index']} | {_fmt(p['extremal'])} | {_fmt(d.get('J_rel'), '.1e')} | "
                     f"{_fmt(d.get('tf_rel'), '.1e')} | {_fmt(d.get('path'), '.1e')} | "
                     f"{_fmt(d.get('costate_rel'), '.1e')} | {_fmt(p.get('within_tolerance'))} |")
        L.append("")
    L += referee_lines(result)
    oracle = for_case(case)
    if oracle is not None:
        L += ["Closed form: " + ", ".join(f"{k} = {v:.12g}" for k, v in oracle.items() if isinstance(v, float)), ""]
    for title, name in figs.items():
        L += [f"![{title}]({link_prefix}{name})", ""]
    return "\n".join(L)


def write_report(case, result, objects, out_dir):
    """One case's figures and ``report.md`` in ``out_dir``. Returns {title: file name}."""
    out_dir = Path(out_dir)
    figs = {"paths over terrain": figures.paths_figure(case, result, out_dir / "paths.png")}
    if result.get("indirect", {}).get("extremals"):
        figs["altitude along the best extremal"] = figures.altitude_figure([(case, result)], out_dir / "altitude.png")
        if any((e.get("checks") or {}).get("D") or e.get("D") for e in result["indirect"]["extremals"]):
            figs["conjugate-point determinant D(t)"] = figures.determinant_figure(case, result, out_dir / "determinant.png")
    if result.get("comparison"):
        figs["costates and Hamiltonian"] = figures.overlay_figure(case, result, out_dir / "overlay.png")
    if (result.get("referee") or {}).get("available") and objects.get("referee") is not None:
        figs["global referee: value function and geodesic"] = referee_figure(
            case, result, objects["referee"], out_dir / "referee.png")
    if any(any(m.get("rel_change") for m in s.get("mesh") or []) for s in (result.get("direct") or {}).get("solutions", [])):
        figs["direct mesh convergence"] = figures.mesh_figure(case, result, out_dir / "mesh.png")
    text = [f"# tfcheck: {case.name}", "", EXPLAIN, _tolerance_line(result), "", case_section(case, result, figs)]
    atomic_write_text(out_dir / "report.md", "\n".join(text) + "\n")
    return figs


def _tolerance_line(result):
    tol = result.get("tolerances") or DEFAULT.to_dict()
    return "Tolerances: " + ", ".join(f"{k} = {v:g}" for k, v in sorted(tol.items()))


def write_batch_report(runs, out, title="tfcheck report", laws=()):
    """``out/report.md`` over the cases already run (``runs``: (case, result) pairs, each case's
    own report in ``out/<case>/``): verdicts and summary, closed forms, the time-against-masking
    figure where a terrain has two K values, and for each of ``laws`` -- (case, exact result,
    printed-law indirect section, rows of :func:`compare.batch.law_comparison`) -- the section on
    the printed Eq. (25)."""
    out = Path(out)
    L = [f"# {title}", "", EXPLAIN, _tolerance_line(runs[0][1]) if runs else "", "",
         "## Verdicts", "", SUMMARY_HEADER]
    L += [case_summary_row(c, r) for c, r in runs]
    L.append("")
    # closed forms
    cf = [(c, r, for_case(c)) for c, r in runs if for_case(c) is not None]
    if cf:
        L += ["## Closed-form cases", "", "Each engine's best solution against the exact value.", "",
              "| case | exact J | indirect J | rel err | direct J | rel err | exact tf | indirect tf | direct tf |",
              "|---|---|---|---|---|---|---|---|---|"]
        for c, r, o in cf:
            exs = (r.get("indirect") or {}).get("extremals", [])
            sols = [s for s in (r.get("direct") or {}).get("solutions", []) if s.get("success")]
            ib = exs[0] if exs else None
            db = sols[0] if sols else None
            rel = lambda v: None if v is None else abs(v - o["J"]) / abs(o["J"])  # noqa: E731
            L.append(f"| {c.name} | {o['J']:.12g} | {_fmt(ib and ib['J'], '.12g')} | {_fmt(ib and rel(ib['J']), '.1e')} | "
                     f"{_fmt(db and db['J'], '.12g')} | {_fmt(db and rel(db['J']), '.1e')} | {_fmt(o.get('tf'), '.12g')} | "
                     f"{_fmt(ib and ib['tf'], '.12g')} | {_fmt(db and db['tf'], '.12g')} |")
        L.append("")
    # Figs. 5-6: same terrain, different K
    by_terrain = {}
    for c, r in runs:
        key = (repr(c.terrain.to_dict()), tuple(c.start), tuple(c.goal), repr(c.wind), repr(c.threats))
        by_terrain.setdefault(key, []).append((c, r))
    for group in by_terrain.values():
        Ks = sorted({c.K for c, _ in group})
        if len(Ks) > 1:
            name = "time-vs-masking-" + group[0][0].name + ".png"
            group = sorted(group, key=lambda cr: cr[0].K)
            figures.altitude_figure(group, out / name)
            L += [f"## Minimum time against maximum masking ({', '.join(c.name for c, _ in group)})", "",
                  "The paper's Figs. 5 and 6: the best extremal for each K over the same terrain, and the "
                  "altitude flown along it.", "", "| K | tf | mean altitude | max altitude |", "|---|---|---|---|"]
            for c, r in group:
                exs = (r.get("indirect") or {}).get("extremals", [])
                best = next((e for e in exs if e.get("local_min")), None)
                if best is not None:
                    h = c.F(np.asarray(best["path"]["x"]), np.asarray(best["path"]["y"]))
                    t = np.asarray(best["path"]["t"])
                    mean = float(np.sum(0.5 * (h[1:] + h[:-1]) * np.diff(t)) / t[-1])
                    L.append(f"| {c.K:g} | {best['tf']:.6g} | {mean:.6g} | {float(h.max()):.6g} |")
            L += ["", f"![time vs masking]({name})", ""]
    for c, r, paper, rows in laws:
        fig = figures.law_figure(c, r["indirect"], paper, out / f"laws-{c.name}.png")
        L += [f"## The printed Eq. (25) against the exact heading-rate law ({c.name})", "",
              "The same search run with chi_dot from Eq. (25) exactly as printed. The exact law is "
              "chi_dot from differentiating the costates (Eqs. 23-24) along the flow and equating with "
              "Eq. (20). Each exact extremal is paired with the nearest printed-law extremal to the same "
              "goal (one printed-law extremal can be the nearest to several). The printed law is not an "
              "extremal law: its paths violate the Euler-Lagrange equations (see the indirect engine's "
              "`euler_lagrange_max_abs` check), so its costs are those of other paths, not of minima.", "",
              f"![laws]({fig})", "",
              f"Printed law: {len(paper.get('extremals', []))} extremal(s); exact law: {len(rows)}.", "",
              "| exact extremal | J exact | J printed law | rel diff | path distance / L |", "|---|---|---|---|---|"]
        for i, e, p, d in rows:
            L.append(f"| {i} | {e['J']:.10g} | {_fmt(p and p['J'], '.10g')} | "
                     f"{_fmt(p and abs(p['J'] - e['J']) / e['J'], '.2e')} | {_fmt(d, '.2e')} |")
        L.append("")
    L += ["## Cases", ""]
    for c, r in runs:
        L += [case_section(c, r, r.get("figures", {}), level="###", link_prefix=f"{c.name}/"), ""]
    atomic_write_text(out / "report.md", "\n".join(L) + "\n")
