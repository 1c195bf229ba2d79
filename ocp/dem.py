"""Loading gridded terrain: ESRI ASCII grids, ``.npz``/``.npy`` arrays, and the real USGS DEM that
ships inside matplotlib's sample data.

Every loader returns ``(xg, yg, Z)`` with strictly increasing ``xg`` (downrange) and ``yg``
(crossrange) and ``Z[i, j]`` the elevation at ``(xg[i], yg[j])``, or raises
:class:`~ocp.errors.CaseError` naming the field. Cells without data (NaN, inf, or the ESRI
header's ``NODATA_value``) are NaN in ``Z``: the case decides, after cropping and thinning the
lattice to its extent, whether any remain and what to do with them (:func:`nodata_message`,
:func:`fill_nodata`).

Filling nodata (``nodata = "fill"``)
------------------------------------
The holes are filled by discrete Laplace (harmonic) interpolation on the lattice: each filled
value is the mean of its four lattice neighbours (three or two at the lattice's edge), the known
cells held fixed -- one sparse linear solve, the smoothest surface through the known values,
with no new extremum inside a hole. GDAL's ``gdal_fillnodata`` instead takes inverse-distance
weights along rays to the nearest known cells and then smooths; both work in lattice index
space. A hole that is wide against the terrain's features is filled with a smooth bridge, not
terrain: the count filled is in result.json (``terrain.filled_cells``).

Real DEM scaling (``kind = "sample"``)
--------------------------------------
The Jacksboro fault DEM is a 3-arc-second lattice in longitude/latitude with elevations in
metres. Longitude and latitude become metres east and north of the south-west corner with a local
equirectangular projection about the mid latitude phi_m,

    x = R cos(phi_m) (lon - lon_min) pi/180,     y = R (lat - lat_min) pi/180,    R = 6371008.8 m

(the IUGG mean Earth radius; over the 30 km tile the projection's distortion is below 1e-4).
They are then divided by the reference length ``length_unit`` (metres, default 1000) and the
elevations by the reference altitude ``altitude_unit`` (metres, default 1000). With V in
length units per time unit, J = int (1-K) + K F dt trades one time unit against K/(1-K)
altitude units held for one time unit: at K = 0.5, one second of flight costs as much as flying
one ``altitude_unit`` higher for one second.
"""
import math
from pathlib import Path

import numpy as np

from .errors import CaseError

EARTH_RADIUS_M = 6371008.8  # IUGG mean radius


def _check_axis(v, field, name):
    if v.ndim != 1 or v.size < 4:
        raise CaseError(field, f"{name} must be a 1-D array of at least 4 points (got shape {v.shape})")
    if not np.all(np.isfinite(v)):
        raise CaseError(field, f"{name} contains NaN or inf")
    d = np.diff(v)
    if not (np.all(d > 0) or np.all(d < 0)):
        raise CaseError(field, f"{name} is not strictly monotonic")


def _orient(x, y, Z, field):
    """Make both axes increasing, flipping Z to match; check the shape. Non-finite values
    become NaN (nodata)."""
    _check_axis(x, field, "x coordinates")
    _check_axis(y, field, "y coordinates")
    if Z.shape != (x.size, y.size):
        raise CaseError(field, f"elevation array has shape {Z.shape}, expected ({x.size}, {y.size}) for (x, y)")
    Z = np.where(np.isfinite(Z), Z, np.nan)
    if x[1] < x[0]:
        x, Z = x[::-1], Z[::-1, :]
    if y[1] < y[0]:
        y, Z = y[::-1], Z[:, ::-1]
    return x.copy(), y.copy(), np.ascontiguousarray(Z, dtype=float)


def read_esri_ascii(path, field, nodata_value=None):
    """ESRI ASCII grid: header (ncols, nrows, xllcorner|xllcenter, yllcorner|yllcenter, cellsize,
    optional NODATA_value), then nrows rows from north to south. Cell centres are used. Cells
    equal to NODATA_value (or to ``nodata_value``, for a header without one) are NaN."""
    try:
        lines = Path(path).read_text(encoding="utf-8-sig").splitlines()
    except OSError as exc:
        raise CaseError(field, f"cannot read grid file {str(path)!r}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise CaseError(field, f"grid file {str(path)!r} is not text (an ESRI ASCII grid)") from None
    header, i = {}, 0
    while i < len(lines) and lines[i].strip() and lines[i].split()[0].lower() in (
            "ncols", "nrows", "xllcorner", "yllcorner", "xllcenter", "yllcenter", "cellsize", "nodata_value"):
        k, v = lines[i].split()[:2]
        try:
            header[k.lower()] = float(v)
        except ValueError:
            raise CaseError(field, f"grid header {k} is not a number: {v!r}") from None
        i += 1
    for k in ("ncols", "nrows", "cellsize"):
        if k not in header:
            raise CaseError(field, f"grid file {str(path)!r} lacks the header {k}")
    nc, nr, h = header["ncols"], header["nrows"], header["cellsize"]
    if not (h > 0 and math.isfinite(h)):
        raise CaseError(f"{field} (header cellsize)", f"cellsize must be a positive number, got {h:g}")
    for k, v in (("ncols", nc), ("nrows", nr)):
        if not (v >= 1 and v == int(v)):
            raise CaseError(f"{field} (header {k})", f"{k} must be a positive integer, got {v:g}")
    nc, nr = int(nc), int(nr)
    rows = [ln.split() for ln in lines[i:] if ln.strip()]
    if len(rows) != nr or any(len(r) != nc for r in rows):
        lens = sorted({len(r) for r in rows})
        raise CaseError(field, f"grid is ragged: header says {nr} rows x {nc} columns, "
                               f"found {len(rows)} rows of lengths {lens}")
    try:
        A = np.array(rows, dtype=float)
    except ValueError:
        raise CaseError(field, "grid contains a value that is not a number") from None
    for v in {header.get("nodata_value"), nodata_value} - {None}:
        A[A == v] = np.nan
    x0 = header.get("xllcenter", header.get("xllcorner", 0.0) + 0.5 * h)
    y0 = header.get("yllcenter", header.get("yllcorner", 0.0) + 0.5 * h)
    x = x0 + h * np.arange(nc)
    y = y0 + h * np.arange(nr)[::-1]  # first row is the northernmost
    return _orient(x, y, A.T, field)


# GeoTIFF tags and GeoKeys (GeoTIFF 1.1, OGC 19-008r4): what an axis-aligned lattice needs
TAG_PIXEL_SCALE, TAG_TIEPOINT, TAG_TRANSFORMATION, TAG_GEOKEYS, TAG_GDAL_NODATA = 33550, 33922, 34264, 34735, 42113
KEY_MODEL_TYPE, KEY_RASTER_TYPE = 1024, 1025  # model: 1 projected, 2 geographic; raster: 1 area, 2 point
MODEL_GEOGRAPHIC, RASTER_PIXEL_IS_POINT = 2, 2


def _geokeys(values):
    """The GeoKeyDirectory's short-valued keys as {key: value} (keys stored elsewhere skipped)."""
    v = [int(x) for x in values]
    n = v[3] if len(v) >= 4 else 0
    return {v[4 + 4 * k]: v[7 + 4 * k] for k in range(n) if len(v) >= 8 + 4 * k and v[5 + 4 * k] == 0}


def read_geotiff(path, field, nodata_value=None):
    """A single-band GeoTIFF on an axis-aligned lattice in projected coordinates (the file's own
    units: ``scale_xy``/``scale_z`` convert them), read with tifffile (an optional dependency:
    ``pip install "tfcheck[geotiff]"``). The lattice is given by ModelPixelScale and one
    ModelTiepoint; cell centres are used (half a pixel inside the tiepoint for PixelIsArea, the
    GeoTIFF default). Cells equal to GDAL_NODATA (or to ``nodata_value``) are NaN. A rotated or
    sheared raster (ModelTransformation) and a geographic (degree) one are refused: reproject it
    first (for instance ``gdalwarp -t_srs EPSG:<a UTM zone>``)."""
    try:
        import tifffile
    except ImportError:
        raise CaseError(field, 'a GeoTIFF needs the optional package tifffile: pip install "tfcheck[geotiff]"') from None
    try:
        with tifffile.TiffFile(path) as tf:
            page = tf.pages[0]
            tags = {t.code: t.value for t in page.tags.values()}
            A = np.asarray(page.asarray(), dtype=float)
    except (OSError, ValueError, tifffile.TiffFileError) as exc:
        raise CaseError(field, f"cannot read GeoTIFF {str(path)!r}: {exc}") from None
    if A.ndim != 2:
        raise CaseError(field, f"GeoTIFF {str(path)!r} has shape {A.shape}: one band of elevations is needed")
    if TAG_TRANSFORMATION in tags:
        raise CaseError(field, f"GeoTIFF {str(path)!r} is rotated or sheared (ModelTransformation): reproject it onto "
                               "an axis-aligned lattice first")
    if TAG_PIXEL_SCALE not in tags or TAG_TIEPOINT not in tags:
        raise CaseError(field, f"GeoTIFF {str(path)!r} lacks ModelPixelScale or ModelTiepoint: not georeferenced")
    keys = _geokeys(tags.get(TAG_GEOKEYS, ()))
    if keys.get(KEY_MODEL_TYPE) == MODEL_GEOGRAPHIC:
        raise CaseError(field, f"GeoTIFF {str(path)!r} is in geographic coordinates (degrees): reproject it to a "
                               "projected one first (for instance gdalwarp -t_srs EPSG:<a UTM zone>)")
    sx, sy = float(tags[TAG_PIXEL_SCALE][0]), float(tags[TAG_PIXEL_SCALE][1])
    i0, j0, _, X0, Y0, _ = (float(v) for v in tags[TAG_TIEPOINT][:6])
    if not (sx > 0 and sy > 0 and math.isfinite(sx) and math.isfinite(sy)):
        raise CaseError(field, f"GeoTIFF {str(path)!r} has a pixel scale ({sx:g}, {sy:g}) that is not positive")
    half = 0.0 if keys.get(KEY_RASTER_TYPE) == RASTER_PIXEL_IS_POINT else 0.5
    nr, nc = A.shape
    x = X0 + sx * (np.arange(nc) - i0 + half)
    y = Y0 - sy * (np.arange(nr) - j0 + half)  # the first row is the northernmost
    for v in {nodata_value, _gdal_nodata(tags.get(TAG_GDAL_NODATA))} - {None}:
        A[A == v] = np.nan
    return _orient(x, y, A.T, field)


def _gdal_nodata(text):
    """GDAL_NODATA's value (an ASCII number), or None."""
    try:
        return float(str(text).strip().strip("\x00")) if text is not None else None
    except ValueError:
        return None


def check_file(path, field, what):
    """CaseError naming ``field`` unless ``path`` is a non-empty file: says whether it is
    missing, a directory or empty."""
    path = Path(path)
    if path.is_dir():
        raise CaseError(field, f"{what} {str(path)!r} is a directory, not a file")
    if not path.exists():
        raise CaseError(field, f"{what} {str(path)!r} does not exist")
    try:
        empty = path.stat().st_size == 0
    except OSError as exc:
        raise CaseError(field, f"cannot read {what} {str(path)!r}: {exc.strerror}") from None
    if empty:
        raise CaseError(field, f"{what} {str(path)!r} is empty")


def read_grid_file(path, field, origin=None, spacing=None, nodata_value=None):
    """Dispatch on the suffix: ``.asc`` ESRI ASCII; ``.tif``/``.tiff`` GeoTIFF
    (:func:`read_geotiff`); ``.npz`` with arrays z, x, y (z[i, j] at
    (x[i], y[j])); ``.npy`` a 2-D array z[i, j] with ``origin`` = [x0, y0] and ``spacing``.
    Cells equal to ``nodata_value`` (and non-finite ones) are NaN."""
    path = Path(path)
    check_file(path, field, "grid file")
    suffix = path.suffix.lower()
    if suffix == ".asc":
        return read_esri_ascii(path, field, nodata_value)
    if suffix in (".tif", ".tiff"):
        return read_geotiff(path, field, nodata_value)
    xg, yg, Z = _read_array_grid(path, field, suffix, origin, spacing)
    if nodata_value is not None:
        Z[Z == nodata_value] = np.nan
    return xg, yg, Z


def _read_array_grid(path, field, suffix, origin, spacing):
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise CaseError(field, f"cannot read grid file {str(path)!r}: {exc}") from None
    if suffix == ".npz":
        missing = [k for k in ("z", "x", "y") if k not in data.files]
        if missing:
            raise CaseError(field, f"npz grid lacks the arrays {missing} (needs z, x, y)")
        return _orient(np.asarray(data["x"], float), np.asarray(data["y"], float),
                       np.asarray(data["z"], float), field)
    if suffix == ".npy":
        Z = np.asarray(data, float)
        if Z.ndim != 2:
            raise CaseError(field, f"npy grid must be 2-D, got shape {Z.shape}")
        if origin is None or spacing is None:
            raise CaseError(field, "an .npy grid needs terrain.origin = [x0, y0] and terrain.spacing")
        x = origin[0] + spacing * np.arange(Z.shape[0])
        y = origin[1] + spacing * np.arange(Z.shape[1])
        return _orient(x, y, Z, field)
    raise CaseError(field, f"unknown grid format {suffix!r} (use .asc, .tif, .npz or .npy)")


SAMPLES = {"jacksboro": "jacksboro_fault_dem.npz"}


def read_sample(name, field, length_unit=1000.0, altitude_unit=1000.0):
    """A real DEM from matplotlib's sample data, projected to metres and nondimensionalised
    (see the module docstring). Returns (xg, yg, Z) in length and altitude units."""
    if name not in SAMPLES:
        raise CaseError(field, f"unknown sample {name!r} (available: {', '.join(SAMPLES)})")
    import matplotlib.cbook as cbook
    with cbook.get_sample_data(SAMPLES[name]) as d:
        Z = np.asarray(d["elevation"], float)  # rows: latitude from north (ymin field) to south
        lon0, lon1 = float(d["xmin"]), float(d["xmax"])
        lat_a, lat_b = float(d["ymin"]), float(d["ymax"])
    nlat, nlon = Z.shape
    lon = np.linspace(lon0, lon1, nlon)
    lat = np.linspace(lat_a, lat_b, nlat)
    lat_min, lat_mid = min(lat_a, lat_b), 0.5 * (lat_a + lat_b)
    x = EARTH_RADIUS_M * math.cos(math.radians(lat_mid)) * np.radians(lon - lon0) / length_unit
    y = EARTH_RADIUS_M * np.radians(lat - lat_min) / length_unit
    return _orient(x, y, Z.T / altitude_unit, field)


# Gaussian smoothing of a lattice (``smooth = sigma`` in a gridded [terrain] or [masking] table)
SMOOTH_TRUNCATE = 6.0  # kernel radius in standard deviations: the discarded tails weigh < 2e-9
# A lattice is evenly spaced when its steps differ from their mean by less than this fraction
# (DEM lattices are linspace-built; 1e-6 allows their rounding and a projection's last digits)
UNIFORM_RTOL = 1e-6


def lattice_step(g, field, name):
    """The step of an evenly spaced axis ``g``, else CaseError naming ``field``."""
    d = np.diff(g)
    h = float(d.mean())
    if np.max(np.abs(d - h)) > UNIFORM_RTOL * h:
        raise CaseError(field, f"needs an evenly spaced lattice; the {name} steps range over "
                               f"[{d.min():.6g}, {d.max():.6g}]")
    return h


def smooth_lattice(xg, yg, Z, sigma, field):
    """Z convolved with the Gaussian exp(-(dx^2 + dy^2) / (2 sigma^2)) (``sigma`` in the lattice's
    length units): features shorter than about 2 pi sigma are damped -- a sinusoid of wavelength
    lambda keeps the fraction exp(-2 pi^2 sigma^2 / lambda^2) of its amplitude -- and planes stay
    planes. The lattice is mirrored at its edges (scipy's "reflect"), so within about 3 sigma of
    the data's edge the surface is flattened toward zero slope; the case's extent can crop that
    band away (smoothing is applied to the whole lattice before ``stride`` and ``extent``)."""
    from scipy.ndimage import gaussian_filter
    hx, hy = lattice_step(xg, field, "x"), lattice_step(yg, field, "y")
    return gaussian_filter(np.asarray(Z, float), sigma=(sigma / hx, sigma / hy), mode="reflect",
                           truncate=SMOOTH_TRUNCATE)


# ---------------------------------------------------------------- nodata
def nodata_message(xg, yg, Z, where="the extent"):
    """One phrase on the NaN cells of a lattice: their count and the x and y ranges they span
    (in the lattice's units), or None if there are none."""
    bad = np.isnan(Z)
    n = int(bad.sum())
    if not n:
        return None
    i, j = np.nonzero(bad)
    return (f"{n} of the {Z.size} lattice points in {where} have no data, at x in [{xg[i.min()]:.6g}, "
            f"{xg[i.max()]:.6g}] and y in [{yg[j.min()]:.6g}, {yg[j.max()]:.6g}] (first at (x, y) = "
            f"({xg[i[0]]:.6g}, {yg[j[0]]:.6g}))")


def fill_nodata(Z, field):
    """``(Z filled, count)``: the NaN cells of ``Z`` replaced by the discrete Laplace
    interpolation of the known ones (module docstring): for a filled cell c with lattice
    neighbours N(c), |N(c)| z_c - sum_{n in N(c)} z_n = 0, one sparse solve for all of them.
    CaseError naming ``field`` if no cell has data."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.linalg import spsolve
    bad = np.isnan(Z)
    n = int(bad.sum())
    if n == 0:
        return Z, 0
    if n == Z.size:
        raise CaseError(field, "no lattice point in the extent has data: there is nothing to fill from")
    index = np.full(Z.shape, -1)
    index[bad] = np.arange(n)
    bi, bj = np.nonzero(bad)
    degree, rhs = np.zeros(n), np.zeros(n)
    rows, cols = [np.arange(n)], [np.arange(n)]
    off = []
    for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        ni, nj = bi + di, bj + dj
        inside = (ni >= 0) & (ni < Z.shape[0]) & (nj >= 0) & (nj < Z.shape[1])
        k, ni, nj = np.nonzero(inside)[0], ni[inside], nj[inside]
        degree[k] += 1.0
        hole = bad[ni, nj]
        rows.append(k[hole])
        cols.append(index[ni[hole], nj[hole]])
        off.append(np.full(int(hole.sum()), -1.0))
        np.add.at(rhs, k[~hole], Z[ni[~hole], nj[~hole]])
    A = coo_matrix((np.concatenate([degree, *off]), (np.concatenate(rows), np.concatenate(cols))),
                   shape=(n, n)).tocsc()
    out = Z.copy()
    out[bad] = spsolve(A, rhs)
    return out, n
