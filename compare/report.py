"""The validation report: ``report.md`` with figures beside it, readable without the paper.

It renders only: it runs no engine. Everything here works from results (the JSON of
``result.json``), so a stored run is redrawn without solving (:func:`redraw`, ``tfcheck report
--from DIR``). :func:`write_report` writes one case's figures and ``report.md`` into its folder;
:func:`write_batch_report` writes ``OUT/report.md`` over cases already run (by
:mod:`compare.batch`, each into ``OUT/<case>/``), which opens with the verdict table (one line
per case, with where the engines disagree), then the closed-form checks, the minimum-time
against maximum-masking comparison (Figs. 5-6) where a terrain has both K values, the printed
Eq. (25) against the exact law, and each case's section. ``OUT/report.json`` lists the cases and
the files of the batch report (the printed-law run is kept in ``OUT/laws-<case>.json``).
"""
import json
from pathlib import Path

import numpy as np

from ocp.errors import CaseError
from ocp.io import atomic_write_json, atomic_write_text
from indirect.options import RENAMED
from ocp.provenance import FORMAT_VERSION, stamp

from compare.figures import case as figures
from compare.figures.base import nondimensional, unit, unit_name
from compare.referee.plot import REFEREE_TITLE, referee_figure, referee_lines, summary_cell
from .engines import RUN_COMPLETE, RUN_TIMED_OUT, run_status
from .tolerances import DEFAULT

TRANSCRIPTION_KEY_SINCE = 4  # the format that named the direct engine's method transcription (FORMAT_HISTORY)
RUN_STATUS_SINCE = 5  # the format whose run has success, status (an int) and message, and integrators by that name
REPORT_SCHEMA_VERSION = FORMAT_VERSION  # OUT/report.json and OUT/laws-<case>.json: the one format version

EXPLAIN = """\
**How to read this.** Each case is solved twice: by the *indirect* engine (the paper's method:
integrate the state and heading from a chosen initial heading chi(0) with the heading-rate law,
search chi(0) until the path reaches the goal, and test each such *extremal* for conjugate
points, past which it is no longer a minimum) and by the *direct* engine (collocation of the same
cost with IPOPT, started from several guesses and from every extremal, each minimum refined
until its own error estimate meets the tolerances below). Three verdicts are reported apart.
*global*: "agree" when the direct engine's best solution is the cheapest extremal without a
conjugate point (the global candidate) and the pair agrees within the tolerances; "disagree"
when both engines answered and the answers differ; "inconclusive" when an engine failed or found
nothing, or the difference is below what the direct engine's own error estimate resolves.
*minima*: "matched" when every minimum of one engine is one of the other's and every pair
agrees; "incomplete" when one side has a minimum the other has not; "unresolved" when a pair
differs by less than the direct engine's mesh can resolve; "disagree" when a pair differs
though resolved. The headline *verdict* is "disagree" when global or minima disagree (or the
referee refuted the candidate), "inconclusive" when global is, else "agree". Warnings may
change the answer (most severe first); notes explain it. Costs J = integral of (1-K) + K F dt
(Eq. 17): time when K = 0, altitude-weighted when K is near 1; a case's "Problem" line names
what its variant adds (the speed law of Eq. 16, penalties in the integrand).
"""


def _fmt(v, spec=".6g"):
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    return format(v, spec)


def _counts(result):
    exs = (result.get("indirect") or {}).get("extremals", [])
    sols = [s for s in (result.get("direct") or {}).get("solutions", []) if s.get("success")]
    return exs, sols


def _where(result, width=160):
    """Where the engines disagree or why nothing could be said (the first reason), else the
    most severe warning (they come most severe first), else the set of minima's first reason,
    in a line."""
    reasons, warnings = result.get("reasons") or [], result.get("warnings") or []
    minima = ((result.get("verdicts") or {}).get("minima") or {}).get("reasons") or []
    if reasons:
        text = reasons[0] + (f" (+{len(reasons) - 1} more)" if len(reasons) > 1 else "")
    elif warnings:
        text = f"{len(warnings)} warning(s), the first: {warnings[0]}"
    elif minima:
        text = "minima: " + minima[0]
    else:
        text = "-"
    return text if len(text) <= width else text[:width - 3] + "..."


def _verdict(result):
    if result.get("verdict"):
        return result["verdict"]
    return "timeout" if result.get("status") == RUN_TIMED_OUT else "one engine"


def _sub(result, key):
    """One of the verdicts (global, minima, referee) of a result, or "-"."""
    return ((result.get("verdicts") or {}).get(key) or {}).get("verdict") or "-"


def continuation_lines(result):
    """The penalty continuation of a bounded case (the indirect section's ``continuation``): each
    followed family's J(w) and largest violation per weight, its extrapolation to the bound, and
    the junction and costate reports of the judge's ``bounded`` comparison; [] for other cases."""
    cont = (result.get("indirect") or {}).get("continuation")
    if not cont:
        return []
    ws = cont["weights"]
    if not ws:  # not comparable, or no weight solved: the engine's message (above) says why
        return []
    L = [f"Penalty continuation of |gamma| <= {cont['flight_path_max']:g} rad: the extremals of "
         f"w max(0, |gamma| - {cont['flight_path_max']:g})^2 at w = " + ", ".join(f"{w:g}" for w in ws)
         + ", followed from weight to weight (tolerances: "
         + ", ".join(f"{k} = {v:g}" for k, v in sorted((cont.get("tolerances") or {"tol": cont["tol"]}).items()))
         + f"; the extremals above are those at w = {ws[-1]:g}).", "",
         "| family | w | J(w) | tf | chi(0) rad | max (abs(gamma) - max) rad | arcs beyond the bound (t) |",
         "|---|---|---|---|---|---|---|"]
    for f in cont["families"]:
        for m in f["members"]:
            arcs = ", ".join(f"{'+' if a['side'] > 0 else '-'}[{a['t_start']:.5g}, {a['t_end']:.5g}]" for a in m["arcs"])
            L.append(f"| {f['index']} | {m['weight']:g} | {m['J']:.12g} | {m['tf']:.10g} | {m['chi0']:.8g} | "
                     f"{m['max_violation']:.3e} | {arcs or 'none'} |")
    L.append("")
    for f in cont["families"]:
        ex = f.get("extrapolation")
        if ex is None:
            L.append(f"- family {f['index']}: born at w = {f['born']:g}"
                     + (f", lost at w = {f['lost']:g}" if f.get("lost") is not None else "") + ", not extrapolated")
        elif ex["resolved"]:
            L.append(f"- family {f['index']}: J_con = {ex['estimate']:.12g} +- {ex['error']:.2g} (Richardson in 1/w; "
                     f"observed orders " + ", ".join(f"{p:.3g}" for p in ex["orders"] if p is not None) + ")")
        else:
            L.append(f"- family {f['index']}: extrapolation unresolved: {ex['reason']}")
    for p in ((result.get("comparison") or {}).get("bounded") or {}).get("pairs", []):
        js = ", ".join(f"w = {j['weight']:g}: {_fmt(j['distance'], '.2e')}" for j in p["junctions"])
        L.append(f"- direct {p['index']} vs family {p['family']}: {p['J_line']}; junction times against the penalty "
                 f"arcs {js or 'none'}; costate gap away from the junctions "
                 f"{_fmt(p['costate_gap_away_from_junctions'], '.2e')}, multiplier gap "
                 f"{_fmt(p['multiplier_gap_away_from_junctions'], '.2e')}")
    L.append("")
    return L


def case_summary_row(result, link=None, referee=False):
    """One line of the verdict table (``referee``: with the global referee's column)."""
    c = result["case"]
    exs, sols = _counts(result)
    gc = (result.get("comparison") or {}).get("global_candidate") or {}
    pair = next((p for p in (result.get("comparison") or {}).get("pairs", [])
                 if p.get("extremal") == gc.get("extremal") and p.get("differences")), None)
    d = (pair or {}).get("differences", {})
    name = f"[{c['name']}]({link})" if link else c["name"]
    return (f"| {name} | {c['K']:g} | **{_verdict(result)}** | {_sub(result, 'global')} | {_sub(result, 'minima')} | "
            f"{len(exs)} "
            f"({sum(1 for e in exs if e.get('conjugate'))}) | {len(sols)} | {_fmt(gc.get('J'), '.10g')} | "
            f"{_fmt(gc.get('direct_best_J'), '.10g')} | {_fmt(d.get('J_rel'), '.1e')} | {_fmt(d.get('path'), '.1e')} | "
            + (f"{summary_cell(result)} | " if referee else "") + f"{_where(result)} |")


def summary_header(results):
    """The verdict table's header; the referee's column only when one of ``results`` has one."""
    cols = (["case", "K", "verdict", "global", "minima", "extremals (with conjugate pt)", "direct minima", "J global candidate",
             "J direct best", "dJ rel", "path dist / L"] + (["global (referee, dJ rel)"] if _has_referee(results) else [])
            + ["where not, or what to look at"])
    return "| " + " | ".join(cols) + " |\n" + "|---" * len(cols) + "|"


def _has_referee(results):
    return any(r.get("referee") for r in results)


def verdict_line(results):
    """"N cases: a agree, b disagree, c inconclusive" with the cases that are not "agree" named."""
    v = [_verdict(r) for r in results]
    named = lambda w: [r["case"]["name"] for r in results if r.get("verdict") == w]  # noqa: E731
    parts = [f"{v.count('agree')} agree", f"{v.count('disagree')} disagree"]
    if v.count("inconclusive"):
        parts.append(f"{v.count('inconclusive')} inconclusive")
    if v.count("timeout"):
        parts.append(f"{v.count('timeout')} stopped at the time limit")
    if v.count("one engine"):
        parts.append(f"{v.count('one engine')} run on one engine")
    bad = [f"disagree: {', '.join(named('disagree'))}"] * bool(named("disagree")) + \
        [f"inconclusive: {', '.join(named('inconclusive'))}"] * bool(named("inconclusive"))
    return f"**{len(results)} case(s): {', '.join(parts)}**" + (f" ({'; '.join(bad)})" if bad else "") + "."


def units_line(result):
    """The units a case's numbers are in, or that it is nondimensional."""
    if nondimensional(result):
        return "Units: nondimensional (the case declares no [units])."
    names = {q: unit_name(result, q) for q in ("length", "altitude", "time")}
    return ("Units: " + ", ".join(f"{q} {u or 'nondimensional'}" for q, u in names.items())
            + "; J in the time unit, costates in time per length.")


def formulation_line(case):
    """The problem solved, in words: the paper's base problem, or its variant (the speed law of
    Eq. 16, a clearance function, the penalties added to Eq. 17), from result.json's case; None
    for the base problem."""
    veh, pen = case.get("vehicle") or {}, case.get("penalties") or {}
    parts = []
    if veh.get("speed") == "energy":
        parts.append(f"constant specific energy E = {veh['energy']:g}, g = {veh['gravity']:g} "
                     "(Eq. 16: V = sqrt(2 g (E - F)))")
    if isinstance(case.get("clearance"), str):
        parts.append(f"clearance h_c = {case['clearance']}")
    if "flight_path" in pen:
        parts.append(f"{pen['flight_path']:g} gamma^2 added to the integrand of Eq. (17)")
    if "flight_path_excess" in pen:
        t = pen["flight_path_excess"]
        parts.append(f"{t['weight']:g} max(0, |gamma| - {t['max']:g})^2 added to the integrand of Eq. (17)")
    if "heading" in pen:
        t = pen["heading"]
        parts.append(f"{t['weight']:g} (chi - {t['ref']:g})^2 added to the integrand of Eq. (17)")
    con = case.get("constraints") or {}
    if "flight_path_max" in con:
        parts.append(f"the hard bound |gamma| <= {con['flight_path_max']:g}")
    if "heading" in con:
        parts.append(f"the hard bound chi in [{con['heading'][0]:g}, {con['heading'][1]:g}] rad")
    if not parts:
        return None
    return ("Problem: the paper's with " + "; ".join(parts)
            + (" (gamma the flight-path angle of Eq. 14, rad)." if pen or "flight_path_max" in con else "."))


def bounds_lines(result):
    """The direct solutions' hard bounds (ocp.direct.bounds): each arc on a bound with its
    junction times and their error bars, dJ/d(bound) from the multiplier (the sensitivity
    theorem) and the largest excess between the control points; [] without bounds."""
    sols = [(j, s) for j, s in enumerate((result.get("direct") or {}).get("solutions", [])) if s.get("bounds")]
    if not sols:
        return []
    L = ["Direct solutions on their bounds (t of each junction +- its error bar, half the gap between the control "
         "points either side; dJ/d(bound) from the bound's multiplier, the sensitivity theorem):", "",
         "| solution | bound | arcs (side: t_start .. t_end) | dJ/d(bound) | max excess between points (rad) |",
         "|---|---|---|---|---|"]
    for j, s in sols:
        b = s["bounds"]
        rows = []
        if "arcs" in b:
            rows.append(("|gamma| <= max", b["arcs"], f"{b['dJ_dbound']:.6g}",
                         _fmt(b.get("max_violation_between_points"), ".1e")))
        if "heading_arcs" in b:
            d = b["heading_dJ_dbound"]
            rows.append(("chi in [lo, hi]", b["heading_arcs"], f"lo: {d['lo']:.6g}, hi: {d['hi']:.6g}", "n/a"))
        for name, arcs, sens, excess in rows:
            text = "; ".join(f"{'+' if a['side'] > 0 else '-'}: {a['t_start']:.5g} +- {a['t_start_err']:.1g} .. "
                             f"{a['t_end']:.5g} +- {a['t_end_err']:.1g}" for a in arcs) or "none"
            L.append(f"| {j} | {name} | {text} | {sens} | {excess} |")
    return L + [""]


def case_section(result, figs, level="##", link_prefix=""):
    """Markdown of one case: its verdict, reasons, warnings, tables and figures."""
    c = result["case"]
    L = [f"{level} {c['name']}", ""]
    if c.get("description"):
        L += [c["description"], ""]
    vs = result.get("verdicts") or {}
    L += [f"Verdict: **{result.get('verdict') or 'single engine'}**"
          + (" (" + ", ".join(f"{k}: {vs[k]['verdict']}" for k in ("global", "minima", "referee") if vs.get(k)) + ")"
             if vs else ""), ""]
    L += [units_line(result), ""]
    problem = formulation_line(result["case"])
    if problem:
        L += [problem, ""]
    for r in result.get("reasons", []):
        L.append(f"- reason: {r}")
    for r in (vs.get("minima") or {}).get("reasons", []):
        if r not in result.get("reasons", []):
            L.append(f"- minima: {r}")
    for w in result.get("warnings", []):
        L.append(f"- warning: {w}")
    for n in result.get("notes", []):
        L.append(f"- note: {n}")
    if result.get("reasons") or result.get("warnings") or result.get("notes") or (vs.get("minima") or {}).get("reasons"):
        L.append("")
    uJ, ut, ul = (unit(result, q) for q in ("cost", "time", "length"))
    ind = result.get("indirect")
    if ind is not None:
        L += [f"Indirect engine (heading rate `{ind.get('heading_rate')}`): "
              f"{ind.get('message', '') or 'ok'}", "",
              f"| extremal | chi(0) rad | J{uJ} | tf{ut} | miss{ul} | local min | conjugate point (t{ut}; x, y{ul}) |",
              "|---|---|---|---|---|---|---|"]
        for i, e in enumerate(ind.get("extremals", [])):
            c = e.get("conjugate")
            cs = f"{c['time']:.6g}; ({c['x']:.5g}, {c['y']:.5g})" if c else "none"
            L.append(f"| {i} | {e['chi0']:.10g} | {e['J']:.12g} | {e['tf']:.12g} | {e['miss']:.1e} | "
                     f"{_fmt(e.get('local_min'))} | {cs} |")
        L.append("")
        L += continuation_lines(result)
    dr = result.get("direct")
    if dr is not None:
        L += [f"Direct engine: {dr.get('message', '') or 'ok'}", "",
              f"| solution | J{uJ} | tf{ut} | IPOPT status | iterations | reduced Hessian min eig | max abs H |",
              "|---|---|---|---|---|---|---|"]
        for j, s in enumerate(dr.get("solutions", [])):
            L.append(f"| {j} | {s['J']:.12g} | {s['tf']:.12g} | {s.get('status')} | {s.get('iterations')} | "
                     f"{_fmt(s.get('reduced_hessian_min_eig'), '.3g')} | {_fmt(s.get('hamiltonian_max_abs'), '.2e')} |")
        L.append("")
    L += bounds_lines(result)
    pairs = (result.get("comparison") or {}).get("pairs", [])
    if pairs:
        L += ["| direct solution | matched extremal | dJ rel | dtf rel | path dist / L | costate rel | within tol |",
              "|---|---|---|---|---|---|---|"]
        for p in pairs:
            d = p.get("differences") or {}
            L.append(f"| direct {p['index']} | {_fmt(p['extremal'])} | {_fmt(d.get('J_rel'), '.1e')} | "
                     f"{_fmt(d.get('tf_rel'), '.1e')} | {_fmt(d.get('path'), '.1e')} | "
                     f"{_fmt(d.get('costate_rel'), '.1e')} | {_fmt(p.get('within_tolerance'))} |")
        L.append("")
    L += referee_lines(result)
    oracle = result.get("closed_form")
    if oracle:
        L += ["Closed form: " + ", ".join(f"{k} = {v:.12g}" for k, v in sorted(oracle.items()) if isinstance(v, float)), ""]
    for title, names in figs.items():
        names = [names] if isinstance(names, str) else names
        L += [f"![{title}]({link_prefix}{names[0]})" + "".join(
            f" ([{n.rsplit('.', 1)[-1]}]({link_prefix}{n}))" for n in names[1:]), ""]
    return "\n".join(L)


def write_report(result, out_dir, formats=("png",), dpi=None, referee=None, kept=None, worker=None,
                 meanwhile=None):
    """One case's figures (each of ``formats``) and ``report.md`` in ``out_dir``, from its
    result alone -- and the referee's figure from ``referee`` (its grids, which result.json does
    not keep; ``kept``: {title: names} of figures kept from an earlier drawing instead). Returns
    {title: [file names]}."""
    out_dir = Path(out_dir)
    dpi = dpi or figures.DPI
    figs = (worker.draw_case(result, out_dir, formats, dpi, meanwhile) if worker is not None
            else figures.draw_case(result, out_dir, formats, dpi))
    if referee is not None and (result.get("referee") or {}).get("success"):
        figs[REFEREE_TITLE] = referee_figure(result, referee, out_dir, formats, dpi)
    figs.update(kept or {})
    text = [f"# tfcheck: {result['case']['name']}", "", verdict_line([result]), "", summary_header([result]),
            case_summary_row(result, referee=_has_referee([result])), "", EXPLAIN, _tolerance_line(result), "",
            case_section(result, figs)]
    atomic_write_text(out_dir / "report.md", "\n".join(text) + "\n")
    return figs


def _tolerance_line(result):
    """The harness's tolerances, then each engine's as its run used them."""
    tol = result.get("tolerances") or DEFAULT.to_dict()
    line = "Tolerances: " + ", ".join(f"{k} = {v:g}" for k, v in sorted(tol.items()))
    for eng in ("indirect", "direct"):
        et = (result.get(eng) or {}).get("tolerances")
        if et:
            line += f". {eng.capitalize()} engine: " + ", ".join(f"{k} = {v:g}" for k, v in sorted(et.items()))
    return line


def _laws_section(result, laws, out, formats, dpi):
    name = result["case"]["name"]
    figs = figures.save(figures.law_figure(result, laws["printed"]), out, f"laws-{name}", formats, dpi)
    ex = result["indirect"]["extremals"]
    pe = laws["printed"]["extremals"]
    L = [f"## The printed Eq. (25) against the exact heading-rate law ({name})", "",
         "The same search run with chi_dot from Eq. (25) exactly as printed. The exact law is "
         "chi_dot from differentiating the costates (Eqs. 23-24) along the flow and equating with "
         "Eq. (20). Each exact extremal is paired with the nearest printed-law extremal to the same "
         "goal (one printed-law extremal can be the nearest to several). The printed law is not an "
         "extremal law: its paths violate the Euler-Lagrange equations (see the indirect engine's "
         "`euler_lagrange_max_abs` check), so its costs are those of other paths, not of minima.", "",
         f"![laws]({figs[0]})", "",
         f"Printed law: {len(pe)} extremal(s); exact law: {len(laws['pairs'])}.", "",
         f"| exact extremal | J exact{unit(result, 'cost')} | J printed law{unit(result, 'cost')} | rel diff | "
         "path distance / L |", "|---|---|---|---|---|"]
    for i, k, d in laws["pairs"]:
        e, p = ex[i], (pe[k] if k is not None else None)
        L.append(f"| {i} | {e['J']:.10g} | {_fmt(p and p['J'], '.10g')} | "
                 f"{_fmt(p and abs(p['J'] - e['J']) / e['J'], '.2e')} | {_fmt(d, '.2e')} |")
    return L + [""], figs


def _masking_sections(results, out, formats, dpi):
    """Figs. 5-6 for every terrain run at several K: the best extremal of each, and its altitude."""
    by_terrain = {}
    for r in results:
        c = r["case"]
        key = json.dumps([c["terrain"], c["start"], c["goal"], c["wind"], c["threats"]], sort_keys=True)
        by_terrain.setdefault(key, []).append(r)
    L, files = [], []
    for group in by_terrain.values():
        if len({r["case"]["K"] for r in group}) < 2:
            continue
        stem = "time-vs-masking-" + group[0]["case"]["name"]  # named after the first case run
        group = sorted(group, key=lambda r: r["case"]["K"])
        names = figures.save(figures.altitude_figure(group), out, stem, formats, dpi)
        files += names
        L += [f"## Minimum time against maximum masking ({', '.join(r['case']['name'] for r in group)})", "",
              "The paper's Figs. 5 and 6: the best extremal for each K over the same terrain, and the "
              "altitude flown along it.", "",
              f"| K | tf{unit(group[0], 'time')} | mean altitude{unit(group[0], 'altitude')} | "
              f"max altitude{unit(group[0], 'altitude')} |", "|---|---|---|---|"]
        for r in group:
            exs = (r.get("indirect") or {}).get("extremals", [])
            i = next((k for k, e in enumerate(exs) if e.get("local_min")), None)
            if i is not None:
                h = np.asarray(r["figure_data"]["altitude"][i], float)
                t = np.asarray(exs[i]["path"]["t"], float)
                mean = float(np.sum(0.5 * (h[1:] + h[:-1]) * np.diff(t)) / t[-1])
                L.append(f"| {r['case']['K']:g} | {exs[i]['tf']:.6g} | {mean:.6g} | {float(h.max()):.6g} |")
        L += ["", f"![time vs masking]({names[0]})", ""]
    return L, files


def _closed_form_section(results):
    cf = [r for r in results if r.get("closed_form")]
    if not cf:
        return []
    L = ["## Closed-form cases", "", "Each engine's best solution against the exact value.", "",
         "| case | exact J | indirect J | rel err | direct J | rel err | exact tf | indirect tf | direct tf |",
         "|---|---|---|---|---|---|---|---|---|"]
    for r in cf:
        o = r["closed_form"]
        exs, sols = _counts(r)
        ib = exs[0] if exs else None
        db = sols[0] if sols else None
        rel = lambda v: None if v is None else abs(v - o["J"]) / abs(o["J"])  # noqa: E731
        L.append(f"| {r['case']['name']} | {o['J']:.12g} | {_fmt(ib and ib['J'], '.12g')} | {_fmt(ib and rel(ib['J']), '.1e')} | "
                 f"{_fmt(db and db['J'], '.12g')} | {_fmt(db and rel(db['J']), '.1e')} | {_fmt(o.get('tf'), '.12g')} | "
                 f"{_fmt(ib and ib['tf'], '.12g')} | {_fmt(db and db['tf'], '.12g')} |")
    return L + [""]


def write_batch_report(results, out, title, laws=(), formats=("png",), dpi=None, notes=()):
    """``out/report.md`` over the results of ``out/<case>/`` (and its figures, and
    ``out/report.json``): the verdict table first. ``laws``: records of
    :func:`compare.batch.law_comparison`; ``notes``: lines put before the verdict table.
    Files of an earlier summary there that this one does not rewrite are removed."""
    out = Path(out)
    dpi = dpi or figures.DPI
    old = _read_manifest(out)
    L = [f"# {title}", "", verdict_line(results), "", *notes, summary_header(results)]
    L += [case_summary_row(r, link=f"{r['case']['name']}/report.md", referee=_has_referee(results)) for r in results]
    L += ["", EXPLAIN, _tolerance_line(results[0]) if results else "", ""]
    L += _closed_form_section(results)
    more, files = _masking_sections(results, out, formats, dpi)
    L += more
    by_name = {r["case"]["name"]: r for r in results}
    for rec in laws:
        more, names = _laws_section(by_name[rec["case"]], rec, out, formats, dpi)
        L += more
        files += names
        atomic_write_json(out / f"laws-{rec['case']}.json", rec, compact=True)
        files.append(f"laws-{rec['case']}.json")
    L += ["## Cases", ""]
    for r in results:
        L += [case_section(r, r.get("figures", {}), level="###", link_prefix=f"{r['case']['name']}/"), ""]
    atomic_write_text(out / "report.md", "\n".join(L) + "\n")
    files += ["report.md", "report.json"]
    atomic_write_json(out / "report.json", stamp({"title": title, "cases": [r["case"]["name"] for r in results],
                                                  "files": files}))
    for n in sorted(set(old.get("files", [])) - set(files)):
        if "/" not in n:
            (out / n).unlink(missing_ok=True)


def _read_manifest(out):
    try:
        data = json.loads((Path(out) / "report.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def worst_exit(results):
    """The exit code of a batch: a disagreement's (3) over an inconclusive run's (5) over 0."""
    from compare.judging.verdicts import exit_code
    codes = {exit_code(r) for r in results}
    return 3 if 3 in codes else max(codes, default=0)


def redraw(from_dir, formats=("png",), dpi=None):
    """Redraw the figures and report(s) of stored results, solving nothing: ``from_dir`` holds
    one run (``result.json``) or a report (``report.json`` and ``<case>/result.json``). Results
    without figure data (schema 1) are bad input. Returns the worst exit code."""
    from .outdir import previous_files, remove_stale
    d = Path(from_dir)
    if (d / "result.json").is_file():
        dirs, manifest = [d], None
    elif (d / "report.json").is_file():
        manifest = _read_manifest(d)
        dirs = [d / n for n in manifest.get("cases", [])]
    else:
        raise CaseError("--from", f"{str(d)!r} holds neither a result.json nor a report (report.json)")
    results = [_load_result(sub / "result.json") for sub in dirs]  # every file read before any is written
    laws = [_load_json(d / n, "--from") for n in (manifest or {}).get("files", [])
            if n.startswith("laws-") and n.endswith(".json")]
    for sub, result in zip(dirs, results):
        before = previous_files(sub, result["case"]["name"])
        # the referee's figure is drawn from its grids, which result.json does not hold: kept as drawn
        kept = {t: n for t, n in (result.get("figures") or {}).items()
                if t == REFEREE_TITLE and all((sub / x).exists() for x in ([n] if isinstance(n, str) else n))}
        result["figures"] = write_report(result, sub, formats, dpi, kept=kept)
        atomic_write_json(sub / "result.json", result, compact=True)
        remove_stale(sub, before, result)
    if manifest is not None:
        write_batch_report(results, d, manifest.get("title", "tfcheck report"), laws, formats, dpi)
    return worst_exit(results)


def _load_json(p, field):
    try:
        return json.loads(Path(p).read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise CaseError(field, f"cannot read {str(p)!r}: {err}") from None


def _load_result(p):
    r = _load_json(p, "--from")
    if not isinstance(r, dict) or "case" not in r:
        raise CaseError("--from", f"{str(p)!r} is not a tfcheck result")
    if "figure_data" not in r:
        raise CaseError("--from", f"{str(p)!r} has schema_version {r.get('schema_version')} without figure data "
                                  "(written before schema 2): run the case again")
    version = r.get("schema_version")
    if isinstance(version, int) and version > FORMAT_VERSION:
        raise CaseError("--from", f"{str(p)!r} has schema_version {version}, newer than this tfcheck reads "
                                  f"({FORMAT_VERSION}): redraw it with the tfcheck that wrote it")
    return upgrade_result(r)


def upgrade_result(r):
    """A stored result of schema 2, 3 or 4 in the keys of :data:`~ocp.provenance.FORMAT_VERSION`
    (:data:`ocp.provenance.FORMAT_HISTORY`: 4 named the direct engine's method transcription, 5 gave
    the run its success, status and message and named the indirect engine's integrators
    :data:`indirect.options.RENAMED`); the numbers are untouched. Every reader of a stored
    ``result.json`` goes through it."""
    version = r.get("schema_version", FORMAT_VERSION)
    if version < TRANSCRIPTION_KEY_SINCE:
        direct = r.get("direct") or {}
        for section in [direct.get("options") or {}, *(direct.get("solutions") or []),
                        ((r.get("comparison") or {}).get("flags") or {}).get("under_resolved") or {}]:
            if isinstance(section, dict) and "collocation" in section:
                section["transcription"] = section.pop("collocation")
    if version < RUN_STATUS_SINCE:
        if isinstance(r.get("status"), str):
            timed_out = r["status"] == "timeout"
            detail = next(iter(r.get("reasons") or []), "") if timed_out else ""
            r.update(run_status(RUN_TIMED_OUT if timed_out else RUN_COMPLETE, detail))
        ind = r.get("indirect") or {}
        for section in [ind, ind.get("options") or {}, *(ind.get("brackets") or []),
                        *((e.get("checks") or {}).get("bisection") or {} for e in ind.get("extremals") or [])]:
            for old, new in RENAMED.items():
                if isinstance(section, dict) and old in section:
                    section[new] = section.pop(old)
    r["schema_version"] = FORMAT_VERSION
    return r
