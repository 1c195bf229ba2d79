"""``tfcheck study``: the fitted orders, the exclusion of rows on another minimum, the files it
writes and its bad input."""
import json
import math

import numpy as np
import pytest

from compare.cli import main
from compare.study.convergence import check_options, default_intervals, orders
from compare.study.orders import asymptotic_range, successive_orders


def _rows(name, d, Ns, C, p, other=(), status="Solve_Succeeded"):
    """Rows with J_error = C N^-p exactly (and the path errors and costates C N^-(p - 1)), the N
    in ``other`` on another minimum with a wild error."""
    out = []
    for N in Ns:
        far = N in other
        e, ep = (0.3, 0.2) if far else (C * N ** -p, C * N ** -(p - 1))
        out.append({"transcription": name, "degree": d, "intervals": N, "success": True, "same_minimum": not far,
                    "status": status, "J_error": e, "J_difference": e, "tf_error": e, "path_error": ep,
                    "path_geometric_error": ep, "costate_error": ep})
    return out


def test_asymptotic_range_of_a_power_law_with_a_pre_asymptotic_row_and_a_floor():
    """e = 1e-3 N^-4 from N = 8 on, a coarse N = 4 row far off the law (pre-asymptotic), and two
    rows at the 1e-12 floor: the range is 8-64 (64: 2.4e-11, at least 10x the floor), the order
    exactly 4; the coarse row and the floor rows stay out."""
    N = [4, 8, 16, 32, 64, 128, 256]
    e = [5e-4] + [1e-3 * n ** -4.0 for n in N[1:5]] + [2e-12, 1.5e-12]
    fit = asymptotic_range(N, e, 1e-12)
    assert fit["N_range"] == [8, 64] and fit["points"] == 4 and fit["reason"] is None
    assert fit["order"] == pytest.approx(4.0, abs=1e-12)
    p = successive_orders(N, e)
    assert p[0] == pytest.approx(math.log2(5e-4 / (1e-3 * 8 ** -4.0)), rel=1e-12)  # 7.0: outside the band
    assert p[1:4] == pytest.approx([4.0, 4.0, 4.0], abs=1e-12)
    # a least-squares slope over every row above the floor would have been bent by the coarse row
    naive = -np.polyfit(np.log(N[:6]), np.log(e[:6]), 1)[0]
    assert abs(naive - 4.0) > 0.3


def test_an_oscillating_sequence_has_no_asymptotic_range():
    """Errors that rise and fall, as on a spline terrain (two-hills, Radau: 6.0e-9 at N = 16,
    5.7e-8 at N = 32): no three successive meshes agree, the order is None with the reason."""
    N = [8, 16, 32, 64, 128]
    e = [4e-7, 6.0e-9, 5.7e-8, 3e-9, 8e-10]
    fit = asymptotic_range(N, e, 1e-12)
    assert fit["order"] is None and fit["N_range"] is None
    assert "no 3 successive meshes whose orders agree within 0.3" in fit["reason"]
    assert "the error rises between some meshes" in fit["reason"]


def test_too_few_meshes_above_the_floor_is_no_range():
    """Legendre d = 3 on zermelo-shear with the old default meshes: at the floor by N = 8."""
    fit = asymptotic_range([8, 16, 32, 64, 128], [3e-10, 2e-14, 3.5e-14, 5.6e-14, 7e-14], 1e-12)
    assert fit["order"] is None and fit["points"] == 1
    assert fit["reason"].startswith("1 of 5 meshes") and "fewer than 3" in fit["reason"]


def test_rows_on_another_minimum_or_acceptable_are_excluded_from_the_fit():
    rows = _rows("trapezoidal", None, (8, 16, 32, 64), 1e-2, 2, other=(16,))
    o = orders(rows)[0]
    assert o["J_order"] == pytest.approx(2.0, abs=1e-12) and o["path_order"] == pytest.approx(1.0, abs=1e-12)
    assert o["rows_excluded"] == 1 and o["J_points"] == 3 and o["J_theory"] == 2 and o["path_theory"] == 2
    assert [p["N"] for p in o["successive"]] == [[8, 16], [16, 32], [32, 64]]
    assert o["successive"][2]["J"] == pytest.approx(2.0, abs=1e-12)
    # mixed in, the wild row would have bent the slope
    naive = -np.polyfit(np.log([8, 16, 32, 64]), np.log([r["J_error"] for r in rows]), 1)[0]
    assert abs(naive - 2.0) > 0.5
    acc = _rows("trapezoidal", None, (8, 16, 32, 64), 1e-2, 2)
    acc[-1]["status"] = "Solved_To_Acceptable_Level"  # IPOPT's acceptable level: marked, not fitted
    o = orders(acc)[0]
    assert o["rows_excluded"] == 1 and o["J_N_range"] == [8, 32]


def test_theory_columns_say_where_the_literature_gives_none():
    o = {x["transcription"]: x for x in orders(_rows("radau", 3, (8, 16, 32), 1e-2, 5)
                                               + _rows("legendre", 3, (8, 16, 32), 1e-2, 6))}
    assert (o["legendre"]["tf_theory"], o["legendre"]["costate_theory"]) == (6, 4)
    assert o["radau"]["tf_theory"] is None and o["radau"]["costate_theory"] is None
    assert o["radau"]["tf_theory_source"].startswith("none known") and "Hager" in o["radau"]["tf_theory_source"]


def test_default_meshes_per_transcription_and_degree():
    assert default_intervals("trapezoidal", None) == (16, 32, 64, 128, 256)
    assert max(default_intervals("legendre", 3)) < max(default_intervals("legendre", 2))  # high orders: coarse
    assert check_options(["radau"], [3], None)[2] is None


@pytest.mark.parametrize("args, needle", [
    (["--transcriptions", "trapezoidal,simpson"], "--transcriptions: unknown transcription 'simpson'"),
    (["--intervals", "8,0,16"], "--intervals: must be integers >= 1, got 0"),
    (["--intervals", "8,x"], "--intervals: must be a comma list of integers, got 'x'"),
    (["--degrees", "0"], "--degrees: must be an integer in [1, 7] for legendre, got 0"),
    (["--degrees", "8"], "--degrees: must be an integer in [1, 7] for legendre, got 8"),
])
def test_bad_input_is_one_line_and_exit_2_before_anything_runs(tmp_path, capsys, args, needle):
    out = tmp_path / "study"
    assert main(["study", "zermelo-shear", "--out", str(out), *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err and "Traceback" not in err
    assert not out.exists()  # nothing written, not even the folder


@pytest.mark.slow
def test_study_end_to_end_on_zermelo_shear(tmp_path):
    """The command on a shipped closed-form case: study.json (versioned, sorted keys), study.md,
    two PNGs; J_error recomputed from each row's J and the truth's J; the truth is the closed
    form to 1e-12; the fitted orders are theory's within 0.15 where the errors are above the floors."""
    from compare.judging import oracles
    from ocp.case import load_case
    out = tmp_path / "s"
    assert main(["study", "zermelo-shear", "--out", str(out), "--intervals", "4,8,16,32",
                 "--degrees", "2"]) == 0
    text = (out / "study.json").read_text()
    st = json.loads(text)
    from ocp.provenance import FORMAT_VERSION
    assert st["schema_version"] == FORMAT_VERSION and list(st) == sorted(st)
    for k in ("case", "truth", "rows", "orders", "indirect", "provenance"):
        assert k in st
    o = oracles.for_case(load_case("zermelo-shear"))
    assert abs(st["truth"]["J"] - o["J"]) < 1e-12 * o["J"] and st["truth"]["source"] == "indirect"
    assert len(st["rows"]) == 4 * 4
    for r in st["rows"]:
        for k in ("transcription", "degree", "intervals", "variables", "J", "tf", "J_error", "tf_error",
                  "path_error", "path_geometric_error", "costate_error", "hamiltonian_max_abs", "solve_time",
                  "iterations", "status", "ipopt", "same_minimum"):
            assert k in r
        assert r["same_minimum"] and r["success"] and r["ipopt"] == "solved"
        assert r["path_geometric_error"] <= r["path_error"] * (1 + 1e-9)  # the nearest point is no farther
        assert r["J_error"] == pytest.approx(abs(r["J"] - st["truth"]["J"]) / st["truth"]["J"], rel=1e-9, abs=1e-16)
        assert (r["degree"] is None) == (r["transcription"] in ("trapezoidal", "hermite-simpson"))
    by = {(x["transcription"], x["degree"]): x for x in st["orders"]}
    for key, (pJ, pp) in {("trapezoidal", None): (2, 2), ("hermite-simpson", None): (4, 4),
                          ("legendre", 2): (4, 3), ("radau", 2): (3, 3)}.items():
        assert abs(by[key]["J_order"] - pJ) < 0.15 and abs(by[key]["path_order"] - pp) < 0.15, by[key]
        assert by[key]["J_theory"] == pJ and by[key]["path_theory"] == pp
    km = [r for r in st["indirect"]["rows"] if r["integrator"] == "kutta-merson"]
    ad = [r for r in st["indirect"]["rows"] if r["integrator"] == "adaptive"]
    assert km and ad and all(r["success"] for r in km + ad)
    assert abs(st["indirect"]["order"]["J_order"] - 4) < 0.3  # Merson's method is fourth order
    assert st["cold_starts"]["rows"] and all(r["starts"] == len(st["cold_starts"]["starts"])
                                             for r in st["cold_starts"]["rows"])
    md = (out / "study.md").read_text()
    assert "truth" in md and "| trapezoidal |" in md and "theory" in md
    for f in st["figures"].values():
        assert (out / f).stat().st_size > 10000 and f in md


@pytest.mark.slow
def test_a_forced_row_on_the_mirror_minimum_is_marked_and_left_out(tmp_path):
    """One hill on the start-goal line: two mirror minima with the same J. A solve started on the
    side away from the truth lands on the other one: its J error is rounding-level (equal J)
    but its path is far, so it is marked other and the fit is the same as without it."""
    from compare.study.convergence import Truth, direct_row
    from ocp.case import parse_case
    from ocp.direct import bent_guess
    c = parse_case({"name": "one-hill", "K": 0.99, "start": [0.1, 0.5], "goal": [0.9, 0.5],
                    "vehicle": {"vmax": 1.0},
                    "terrain": {"kind": "gaussians", "extent": [[0, 1], [0, 1]], "spacing": 0.02, "base": 1.0,
                                "exact": True, "hills": [{"height": 0.6, "x": 0.5, "y": 0.5, "sigma2": 0.03}]}})
    truth = Truth(c)
    side = 1.0 if np.mean(truth.extremal.path["y"]) > 0.5 else -1.0
    rows = [direct_row(c, truth, "hermite-simpson", None, N) for N in (8, 16, 32)]
    forced = direct_row(c, truth, "hermite-simpson", None, 24, guess=bent_guess(c, -0.3 * side))
    assert all(r["same_minimum"] for r in rows)
    assert not forced["same_minimum"] and forced["success"] and forced["path_error"] > 0.02
    assert forced["J_error"] < 1e-4  # the mirror image costs the same, to the discretisation error
    with_it, without = orders(rows + [forced])[0], orders(rows)[0]
    assert with_it["J_order"] == without["J_order"] and with_it["rows_excluded"] == 1
    assert math.isfinite(without["J_order"])


@pytest.mark.slow
def test_default_study_on_the_smooth_flank_case_reaches_theory(tmp_path):
    """two-hills-flank (closed-form terrain, goal 0.20 higher than the start): with the default
    meshes every transcription has an asymptotic range and its fitted J order (and tf order, where
    the literature gives one) is within 0.3 of theory: trapezoidal 2, Hermite-Simpson 4, Legendre
    2d = 6, Radau 2d - 1 = 5 (d = 3, the default) and 3 (d = 2, whose 2d - 1 term the nearly level
    two-hills hides); the geometric path order within 0.3 of d + 1 or 2, 4."""
    out = tmp_path / "s"
    assert main(["study", "two-hills-flank", "--out", str(out)]) == 0
    st = json.loads((out / "study.json").read_text())
    from compare.study.convergence import run_study
    from ocp.case import load_case
    d2 = run_study(load_case("two-hills-flank"), transcriptions=["radau"], degrees=[2], cold_starts=False)
    theory = {("trapezoidal", None): 2, ("hermite-simpson", None): 4, ("legendre", 3): 6, ("radau", 3): 5,
              ("radau", 2): 3}
    got = {(o["transcription"], o["degree"]): o for o in st["orders"] + d2["orders"]}
    assert set(got) == set(theory)
    for key, pJ in theory.items():
        o = got[key]
        assert o["J_theory"] == pJ and o["J_order"] is not None, o["J_order_reason"]
        assert abs(o["J_order"] - pJ) <= 0.3, (key, o["J_order"], o["J_N_range"])
        assert o["tf_theory"] is None or abs(o["tf_order"] - o["tf_theory"]) <= 0.3, (key, o["tf_order"])
        assert abs(o["path_geometric_order"] - o["path_theory"]) <= 0.3, (key, o["path_geometric_order"])
    assert all(r["same_minimum"] and r["ipopt"] == "solved" for r in st["rows"])
    assert not st["terrain"]["spline"] and "Remedy" not in (out / "study.md").read_text()


def _brachistochrone(start=None):
    """The shipped brachistochrone (Eq. 16 at K = 0 on a tilted plane: a cycloid, closed form in
    compare.judging.oracles), its start moved when given (the oracle takes any two points)."""
    import tomllib
    from ocp.case import SHIPPED_DIR, parse_case
    data = tomllib.loads((SHIPPED_DIR / "brachistochrone.toml").read_text())
    if start is not None:
        data["start"] = start
    return parse_case(data)


def test_the_straight_segment_is_exact_for_every_transcription_so_no_order_is_fitted():
    """flight-path-plane (the penalty 0.5 gamma^2 on a plane, K = 0): the optimum is the straight
    segment at constant heading, so x, y are linear in t and every transcription reproduces it:
    each row's J is the closed form's to rounding (1e-12: IPOPT's tolerance 1e-11 on the scaled
    cost; measured 0 to 7e-15 on N = 4-256), nothing lies 10x above the floor, and the study says
    so instead of fitting an order. The study records the case's formulation."""
    from compare.judging import oracles
    from compare.study.convergence import run_study
    from ocp.case import load_case
    case = load_case("flight-path-plane")
    st = run_study(case, transcriptions=["trapezoidal"], intervals=[4, 8, 16], cold_starts=False)
    J = oracles.for_case(case)["J"]
    assert all(abs(r["J"] - J) <= 1e-12 * J and r["same_minimum"] for r in st["rows"])
    o = st["orders"][0]
    assert o["J_order"] is None and "fewer than 3" in o["J_order_reason"]
    f = st["formulation"]
    assert f["variants"] == ["flight_path"] and f["penalties"] == {"flight_path": 0.5}
    assert f["smooth_running_cost"] and f["kink"] is None and "0.5 gamma^2" in f["problem"]


# The asymptotic ranges of the brachistochrone, per transcription: meshes coarse enough that the
# high orders stay 10x above the floor (Legendre d = 3 is at 3.5e-10 by N = 8), each with at
# least 3 meshes in the asymptotic range (measured: trapezoidal 1.97 over 8-128, Hermite-Simpson
# 3.99 over 4-64, Legendre d = 3 5.83 over 3-8, Radau d = 3 5.09 over 3-16, d = 2 2.97 over 4-64)
BRACHISTOCHRONE_MESHES = {("trapezoidal", None): [8, 16, 32, 64, 128], ("hermite-simpson", None): [4, 8, 16, 32, 64],
                          ("legendre", 3): [3, 4, 6, 8, 12], ("radau", 3): [3, 4, 6, 8, 12, 16],
                          ("radau", 2): [4, 8, 16, 32, 64]}
THEORY_J = {("trapezoidal", None): 2, ("hermite-simpson", None): 4, ("legendre", 3): 6, ("radau", 3): 5,
            ("radau", 2): 3}  # Hager (2000), Bonnans & Laurent-Varin (2006): 2, 4, 2d, 2d - 1
ORDER_TOL = 0.3  # the flank study's tolerance: the asymptotic range's successive orders agree within
#   ORDER_BAND = 0.3, so their least-squares slope lies within it; it still tells 2d - 1 from 2d


@pytest.mark.slow
def test_constant_energy_keeps_the_theory_orders_on_the_brachistochrone():
    """Eq. (16) is smooth: on the brachistochrone every transcription reaches its theory order
    of J (and of tf, where the literature gives one), within ORDER_TOL, the errors measured
    against a truth that is the cycloid's closed-form time to 1e-12. The start is moved to
    x = 0.3: the shipped case's ends lie at the same height, the cycloid is symmetric and Radau's
    h^(2d - 1) term cancels (measured there: d = 3 5.97, d = 2 3.94, i.e. 2d, as on two-hills)."""
    from compare.judging import oracles
    from compare.study.convergence import run_study
    case = _brachistochrone(start=[0.3, 0.1])
    exact = oracles.for_case(case)
    assert exact is not None and exact["J"] == exact["tf"]  # K = 0: J is the time
    got = {}
    for (t, d), Ns in BRACHISTOCHRONE_MESHES.items():
        st = run_study(case, transcriptions=[t], degrees=[d or 3], intervals=Ns, cold_starts=False)
        assert abs(st["truth"]["J"] - exact["J"]) <= 1e-12 * exact["J"]
        assert st["formulation"]["variants"] == ["energy"] and st["formulation"]["smooth_running_cost"]
        got[t, d] = st["orders"][0]
    for key, pJ in THEORY_J.items():
        o = got[key]
        assert o["J_order"] is not None, (key, o["J_order_reason"])
        assert abs(o["J_order"] - pJ) <= ORDER_TOL, (key, o["J_order"], o["J_N_range"])
        if o["tf_theory"] is not None:
            assert abs(o["tf_order"] - pJ) <= ORDER_TOL, (key, o["tf_order"])


@pytest.mark.slow
def test_the_truth_of_a_kinked_penalty_is_integrated_adaptively():
    """two-hills-flight-path-excess (the exterior penalty, C^1 at |gamma| = 0.2): Kutta-Merson at
    fixed steps integrates through the kink unaligned and its path is erratic (6.7e-3 of the
    diagonal off at 20000 steps), so the truth's path comes from the adaptive integrator; its
    own check, against rtol 1e-14, is then within 1e-8 of the diagonal (measured 5.0e-11) and its
    J within 1e-10 (measured 1.0e-13): the floors are the truth's, not the fixed steps' 1.6e-4.
    The study records the kink."""
    from compare.study.convergence import Truth, floors_for, formulation_record
    from ocp.case import load_case
    case = load_case("two-hills-flight-path-excess")
    truth = Truth(case)
    ch = truth.checks
    assert "path_change_at_2x_steps" not in ch and ch["path_change_at_rtol_1e-14"] < 1e-8
    assert ch["J_fine_path_rel"] < 1e-10 and truth.to_json()["fine_path"]["integrator"] == "adaptive"
    assert floors_for(ch)["J_error"] < 1e-9
    f = formulation_record(case)
    assert not f["smooth_running_cost"] and "C^1" in f["kink"] and f["variants"] == ["flight_path_excess"]
