"""Case files: every shipped case validates; every class of bad input is refused with a one-line
message naming the field, and `tfcheck validate` exits 2 without a traceback."""
import subprocess
import sys

import numpy as np
import pytest

from conftest import BASE_CASE, ROOT
from ocp.case import load_case, parse_case, shipped_cases
from ocp.errors import CaseError


def test_shipped_cases_validate():
    names = shipped_cases()
    assert {"two-hills", "two-hills-k0", "two-hills-wind", "two-hills-threat", "jacksboro", "jacksboro-smooth",
            "flat", "plane-k0", "xonly-k0", "zermelo-constant", "zermelo-shear", "sphere"} <= set(names)
    for n in names:
        c = load_case(n)
        assert c.name == n
        d = c.to_dict()
        assert d["K"] == c.K and d["start"] == list(c.start)


def test_variants_of_a_case_are_validated_like_any_case():
    """load_case(ref, changes): fields replaced before validation, dotted keys reaching into
    tables; a bad replacement is refused naming the field."""
    c = load_case("two-hills", {"K": 0.3, "terrain.exact": True, "fan.headings": 12})
    assert c.K == 0.3 and c.F.kind == "exact" and c.fan_headings == 12
    assert load_case("two-hills").K == 0.99  # the file itself is untouched
    with pytest.raises(CaseError, match="terrain.spacing: must be > 0"):
        load_case("two-hills", {"terrain.spacing": -1.0})


def test_defaults(write_case):
    c = load_case(write_case(BASE_CASE, "mycase.toml"))
    assert c.name == "mycase"  # default: the file's stem
    assert c.vmin == c.vmax == 1.0
    assert c.clearance == 0.0 and c.threats == [] and not c.has_wind
    assert c.M is c.F
    assert c.F.kind == "spline" and c.F.Z.shape == (21, 21)


def test_composite_terrain_is_sum(write_case):
    """F = h_c + f + P (Eq. 4) on the lattice."""
    text = BASE_CASE.replace('K = 0.5', 'K = 0.5\nclearance = 0.1') + """
[[threats]]
height = 0.3
x = 0.6
y = 0.3
sigma2 = 0.01
"""
    c = load_case(write_case(text))
    X, Y = np.meshgrid(c.F.xg, c.F.yg, indexing="ij")
    f = 1.0 + 0.6 * np.exp(-((X - 0.5) ** 2 + (Y - 0.45) ** 2) / 0.03)
    P = 0.3 * np.exp(-((X - 0.6) ** 2 + (Y - 0.3) ** 2) / 0.01)
    np.testing.assert_allclose(c.F.Z, 0.1 + f + P, rtol=0, atol=1e-15)


def _mutate(old, new):
    assert old in BASE_CASE
    return BASE_CASE.replace(old, new)


BAD = [
    ("malformed TOML", "K = = 1\n", "case", "malformed TOML"),
    ("unknown key", _mutate("K = 0.5", "K = 0.5\nstrat = [0, 0]"), "strat", "did you mean 'start'"),
    ("unknown nested key", _mutate("vmax = 1.0", "vmax = 1.0\nvmim = 0.5"), "vehicle.vmim", "did you mean 'vmin'"),
    ("missing K", _mutate("K = 0.5\n", ""), "K", "missing required field"),
    ("missing vehicle", _mutate("[vehicle]\nvmax = 1.0\n", ""), "vehicle", "missing required field"),
    ("missing terrain kind", _mutate('kind = "gaussians"\n', ""), "terrain.kind", "missing required field"),
    ("wrong type K", _mutate("K = 0.5", 'K = "half"'), "K", "must be a number"),
    ("wrong type start", _mutate("start = [0.1, 0.5]", "start = [0.1]"), "start", "pair of numbers"),
    ("bool as number", _mutate("vmax = 1.0", "vmax = true"), "vehicle.vmax", "must be a number"),
    ("K above 1", _mutate("K = 0.5", "K = 1.5"), "K", "0 <= K <= 1"),
    ("K below 0", _mutate("K = 0.5", "K = -0.1"), "K", "0 <= K <= 1"),
    ("vmax zero", _mutate("vmax = 1.0", "vmax = 0.0"), "vehicle.vmax", "must be > 0"),
    ("vmin zero", _mutate("vmax = 1.0", "vmax = 1.0\nvmin = 0.0"), "vehicle.vmin", "0 < vmin <= vmax"),
    ("vmin above vmax", _mutate("vmax = 1.0", "vmax = 1.0\nvmin = 2.0"), "vehicle.vmin", "0 < vmin <= vmax"),
    ("start outside", _mutate("start = [0.1, 0.5]", "start = [1.1, 0.5]"), "start", "outside the terrain extent"),
    ("goal outside", _mutate("goal = [0.9, 0.45]", "goal = [0.9, -0.45]"), "goal", "outside the terrain extent"),
    ("goal is the start", _mutate("goal = [0.9, 0.45]", "goal = [0.1, 0.5]"), "goal", "is the start"),
    ("expression not finite", _mutate('kind = "gaussians"', 'kind = "expression"\nexpr = "1 + sqrt(x - 0.3)"').replace(
        "base = 1.0\nhills = [ { height = 0.6, x = 0.5, y = 0.45, sigma2 = 0.03 } ]\n", ""),
     "terrain", "the surface is nan at (x, y) = (0, 0), not finite (126 of its 441 lattice points are not)"),
    ("extent reversed", _mutate("[[0.0, 1.0], [0.0, 1.0]]", "[[1.0, 0.0], [0.0, 1.0]]"), "terrain.extent", "reversed or empty"),
    ("extent empty", _mutate("[[0.0, 1.0], [0.0, 1.0]]", "[[0.0, 1.0], [0.5, 0.5]]"), "terrain.extent", "reversed or empty"),
    ("spacing too coarse", _mutate("spacing = 0.05", "spacing = 0.4"), "terrain.spacing", "too coarse for a cubic spline"),
    ("bad terrain kind", _mutate('kind = "gaussians"', 'kind = "gausians"'), "terrain.kind", "did you mean 'gaussians'"),
    ("sigma2 not positive", _mutate("sigma2 = 0.03", "sigma2 = 0.0"), "terrain.hills[0].sigma2", "must be > 0"),
    ("expression builtin", _mutate('kind = "gaussians"', 'kind = "expression"\nexpr = "__import__(1)"').replace(
        "base = 1.0\nhills = [ { height = 0.6, x = 0.5, y = 0.45, sigma2 = 0.03 } ]\n", ""),
     "terrain.expr", "'__import__' is not allowed"),
    ("wind expression attribute", BASE_CASE + '[wind]\nu = "x.real"\n', "wind.u", "Attribute is not allowed"),
    ("integrand not positive", _mutate("base = 1.0", "base = -3.0").replace("K = 0.5", "K = 0.9"),
     "terrain", "minimum on the lattice is"),
    ("wind too strong", BASE_CASE + '[wind]\nu = "1.2*x"\n', "wind", "wind speed must stay below vmax"),
    ("grid file missing", _mutate('kind = "gaussians"', 'kind = "grid"\nfile = "nope.asc"').replace(
        "extent = [[0.0, 1.0], [0.0, 1.0]]\nspacing = 0.05\nbase = 1.0\n"
        "hills = [ { height = 0.6, x = 0.5, y = 0.45, sigma2 = 0.03 } ]\n", ""),
     "terrain.file", "does not exist"),
]


@pytest.mark.parametrize("label, text, fld, needle", BAD, ids=[b[0] for b in BAD])
def test_bad_input(write_case, label, text, fld, needle):
    with pytest.raises(CaseError) as err:
        load_case(write_case(text))
    assert err.value.field == fld, str(err.value)
    assert needle in str(err.value)
    assert "\n" not in str(err.value)


def test_integrand_minimum_is_located(write_case):
    text = _mutate("base = 1.0", "base = -3.0").replace("K = 0.5", "K = 0.9")
    with pytest.raises(CaseError) as err:
        load_case(write_case(text))
    # min of 0.1 + 0.9 (-3 + hill) is at the lattice point farthest from the hill: a corner
    assert "-2.6" in str(err.value) and "(x, y) = (" in str(err.value)


ASC_HEADER = "ncols 5\nnrows 4\nxllcorner 0\nyllcorner 0\ncellsize 1\n"


@pytest.mark.parametrize("body, needle", [
    ("1 2 3 4 5\n1 2 3 4\n1 2 3 4 5\n1 2 3 4 5\n", "ragged"),
    # the second row from the top is y = 2.5 (cell centres 0.5 ... 3.5), the third column x = 2.5
    ("1 2 3 4 5\n1 2 nan 4 5\n1 2 3 4 5\n1 2 3 4 5\n", "1 of the 20 lattice points in the extent have no data, "
                                                         "at x in [2.5, 2.5] and y in [2.5, 2.5]"),
    ("1 2 3 4 5\n1 2 inf 4 5\n1 2 3 4 5\n1 2 3 4 5\n", "first at (x, y) = (2.5, 2.5)"),
    ("1 2 3 4 5\n1 2 x 4 5\n1 2 3 4 5\n1 2 3 4 5\n", "not a number"),
])
def test_bad_grid_files(tmp_path, body, needle):
    (tmp_path / "dem.asc").write_text(ASC_HEADER + body)
    data = {"K": 0.0, "start": [1.0, 1.0], "goal": [3.0, 2.0], "vehicle": {"vmax": 1.0},
            "terrain": {"kind": "grid", "file": "dem.asc"}}
    with pytest.raises(CaseError) as err:
        parse_case(data, base_dir=tmp_path)
    assert err.value.field == "terrain.file" and needle in str(err.value)


def test_non_monotonic_npz(tmp_path):
    x = np.array([0.0, 1.0, 0.5, 2.0, 3.0])
    np.savez(tmp_path / "g.npz", z=np.ones((5, 4)), x=x, y=np.arange(4.0))
    data = {"K": 0.0, "start": [1.0, 1.0], "goal": [2.0, 2.0], "vehicle": {"vmax": 1.0},
            "terrain": {"kind": "grid", "file": "g.npz"}}
    with pytest.raises(CaseError, match="not strictly monotonic"):
        parse_case(data, base_dir=tmp_path)


def test_grid_formats_agree(tmp_path):
    """The same lattice as .asc, .npz and .npy gives the same surface (the ESRI rows run north to south)."""
    xg, yg = np.arange(6.0), np.arange(5.0)
    Z = 1.0 + 0.1 * xg[:, None] + 0.02 * yg[None, :] ** 2
    rows = "\n".join(" ".join(f"{v:.17g}" for v in Z[:, j]) for j in reversed(range(yg.size)))
    (tmp_path / "g.asc").write_text("ncols 6\nnrows 5\nxllcenter 0\nyllcenter 0\ncellsize 1\n" + rows + "\n")
    np.savez(tmp_path / "g.npz", z=Z, x=xg, y=yg)
    np.save(tmp_path / "g.npy", Z)
    base = {"K": 0.0, "start": [1.0, 1.0], "goal": [4.0, 3.0], "vehicle": {"vmax": 1.0}}
    surfaces = []
    for t in ({"kind": "grid", "file": "g.asc"}, {"kind": "grid", "file": "g.npz"},
              {"kind": "grid", "file": "g.npy", "origin": [0.0, 0.0], "spacing": 1.0}):
        c = parse_case({**base, "terrain": t}, base_dir=tmp_path)
        surfaces.append(c.F)
        np.testing.assert_array_equal(c.F.xg, xg)
        np.testing.assert_allclose(c.F.Z, Z, rtol=0, atol=1e-15)
    scaled = parse_case({**base, "terrain": {"kind": "grid", "file": "g.npz", "scale_xy": 2.0,
                                             "scale_z": 3.0, "offset_z": 1.0}}, base_dir=tmp_path)
    np.testing.assert_allclose(scaled.F.xg, 2 * xg)
    np.testing.assert_allclose(scaled.F.Z, 3 * Z + 1.0)


SMOOTH_TOL = 1e-7  # relative: the sampled, 6-sigma-truncated kernel against the continuous Gaussian


def test_smoothing_damps_a_sinusoid_by_the_closed_form(tmp_path):
    """smooth = sigma: a Gaussian low-pass of the lattice. z = sin(2 pi x / lam) + (plane) keeps
    exp(-2 pi^2 sigma^2 / lam^2) of the sinusoid's amplitude (the Gaussian's Fourier transform)
    and the plane unchanged, away from the mirrored edges; in the case's length units (after
    scale_xy), before stride."""
    h, lam, sigma = 0.05, 1.0, 0.15
    xg, yg = np.arange(0.0, 6.0 + h / 2, h), np.arange(0.0, 4.0 + h / 2, h)
    X, Y = np.meshgrid(xg, yg, indexing="ij")
    Z = np.sin(2 * np.pi * X / lam) + 0.3 * X - 0.2 * Y + 1.0
    np.savez(tmp_path / "g.npz", z=Z, x=xg / 2, y=yg / 2)  # scale_xy = 2 restores the lengths
    base = {"K": 0.0, "start": [2.0, 1.5], "goal": [4.0, 2.5], "vehicle": {"vmax": 1.0}}
    c = parse_case({**base, "terrain": {"kind": "grid", "file": "g.npz", "scale_xy": 2.0, "smooth": sigma}},
                   base_dir=tmp_path)
    inner = (X > 1.0) & (X < 5.0) & (Y > 1.0) & (Y < 3.0)  # > 6 sigma from every edge
    expected = np.exp(-2 * np.pi ** 2 * sigma ** 2 / lam ** 2) * np.sin(2 * np.pi * X / lam) + 0.3 * X - 0.2 * Y + 1.0
    assert np.exp(-2 * np.pi ** 2 * sigma ** 2 / lam ** 2) == pytest.approx(0.6414, abs=1e-4)
    np.testing.assert_allclose(c.F.Z[inner], expected[inner], rtol=0, atol=SMOOTH_TOL)
    assert c.terrain.params["smooth"] == sigma
    # smoothing happens on the full lattice, before stride thins it
    c2 = parse_case({**base, "terrain": {"kind": "grid", "file": "g.npz", "scale_xy": 2.0, "smooth": sigma,
                                         "stride": 2}}, base_dir=tmp_path)
    np.testing.assert_array_equal(c2.F.Z, c.F.Z[::2, ::2])


@pytest.mark.parametrize("terrain, needle", [
    ({"kind": "grid", "file": "g.npz", "smooth": -0.1}, "terrain.smooth: must be >= 0"),
    ({"kind": "grid", "file": "g.npz", "smooth": "wide"}, "terrain.smooth: must be a number"),
    ({"kind": "grid", "file": "uneven.npz", "smooth": 0.1}, "terrain.smooth: needs an evenly spaced lattice"),
    ({"kind": "gaussians", "smooth": 0.1, "extent": [[0, 5], [0, 4]]}, "terrain.smooth: not used by kind 'gaussians'"),
])
def test_bad_smoothing(tmp_path, terrain, needle):
    np.savez(tmp_path / "g.npz", z=np.ones((6, 5)), x=np.arange(6.0), y=np.arange(5.0))
    np.savez(tmp_path / "uneven.npz", z=np.ones((6, 5)), x=np.array([0, 1, 2, 3.5, 4, 5.0]), y=np.arange(5.0))
    base = {"K": 0.0, "start": [1.0, 1.0], "goal": [4.0, 3.0], "vehicle": {"vmax": 1.0}}
    with pytest.raises(CaseError, match=needle):
        parse_case({**base, "terrain": terrain}, base_dir=tmp_path)


def test_real_dem_scaling():
    """The Jacksboro tile: 3 arc seconds is about 92.6 m north-south and 74.5 m east-west at 36.6 N."""
    from ocp import dem
    xg, yg, Z = dem.read_sample("jacksboro", "terrain.name", 1.0, 1.0)
    assert np.diff(yg).mean() == pytest.approx(6371008.8 * np.radians(0.2866666 / 343), rel=2e-3)
    assert np.diff(yg).mean() == pytest.approx(92.9, abs=0.5)
    assert np.diff(xg).mean() == pytest.approx(74.6, abs=0.5)
    assert Z.min() == 236 and Z.max() == 1076  # metres, as stored


CLI = [sys.executable, "-m", "compare.cli"]


def test_cli_validate_bad_input_exit_2(write_case):
    p = write_case(_mutate("K = 0.5", "K = 7"))
    r = subprocess.run(CLI + ["validate", str(p)], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "K: must satisfy 0 <= K <= 1" in lines[0]
    assert "Traceback" not in r.stderr


def test_cli_validate_missing_file():
    r = subprocess.run(CLI + ["validate", "two-hils"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2 and "did you mean the shipped case 'two-hills'" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_cli_validate_prints_normalised():
    import json
    r = subprocess.run(CLI + ["validate", "two-hills"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["K"] == 0.99 and d["vehicle"] == {"vmax": 1.0, "vmin": 0.2}
    assert d["surface"]["lattice"] == [101, 101]


JACKSBORO_WINDOW = """
K = 0.5
start = [10.0, 12.0]
goal = [20.0, 16.0]
[vehicle]
vmax = 0.05
[terrain]
kind = "sample"
name = "jacksboro"
extent = [[9.0, 21.0], [8.0, 20.0]]
stride = 8
"""


def test_units_are_the_cases_and_a_dems_sizes_are_checked(write_case):
    """[units] names length, altitude and time (free text, recorded by to_dict); without it a
    case is nondimensional, and a sample DEM's length_unit / scale_xy (metres) names its units;
    a declared unit of known size that is not the DEM's is one line naming the field."""
    from ocp.case import load_case
    assert load_case(write_case(BASE_CASE)).to_dict()["units"] == {"length": None, "altitude": None, "time": None}
    c = load_case(write_case(BASE_CASE + '[units]\nlength = "furlong"\ntime = "fortnight"\n'))
    assert c.units == {"length": "furlong", "altitude": None, "time": "fortnight"}  # not validated physics
    assert load_case("jacksboro").to_dict()["units"] == {"length": "km", "altitude": "km", "time": "s"}
    assert load_case(write_case(JACKSBORO_WINDOW)).units == {"length": "km", "altitude": "km", "time": None}
    # 1000 m units scaled by 1000: metres in x and y (the extent, in km, scaled alike)
    metres = JACKSBORO_WINDOW.replace("extent = [[9.0, 21.0], [8.0, 20.0]]",
                                      "extent = [[9000.0, 21000.0], [8000.0, 20000.0]]\nscale_xy = 1000.0")
    metres = metres.replace("[10.0, 12.0]", "[10000.0, 12000.0]").replace("[20.0, 16.0]", "[20000.0, 16000.0]")
    assert load_case(write_case(metres)).units["length"] == "m"
    for table, field, words in (('[units]\nlength = "m"\n', "units.length", "'m' is 1 m, but the DEM's unit"),
                                ('[units]\naltitude = "ft"\n', "units.altitude", "'ft' is 0.3048 m"),
                                ('[units]\nspeed = "m/s"\n', "units.speed", "unknown key"),
                                ('[units]\ntime = ""\n', "units.time", "must be a unit's name")):
        with pytest.raises(CaseError) as err:
            load_case(write_case(JACKSBORO_WINDOW + table))
        assert err.value.field == field and words in str(err.value), str(err.value)
        assert "\n" not in str(err.value)
