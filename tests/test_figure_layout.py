"""No text on text: every figure tfcheck draws (a case's set, the referee's, the law comparison,
the masking figure, the sweep's maps and K plot) drawn on Agg, every visible text's window extent
measured, and the figure fails when two texts overlap or a text inside an axes covers a data
point of a line there (a label hiding data). Representative synthetic results in the default
tier; the shipped cases' own runs in the slow tier."""
import json
from pathlib import Path

import numpy as np
import pytest

from compare.figures import case as plotting
from test_figures import fake_result, with_wind

TOUCH_PX = 0.5  # texts may touch (their boxes include the line spacing): overlap beyond this fails
LAYOUT_DPI = 100


def _texts(fig):
    """The visible, non-empty texts of ``fig`` as drawn: tick labels only of ticks in view."""
    from matplotlib.text import Text
    ticks = set()
    out = []
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                ticks.update((tick.label1, tick.label2))
                loc = tick.get_loc()
                if loc is not None and lo - 1e-9 * abs(hi - lo) <= loc <= hi + 1e-9 * abs(hi - lo):
                    out += [t for t in (tick.label1, tick.label2) if t.get_visible() and t.get_text()]
    for t in fig.findobj(Text):
        if t not in ticks and t.get_visible() and t.get_text().strip():
            out.append(t)
    return out


def layout_problems(fig):
    """What is wrong with ``fig``'s text: pairs of overlapping texts, and texts in an axes over
    a line's data points there. Empty: nothing."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    fig.set_dpi(LAYOUT_DPI)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    rend = canvas.get_renderer()
    texts = _texts(fig)
    boxes = [t.get_window_extent(rend).expanded(1.0, 1.0) for t in texts]
    bad = []
    for i in range(len(texts)):
        for j in range(i):
            a, b = boxes[i], boxes[j]
            w = min(a.x1, b.x1) - max(a.x0, b.x0)
            h = min(a.y1, b.y1) - max(a.y0, b.y0)
            if w > TOUCH_PX and h > TOUCH_PX:
                bad.append(f"{texts[i].get_text()!r} overlaps {texts[j].get_text()!r}")
    for ax in fig.axes:
        inside = [(t, b) for t, b in zip(texts, boxes) if t in ax.texts]
        for line in ax.get_lines():
            if not line.get_visible() or len(line.get_xdata()) < 2:
                continue
            xy = line.get_transform().transform(np.column_stack((line.get_xdata(), line.get_ydata())))
            xy = xy[np.all(np.isfinite(xy), axis=1)]
            if line.get_linestyle() not in ("None", "", " ") and len(xy) > 1:  # a drawn line: every 2 px along it
                steps = np.maximum(1, np.ceil(np.hypot(*np.diff(xy, axis=0).T) / 2.0)).astype(int)
                xy = np.concatenate([np.linspace(p, q, n, endpoint=False) for p, q, n in zip(xy[:-1], xy[1:], steps)]
                                    + [xy[-1:]])
            box = ax.bbox
            xy = xy[(xy[:, 0] >= box.x0) & (xy[:, 0] <= box.x1) & (xy[:, 1] >= box.y0) & (xy[:, 1] <= box.y1)]
            for t, b in inside:
                hit = (xy[:, 0] > b.x0) & (xy[:, 0] < b.x1) & (xy[:, 1] > b.y0) & (xy[:, 1] < b.y1)
                if hit.any():
                    bad.append(f"{t.get_text()!r} hides {int(hit.sum())} point(s) of a line")
    return bad


def _representative():
    """Results that exercise every layout: threats, many extremals (two D(t) figures), wind,
    coinciding paths, the referee's geodesic, a case in km, s."""
    r1 = fake_result()
    r2 = with_wind(fake_result(name="windy", n_ext=13, conj=(1, 5, 12), threats=False))
    r3 = fake_result(name="coinciding", n_ext=4, conj=(1, 2, 3))
    for e in r3["indirect"]["extremals"][1:]:
        e["path"] = dict(r3["indirect"]["extremals"][1]["path"])
    r3["referee"] = {"success": True, "status": 0, "J": 1.0, "error_bar": 1e-4, "global": "confirmed",
                     "path": {"x": [0.1, 0.5, 0.9], "y": [0.5, 0.3, 0.45]}}
    r3["case"]["units"] = {"length": "km", "altitude": "km", "time": "s"}
    return [r1, r2, r3]


def _all_figures(result):
    for title, stem, draw in plotting.case_figures(result):
        yield f"{result['case']['name']}/{stem}", draw()


@pytest.mark.parametrize("k", range(3))
def test_no_text_on_text_in_a_cases_figures(k):
    r = _representative()[k]
    problems = {name: layout_problems(fig) for name, fig in _all_figures(r)}
    assert not {n: p for n, p in problems.items() if p}


def test_no_text_on_text_in_the_referee_law_masking_and_sweep_figures():
    from types import SimpleNamespace
    from compare.figures.sweep import sweep_figure
    from compare.referee.plot import referee_figure
    r = _representative()[2]
    xs = np.linspace(0.0, 1.0, 31)
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    referee = SimpleNamespace(fine=SimpleNamespace(xs=xs, ys=xs, dims=(31, 31)), values=np.hypot(X - 0.1, Y - 0.5))
    import compare.referee.plot as rp
    figs = {}
    real_save = rp.save
    rp.save = lambda fig, *a, **k: figs.setdefault("referee", fig)
    try:
        referee_figure(r, referee, None)
    finally:
        rp.save = real_save
    figs["laws"] = plotting.law_figure(r, r["indirect"])
    other = fake_result(name="K=0.5")
    other["case"]["K"] = 0.5
    figs["masking"] = plotting.altitude_figure([r, other])
    reasons = ["direct minimum 1 (J = 1.2) has no indirect counterpart", "the engines' best J differ by 3e-3"]
    goals = [[0.9, 0.45], [0.9, 0.2], [0.7, 0.8], [0.5, 0.1]]
    points = [{"case": "two-hills-wind", "K": 0.99, "goal": g, "verdict": v, "reason": why, "J": 1.0, "tf": 1.0}
              for g, v, why in zip(goals, ("agree", "disagree", "inconclusive", "timeout"),
                                   (None, reasons[0], reasons[1], "exceeded the time limit of 60 s"))]
    figs["sweep map"] = sweep_figure(points)
    figs["sweep K"] = sweep_figure([{**p, "goal": [0.9, 0.45], "K": K, "J": 1 + K, "tf": 1 - 0.1 * K}
                                    for p, K in zip(points, (0.0, 0.5, 0.9, 0.99))])
    problems = {name: layout_problems(fig) for name, fig in figs.items()}
    assert not {n: p for n, p in problems.items() if p}


def test_the_layout_check_finds_overlaps_and_hidden_data():
    """The check itself: two texts placed on each other, and a label over a curve, are found."""
    from compare.figures.base import Sheet
    sheet = Sheet(3.0, 2.0)
    ax = sheet.add(0.5, 0.4, 2.2, 1.4)
    ax.plot([0, 1], [0, 1])
    ax.text(0.5, 0.5, "over the line")
    assert any("hides" in p for p in layout_problems(sheet.fig))
    sheet = Sheet(3.0, 2.0)
    sheet.fig.text(0.1, 0.5, "first label")
    sheet.fig.text(0.15, 0.5, "second label")
    assert layout_problems(sheet.fig) == ["'second label' overlaps 'first label'"]


SHIPPED_RUNS = ("two-hills", "two-hills-wind", "two-hills-threat", "sphere", "jacksboro", "zermelo-shear")


@pytest.mark.slow
@pytest.mark.parametrize("name", SHIPPED_RUNS)
def test_no_text_on_text_in_the_shipped_cases_figures(name, tmp_path):
    """Every figure of a shipped case's real run (both engines)."""
    import compare.cli as cli
    assert cli.main(["run", name, "--out", str(tmp_path), "--no-report"]) in (0, 3)
    r = json.loads((Path(tmp_path) / "result.json").read_text())
    problems = {n: layout_problems(fig) for n, fig in _all_figures(r)}
    assert not {n: p for n, p in problems.items() if p}


BASELINES = Path(__file__).parent / "data" / "figures"
BASELINE_DPI = 50  # small files (a few tens of KiB); enough pixels for a lost arrow field or key to show
RMS_TOL = 2.0  # compare_images' RMS of the 0-255 grey levels: a redraw here gives 0, a renderer's
#   antialiasing differences stay well below 1; the windy paths figure without its wind arrows is 5.7
#   away, without its key's texts 17.0 (measured), so losing either fails


def _baseline_figures():
    r1, r2, r3 = _representative()
    return {"paths-windy": plotting.paths_figure(r2), "paths-coinciding": plotting.paths_figure(r3),
            "overlay": plotting.overlay_figure(r1)}


@pytest.mark.parametrize("name", ["paths-windy", "paths-coinciding", "overlay"])
def test_figures_look_as_their_baselines(name, tmp_path):
    """The figure drawn now against its committed PNG (tests/data/figures), by matplotlib's
    ``compare_images`` at :data:`RMS_TOL`. Fonts are matplotlib's bundled DejaVu Sans and the
    resolution fixed, so the drawing is deterministic. Regenerate after an intended change with
    ``TFCHECK_REGENERATE_BASELINES=1 python -m pytest tests/test_figure_layout.py -k baselines``
    and look at the new files before committing them."""
    import os
    from matplotlib.testing.compare import compare_images
    from compare.figures.base import save
    fig = _baseline_figures()[name]
    save(fig, tmp_path, name, ("png",), BASELINE_DPI)
    want = BASELINES / f"{name}.png"
    if os.environ.get("TFCHECK_REGENERATE_BASELINES"):
        BASELINES.mkdir(parents=True, exist_ok=True)
        want.write_bytes((tmp_path / f"{name}.png").read_bytes())
    assert compare_images(str(want), str(tmp_path / f"{name}.png"), RMS_TOL) is None


def test_a_key_too_long_for_its_figure_takes_more_columns_and_stays_on_the_sheet():
    """A case with many extremals (and their direct minima): the paths figure draws the cheapest
    MAX_DRAWN_EXTREMALS and names the rest in one key line; the key gets as many columns as it
    needs, and every one of its texts lies inside the figure."""
    from compare.figures.base import key_artists, key_columns
    from compare.figures.layers import MAX_DRAWN_EXTREMALS
    assert key_columns(10, 4.0) == 1 and key_columns(60, 4.0) == 3
    r = fake_result(name="many", n_ext=30, conj=(3, 7, 11, 19))
    fig = dict((stem, draw) for _, stem, draw in plotting.case_figures(r))["paths"]()
    fig.canvas.draw()
    box = fig.bbox
    _, texts = key_artists(fig)
    words = [t.get_text() for t in texts]
    assert sum(w.startswith("extremal ") for w in words) == MAX_DRAWN_EXTREMALS
    assert any(w.startswith(f"{30 - MAX_DRAWN_EXTREMALS} more extremal(s) not drawn") for w in words), words
    for t in texts:
        e = t.get_window_extent()
        assert box.x0 <= e.x0 and e.x1 <= box.x1 + 1 and box.y0 <= e.y0 and e.y1 <= box.y1, t.get_text()
