"""``tfcheck study`` on a case with hard bounds (compare.study.bounded): the orders and the
successive-difference order on sequences whose order is known, the junctions placed on a
flight-path angle whose junction is known, the closed-form plane (J exact at every even N), the
reference's error bar against an independent extrapolation, bad input, and the command end to end."""
import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from compare.cli import main
from compare.judging.oracles import for_case
from compare.study.bounded import (ReferenceMesh, bounded_orders, flight_path_arcs, junction_names,
                                   match_junctions, run_bounded_study, solve_reference)
from ocp.case import load_case

BOUNDED_CASE = "two-hills-flight-path-bound"  # the shipped case
J_TOL = 1e-9  # IPOPT's tolerance (1e-11 scaled) leaves J within ~1e-10 of the NLP's minimum (test_bounds)


def _rows(name, d, Ns, C, p, J_ref=1.0, junction_C=1e-2, junction_p=1.0):
    """Rows with J = J_ref (1 + C N^-p) exactly and one junction whose error is junction_C N^-junction_p."""
    return [{"transcription": name, "degree": d, "intervals": N, "status": "Solve_Succeeded", "same_minimum": True,
             "J": J_ref * (1 + C * N ** -p), "J_error": C * N ** -p, "tf_error": C * N ** -p,
             "junctions": [{"error": junction_C * N ** -junction_p}]} for N in Ns]


FLOORS = {"J_error": 1e-12, "tf_error": 1e-12, "junctions": [1e-9], "J_difference_rounding": 1e-12}


DIFFERENCE_ORDER_TOL = 1e-4  # D_k's denominators 1 + C N^-p (C N^-p <= 4e-4 at N = 8 below) shift
#   its successive orders from p by log((1 + C N_k+2^-p) / (1 + C N_k+1^-p)) / log 2 <= 1e-5


@pytest.mark.parametrize("p, C", [(2.0, 1e-3), (2.7, 1e-3), (6.0, 1e2)])
def test_orders_and_the_successive_difference_order_of_a_power_law(p, C):
    """J - J* = C N^-p (above the floors on N = 8-64): the error's fitted order is p; the successive
    differences D_k = |J_k+1 - J_k| / J_k+1 = C N_k^-p (1 - 2^-p) / (1 + C N_k+1^-p) on doubling
    meshes give p too, up to their denominators; the junction's order 1 is its own."""
    Ns = [8, 16, 32, 64]
    (o,) = bounded_orders(_rows("legendre", 3, Ns, C, p), FLOORS)
    assert o["J_order"] == pytest.approx(p, abs=1e-9)
    assert o["difference"]["order"] == pytest.approx(p, abs=DIFFERENCE_ORDER_TOL)
    assert all(q == pytest.approx(p, abs=DIFFERENCE_ORDER_TOL) for q in o["difference"]["successive"])
    assert o["junctions"][0]["order"] == pytest.approx(1.0, abs=1e-9)
    assert o["J_below_floor"] == []


def test_rows_within_ten_times_the_references_error_bar_are_below_the_floor():
    """With the reference's error bar at 1e-8, the rows of 1e-3 N^-4 below 1e-7 (N = 16: 1.5e-8;
    N = 32: 1e-9) certify nothing: listed below the floor, left out, too few for an order."""
    (o,) = bounded_orders(_rows("hermite-simpson", None, [4, 8, 16, 32], 1e-3, 4.0),
                          {**FLOORS, "J_error": 1e-8})
    assert o["J_below_floor"] == [16, 32] and o["J_order"] is None and "fewer than 3" in o["J_order_reason"]


def _solution(t, gamma, gmax, tf):
    """A stand-in for a DirectSolution: what flight_path_arcs reads (its bounds' flight path and tf)."""
    return SimpleNamespace(tf=tf, bounds={"flight_path_max": gmax,
                                          "flight_path": {"t": list(t), "gamma": list(gamma)}})


def test_a_junction_is_placed_where_the_off_arc_slack_extrapolates_to_zero():
    """gamma = gamma_max up to t = 0.3, then gamma_max - 1.2 (t - 0.3), on points that straddle 0.3
    unevenly: the linear extrapolation puts the junction at 0.3 exactly (to rounding), not at the
    midpoint 0.3025 of the bracketing points; the arc's start at t = 0 is no junction."""
    t = np.concatenate([np.linspace(0.0, 0.295, 60), [0.31, 0.32, 0.33, 0.5]])
    gamma = np.where(t <= 0.3, 0.2, 0.2 - 1.2 * (t - 0.3))
    (arc,) = flight_path_arcs(_solution(t, gamma, 0.2, 1.0))
    assert arc["side"] == 1 and arc["t_start"] == 0.0 and arc["bracket_end"] == [0.295, 0.31]
    assert arc["t_end"] == pytest.approx(0.3, abs=1e-12)
    assert [j["end"] for j in junction_names([arc], 1.0)] == ["exit"]


def test_a_fragmented_arc_is_matched_to_the_references_by_its_outer_ends():
    """A row whose climb came out as three pieces and whose descent as one: the climb's junctions
    are the pieces' outer ends, the descent's its own."""
    ref = [{"side": 1, "t_start": 0.1, "t_end": 0.35}, {"side": -1, "t_start": 0.66, "t_end": 0.91}]
    row = [{"side": 1, "t_start": 0.11, "t_end": 0.33}, {"side": 1, "t_start": 0.335, "t_end": 0.34},
           {"side": 1, "t_start": 0.345, "t_end": 0.352}, {"side": -1, "t_start": 0.67, "t_end": 0.9}]
    got = match_junctions(row, ref, junction_names(ref, 1.0))
    assert [g["t"] for g in got] == [0.11, 0.352, 0.67, 0.9] and [g["fragments"] for g in got] == [3, 3, 1, 1]


def _v_path(case, T):
    """Heading +alpha for the first half of T, -alpha after (cos(alpha) = sin(gamma_max) / sin(theta)):
    up the plane of flight-path-bound-plane at exactly the bound (its closed form)."""
    s, gm = case.terrain.params["slope_x"], case.formulation.flight_path_max
    alpha = math.acos(math.sin(gm) * math.sqrt(1 + s * s) / s)
    t = np.linspace(0.0, T, 401)
    chi = np.where(t < T / 2, alpha, -alpha)
    xd, yd = np.cos(chi) / math.sqrt(1 + s * s), -np.sin(chi)
    cum = lambda v: np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])  # noqa: E731
    return {"t": t, "x": case.start[0] + cum(xd), "y": case.start[1] + cum(yd), "chi": chi, "label": "V"}


def test_the_closed_form_plane_has_zero_error_at_every_even_N_and_no_order():
    """flight-path-bound-plane from the two-heading path: Legendre's J is the closed form
    dF / (V sin gamma_max) at every even N (the corner on a node), the reference's too, so every
    row's error is zero to IPOPT's tolerance, nothing lies above the floor and no order is fitted;
    the whole path is on the bound, one arc from 0 to tf, no junction."""
    case = load_case("flight-path-bound-plane")
    T = for_case(case)["J"]
    st = run_bounded_study(case, ["legendre"], [3], intervals=[4, 8, 16], start=_v_path(case, T),
                           reference=ReferenceMesh("legendre", 3, 64))
    ref = st["reference"]
    assert abs(ref["J"] - T) / T < J_TOL and ref["J_error_bar"] < J_TOL and ref["solved"]
    assert ref["junctions"] == [] and [(a["t_start"], a["t_end"]) for a in ref["arcs"]] == [(0.0, ref["tf"])]
    for r in st["rows"]:
        assert r["ipopt"] == "solved" and abs(r["J"] - T) / T < J_TOL and r["J_error"] < 2 * J_TOL
    (o,) = st["orders"]
    assert o["J_order"] is None and "above the floor" in o["J_order_reason"] and o["J_below_floor"] == [4, 8, 16]


@pytest.mark.parametrize("args, needle", [
    (["--intervals", "50,800"], "--intervals: must be at most 400 on a bounded case"),
    (["--transcriptions", "simpson"], "--transcriptions: unknown transcription 'simpson'"),
])
def test_bad_input_on_a_bounded_case_is_one_line_and_exit_2(tmp_path, capsys, args, needle):
    out = tmp_path / "study"
    assert main(["study", BOUNDED_CASE, "--out", str(out), *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.slow
def test_the_references_error_bar_covers_an_independent_extrapolation():
    """On two-hills-flight-path-bound the reference (Hermite-Simpson, N = 1600) is within its error bar
    (its change from N = 800) of the trapezoid's Richardson extrapolation from N = 800 and 1600
    (J + (J - J(N / 2)) / 3: its errors fall at order 2.00-2.04 on this case, the study's rows), an
    estimate of J* by another transcription and no reference."""
    from ocp.direct import DirectProblem
    from compare.study.bounded import best_minimum
    case = load_case(BOUNDED_CASE)
    start = best_minimum(case)
    ref = solve_reference(case, start)
    J = [DirectProblem(case, transcription="trapezoidal", intervals=N).solve(guess=start).J for N in (800, 1600)]
    richardson = J[1] + (J[1] - J[0]) / 3
    assert ref.solved and abs(ref.J - richardson) / ref.J <= ref.J_error_bar


@pytest.mark.slow
def test_the_bounded_study_end_to_end(tmp_path):
    """The command on two-hills-flight-path-bound: study.json (versioned, sorted keys), study.md
    saying whose the reference is, both figures; the trapezoid keeps its order 2 through the
    junctions (its successive orders 2.00-2.03 there); the four junctions of two arcs."""
    out = tmp_path / "s"
    assert main(["study", BOUNDED_CASE, "--out", str(out), "--transcriptions", "trapezoidal,legendre"]) == 0
    text = (out / "study.json").read_text()
    st = json.loads(text)
    from ocp.provenance import FORMAT_VERSION
    assert st["schema_version"] == FORMAT_VERSION and list(st) == sorted(st)
    assert st["kind"] == "bounded" and st["reference"]["source"] == "direct"
    assert [j["name"] for j in st["reference"]["junctions"]] == ["climb 1 entry", "climb 1 exit",
                                                                  "descent 2 entry", "descent 2 exit"]
    trap = next(o for o in st["orders"] if o["transcription"] == "trapezoidal")
    assert trap["J_order"] == pytest.approx(2.0, abs=0.1) and trap["difference"]["order"] == pytest.approx(2.0, abs=0.1)
    md = (out / "study.md").read_text()
    assert "The reference is the direct engine's own" in md and "below the floor" in md
    assert (out / "study-error-vs-N.png").stat().st_size > 0 and (out / "study-junctions-vs-N.png").stat().st_size > 0
