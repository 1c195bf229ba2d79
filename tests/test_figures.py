"""The figures and the report drawn from results alone: what each figure shows (artists, labels,
colour bar, scales), the formats written, `tfcheck report --from` solving nothing, stale files of
an earlier run removed, a folder of another case's run refused, the report's first screen, and
matplotlib imported only to draw. Synthetic results (no engine runs), small lattices, low dpi."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from compare.outdir import check_out_dir, previous_files, remove_stale
from compare.report import redraw, write_batch_report
from ocp.provenance import FORMAT_VERSION
from conftest import ROOT, BASE_CASE
from harness_fakes import direct_solution, extremal
from compare.figures import checks as figure_checks, case as plotting
from compare.figures.base import key_artists
from ocp.errors import CaseError

DPI = 40  # small files; what is tested is the content, not the pixels


def _D(t, crossings=(), swing=1.0):
    """A determinant along [0, t_f]: D(0) = 0, growing, with sign changes at ``crossings``;
    before the first its largest |D| is ``swing`` times the largest overall."""
    t = np.asarray(t)
    d = np.tanh(5 * t)
    for c in crossings:
        d = d * np.tanh(40 * (c - t))
    if crossings:
        d = np.where(t < crossings[0], swing * d, d)
    return d


def fake_result(name="fake", n_ext=3, conj=(1,), verdict="agree", reasons=(), threats=True, lattice=24,
                H_indirect=1e-17):
    """A schema-2 result with every section the figures read."""
    exs = []
    for i in range(n_ext):
        e = extremal(1.0 + 0.1 * i, bulge=0.1 * (i - 1), tf=1.0 + 0.05 * i,
                     conjugate={"time": 0.5, "x": 0.5, "y": 0.5} if i in conj else None,
                     costates=(np.linspace(-1, 0, 60), np.linspace(0.5, -0.5, 60)))
        t = e["path"]["t"]
        e["checks"]["D"] = {"t": t, "D": list(_D(t, (0.5,) if i in conj else (), 1e-3))}
        e["checks"]["H"] = [H_indirect] * len(t)
        exs.append(e)
    sols = [direct_solution(1.0, -0.1, costates=(np.linspace(-1, 0, 80), np.linspace(0.5, -0.5, 80))),
            direct_solution(1.2, 0.1)]
    for s in sols:
        s["hamiltonian"] = [1e-8] * len(s["path"]["t"])
        s["mesh"] = [{"intervals": 50, "rel_change": None}, {"intervals": 100, "rel_change": 1e-7},
                     {"intervals": 200, "rel_change": 1e-9}]
    x = np.linspace(0.0, 1.0, lattice)
    X, Y = np.meshgrid(x, x, indexing="ij")
    Z = 1.0 + 0.6 * np.exp(-((X - 0.5) ** 2 + (Y - 0.45) ** 2) / 0.03)
    th = [{"height": 0.3, "x": 0.6, "y": 0.25, "sigma2": 0.01}] if threats else []
    return {"schema_version": FORMAT_VERSION,
            "case": {"name": name, "K": 0.99, "start": [0.1, 0.5], "goal": [0.9, 0.45], "threats": th,
                     "terrain": {"kind": "gaussians", "extent": [[0.0, 1.0], [0.0, 1.0]]},
                     "wind": {"u": 0.0, "v": 0.0}, "vehicle": {"vmax": 1.0, "vmin": 1.0}},
            "tolerances": {"hamiltonian": 1e-5, "J_rel": 1e-6},
            "indirect": {"extremals": exs, "fan": [{"x": list(np.linspace(0.1, 1.0, 5)), "y": [0.5] * 5}] * 4},
            "direct": {"solutions": sols, "options": {"refine_tol": 1e-8, "transcription": "legendre"}},
            "comparison": {"pairs": [{"index": 0, "extremal": 0, "differences": {"J_rel": 1e-10}},
                                     {"index": 1, "extremal": 2, "differences": {}}],
                           "global_candidate": {"extremal": 0, "J": 1.0, "direct_best_J": 1.0}},
            "verdict": verdict, "reasons": list(reasons), "warnings": [],
            "figure_data": {"map": {"label": "F", "x": list(x), "y": list(x), "z": Z.tolist()},
                            "altitude": [list(np.full(60, 1.1)) for _ in exs],
                            "units": {"length": "km", "altitude": "km"}, "H_scale": 1.6},
            "figures": {}}


def _axes_by_label(fig):
    return {a.get_xlabel(): a for a in fig.axes if a.get_xlabel()}


def test_paths_figure_shows_the_map_colour_bar_and_distinguishable_paths():
    from matplotlib.collections import LineCollection
    from matplotlib.image import AxesImage
    from matplotlib.patches import Circle
    r = fake_result()
    fig = plotting.paths_figure(r)
    ax = _axes_by_label(fig)["x, downrange (km)"]
    assert ax.get_ylabel() == "y, crossrange (km)"
    assert any(isinstance(a, AxesImage) for a in ax.get_images())  # the filled elevation map
    cbar = [a for a in fig.axes if "terrain F" in a.get_ylabel()]
    assert cbar and cbar[0].get_ylabel().endswith("(km)")  # the colour bar, with units
    assert ax.collections, "no contours"
    lines = [ln for ln in ax.get_lines() if len(ln.get_xdata()) == 60]  # the extremals' paths
    styles = {(ln.get_color(), str(ln.get_linestyle())) for ln in lines}
    assert len(lines) == 3 and len(styles) == 3
    dashed = [ln for ln, e in zip(lines, r["indirect"]["extremals"]) if ln.get_linestyle() != "-"]
    assert len(dashed) == 1  # the extremal past its conjugate point
    direct = [ln for ln in ax.get_lines() if len(ln.get_xdata()) == 80]
    assert len({ln.get_marker() for ln in direct}) == 2 and all(ln.get_linestyle() == "None" for ln in direct)
    fan = [c for c in ax.collections if isinstance(c, LineCollection) and len(c.get_segments()) == 4]
    assert fan and fan[0].get_alpha() < 1 and fan[0].get_linewidth()[0] < min(ln.get_linewidth() for ln in lines)
    assert any(isinstance(p, Circle) and p.get_radius() == pytest.approx(0.1) for p in ax.patches)  # threat dome
    texts = [t.get_text() for t in key_artists(fig)[1]]
    assert "extremal 1: J = 1.1, conjugate pt" in texts and "threat dome: P > height/e inside" in texts
    assert any(t.startswith("direct 1: J = 1.2 (extremal 2)") for t in texts)
    for i in range(3):  # the key names every extremal, and every direct solution drawn
        assert sum(t.startswith(f"extremal {i}: J = ") for t in texts) == 1
    assert sum(t.startswith("direct ") for t in texts) == 2


def test_keys_lie_outside_the_axes_and_name_every_entry():
    """Every key (legend) handle and text lies on the sheet and off every axes (its tick labels
    included); the texts do not overlap each other; each text's handle is level with it."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    r = fake_result()
    for fig in (plotting.paths_figure(r), plotting.overlay_figure(r), plotting.altitude_figure([r]),
                plotting.mesh_figure(r)):
        rend = FigureCanvasAgg(fig).get_renderer()
        handles, texts = key_artists(fig)
        assert len(handles) == len(texts) > 0
        W, H = fig.get_size_inches() * fig.dpi
        boxes = [a.get_window_extent(rend) for a in handles + texts]
        for b in boxes:
            assert b.x0 >= 0 and b.y0 >= 0 and b.x1 <= W + 1 and b.y1 <= H + 1  # on the sheet
            for a in fig.axes:
                assert not b.overlaps(a.get_tightbbox(rend)), a.get_xlabel()
        tb = boxes[len(handles):]
        assert not any(tb[i].overlaps(tb[j]) for i in range(len(tb)) for j in range(i))
        for h, b in zip(handles, tb):
            hb = h.get_window_extent(rend)
            assert abs(0.5 * (hb.y0 + hb.y1) - 0.5 * (b.y0 + b.y1)) < 0.3 * b.height and hb.x1 < b.x0


def test_the_terrain_layer_lies_where_its_values_are():
    """Pixels of the drawn map (no hillshade, no contours) have the colour of the terrain at
    their own coordinates (the lattice read as z[i][j] = F(x[i], y[j]), drawn with y up): on a
    terrain that rises in x only a little and in y a lot, a transposed or flipped map fails."""
    from matplotlib import colormaps
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from compare.figures.base import Sheet
    r = fake_result()
    x = np.linspace(0.0, 1.0, 24)
    y = np.linspace(0.0, 1.0, 31)
    Z = 1.0 + 0.2 * x[:, None] + 0.8 * y[None, :] ** 2
    r["figure_data"]["map"] = {"label": "F", "x": list(x), "y": list(y), "z": Z.tolist()}
    sheet = Sheet(3.0, 3.0)
    ax = sheet.add(0.5, 0.5, 2.0, 2.0)
    plotting.terrain_axes(sheet.fig, ax, None, r, hillshade=False, contours=False)
    sheet.fig.set_dpi(100)
    canvas = FigureCanvasAgg(sheet.fig)
    canvas.draw()
    rgb = np.asarray(canvas.buffer_rgba())[..., :3].astype(float)
    H = rgb.shape[0]
    greys = colormaps["Greys"]
    for px, py in ((0.3, 0.2), (0.7, 0.25), (0.55, 0.8), (0.25, 0.9), (0.85, 0.6)):
        X, Y = ax.transData.transform((px, py))
        z = 1.0 + 0.2 * px + 0.8 * py ** 2
        want = 255 * np.array(greys(0.06 + 0.44 * (z - Z.min()) / (Z.max() - Z.min()))[:3])
        got = rgb[H - 1 - int(Y), int(X)]
        assert np.abs(got - want).max() <= 4, (px, py, got, want)  # 1/100 of the terrain's range: about 1 grey level


def test_png_writer_round_trips_pixels_and_resolution(tmp_path):
    """tfcheck's PNG encoder (filter none, zlib): Pillow reads back the same pixels and dpi."""
    from PIL import Image
    from compare.figures.base import png_bytes
    rgb = np.random.default_rng(3).integers(0, 256, size=(37, 53, 3), dtype=np.uint8)
    (tmp_path / "a.png").write_bytes(png_bytes(rgb, 150))
    with Image.open(tmp_path / "a.png") as im:
        assert im.mode == "RGB" and im.size == (53, 37)
        assert np.array_equal(np.asarray(im), rgb)
        assert im.info["dpi"] == pytest.approx((150, 150), abs=0.02)


def test_drawing_a_case_pauses_the_collector_and_restores_its_state(tmp_path, monkeypatch):
    import gc
    seen = []
    real_save = plotting.save
    monkeypatch.setattr(plotting, "save", lambda *a, **k: seen.append(gc.isenabled()) or real_save(*a, **k))
    for enabled in (True, False):
        (gc.enable if enabled else gc.disable)()
        try:
            plotting.draw_case(fake_result(), tmp_path, dpi=DPI)
            assert gc.isenabled() is enabled
        finally:
            gc.enable()
    assert seen and not any(seen)  # every figure drawn with the collector paused


def test_writer_writes_every_file_and_raises_the_first_failure(tmp_path):
    from compare.figures.base import Writer
    r = fake_result()
    with pytest.raises(FileNotFoundError):
        with Writer() as w:
            w.submit(lambda: (_ for _ in ()).throw(FileNotFoundError("a failed write")))
            plotting.save(plotting.mesh_figure(r), tmp_path, "m", ("png",), dpi=DPI, writer=w)
    assert (tmp_path / "m.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"  # written although a job before it failed


def test_determinant_strips_show_every_zero_crossing_on_a_symlog_scale():
    r = fake_result(n_ext=13, conj=(1, 5, 12))
    figs = plotting.determinant_figures(r)
    assert len(figs) == 2  # 13 strips: at most DET_PANELS a figure
    ax = figs[0].axes[0]
    curves = [ln for ln in ax.get_lines() if len(ln.get_xdata()) == 60]
    assert len(curves) == figure_checks.DET_PANELS and len(figs[1].axes[0].get_lines()) >= 1
    assert [t.get_text() for t in ax.get_yticklabels()][-2:] == ["extremal 1", "extremal 0"]
    # extremal 1 swings to 1e-3 of max|D| before its crossing: on the symmetric-log strip that
    # swing lies well outside the linear band, on both sides of the zero line, so it shows
    floor = figure_checks.symlog_floor([e for e in r["indirect"]["extremals"]])
    assert floor <= 1e-4
    y0 = figure_checks.DET_PANELS - 1 - 1
    y = curves[1].get_ydata() - y0
    t = np.asarray(curves[1].get_xdata())
    band = figure_checks.STRIP * figure_checks.symlog(np.array([floor]), floor)[0]
    assert y[t < 0.45].max() > 2.5 * band and y[t > 0.55].min() < -2.5 * band
    assert np.abs(y).max() <= figure_checks.STRIP + 1e-12  # a strip stays in its row
    assert len([ln for ln in ax.get_lines() if ln.get_marker() == "X"]) == 2  # extremals 1 and 5
    assert "conjugate-point determinant D(t) (1 of 2)" in figs[0].texts[0].get_text()
    assert figure_checks.symlog(np.array([-1.0, -floor, 0.0, floor, 1.0]), floor) == pytest.approx(
        [-1.0, -1.0 / (1 - math.log10(floor)), 0.0, 1.0 / (1 - math.log10(floor)), 1.0])


def test_hamiltonian_rounding_is_a_floor_not_noise():
    r = fake_result(H_indirect=1e-17)
    fig = plotting.overlay_figure(r)
    a1, a2 = fig.axes
    assert a1.get_xlabel() == "t / tf" and "costates" in a1.get_ylabel() and "|H|" in a2.get_ylabel()
    floor = figure_checks.ROUNDING_ULPS * np.finfo(float).eps
    lines = a2.get_lines()
    assert any(np.allclose(ln.get_ydata(), floor) and ln.get_linestyle() == "-" for ln in lines)  # the floor line
    assert all(min(ln.get_ydata()) >= floor for ln in lines if len(ln.get_ydata()) > 2)
    dashed = [ln for ln in lines if ln.get_linestyle() == "--"]
    assert not dashed  # the indirect |H| is rounding everywhere: no curve of noise, a note instead
    assert [t.get_text() for t in a2.texts] == ["Hamiltonian residual |H| (H = 0, Eq. 22)"]  # the title alone: the
    # floor and the tolerance are named in the key, not over the data
    assert any("indirect |H| below: max 0.0 eps" in t.get_text() for t in key_artists(fig)[1])
    r2 = fake_result(H_indirect=1e-9)  # above the floor: drawn
    assert [ln for ln in plotting.overlay_figure(r2).axes[1].get_lines() if ln.get_linestyle() == "--"]


def test_every_format_written_deterministically(tmp_path):
    r = fake_result()
    names = plotting.save(plotting.mesh_figure(r), tmp_path, "m", ("png", "svg", "pdf"), dpi=DPI)
    assert names == ["m.png", "m.svg", "m.pdf"]
    assert (tmp_path / "m.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"<svg" in (tmp_path / "m.svg").read_bytes()[:400]
    assert (tmp_path / "m.pdf").read_bytes()[:5] == b"%PDF-"
    from PIL import Image
    w, h = plotting.mesh_figure(r).get_size_inches()
    with Image.open(tmp_path / "m.png") as im:
        assert im.size == (int(w * DPI), int(h * DPI)) and im.mode == "RGB"  # Agg truncates
    svg, pdf = (tmp_path / "m.svg").read_text(), (tmp_path / "m.pdf").read_bytes()
    assert ">fake: direct mesh refinement (legendre)</text>" in svg  # text as text: editable
    assert b"/FontFile2" in pdf and b"/Subtype /Type3" not in pdf  # TrueType (Type 42) embedded, no Type 3
    first = {n: (tmp_path / n).read_bytes() for n in names}
    plotting.save(plotting.mesh_figure(r), tmp_path, "m", ("png", "svg", "pdf"), dpi=DPI)
    assert first == {n: (tmp_path / n).read_bytes() for n in names}  # no dates: bitwise the same


def _write_run(d, result):
    d.mkdir(parents=True, exist_ok=True)
    (d / "result.json").write_text(json.dumps(result))
    return d


@pytest.fixture
def no_engines(monkeypatch):
    """Any engine call fails the test: --from must solve nothing."""
    import compare.run as run
    import indirect.engine as ie
    import ocp.direct as od

    def boom(*a, **k):
        raise AssertionError("an engine ran")
    for mod, name in ((run, "run_indirect"), (run, "run_direct"), (ie, "solve_indirect"), (od, "solve_direct")):
        monkeypatch.setattr(mod, name, boom)


def test_report_from_redraws_without_solving(tmp_path, no_engines):
    import compare.cli as cli
    d = _write_run(tmp_path / "run", fake_result())
    assert cli.main(["report", "--from", str(d), "--figure-format", "svg,png", "--dpi", str(DPI)]) == 0
    res = json.loads((d / "result.json").read_text())
    assert res["figures"]["paths over terrain"] == ["paths.png", "paths.svg"]  # PNG first
    for names in res["figures"].values():
        for n in names:
            assert (d / n).stat().st_size > 0
    md = (d / "report.md").read_text()
    assert "![paths over terrain](paths.png) ([svg](paths.svg))" in md


def test_bad_figure_options_are_one_line_before_anything_is_written(tmp_path, capsys, no_engines):
    import compare.cli as cli
    for args in (["--figure-format", "png,bmp"], ["--figure-format", ","]):
        assert cli.main(["run", "flat", "--out", str(tmp_path / "new"), *args]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--figure-format" in err[0] and "png, svg, pdf" in err[0]
    assert cli.main(["report", "--out", str(tmp_path / "new"), "--dpi", "5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--dpi: must be an integer in [20, 1200], got 5" in err[0]
    assert not (tmp_path / "new").exists()


def test_report_from_refuses_results_without_figure_data(tmp_path, capsys, no_engines):
    import compare.cli as cli
    old = fake_result()
    del old["figure_data"]
    old["schema_version"] = 1
    d = _write_run(tmp_path / "old", old)
    assert cli.main(["report", "--from", str(d)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--from" in err[0] and "schema_version 1" in err[0]
    assert sorted(p.name for p in d.iterdir()) == ["result.json"]  # nothing written
    assert cli.main(["report", "--from", str(tmp_path / "missing")]) == 2


def test_report_from_reads_a_result_of_schema_3_in_the_new_names(tmp_path, no_engines):
    """A schema-3 result names the direct engine's method ``collocation``: --from redraws it and
    stores it in the current schema with the key ``transcription``, every other value as read."""
    import compare.cli as cli
    old = fake_result()
    old["schema_version"] = 3
    old["direct"]["options"]["collocation"] = old["direct"]["options"].pop("transcription")
    d = _write_run(tmp_path / "old", old)
    assert cli.main(["report", "--from", str(d)]) == 0
    new = json.loads((d / "result.json").read_text())
    assert new["schema_version"] == FORMAT_VERSION and new["direct"]["options"] == {"refine_tol": 1e-8,
                                                                                   "transcription": "legendre"}
    assert new["direct"]["solutions"] == json.loads(json.dumps(fake_result()["direct"]["solutions"]))
    newer = dict(old, schema_version=FORMAT_VERSION + 1)
    assert cli.main(["report", "--from", str(_write_run(tmp_path / "newer", newer))]) == 2


def test_rerun_removes_the_earlier_runs_stale_files(tmp_path, no_engines):
    d = _write_run(tmp_path / "run", fake_result())
    redraw(d, formats=("png", "svg"), dpi=DPI)
    assert (d / "determinant.svg").exists() and (d / "mesh.svg").exists()
    (d / "notes.txt").write_text("the user's own file")
    r = json.loads((d / "result.json").read_text())
    for e in r["indirect"]["extremals"]:
        del e["checks"]["D"]  # a result without determinants: its figure is stale
    (d / "result.json").write_text(json.dumps(r))
    redraw(d, formats=("png",), dpi=DPI)
    names = {p.name for p in d.iterdir()}
    assert not any(n.endswith(".svg") for n in names) and "determinant.png" not in names
    assert {"paths.png", "mesh.png", "report.md", "result.json", "notes.txt"} <= names


def test_a_folder_with_another_cases_run_is_refused(tmp_path):
    d = _write_run(tmp_path / "run", fake_result(name="two-hills"))
    with pytest.raises(CaseError, match=r"--out.*holds the run of case 'two-hills' \(result\.json\)"):
        check_out_dir(d, "flat")
    # the same case: reused, the earlier run's files (read once) cleaned afterwards if stale
    assert check_out_dir(d, "two-hills") == previous_files(d, "two-hills") == {"result.json"}
    assert check_out_dir(tmp_path / "empty", "flat") == set()
    assert previous_files(d, "flat") == set()
    assert remove_stale(d, {"result.json", "gone.png"}, {"figures": {}}) == ["gone.png"]


def test_run_case_refuses_before_any_engine_runs(tmp_path, no_engines):
    from compare.run import run_case
    from ocp.case import parse_case
    import tomllib
    d = _write_run(tmp_path / "run", fake_result(name="two-hills"))
    case = parse_case(tomllib.loads(BASE_CASE), name="other")
    with pytest.raises(CaseError, match="holds the run of case 'two-hills'"):
        run_case(case, out_dir=d)


def test_summary_opens_with_the_verdict_table(tmp_path):
    good = fake_result(name="good")
    bad = fake_result(name="bad", verdict="disagree", reasons=["direct minimum 1 (J = 1.2) has no indirect counterpart"])
    for r in (good, bad):
        _write_run(tmp_path / r["case"]["name"], r)
    write_batch_report([good, bad], tmp_path, "a report", formats=("png",), dpi=DPI)
    lines = (tmp_path / "report.md").read_text().splitlines()
    assert lines[0] == "# a report"
    assert lines[2] == "**2 case(s): 1 agree, 1 disagree** (disagree: bad)."
    assert lines[4].startswith("| case | K | verdict |") and "where not" in lines[4]
    assert lines[6].startswith("| [good](good/report.md) | 0.99 | **agree** |")
    assert lines[7].startswith("| [bad](bad/report.md) | 0.99 | **disagree** |")
    assert lines[7].endswith("direct minimum 1 (J = 1.2) has no indirect counterpart |")
    man = json.loads((tmp_path / "report.json").read_text())
    assert man["cases"] == ["good", "bad"] and "report.md" in man["files"]
    assert man["schema_version"] == FORMAT_VERSION and man["provenance"]["tool"] == "tfcheck"


def test_figure_data_map_and_altitude(write_case):
    """The map is the case's own lattice when it is small, the surface resampled at MAP_POINTS
    a side when finer (against the closed-form Gaussian); the altitude is F along each path."""
    from ocp.case import load_case
    small = load_case(write_case(BASE_CASE))  # spacing 0.05: 21 points a side
    res = {"indirect": {"extremals": [{"path": {"x": [0.1, 0.5], "y": [0.5, 0.45]}}]}}
    fd = plotting.figure_data(small, res)
    assert np.array_equal(fd["map"]["x"], small.F.xg) and np.array_equal(fd["map"]["z"], small.F.Z)
    assert fd["altitude"][0] == pytest.approx([1.0 + 0.6 * math.exp(-(0.4 ** 2 + 0.05 ** 2) / 0.03), 1.6], abs=2e-3)
    assert fd["H_scale"] == pytest.approx(0.5 + 0.5 * 1.6) and fd["units"] == {"length": None, "altitude": None, "time": None}
    fine = load_case(write_case(BASE_CASE.replace("spacing = 0.05", "spacing = 0.004")))  # 251 a side
    fd = plotting.figure_data(fine, {})
    x, y, z = (np.asarray(fd["map"][k]) for k in ("x", "y", "z"))
    assert x.size == y.size == plotting.MAP_POINTS and z.shape == (x.size, y.size)
    X, Y = np.meshgrid(x, y, indexing="ij")
    assert np.abs(z - (1.0 + 0.6 * np.exp(-((X - 0.5) ** 2 + (Y - 0.45) ** 2) / 0.03))).max() < 1e-6


def test_matplotlib_only_imported_to_draw(tmp_path):
    """Importing the harness and the figures module costs no matplotlib; drawing imports
    neither pyplot nor any GUI backend."""
    code = f"""if 1:
        import json, sys
        import compare.run, compare.report, compare.batch, compare.cli, compare.figures.case
        assert not any(m == "matplotlib" or m.startswith("matplotlib.") for m in sys.modules), "imported"
        sys.path.insert(0, {str(ROOT / 'tests')!r})
        from test_figures import fake_result
        compare.figures.case.draw_case(fake_result(), {str(tmp_path)!r}, dpi=20)
        bad = [m for m in sys.modules if m == "matplotlib.pyplot" or m.startswith(("matplotlib.backends.backend_qt",
               "matplotlib.backends.backend_tk", "matplotlib.backends.backend_gtk", "tkinter", "PyQt", "PySide"))]
        assert not bad, bad
    """
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                       env={"PATH": "/usr/bin:/bin", "HOME": str(tmp_path)})
    assert r.returncode == 0, r.stderr[-2000:]


@pytest.mark.slow
def test_cli_formats_rerun_and_redraw_end_to_end(tmp_path):
    """`tfcheck run` writes every format asked for; a rerun with fewer removes the others; a
    folder of another case's run is refused (exit 2, nothing run); `report --from` redraws."""
    cli = [sys.executable, "-m", "compare.cli"]
    d = tmp_path / "flat"

    def run(*args):
        return subprocess.run(cli + list(args), capture_output=True, text=True, cwd=ROOT)
    r = run("run", "flat", "--out", str(d), "--engines", "indirect", "--figure-format", "png,svg,pdf", "--dpi", "40")
    assert r.returncode == 0, r.stderr
    assert {"paths.png", "paths.svg", "paths.pdf", "determinant.pdf"} <= {p.name for p in d.iterdir()}
    r = run("run", "flat", "--out", str(d), "--engines", "indirect", "--dpi", "40")
    assert r.returncode == 0, r.stderr
    assert not [p.name for p in d.iterdir() if p.suffix in (".svg", ".pdf")]
    r = run("run", "two-hills", "--out", str(d))
    assert r.returncode == 2 and "holds the run of case 'flat'" in r.stderr and len(r.stderr.splitlines()) == 1
    r = run("report", "--from", str(d), "--figure-format", "svg")
    assert r.returncode == 0, r.stderr
    assert (d / "paths.svg").exists() and not (d / "paths.png").exists()
    assert json.loads((d / "result.json").read_text())["figures"]["paths over terrain"] == ["paths.svg"]


@pytest.mark.slow
def test_figures_bench_quick_against_a_revision(tmp_path):
    """The quick figures bench against the committed HEAD, run from a temporary worktree: both
    sides' phase and redraw measured in the same repeats, their ratio that of the medians, the
    file stamped with the format version and provenance, and the worktree gone afterwards."""
    import subprocess
    from compare.bench.figures import run
    from ocp.provenance import FORMAT_VERSION
    out = run(tmp_path, quick=True, against="HEAD")
    data = json.loads((tmp_path / "bench-figures.json").read_text())
    assert data == json.loads(json.dumps(out)) and data["schema_version"] == FORMAT_VERSION
    assert data["provenance"]["machine"]["cpus"] >= 1
    r = data["results"]
    assert {"case_set", "case_set_110dpi", "per_figure", "cold_process", "phase", "against"} == set(r)
    assert r["phase"]["repeats"] == 1 and r["phase"]["target_s"] == 0.35 and r["case_set"]["cpu"]["repeats"] == 2
    assert set(r["per_figure"]) == {"paths", "altitude", "determinant"}  # indirect only: no pairs, no mesh
    a = r["against"]
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    assert a["commit"] == head and a["revision"] == "HEAD"
    for m in ("phase", "redraw"):
        assert a["this"][m]["repeats"] == a["against"][m]["repeats"] == 1
        assert a["this_over_against"][m] == pytest.approx(a["this"][m]["median_s"] / a["against"][m]["median_s"])
    md = (tmp_path / "bench-figures.md").read_text()
    assert "| all figures of the case, PNG 150 dpi |" in md and f"## Against HEAD ({head[:10]})" in md
    assert "| the figures phase of `tfcheck run`" in md
    worktrees = subprocess.run(["git", "worktree", "list"], cwd=ROOT, capture_output=True, text=True).stdout
    assert "tfcheck-against-" not in worktrees


def test_an_unevenly_spaced_lattice_is_drawn_as_cells():
    from matplotlib.collections import QuadMesh
    r = fake_result()
    x = np.asarray(r["figure_data"]["map"]["x"])
    r["figure_data"]["map"]["x"] = list(x ** 1.5)  # still [0, 1], uneven steps
    ax = _axes_by_label(plotting.paths_figure(r))["x, downrange (km)"]
    assert not ax.get_images() and any(isinstance(c, QuadMesh) for c in ax.collections)


def test_referee_figure_from_its_grids(tmp_path):
    """The referee's figure (drawn from its grids, which result.json does not keep): the value
    function's level sets over the elevation map, the geodesic and every extremal, a colour bar."""
    from types import SimpleNamespace
    from compare.referee.plot import referee_figure
    r = fake_result()
    xs = np.linspace(0.0, 1.0, 31)
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    grid = SimpleNamespace(xs=xs, ys=xs, dims=(31, 31))
    referee = SimpleNamespace(fine=grid, values=np.hypot(X - 0.1, Y - 0.5))
    r["referee"] = {"success": True, "status": 0, "J": 1.0, "error_bar": 1e-4, "global": "confirmed",
                    "path": {"x": [0.1, 0.9], "y": [0.5, 0.45]}}
    names = referee_figure(r, referee, tmp_path, ("png", "svg"), dpi=DPI)
    assert names == ["referee.png", "referee.svg"] and all((tmp_path / n).stat().st_size > 0 for n in names)


def with_wind(r, u=lambda X, Y: 0.1 + 0.0 * X, v=lambda X, Y: 0.0 * X):
    x = (np.arange(5) + 0.5) / 5
    X, Y = np.meshgrid(x, x, indexing="ij")
    r["figure_data"]["wind"] = {"x": list(x), "y": list(x), "u": u(X, Y).tolist(), "v": v(X, Y).tolist()}
    r["case"]["wind"] = {"u": 0.1, "v": 0.0}
    return r


def test_wind_is_drawn_with_its_scale_in_the_key():
    """The wind field of figure_data is a quiver on the map; the key's arrow is the speed its
    text names at the quiver's own scale (inches per speed), so the key measures the arrows."""
    from matplotlib.quiver import Quiver
    from compare.figures import layers
    r = with_wind(fake_result(), u=lambda X, Y: 0.4 * Y, v=lambda X, Y: 0.1 + 0.0 * X)
    fig = plotting.paths_figure(r)
    ax = _axes_by_label(fig)["x, downrange (km)"]
    (q,) = [c for c in ax.collections if isinstance(c, Quiver)]
    smax = math.hypot(0.4 * 0.9, 0.1)  # the fastest lattice point, y = 0.9
    spacing = 0.2 * layers.axes_inches(ax)[0]  # inches between arrows (the map is 1 x 1)
    assert q.scale == pytest.approx(smax / (layers.WIND_ARROW * spacing))
    handles, texts = key_artists(fig)
    (k,) = [i for i, t in enumerate(texts) if t.get_text().startswith("wind")]
    assert texts[k].get_text() == "wind Q, R (Eq. 15): arrow 0.25"  # 1, 2, 2.5, 5 times a decade below smax
    a, b = handles[k]._posA_posB
    assert abs(b[0] - a[0]) == pytest.approx(0.25 / q.scale)
    r2 = fake_result()
    assert not [c for c in _axes_by_label(plotting.paths_figure(r2))["x, downrange (km)"].collections
                if isinstance(c, Quiver)]  # no wind: no arrows, no key entry
    assert not any(t.get_text().startswith("wind") for t in key_artists(plotting.paths_figure(r2))[1])


def test_the_global_candidate_is_heavier_labelled_and_bold_in_the_key():
    from compare.figures import layers
    r = fake_result()
    r["comparison"]["global_candidate"]["extremal"] = 2  # the judge's choice, not the lowest J
    fig = plotting.paths_figure(r)
    ax = _axes_by_label(fig)["x, downrange (km)"]
    lines = [ln for ln in ax.get_lines() if len(ln.get_xdata()) == 60]
    assert [ln.get_linewidth() for ln in lines] == [2.0, 1.5, layers.CANDIDATE_LW]
    assert [t.get_text() for t in ax.texts if t.get_text().startswith("J = ")] == ["J = 1.2"]
    texts = key_artists(fig)[1]
    bold = [t.get_text() for t in texts if t.get_weight() == "bold"]
    assert bold == ["extremal 2: J = 1.2, global candidate"]
    del r["comparison"]
    assert layers.global_candidate(r) == 0  # without a judge: the lowest-J local minimum


def test_coinciding_paths_are_drawn_in_dash_phases():
    """Paths closer than COINCIDE_IN hide each other: grouped (parallel lines at 0.8 and 1.5
    times that distance: in and out), and drawn with one dash pattern in shifted phases."""
    from compare.figures import layers
    t = np.linspace(0.0, 3.0, 200)
    line = np.column_stack((t, 1.0 + 0.0 * t))
    near, far = line + [0.0, 0.8 * layers.COINCIDE_IN], line + [0.0, 1.5 * layers.COINCIDE_IN]
    assert layers.coincident_groups([line, near]) == [[0, 1]] and layers.coincident_groups([line, far]) == []
    assert layers.coincident_groups([line, near, far]) == [[0, 1, 2]]  # far lies near near: linked
    half = line[:100]  # lies on line all along: it joins, though line does not lie on it
    assert layers.coincident_groups([line, half]) == [[0, 1]]
    r = fake_result(n_ext=4, conj=(1, 2, 3))
    exs = r["indirect"]["extremals"]
    for e in exs[1:]:
        e["path"] = dict(exs[1]["path"])  # three conjugate extremals on one path
    ax = _axes_by_label(plotting.paths_figure(r))["x, downrange (km)"]
    lines = [ln for ln in ax.get_lines() if len(ln.get_xdata()) == 60]
    styles = [ln.get_linestyle() for ln in lines]
    assert styles[0] == "-"
    phases = [ln._unscaled_dash_pattern for ln in lines[1:]]
    d = layers.PHASE_DASH / 1.5
    assert phases == [(0.0, (d, 2 * d)), (d, (d, 2 * d)), (2 * d, (d, 2 * d))]
