"""What every figure of tfcheck shares: the figure data computed once per case
(:func:`figure_data`), the sheet laid out once in inches (:class:`Sheet`), saving in each format
(:func:`save`, with a :class:`Writer` thread for the PNGs), the colours, markers, fonts and the
key (:func:`legend`). The figures themselves are in :mod:`compare.figures.case` (the terrain map and
the paths over it, the altitude, a case's set) and :mod:`compare.figures.checks` (D(t), the
costates and Hamiltonian, the mesh).

Figures are :class:`matplotlib.figure.Figure` objects saved straight through the non-interactive
canvases (Agg for PNG, the SVG and PDF backends): matplotlib is imported only when a figure is
drawn, pyplot never (no backend
is chosen or probed, the user's session is left alone). Every figure is laid out once in inches:
no ``tight_layout`` or ``bbox_inches`` pass, each of which redraws the whole figure. PNGs: text
without hinting (:data:`AGG_RC`), RGB compressed by
zlib (:func:`png_bytes`) on the writer's thread. Files are written atomically (:mod:`ocp.io`);
SVG and PDF carry no date, so a redraw is bytewise the same."""
import io
import math
import struct
import zlib
from pathlib import Path

import numpy as np

from ocp.io import atomic_write_bytes

from .options import DPI

MAP_POINTS = 201  # the map's lattice, at most this many points a side: a 5-inch axes at 150 dpi is
# 750 pixels, so 200 samples (bilinearly interpolated) are 3-4 pixels each, below what the eye
# resolves on a smooth surface; the case's own lattice is used whenever it is no finer
CONTOUR_POINTS = 101  # contours are traced on every k-th map point, at most this many a side:
# linear interpolation puts a contour h^2 |F''| / (8 |grad F|) off, estimated at 101 points on
# two-hills (|F''| <= 40, |grad F| about 3) as 2e-4 of the extent, a tenth of a pixel; the
# tracing cost grows with the lattice
CONTOUR_LEVELS = 12  # about this many contour levels (rounded by MaxNLocator), shared with the colour bar
ROUNDING_ULPS = 16  # the rounding floor of |H| / H_scale: H sums three terms of size <= H_scale,
# each a few dozen flops, so its rounding error is a few eps (measured: <= 1.4 eps on two-hills);
# 16 eps is drawn as the floor, values below it are rounding, not residuals
DET_PANELS = 12  # at most this many D(t) strips a figure (readable at 0.62 in each); more: more figures
FONT = 8  # points: tick labels and legends; titles and axis labels one point larger

EXTREMAL_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink",
                    "tab:olive", "tab:cyan", "tab:red", "tab:gray", "darkgoldenrod", "navy")
THREAT_COLOUR = "darkred"  # with a hatch, apart from the red of an extremal
FAN_COLOUR = "#6b7fa3"  # slate: lighter than every extremal, and apart from the black contours
DIRECT_MARKERS = ("o", "s", "^", "D", "v", "P", "h", "<", ">", "p", "*", "X")


def colour(i):
    return EXTREMAL_COLOURS[i % len(EXTREMAL_COLOURS)]


# ------------------------------------------------------------------ data (once per case)
def figure_data(case, result):
    """The figures' view of the terrain: ``{"map": {label, x, y, z}, "altitude": [F along the
    path of extremal i, at its nodes], "units": {length, altitude, time}, "H_scale", "wind"}``.
    ``z[i][j]`` is the surface at (x[i], y[j]): the composite terrain F (Eq. 4), or the masking M
    where F is flat (the `sphere` case). Units are the case's (:attr:`ocp.case.Case.units`: names,
    None where nondimensional). ``wind`` (only on a case with wind): the winds Q, R of Eq. (15)
    on a lattice of :data:`WIND_POINTS` a side, ``{x, y, u, v}`` with ``u[i][j]`` at (x[i], y[j])."""
    S, label = case.F, "F"
    if np.ptp(S.Z) == 0 and case.M is not case.F:
        S, label = case.M, "M"
    if S.xg.size <= MAP_POINTS and S.yg.size <= MAP_POINTS:
        x, y, Z = S.xg, S.yg, S.Z
    else:
        (x0, x1), (y0, y1) = S.extent
        x = np.linspace(x0, x1, min(S.xg.size, MAP_POINTS))
        y = np.linspace(y0, y1, min(S.yg.size, MAP_POINTS))
        Z = S(*np.meshgrid(x, y, indexing="ij"))
    exs = (result.get("indirect") or {}).get("extremals", [])
    alt = [case.F(np.asarray(e["path"]["x"]), np.asarray(e["path"]["y"])) for e in exs]
    data = {"map": {"label": label, "x": x, "y": y, "z": np.broadcast_to(Z, (x.size, y.size))},
            "altitude": alt, "units": dict(case.units), "H_scale": case.hamiltonian_scale}
    if case.has_wind:
        (x0, x1), (y0, y1) = case.extent
        wx = x0 + (x1 - x0) * (np.arange(WIND_POINTS) + 0.5) / WIND_POINTS  # cell centres: no arrow on the frame
        wy = y0 + (y1 - y0) * (np.arange(WIND_POINTS) + 0.5) / WIND_POINTS
        X, Y = np.meshgrid(wx, wy, indexing="ij")
        data["wind"] = {"x": wx, "y": wy, "u": np.broadcast_to(case.wind_u(X, Y), X.shape),
                        "v": np.broadcast_to(case.wind_v(X, Y), X.shape)}
    return data


WIND_POINTS = 13  # wind arrows a side of the map: 0.35 in apart on a 4.6-inch map, light enough to
# read the paths through, dense enough to show a shear (zermelo-shear: 13 rows of arrows)


def unit_name(result, quantity):
    """The unit of ``quantity`` in ``result``'s case: "length", "altitude", "time", "cost" (J, in
    the time unit), "costate" (dJ/dx: time per length) or "speed" (length per time); a name, or
    None where the case is nondimensional. Read from the case's ``units`` (result.json), else
    from ``figure_data``."""
    u = (result.get("case") or {}).get("units") or (result.get("figure_data") or {}).get("units") or {}
    L, A, T = u.get("length"), u.get("altitude"), u.get("time")
    return {"length": L, "altitude": A, "time": T, "cost": T, "costate": f"{T}/{L}" if T and L else None,
            "speed": f"{L}/{T}" if L and T else None}[quantity]


def unit(result, quantity):
    """" (km)" for an axis label, "" where ``quantity`` is nondimensional (:func:`unit_name`)."""
    u = unit_name(result, quantity)
    return f" ({u})" if u else ""


def value(result, quantity, v, spec):
    """``v`` formatted by ``spec`` with its unit after it ("178.692 s"), bare where nondimensional."""
    u = unit_name(result, quantity)
    return format(v, spec) + (f" {u}" if u else "")


def nondimensional(result):
    """True when the case names no unit at all."""
    return not any(unit_name(result, q) for q in ("length", "altitude", "time"))


# ------------------------------------------------------------------ matplotlib, lazily
def _mpl():
    """matplotlib's Figure class (imported on first use; pyplot and GUI backends never)."""
    from matplotlib.figure import Figure
    return Figure


class Sheet:
    """A figure laid out once, in inches: ``add(left, bottom, width, height)`` places an axes."""

    def __init__(self, width, height):
        self.fig = _mpl()(figsize=(width, height))
        self.w, self.h = width, height

    def add(self, left, bottom, width, height, **kw):
        return self.fig.add_axes((left / self.w, bottom / self.h, width / self.w, height / self.h), **kw)


PNG_COMPRESS_LEVEL = 1  # zlib level of the PNGs: on the two-hills paths figure (1347 x 813) level 1
# takes 16 ms for 362 KiB, level 6 33 ms for 316 KiB (measured)


AGG_RC = {"text.hinting": "no_hinting"}  # PNG text drawn from the glyphs' outlines without FreeType's
# hinter: the figures' draw took 273 ms instead of 337 with the native hinter (two-hills, 2050
# characters); at 150 dpi the letters are as legible (looked at), slightly softer


def png_bytes(rgb, dpi):
    """An 8-bit RGB PNG of ``rgb`` (rows top first, shape (h, w, 3), uint8) with its resolution in
    pHYs (pixels per metre). Every row has filter type 0 (none): on these figures (flat colours,
    thin lines) zlib alone gives files 6 % smaller than Pillow's adaptive filters at level 1, in
    half the time (16 against 29 ms on the two-hills paths figure), and ``zlib.compress`` releases
    the GIL for the whole buffer, so it runs beside the next figure's drawing (:class:`Writer`)."""
    h, w, _ = rgb.shape
    raw = np.empty((h, 3 * w + 1), np.uint8)
    raw[:, 0] = 0  # the filter type byte of each row
    raw[:, 1:] = np.asarray(rgb).reshape(h, 3 * w)
    ppm = int(dpi / 0.0254 + 0.5)

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data))
    return b"".join((b"\x89PNG\r\n\x1a\n", chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)),
                     chunk(b"pHYs", struct.pack(">IIB", ppm, ppm, 1)),
                     chunk(b"IDAT", zlib.compress(raw, PNG_COMPRESS_LEVEL)), chunk(b"IEND", b"")))


class Writer:
    """Writes the files of :func:`save` on one background thread, so that the PNGs' compression
    (:func:`png_bytes`: zlib releases the GIL) and the atomic writes (with their fsync) overlap
    the drawing of the next figure. ``with Writer() as w: save(..., writer=w)``: leaving the block
    waits for every file and raises the first error of any."""

    def __enter__(self):
        from concurrent.futures import ThreadPoolExecutor
        self._pool, self._jobs = ThreadPoolExecutor(1, thread_name_prefix="tfcheck-figures"), []
        return self

    def submit(self, fn, *args):
        self._jobs.append(self._pool.submit(fn, *args))

    def __exit__(self, *exc):
        self._pool.shutdown(wait=True)
        for job in self._jobs:
            job.result()  # the first failure is raised (after every file was attempted)
        return False


def agg_canvas(fig):
    """matplotlib's Agg canvas for ``fig`` (no GUI backend)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    return FigureCanvasAgg(fig)


class NoCollection:
    """``with NoCollection():`` pauses Python's cyclic garbage collector for the block and
    restores its state after (as ``timeit`` does). A case's figures allocate some 10^5 objects
    in cycles (artists and their figure), which made the collector run about 50 times during
    them, one a full collection of the whole process (50 ms in ``tfcheck run two-hills``); paused,
    their garbage is collected in one young-generation pass after the block (the figures phase
    30-50 ms shorter, one full collection fewer in the run, measured)."""

    def __enter__(self):
        import gc
        self._was = gc.isenabled()
        gc.disable()
        return self

    def __exit__(self, *exc):
        import gc
        if self._was:
            gc.enable()
        return False


VECTOR_RC = {"svg.hashsalt": "tfcheck",  # SVG ids from a fixed salt: a redraw is bytewise the same
             "svg.fonttype": "none",  # SVG text as <text> elements, not outlined glyphs: a journal relabels it
             "pdf.fonttype": 42}  # PDF fonts embedded as TrueType (Type 42), editable, not Type 3 bitmaps


def _write_png(path, rgba, dpi):
    atomic_write_bytes(path, png_bytes(rgba[..., :3], dpi))


def save(fig, out_dir, stem, formats=("png",), dpi=DPI, writer=None):
    """Write ``fig`` as ``out_dir/stem.<fmt>`` for each format (atomically); returns the names.
    PNGs are opaque RGB (the figure is drawn on white), so the alpha channel is not encoded.
    With a :class:`Writer` the PNG is compressed and written on its thread (the names are
    returned at once; the files exist when the writer's block ends)."""
    for fmt in formats:
        path = Path(out_dir) / f"{stem}.{fmt}"
        if fmt == "png":
            from matplotlib import rc_context
            fig.set_dpi(dpi)
            canvas = agg_canvas(fig)
            with rc_context(AGG_RC):
                canvas.draw()
            rgba = np.asarray(canvas.buffer_rgba())  # the renderer's buffer: the next figure draws on its own
            if writer is None:
                _write_png(path, rgba, dpi)
            else:
                writer.submit(_write_png, path, rgba, dpi)
        else:  # no dates, and SVG ids from a fixed salt: a redraw is bytewise the same
            from matplotlib import rc_context
            buf = io.BytesIO()
            meta = {"svg": {"Date": None}, "pdf": {"CreationDate": None}}.get(fmt)
            with rc_context(VECTOR_RC):
                fig.savefig(buf, format=fmt, dpi=dpi, metadata=meta)
            atomic_write_bytes(path, buf.getvalue())
    return file_names(stem, formats)


def file_names(stem, formats):
    """The names :func:`save` writes for ``stem``, one per format, in the order given."""
    return [f"{stem}.{fmt}" for fmt in formats]


def _em(text):
    """Width of ``text`` in em of DejaVu Sans (matplotlib's default font), from its advance
    widths: digits 0.636, space 0.318, upper case about 0.70, lower case and punctuation about
    0.56 on average (a slight overestimate: a legend must not be cut)."""
    return sum(0.636 if ch.isdigit() else 0.318 if ch == " " else 0.70 if ch.isupper() else 0.56 for ch in text)


BOLD_WIDTH = 1.12  # DejaVu Sans Bold's advance widths against the regular face's (0.69 against 0.61 em
#   for lower case, measured on the key texts)


def legend_width(labels, fontsize=FONT, bold=()):
    """Inches a one-column legend of ``labels`` needs: the widest label (those numbered in
    ``bold`` :data:`BOLD_WIDTH` wider), the handle (2.6 em) and the gaps beside it and a margin (1.6 em)."""
    return (max((_em(s) * (BOLD_WIDTH if k in bold else 1.0) for k, s in enumerate(labels)), default=0.0) + 4.2) \
        * fontsize / 72.0


def case_info(result):
    c = result.get("case") or {}
    ext = c.get("terrain", {}).get("extent") or [[0.0, 1.0], [0.0, 1.0]]
    wind = c.get("wind") or {}
    windy = not (wind.get("u", 0.0) == 0.0 and wind.get("v", 0.0) == 0.0)
    return c, ext, windy


# ------------------------------------------------------------------ shared drawing helpers
KEY_ROW = 1.55  # the key's row pitch in font sizes (matplotlib's legend: text height 1.2 + spacing 0.5 em)
KEY_HANDLE, KEY_PAD = 2.6, 0.8  # the key's handle length and the gap to its text, in font sizes
KEY_GID = "key"  # the gid of every artist of a key (handles and texts), so they can be found


KEY_BOTTOM = 0.08  # inches: the lowest a key's last row may reach on its sheet


def key_columns(n, top_inches, fontsize=FONT):
    """Columns a key of ``n`` rows needs to fit between ``top_inches`` and the sheet's bottom
    (:data:`KEY_BOTTOM`), filled top to bottom (a case with many extremals gets a second)."""
    fit = max(1, int((top_inches - KEY_BOTTOM) / (KEY_ROW * fontsize / 72.0)))
    return max(1, math.ceil(n / fit))


def legend(sheet, ax_top_inches, x_inches, handles, labels, ncol=None, col_gap=0.3, bold=()):
    """The key (legend) of a figure drawn as plain artists: one handle (a copy of the style of
    ``handles[k]``: a line, with its marker in the middle, or a patch) and one text per entry,
    the first row's top at ``ax_top_inches``, the left edge at ``x_inches`` (inches from the
    sheet's lower left); ``ncol`` columns (default: :func:`key_columns`) filled top to bottom, each as wide as its labels
    (:func:`legend_width`) plus ``col_gap`` inches; the texts of the entries numbered in ``bold`` in
    bold. A handle with a ``key_artist(x0, x1, y, pt)`` method draws itself. Same look as matplotlib's frameless legend,
    without its offset-box layout, which measured every label again at each draw (59 ms of the
    two-hills paths figure's 125 ms draw; this key: about 15). Returns the texts."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch, Rectangle
    if ncol is None:  # as many columns as it takes to stay on the sheet
        ncol = key_columns(len(labels), ax_top_inches)
    fig, pt = sheet.fig, FONT / 72.0  # one font size in inches
    rows = math.ceil(len(labels) / max(ncol, 1))
    inch = fig.dpi_scale_trans
    texts, x = [], x_inches
    for c in range(max(ncol, 1)):
        col = list(zip(handles, labels))[c * rows:(c + 1) * rows]
        for r, (h, text) in enumerate(col):
            y = ax_top_inches - (r + 0.5) * KEY_ROW * pt
            x0, x1 = x, x + KEY_HANDLE * pt
            if hasattr(h, "key_artist"):
                art = h.key_artist(x0, x1, y, pt)
            elif isinstance(h, Patch):
                art = Rectangle((x0, y - 0.35 * pt), x1 - x0, 0.7 * pt)
                art.update_from(h)
            else:
                art = Line2D([x0, 0.5 * (x0 + x1), x1], [y, y, y])
                art.update_from(h)
                art.set_markevery([1])
            art.set(transform=inch, clip_on=False, gid=KEY_GID, path_effects=[])
            fig.add_artist(art)
            texts.append(fig.text(x1 + KEY_PAD * pt, y, text, transform=inch, va="center", ha="left",
                                  fontsize=FONT, gid=KEY_GID, weight="bold" if c * rows + r in bold else "normal"))
        x += legend_width([t for _, t in col]) + col_gap
    return texts


def key_artists(fig):
    """The artists of ``fig``'s key (:func:`legend`): (handles, texts)."""
    arts = [a for a in fig.get_children() if a.get_gid() == KEY_GID]
    return [a for a in arts if not hasattr(a, "get_text")], [a for a in arts if hasattr(a, "get_text")]


SUPERSCRIPT = str.maketrans("-0123456789", "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079")


def log_axis(axis):
    """Decade tick labels as 10 with Unicode superscripts: the default mathtext labels cost a
    parse each (0.13 s for a case's figures in a fresh process)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter
    axis.set_major_locator(LogLocator(base=10.0, numticks=8))
    axis.set_major_formatter(FuncFormatter(
        lambda v, _: f"10{str(int(round(math.log10(v)))).translate(SUPERSCRIPT)}" if v > 0 else ""))
    axis.set_minor_formatter(NullFormatter())


TICKS = 6  # at most about this many major ticks on a linear axis: every tick is five artists
# (two marks, a grid line, two labels) built at each draw; 5-6 instead of matplotlib's 7-9 save
# about 10 % of a case's drawing time and leave every axis readable (at 5 some had two)


def few_ticks(*axes, which="xy"):
    """At most :data:`TICKS` major ticks (at 1, 2, 2.5, 5 times a power of ten) on the linear
    axes ``which`` of each of ``axes``."""
    from matplotlib.ticker import MaxNLocator
    for ax in axes:
        for name in which:
            getattr(ax, name + "axis").set_major_locator(MaxNLocator(TICKS, steps=[1, 2, 2.5, 5, 10]))


def title(ax, text, size=FONT + 1, **kw):
    """A title above the axes as plain text: ``Axes.set_title`` would measure every tick label
    (of the axes and of all that share it) at each draw to keep clear of them."""
    from matplotlib.transforms import ScaledTranslation
    lift = ScaledTranslation(0.0, 3.0 / 72.0, ax.figure.dpi_scale_trans)  # 3 points above the frame
    ax.text(kw.pop("x", 0.5), 1.0, text, transform=ax.transAxes + lift, ha=kw.pop("ha", "center"), va="bottom",
            fontsize=size, **kw).set_in_layout(False)
    return ax


def halo(lw):
    from matplotlib import patheffects
    return [patheffects.withStroke(linewidth=lw + 1.6, foreground="w", alpha=0.85)]


# Direct solutions drawn, at most: the cheapest this many converged ones (the rest: one key line)
MAX_DRAWN_DIRECT = 10


def direct_converged(result):
    """(index, solution) of the converged direct solutions with a path."""
    return [(j, s) for j, s in enumerate((result.get("direct") or {}).get("solutions", []))
            if s.get("success") and s.get("path")]


def undrawn_line(result, what, costs, where=""):
    """The key line of what a map leaves out: "<n> more <what> not drawn, J = <min> to <max><where>"
    for the costs ``costs`` of those left out; None when nothing is."""
    if not costs:
        return None
    return (f"{len(costs)} more {what} not drawn, J = {value(result, 'cost', min(costs), '.6g')} to "
            f"{value(result, 'cost', max(costs), '.6g')}{where}")


def direct_drawn(result):
    """(index, solution) of the direct solutions drawn: the :data:`MAX_DRAWN_DIRECT` cheapest
    converged ones with a path, in index order."""
    ok = direct_converged(result)
    keep = {j for j, _ in sorted(ok, key=lambda js: js[1]["J"])[:MAX_DRAWN_DIRECT]}
    return [(j, s) for j, s in ok if j in keep]


def direct_marker(result, j):
    """Direct solution j's marker: one shape per drawn solution, the same in every figure."""
    drawn = [jj for jj, _ in direct_drawn(result)]
    return DIRECT_MARKERS[(drawn.index(j) if j in drawn else j) % len(DIRECT_MARKERS)]


def direct_matches(result):
    return {p["index"]: p["extremal"] for p in (result.get("comparison") or {}).get("pairs", [])}


