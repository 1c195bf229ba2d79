"""GeoTIFF terrain (ocp.dem.read_geotiff): a plane written as a GeoTIFF with its georeferencing
tags reads back at the cell centres the tags define, its GDAL_NODATA cells as holes; rotated and
geographic rasters are refused in one line."""
import numpy as np
import pytest

from ocp.dem import read_grid_file
from ocp.errors import CaseError

tifffile = pytest.importorskip("tifffile")

SX, SY, X0, Y0 = 30.0, 20.0, 1000.0, 5000.0  # metres: pixel sizes, the north-west corner


def _write(path, A, model_type=1, extra=()):
    keys = (1, 1, 0, 1, 1024, 0, 1, model_type)  # GeoKeyDirectory: version, one key (GTModelType)
    tags = [(33550, "d", 3, (SX, SY, 0.0), False), (33922, "d", 6, (0.0, 0.0, 0.0, X0, Y0, 0.0), False),
            (34735, "H", len(keys), keys, False), (42113, "s", 0, "-9999", False), *extra]
    tifffile.imwrite(path, A.astype(np.float32), extratags=tags)


def test_a_plane_reads_back_at_its_cell_centres_with_its_holes(tmp_path):
    nr, nc = 4, 6
    cols, rows = np.meshgrid(np.arange(nc), np.arange(nr))
    xc, yc = X0 + SX * (cols + 0.5), Y0 - SY * (rows + 0.5)  # PixelIsArea: centres half a pixel in
    A = 100.0 + 0.01 * xc - 0.02 * yc
    A[1, 2] = -9999.0
    _write(tmp_path / "dem.tif", A)
    x, y, Z = read_grid_file(tmp_path / "dem.tif", "terrain.file")
    np.testing.assert_allclose(x, X0 + SX * (np.arange(nc) + 0.5))
    np.testing.assert_allclose(y, Y0 - SY * (np.arange(nr)[::-1] + 0.5))  # increasing: south to north
    expected = 100.0 + 0.01 * x[:, None] - 0.02 * y[None, :]
    hole = np.isnan(Z)
    assert hole.sum() == 1 and hole[2, nr - 1 - 1]
    np.testing.assert_allclose(Z[~hole], expected[~hole], rtol=1e-6)  # float32 storage


@pytest.mark.parametrize("model_type, extra, needle", [
    (2, (), "geographic coordinates (degrees): reproject it"),
    (1, ((34264, "d", 16, tuple(np.eye(4).ravel()), False),), "rotated or sheared"),
])
def test_a_raster_tfcheck_cannot_use_is_refused(tmp_path, model_type, extra, needle):
    _write(tmp_path / "dem.tif", np.zeros((3, 3)), model_type=model_type, extra=extra)
    with pytest.raises(CaseError) as err:
        read_grid_file(tmp_path / "dem.tif", "terrain.file")
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_a_case_on_a_geotiff_loads_in_the_files_units_scaled(tmp_path):
    """kind = "grid" with file = "dem.tif": metres scaled to km by scale_xy and scale_z, the
    terrain spline reproducing the plane at a lattice node."""
    from ocp.case import load_case
    nr, nc = 10, 12
    cols, rows = np.meshgrid(np.arange(nc), np.arange(nr))
    A = 200.0 + 0.01 * (X0 + SX * (cols + 0.5))
    _write(tmp_path / "dem.tif", A)
    (tmp_path / "c.toml").write_text(
        'K = 0.5\nstart = [1.05, 4.85]\ngoal = [1.3, 4.85]\n[vehicle]\nvmax = 0.05\n'
        '[terrain]\nkind = "grid"\nfile = "dem.tif"\nscale_xy = 0.001\nscale_z = 0.001\n')
    case = load_case(tmp_path / "c.toml")
    x, y = X0 + SX * 3.5, Y0 - SY * 4.5
    assert float(case.F(x / 1000, y / 1000)) == pytest.approx((200.0 + 0.01 * x) / 1000, rel=1e-6)
