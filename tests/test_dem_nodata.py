"""DEMs as they come: nodata cells found after the case's crop and stride, counted and located in
(x, y), refused with that, or filled by Laplace interpolation (counted in result.json); a
NODATA value given in the case for a grid whose header lacks one; grid files that are a
directory, missing or empty named as such."""
import numpy as np
import pytest

from ocp.case import parse_case
from ocp.dem import fill_nodata
from ocp.errors import CaseError

NX, NY = 12, 10  # ESRI cell centres at x = 0.5 ... 11.5, y = 0.5 ... 9.5 (cellsize 1)


def _asc(tmp_path, Z, nodata_line="NODATA_value -9999\n"):
    """Write Z[i, j] at (x_i, y_j) as an ESRI grid (rows north to south)."""
    rows = "\n".join(" ".join(f"{v:.17g}" for v in Z[:, j]) for j in reversed(range(Z.shape[1])))
    (tmp_path / "dem.asc").write_text(f"ncols {NX}\nnrows {NY}\nxllcorner 0\nyllcorner 0\ncellsize 1\n"
                                      f"{nodata_line}{rows}\n")


def _plane():
    x, y = np.arange(NX) + 0.5, np.arange(NY) + 0.5
    return 1.0 + 0.05 * x[:, None] + 0.02 * y[None, :]


def _case(tmp_path, **terrain):
    return parse_case({"K": 0.5, "start": [3.0, 3.0], "goal": [8.0, 6.0], "vehicle": {"vmax": 1.0},
                       "terrain": {"kind": "grid", "file": "dem.asc", **terrain}}, base_dir=tmp_path)


@pytest.fixture
def bordered(tmp_path):
    """A plane with a nodata border two cells wide, as real DEMs have."""
    Z = _plane()
    Z[:2, :] = Z[-2:, :] = Z[:, :2] = Z[:, -2:] = -9999
    _asc(tmp_path, Z)
    return tmp_path


def test_nodata_cropped_away_by_the_extent_is_accepted(bordered):
    c = _case(bordered, extent=[[2.5, 9.5], [2.5, 7.5]])
    assert c.F.Z.shape == (8, 6) and np.isfinite(c.F.Z).all()
    np.testing.assert_allclose(c.F.Z, _plane()[2:10, 2:8], rtol=0, atol=1e-15)


def test_nodata_left_in_the_extent_is_counted_and_located(bordered):
    with pytest.raises(CaseError) as err:
        _case(bordered, extent=[[0.5, 9.5], [2.5, 7.5]])
    # columns x = 0.5, 1.5 of the six rows y = 2.5 ... 7.5: 12 of the 10 x 6 points
    assert err.value.field == "terrain.file"
    msg = str(err.value)
    assert "12 of the 60 lattice points in the extent have no data, at x in [0.5, 1.5] and y in [2.5, 7.5]" in msg
    assert 'terrain.nodata = "fill"' in msg and "\n" not in msg


def test_the_stride_applies_before_the_check(tmp_path):
    """stride 2 keeps x = 0.5, 2.5, ...: a hole at x = 1.5 is thinned away."""
    Z = _plane()
    Z[1, 4] = -9999
    _asc(tmp_path, Z)
    with pytest.raises(CaseError, match=r"at x in \[1.5, 1.5\] and y in \[4.5, 4.5\]"):
        _case(tmp_path)
    c = _case(tmp_path, stride=2)
    assert np.isfinite(c.F.Z).all()


def test_fill_reproduces_a_plane_and_is_counted_in_to_dict(tmp_path):
    """A plane satisfies the discrete Laplace equation exactly (each value the mean of its four
    neighbours), so a hole with data all round it is filled with the plane itself."""
    Z = _plane()
    Z[4:7, 3:6] = -9999  # a 3 x 3 hole
    _asc(tmp_path, Z)
    c = _case(tmp_path, nodata="fill")
    np.testing.assert_allclose(c.F.Z, _plane(), rtol=0, atol=1e-13)
    t = c.to_dict()["terrain"]
    assert (t["nodata"], t["fill_method"], t["filled_cells"]) == ("fill", "laplace", 9)


def test_fill_is_the_mean_of_the_neighbours():
    """The discrete Laplace equation at every filled cell (independent of the solver): the value
    is the mean of its lattice neighbours; known cells are untouched."""
    rng = np.random.default_rng(7)
    Z = rng.normal(size=(9, 7))
    Z[0, :3] = Z[4:6, 2:5] = Z[8, 6] = np.nan
    F, n = fill_nodata(Z, "terrain.file")
    assert n == 3 + 6 + 1
    known = ~np.isnan(Z)
    np.testing.assert_array_equal(F[known], Z[known])
    for i, j in np.argwhere(~known):
        nb = [F[a, b] for a, b in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)) if 0 <= a < 9 and 0 <= b < 7]
        assert F[i, j] == pytest.approx(np.mean(nb), abs=1e-12)


def test_a_nodata_value_given_in_the_case(tmp_path):
    """A header without NODATA_value: nodata_value marks the cells."""
    Z = _plane()
    Z[5, 5] = 32767
    _asc(tmp_path, Z, nodata_line="")
    assert _case(tmp_path).F.Z.max() == 32767  # without it, 32767 is an elevation
    with pytest.raises(CaseError, match=r"1 of the 120 lattice points .* at x in \[5.5, 5.5\] and y in \[5.5, 5.5\]"):
        _case(tmp_path, nodata_value=32767)
    c = _case(tmp_path, nodata_value=32767, nodata="fill")
    assert c.F.Z[5, 5] == pytest.approx(_plane()[5, 5], abs=1e-13)
    assert c.to_dict()["terrain"]["nodata_value"] == 32767


def test_an_unknown_nodata_policy_lists_the_valid_ones(bordered):
    with pytest.raises(CaseError, match="terrain.nodata: .*'error'.*'fill'|terrain.nodata: .*error, fill"):
        _case(bordered, nodata="interpolate")


@pytest.mark.parametrize("make, needle", [(lambda p: p.mkdir(), "is a directory, not a file"),
                                          (lambda p: None, "does not exist"),
                                          (lambda p: p.write_text(""), "is empty")])
def test_a_grid_file_that_is_not_one_says_why(tmp_path, make, needle):
    make(tmp_path / "dem.asc")
    with pytest.raises(CaseError) as err:
        _case(tmp_path)
    assert err.value.field == "terrain.file" and needle in str(err.value)


def test_a_huge_dem_names_no_key_the_user_did_not_set(tmp_path):
    x = np.arange(1100.0)
    np.savez(tmp_path / "big.npz", z=np.ones((1100, 1000)), x=x, y=np.arange(1000.0))
    data = {"K": 0.5, "start": [3.0, 3.0], "goal": [800.0, 600.0], "vehicle": {"vmax": 1.0},
            "terrain": {"kind": "grid", "file": "big.npz"}}
    with pytest.raises(CaseError) as err:
        parse_case(data, base_dir=tmp_path)
    assert err.value.field == "terrain.file" and "1100 x 1000" in str(err.value)
    data["terrain"]["extent"] = [[0.0, 1099.0], [0.0, 999.0]]
    with pytest.raises(CaseError) as err:
        parse_case(data, base_dir=tmp_path)
    assert err.value.field == "terrain.extent"
    data["terrain"]["stride"] = 1
    with pytest.raises(CaseError) as err:
        parse_case(data, base_dir=tmp_path)
    assert err.value.field == "terrain.stride"


def test_smoothing_reads_only_its_reach_around_the_window(tmp_path):
    """smooth = 1 on a unit lattice reaches int(6 * 1 + 0.5) + 1 = 7 cells (SMOOTH_TRUNCATE = 6):
    a hole 10 cells beyond the window is not read, and the window's values are those of the
    lattice smoothed whole (with any value in the hole); a hole 3 cells beyond it is refused."""
    x, y = np.arange(40.0), np.arange(30.0)
    Z = np.sin(x / 5.0)[:, None] + np.cos(y / 4.0)[None, :] + 3.0
    base = {"K": 0.5, "start": [3.0, 3.0], "goal": [15.0, 12.0], "vehicle": {"vmax": 1.0}}
    terrain = {"kind": "grid", "file": "g.npz", "smooth": 1.0, "extent": [[0.0, 20.0], [0.0, 20.0]]}
    np.savez(tmp_path / "g.npz", z=Z, x=x, y=y)
    whole = parse_case({**base, "terrain": terrain}, base_dir=tmp_path).F.Z
    far = Z.copy()
    far[30, 10] = np.nan
    np.savez(tmp_path / "g.npz", z=far, x=x, y=y)
    np.testing.assert_allclose(parse_case({**base, "terrain": terrain}, base_dir=tmp_path).F.Z, whole,
                               rtol=0, atol=1e-13)
    near = Z.copy()
    near[23, 10] = np.nan
    np.savez(tmp_path / "g.npz", z=near, x=x, y=y)
    with pytest.raises(CaseError, match=r"in the extent and the smoothing's reach around it have no data, at x in \[23, 23\]"):
        parse_case({**base, "terrain": terrain}, base_dir=tmp_path)
