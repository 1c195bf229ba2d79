"""A sweep's ``summary.md`` (a table of the spec's current jobs) and ``summary.png`` (verdicts over
the goals, one panel per K)."""
import io
from pathlib import Path

import numpy as np

COLOURS = {"agree": "tab:green", "disagree": "tab:red", "timeout": "tab:orange",
           "error": "tab:gray", "crashed": "black", "done": "tab:blue", "interrupted": "tab:purple"}


def label(row):
    """What a row shows: the verdict of a finished job, else its status."""
    if row["status"] != "done":
        return row["status"]
    return row.get("verdict") or "done"


def _fmt(v):
    return "" if v is None else f"{v:.8g}"


def write_summary(rows, out_dir):
    """``rows``: the latest row of each current job. K and goal are the job's effective values
    (the case's own when the spec does not sweep them)."""
    from ocp.io import atomic_write_bytes, atomic_write_text
    labels = sorted({label(r) for r in rows})
    lines = ["# Sweep summary", "", f"{len(rows)} jobs: " + ", ".join(
        f"{sum(1 for r in rows if label(r) == lab)} {lab}" for lab in labels), "",
        "| job | case | K | goal | status | verdict | best J (indirect) | best J (direct) | s |",
        "|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: r.get("label", r["key"])):
        s = r.get("summary") or {}
        bi = min((e["J"] for e in s.get("indirect", [])), default=None)
        bd = min((e["J"] for e in s.get("direct", [])), default=None)
        goal = r.get("goal")
        lines.append(f"| [{r['key']}](jobs/{r['key']}/) | {Path(r['case']).stem} | {r.get('K', '')} | "
                     f"{goal if goal else ''} | {r['status']} | {r.get('verdict') or ''} | "
                     f"{_fmt(bi)} | {_fmt(bd)} | {r.get('seconds', '')} |")
        if r["status"] != "done":
            lines.append(f"|  |  |  |  | {r.get('message', '')} |  |  |  |  |")
    atomic_write_text(Path(out_dir) / "summary.md", "\n".join(lines) + "\n")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    Ks = sorted({r.get("K") for r in rows if r.get("K") is not None}) or [None]
    fig, axes = plt.subplots(1, len(Ks), figsize=(4.2 * len(Ks), 4), squeeze=False)
    for ax, K in zip(axes[0], Ks):
        sel = [r for r in rows if r.get("K") == K]
        for lab, col in COLOURS.items():
            pts = [r["goal"] for r in sel if label(r) == lab and r.get("goal")]
            if pts:
                P = np.array(pts)
                ax.scatter(P[:, 0], P[:, 1], c=col, label=lab, s=40, edgecolors="k", linewidths=0.4)
        ax.set_title(f"K = {K}" if K is not None else "K from case")
        ax.set_xlabel("goal x")
        ax.set_ylabel("goal y")
        ax.set_aspect("equal", adjustable="datalim")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="best")
    fig.suptitle("Sweep verdicts by goal")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(Path(out_dir) / "summary.png", buf.getvalue())
