"""A sweep's ``summary.md`` (a table of the spec's current jobs, the method axes as columns),
``summary.csv`` (the same rows, one per job) and ``summary.png`` (verdicts over the goals, one
panel per K)."""
import io
import re
from pathlib import Path


from .jobs import METHOD_AXES

SUMMARY_DPI = 110  # summary.png's resolution


def label(row):
    """What a row shows: the verdict of a finished job, else its status."""
    if row["status"] != "done":
        return row["status"]
    return row.get("verdict") or "done"


def _cell(text, width=200):
    """Free text in one Markdown table cell: no pipes, no newlines, at most ``width`` characters."""
    if not text:
        return ""
    t = " ".join(str(text).split()).replace("|", "/")
    return t if len(t) <= width else t[:width - 3] + "..."


def verdict_of(row):
    """(verdict, first reason) of a row, as the figure shows it: a finished job's verdict and the
    first of its reasons (None without), else the job's status and its message."""
    if row["status"] != "done":
        return row["status"], row.get("message")
    return row.get("verdict") or "done", row.get("reason")


def reason_kind(text):
    """What kind of reason a line gives, for the map's key: the line without the solutions it
    names and its numbers ("direct 3, 4: IPOPT stopped at its acceptable level (...)" and
    "direct 3: IPOPT ..." are one kind; "direct 4 vs extremal 11: path = 1.4e-06 > 1e-06, the
    direct engine's own estimate ..." is "path beyond tolerance, unresolved"). The full lines
    are in summary.md."""
    if not text:
        return text
    t = re.sub(r"^(the global minimum, )?(direct \d+(, \d+)*( vs extremal \d+)?|extremal \d+)( is unresolved)?,? ?:? ?",
               "", str(text))
    m = re.match(r"(\w+) = \S+ > ", t)
    if m:
        return f"{m.group(1)} beyond tolerance" + (", unresolved" if "own estimate" in t or "unresolved" in text else "")
    t = re.split(r"[(:;]|, ", t)[0].strip()
    return re.sub(r"[-+]?\d+(\.\d+)?(e[-+]?\d+)?", "#", t) or str(text)


def _points(rows):
    """The figure's points (:func:`compare.figures.sweep.sweep_figure`), one per row, each
    reason by its kind (:func:`reason_kind`)."""
    out = []
    for r in rows:
        verdict, reason = verdict_of(r)
        reason = reason_kind(reason)
        best = min((e for e in (r.get("summary") or {}).get("indirect", [])), key=lambda e: e["J"], default=None)
        out.append({"case": r["case"], "K": r.get("K"), "goal": r.get("goal"), "verdict": verdict, "reason": reason,
                    "J": best and best["J"], "tf": best and best.get("tf")})
    return out


def _fmt(v):
    return "" if v is None else f"{v:.8g}"


def _best_J(row, engine):
    return min((e["J"] for e in (row.get("summary") or {}).get(engine, [])), default=None)


def _axes(rows):
    return [a for a in METHOD_AXES if any(a in (r.get("method") or {}) for r in rows)]


def summary_csv(rows):
    """One CSV row per job (the columns below, empty where a value does not apply),
    sorted by label; floats as Python's shortest repr (they read back exactly)."""
    import csv
    columns = ("key", "label", "case", "K", "goal_x", "goal_y", *METHOD_AXES, "status", "verdict", "global",
               "minima", "best_J_indirect", "best_J_direct", "extremals", "direct_minima", "seconds", "reason",
               "message")
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in sorted(rows, key=lambda r: r.get("label", r["key"])):
        m, s, g = r.get("method") or {}, r.get("summary") or {}, r.get("goal") or [None, None]
        vals = {"key": r["key"], "label": r.get("label"), "case": Path(r["case"]).stem, "K": r.get("K"),
                "goal_x": g[0], "goal_y": g[1], **{a: m.get(a) for a in METHOD_AXES}, "status": r["status"],
                "verdict": r.get("verdict"), "global": (r.get("verdicts") or {}).get("global"),
                "minima": (r.get("verdicts") or {}).get("minima"), "reason": r.get("reason"),
                "best_J_indirect": _best_J(r, "indirect"),
                "best_J_direct": _best_J(r, "direct"),
                "extremals": len(s["indirect"]) if "indirect" in s else None,
                "direct_minima": len(s["direct"]) if "direct" in s else None,
                "seconds": r.get("seconds"), "message": r.get("message")}
        w.writerow(["" if vals[c] is None else (repr(float(vals[c])) if isinstance(vals[c], float) else vals[c])
                    for c in columns])
    return buf.getvalue()


def write_summary(rows, out_dir):
    """``rows``: the latest row of each current job. K and goal are the job's effective values
    (the case's own when the spec does not sweep them)."""
    from ocp.io import atomic_write_text
    labels = sorted({label(r) for r in rows})
    axes = _axes(rows)
    lines = ["# Sweep summary", "", f"{len(rows)} jobs: " + ", ".join(
        f"{sum(1 for r in rows if label(r) == lab)} {lab}" for lab in labels), "",
        "| job | case | K | goal | " + "".join(f"{a} | " for a in axes)
        + "status | verdict | global | minima | best J (indirect) | best J (direct) | s | first reason |",
        "|---|---|---|---|" + "---|" * len(axes) + "---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: r.get("label", r["key"])):
        goal, m, vs = r.get("goal"), r.get("method") or {}, r.get("verdicts") or {}
        why = r.get("reason") if r["status"] == "done" else r.get("message")
        lines.append(f"| [{r.get('label', r['key'])}](jobs/{r['key']}/) | {Path(r['case']).stem} | {r.get('K', '')} | "
                     f"{goal if goal else ''} | " + "".join(f"{m.get(a, '')} | " for a in axes)
                     + f"{r['status']} | {r.get('verdict') or ''} | {vs.get('global') or ''} | {vs.get('minima') or ''} | "
                     f"{_fmt(_best_J(r, 'indirect'))} | {_fmt(_best_J(r, 'direct'))} | {r.get('seconds', '')} | "
                     f"{_cell(why)} |")
    atomic_write_text(Path(out_dir) / "summary.md", "\n".join(lines) + "\n")
    atomic_write_text(Path(out_dir) / "summary.csv", summary_csv(rows))
    from compare.figures.base import save
    from compare.figures.sweep import sweep_figure
    save(sweep_figure(_points(rows)), out_dir, "summary", ("png",), SUMMARY_DPI)
