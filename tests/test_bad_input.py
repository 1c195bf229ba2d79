"""Bad input that is easy to let through: each is one line naming the field, exit 2.

Inputs that crashed the interpreter's machinery (a RecursionError, an OverflowError) are run in
a child process, so that a regression there cannot take the test runner down."""
import json
import subprocess
import sys

import numpy as np
import pytest

from conftest import BASE_CASE, ROOT
from ocp.case import load_case
from ocp.limits import MAX_LATTICE_POINTS
from ocp.errors import CaseError

EXPR_CASE = BASE_CASE.replace('kind = "gaussians"', 'kind = "expression"\nexpr = EXPR').replace(
    "base = 1.0\nhills = [ { height = 0.6, x = 0.5, y = 0.45, sigma2 = 0.03 } ]\n", "")

# (label, TOML value of terrain.expr, field, words of the message)
EXPRESSIONS = [
    ("overflowing power", '"1 + 10**400"', "terrain.expr", "a power of constants is not finite"),
    ("overflowing literal", '"1 + 1e400"', "terrain.expr", "is not finite (it overflows double precision)"),
    ("division of constants by zero", '"1 + 1/0"', "terrain.expr", "a quotient of constants is not finite"),
    ("deep unary minus", '"' + "-" * 1500 + '1"', "terrain.expr", "nested more than 100 levels deep"),
    ("deep calls", '"' + "exp(" * 150 + "x" + ")" * 150 + '"', "terrain.expr", "nested more than 100 levels deep"),
    ("inf in TOML for an expression", "inf", "terrain.expr", "must be finite, got inf"),
    ("nan in TOML for an expression", "nan", "terrain.expr", "must be finite, got nan"),
    ("inf named in an expression", '"1 + inf*x"', "terrain.expr", "'inf' is not finite"),
]


def test_bad_expressions_in_a_child_process(tmp_path):
    """All of them through load_case in one child; each must be a CaseError with its field."""
    files = []
    for i, (_, value, _, _) in enumerate(EXPRESSIONS):
        p = tmp_path / f"e{i}.toml"
        p.write_text(EXPR_CASE.replace("EXPR", value))
        files.append(str(p))
    code = ("import json, sys\nfrom ocp.case import load_case\nfrom ocp.errors import CaseError\nout = []\n"
            "for f in sys.argv[1:]:\n"
            "    try:\n        load_case(f); out.append(['accepted', ''])\n"
            "    except CaseError as e:\n        out.append([e.field, str(e)])\n"
            "print(json.dumps(out))\n")
    r = subprocess.run([sys.executable, "-c", code, *files], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-2000:]
    for (label, _, field, needle), (got_field, text) in zip(EXPRESSIONS, json.loads(r.stdout)):
        assert got_field == field and needle in text and "\n" not in text, (label, text)


def _mutate(old, new):
    assert old in BASE_CASE
    return BASE_CASE.replace(old, new)


PLANE = _mutate('kind = "gaussians"', 'kind = "plane"').replace(
    "base = 1.0\nhills = [ { height = 0.6, x = 0.5, y = 0.45, sigma2 = 0.03 } ]\n", "base = 1.0\n")

BAD = [
    ("spacing that cannot be held", PLANE.replace("spacing = 0.05", "spacing = 1e-300"), "terrain.spacing",
     "it cannot be held in memory"),
    ("lattice above the limit", PLANE.replace("spacing = 0.05", "spacing = 0.0005"), "terrain.spacing",
     "2001 x 2001 = 4.004e+06 points, above the limit of 1002001 (1001 x 1001): it would take about 128 s"),
    ("height near 1e308", PLANE.replace("base = 1.0", "base = 1e308"), "terrain", "1e+308 (the surface at"),
    ("slope near 1e308", PLANE.replace("base = 1.0", "base = 1.0\nslope_y = 1e200"), "terrain", "beyond 1e+100"),
    ("speed near 1e308", _mutate("vmax = 1.0", "vmax = 1e308"), "vehicle.vmax", "beyond 1e+100"),
    ("goal on the edge", _mutate("goal = [0.9, 0.45]", "goal = [1.0, 0.45]"), "goal",
     "[1.0, 0.45] is on the terrain's edge x = 1: the indirect engine's paths stop at the edge"),
    ("inf where a number belongs", _mutate("K = 0.5", "K = 0.5\nclearance = inf"), "clearance", "must be finite"),
    # the extent's diagonal is sqrt(2): 1e-3 of it is 1.414e-3, so a goal 1e-3 away is refused ...
    ("goal next to the start", _mutate("goal = [0.9, 0.45]", "goal = [0.101, 0.5]"), "goal",
     "is 0.001 from the start [0.1, 0.5], closer than 0.001 of the extent's diagonal (0.00141)"),
    ("goal 1e-13 from the start", _mutate("goal = [0.9, 0.45]", "goal = [0.1000000000001, 0.5]"), "goal",
     "closer than 0.001 of the extent's diagonal"),
    # |goal - start| = hypot(0.8, 0.05) = 0.80156 at vmax 1: no flight is shorter
    ("tf_max below any flight", _mutate("K = 0.5", "K = 0.5\ntf_max = 0.8"), "tf_max",
     "0.8 is below the shortest possible flight time 0.801561 = |goal - start| / (vmax) = 0.801561 / 1"),
    # with a uniform wind of 0.25 the ground speed reaches 1.25: the bound is 0.80156 / 1.25
    ("tf_max below any flight with wind", _mutate("K = 0.5", "K = 0.5\ntf_max = 0.64") + "[wind]\nu = 0.25\n",
     "tf_max", "0.64 is below the shortest possible flight time 0.641249 = |goal - start| / (vmax + the largest "
               "wind speed 0.25)"),
    ("fan.headings above the cap", BASE_CASE + "[fan]\nheadings = 100000000\n", "fan.headings",
     "must be in [1, 3600]"),
]


@pytest.mark.parametrize("label, text, fld, needle", BAD, ids=[b[0] for b in BAD])
def test_bad_input(write_case, label, text, fld, needle):
    with pytest.raises(CaseError) as err:
        load_case(write_case(text))
    assert err.value.field == fld, str(err.value)
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_a_goal_within_1_percent_of_the_edge_is_warned_about(write_case):
    """Within 1 % of the diagonal (0.0141 on the unit square) a warning; farther, none."""
    near = load_case(write_case(_mutate("goal = [0.9, 0.45]", "goal = [0.9, 0.005]")))
    assert near.warnings == ["goal: [0.9, 0.005] is 0.005 from the terrain's edge y = 0, closer than 1% of "
                             "the diagonal (0.0141): extremals passing it on the outer side may not be found, "
                             "as the indirect engine's paths stop at the edge before their closest approach "
                             "to it; move the goal inward or enlarge the extent"]
    assert load_case(write_case(_mutate("goal = [0.9, 0.45]", "goal = [0.9, 0.015]"))).warnings == []


@pytest.mark.slow
def test_validate_prints_the_edge_warning(write_case):
    p = write_case(_mutate("goal = [0.9, 0.45]", "goal = [0.995, 0.45]"))
    r = subprocess.run([sys.executable, "-m", "compare.cli", "validate", str(p)], capture_output=True,
                       text=True, cwd=ROOT)
    assert r.returncode == 0 and json.loads(r.stdout)["goal"] == [0.995, 0.45]
    assert r.stderr.startswith("tfcheck: warning: ") and "0.005 from the terrain's edge x = 1" in r.stderr


def test_the_lattice_limit_is_inclusive(write_case):
    """A 1001 x 1001 lattice (the limit) is accepted; its spacing is the one just refused / 2."""
    case = load_case(write_case(PLANE.replace("spacing = 0.05", "spacing = 0.001")))
    assert case.F.Z.size == MAX_LATTICE_POINTS


def _asc(tmp_path, header):
    rows = "\n".join(" ".join(str(v) for v in r) for r in np.arange(36.0).reshape(6, 6))
    (tmp_path / "g.asc").write_text(header + rows + "\n")
    return (PLANE.split("[terrain]")[0].replace("start = [0.1, 0.5]", "start = [1.0, 1.0]")
            .replace("goal = [0.9, 0.45]", "goal = [2.0, 2.0]") + '[terrain]\nkind = "grid"\nfile = "g.asc"\n')


@pytest.mark.parametrize("cellsize", ["0", "-0.5"])
def test_esri_cellsize_not_positive_names_cellsize(tmp_path, write_case, cellsize):
    text = _asc(tmp_path, f"ncols 6\nnrows 6\nxllcorner 0\nyllcorner 0\ncellsize {cellsize}\n")
    with pytest.raises(CaseError, match=r"terrain.file \(header cellsize\): cellsize must be a positive number"):
        load_case(write_case(text))


def test_stride_leaving_too_few_points_names_stride(tmp_path, write_case):
    text = _asc(tmp_path, "ncols 6\nnrows 6\nxllcorner 0\nyllcorner 0\ncellsize 0.5\n")
    load_case(write_case(text))
    with pytest.raises(CaseError) as err:
        load_case(write_case(text + "stride = 2\n"))
    assert err.value.field == "terrain.stride" and "2 leaves 3 lattice points along x" in str(err.value)


def test_byte_order_mark_is_accepted(tmp_path):
    text = (ROOT / "ocp" / "cases" / "flat.toml").read_text()
    p = tmp_path / "bom.toml"
    p.write_bytes(b"\xef\xbb\xbf" + text.encode())
    assert load_case(p).to_dict() == load_case("flat").to_dict()


@pytest.mark.parametrize("changes, outcome", [
    ({"K.x": 1}, "K: is not a table, so 'K.x' cannot be set"),
    ({"vehicle.vmax.fast": 2}, "vehicle.vmax: is not a table"),
    ({"terrain.nope": 1}, "terrain.nope: unknown key"),
    ({"nope.deeper": 1}, "nope: unknown key"),
    ({"": 1}, "changes: '' is not a dotted key"),
    ({"goal": (0.5, 0.25)}, None),  # a tuple for a list: accepted
    ({"terrain.hills": ({"height": 0.2, "x": 0.5, "y": 0.5, "sigma2": 0.1},)}, None),
])
def test_load_case_changes_are_case_errors_or_accepted(changes, outcome):
    if outcome is None:
        case = load_case("two-hills", changes)
        key, value = next(iter(changes.items()))
        assert case.goal == (0.5, 0.25) if key == "goal" else case.terrain.params["hills"][0]["height"] == 0.2
        return
    with pytest.raises(CaseError) as err:
        load_case("two-hills", changes)
    assert str(err.value) == f"two-hills: {outcome}" or str(err.value).startswith(f"two-hills: {outcome}")


@pytest.mark.slow
@pytest.mark.parametrize("label", ["deep unary minus", "overflowing power", "inf in TOML for an expression"])
def test_cli_bad_expressions_exit_2(tmp_path, label):
    _, value, field, needle = next(e for e in EXPRESSIONS if e[0] == label)
    p = tmp_path / "c.toml"
    p.write_text(EXPR_CASE.replace("EXPR", value))
    r = subprocess.run([sys.executable, "-m", "compare.cli", "validate", str(p)], capture_output=True,
                       text=True, cwd=ROOT)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert f"{field}: " in r.stderr and needle in r.stderr


@pytest.mark.parametrize("text", [_mutate("goal = [0.9, 0.45]", "goal = [0.10142, 0.5]"),
                                  _mutate("K = 0.5", "K = 0.5\ntf_max = 0.6413") + "[wind]\nu = 0.25\n",
                                  BASE_CASE + "[fan]\nheadings = 3600\n"])
def test_just_inside_each_geometric_bound_is_accepted(write_case, text):
    load_case(write_case(text))
