"""The indirect engine on a bounded case by penalty continuation (indirect.continuation), the
Richardson extrapolation of J(w) to the bound (compare.judging.extrapolation) and the verdict of
the penalty against the hard bound (compare.judging.bounded).

Closed forms first: J(w) = J_con - c h / (1 + a h), h = 1/w, has every power of h; the polynomial
through n of its points errs at h = 0 by exactly (c / a^2) prod(-h_i) / (z prod(z - h_i)), z = -1/a
(the interpolation error of 1/(z - h)), which the extrapolation must reproduce. Then the real case
(two-hills, K = 0.99, |gamma| <= 0.2): J(w) rising toward J_con, the largest violation falling as
1/w, and J_con against an independent estimate: to first order in 1/w the gap J_con - J(w) is the
penalty the path pays, w integral of max(0, |gamma| - gamma_max)^2 dt (at the penalty minimum
x_w = x* + d, the violation is mu / 2w and J(w) = J_con - mu^2 / 4w, the penalty paid mu^2 / 4w)."""
import math

import numpy as np
import pytest

from compare.judging.bounded import judge_bounded
from compare.judging.extrapolation import ORDER_TOL, richardson
from compare.tolerances import DEFAULT, Tolerances
from indirect.continuation import NOT_COMPARABLE, RESOLVED, excess, solve_continuation
from ocp.case import load_case
from ocp.errors import CaseError

CASE = "two-hills-flight-path-bound"
WEIGHTS = (10.0, 100.0, 1e3, 1e4)  # where the default tolerance stops on this case
SLOPE_TOL = 0.05  # |slope + 1| of log(violation) against log(w) over the four weights: the 1/w^2 term still
#   shows at w = 10 (measured slope -0.975 over all four, -0.995 over the last three)
PAID_TOL = 10.0  # the first-order identity gap = penalty paid holds to O(1/w) relative: allowed 10/w
#   (measured 2.2e-4 at w = 1e4)


# ---------------------------------------------------------------- Richardson, closed forms
def _rational(J_con, c, a, weights):
    return [J_con - c * (1 / w) / (1 + a / w) for w in weights]


@pytest.mark.parametrize("n", [3, 4, 5])
def test_richardson_recovers_a_rational_sequence_to_its_predicted_error(n):
    J_con, c, a = 1.5, 0.7, 3.0
    ws = [10.0 ** (k + 1) for k in range(n)]
    ex = richardson(ws, _rational(J_con, c, a, ws))
    z, hs = -1.0 / a, [1.0 / w for w in ws]
    predicted = (c / a ** 2) * math.prod(-h for h in hs) / (z * math.prod(z - h for h in hs))
    assert ex.resolved
    assert ex.estimate - J_con == pytest.approx(predicted, rel=1e-6, abs=1e-15)
    assert abs(ex.estimate - J_con) <= ex.error  # the bar covers the true error


@pytest.mark.parametrize("label, values", [
    ("log w", lambda w: math.log(w)),
    ("w", lambda w: w),
    ("sqrt w", lambda w: -1.0 / math.sqrt(w)),  # converges, but as w^(-1/2): not Eq. (1)
])
def test_a_sequence_not_approaching_as_1_over_w_is_unresolved(label, values):
    ws = [10.0, 100.0, 1e3, 1e4]
    ex = richardson(ws, [values(w) for w in ws])
    assert not ex.resolved and ex.estimate is None and ex.error is None
    assert "do not fall as 1/w" in ex.reason
    assert abs(ex.orders[-1] - 1.0) > ORDER_TOL


def test_a_sequence_that_is_not_monotone_is_unresolved():
    ws = [10.0, 100.0, 1e3, 1e4]
    ex = richardson(ws, [1.0 + (-1) ** k / w for k, w in enumerate(ws)])
    assert not ex.resolved and "not monotone" in ex.reason


def test_two_weights_are_unresolved_and_bad_weights_refused():
    assert not richardson([10.0, 100.0], [1.0, 1.1]).resolved
    with pytest.raises(ValueError, match="increasing"):
        richardson([100.0, 10.0, 1e3], [1.0, 1.1, 1.2])


# ---------------------------------------------------------------- the real case
@pytest.fixture(scope="module")
def cont():
    return solve_continuation(load_case(CASE), weights=WEIGHTS, extrapolate=richardson)


def test_the_continuation_resolves_and_J_rises_toward_J_con(cont):
    assert cont.status == RESOLVED and cont.success, cont.message
    best = cont.families[cont.best_family]
    assert [m.weight for m in best.members] == list(WEIGHTS)
    for f in cont.families:
        Js = [m.J for m in f.members]
        assert all(b > a for a, b in zip(Js, Js[1:])), f.index
        if f.extrapolation is not None and f.extrapolation.resolved:
            assert Js[-1] < f.extrapolation.estimate  # J(w) <= J_con: a path keeping the bound pays no penalty


def test_the_largest_violation_falls_as_1_over_w(cont):
    best = cont.families[cont.best_family]
    w = np.array([m.weight for m in best.members])
    v = np.array([m.max_violation for m in best.members])
    assert np.all(v > 0)
    slope = np.polyfit(np.log(w), np.log(v), 1)[0]
    assert abs(slope + 1.0) <= SLOPE_TOL, slope


def test_the_next_extrapolation_lies_within_the_previous_bar(cont):
    best = cont.families[cont.best_family]
    ws, Js = [m.weight for m in best.members], [m.J for m in best.members]
    prev = richardson(ws[:3], Js[:3], noise=1e-10 * Js[2])
    assert prev.resolved and cont.extrapolation.resolved
    assert abs(cont.extrapolation.estimate - prev.estimate) <= prev.error
    assert cont.extrapolation.error < prev.error


def test_J_con_against_the_penalty_paid(cont):
    """J(w) + w int e^2 dt estimates J_con to O(1/w) (the module docstring), independently of the sequence."""
    best = cont.families[cont.best_family]
    e = cont.final.extremals[best.last.extremal]
    exc, _ = excess(cont.final_case, e.path, cont.flight_path_max)
    w = best.last.weight
    paid = w * np.trapezoid(np.maximum(exc, 0.0) ** 2, np.asarray(e.path["t"]))
    ex = cont.extrapolation
    assert abs(best.last.J + paid - ex.estimate) <= ex.error + PAID_TOL * paid / w


def test_the_exceedance_arcs_converge_as_the_weight_grows(cont):
    """The arcs where |gamma| > gamma_max at successive weights: the same sides, their ends moving
    less and less (tenfold per decade measured; at least fivefold asked)."""
    best = cont.families[cont.best_family]
    arcs = [m.arcs for m in best.members]
    assert all([a["side"] for a in x] == [a["side"] for a in arcs[0]] for x in arcs)
    moves = [max(max(abs(a["t_start"] - b["t_start"]), abs(a["t_end"] - b["t_end"])) for a, b in zip(x, y))
             for x, y in zip(arcs, arcs[1:])]
    assert all(m2 * 5 <= m1 for m1, m2 in zip(moves, moves[1:])), moves


def test_heading_bounds_are_not_comparable():
    case = load_case(CASE, {"constraints.heading": [-1.5, 1.5]})
    r = solve_continuation(case, extrapolate=richardson)
    assert r.status == NOT_COMPARABLE and not r.success and r.weights == []
    assert "not comparable" in r.message and r.to_json()["extremals"] == []


def test_a_case_without_a_bound_and_an_unknown_option_are_refused():
    with pytest.raises(ValueError, match="no flight-path bound"):
        solve_continuation(load_case("two-hills"))
    with pytest.raises(ValueError, match="unknown option 'weight'"):
        solve_continuation(load_case(CASE), weight=(10.0,))


def test_continuation_options_on_an_unbounded_case_are_bad_input():
    from compare.run import run_case
    with pytest.raises(CaseError, match="apply only to a case with hard bounds"):
        run_case("two-hills", engine_options={"engines": ["indirect"], "indirect": {"weights": [10.0, 100.0]}},
                 report_options=None)


# ---------------------------------------------------------------- the verdict, on synthetic direct sections
def _direct(section, J_rel_est, J_shift=0.0, families=None):
    """A bounded direct section whose solutions are the continuation's extremals at the largest
    weight (their paths, costates and arcs), at J_con (1 + J_shift) with the error estimate given."""
    cont = section["continuation"]
    fams = {f["index"]: f for f in cont["families"]}
    sols = []
    for e in section["extremals"]:
        f = fams[e["family"]]
        if not e["local_min"] or (families is not None and f["index"] not in families):
            continue
        J_con = f["extrapolation"]["estimate"]
        arcs = [{**a, "t_start_err": 0.0, "t_end_err": 0.0} for a in f["members"][-1]["arcs"]]
        sols.append({"success": True, "J": J_con * (1 + J_shift), "tf": e["tf"], "path": e["path"],
                     "costates": e["costates"], "error_estimate": {"J_rel": J_rel_est}, "is_local_min": True,
                     "hamiltonian_max_abs": 0.0, "status": "Solve_Succeeded",
                     "bounds": {"flight_path_max": cont["flight_path_max"], "arcs": arcs,
                                "multipliers": {"t": e["penalty"]["t"], "gamma": e["penalty"]["multiplier"]},
                                "max_violation_between_points": 0.0}})
    return {"success": True, "status": 0, "solutions": sols, "warm_starts": []}


@pytest.fixture(scope="module")
def section(cont):
    return cont.to_json()


def _judge(section, direct, tol=DEFAULT):
    case = load_case(CASE)
    return judge_bounded(section, direct, tol, case.diagonal, case.hamiltonian_scale)


def test_the_verdict_agrees_within_the_bars(section):
    """Global agrees; the minima are unresolved for the one family whose extrapolation's bar exceeds
    the tolerance (born at w = 100: three weights, a bar of 2e-5 relative), and for it alone."""
    cmp = _judge(section, _direct(section, 1e-9))
    assert cmp["verdicts"]["global"]["verdict"] == "agree", cmp["verdicts"]
    fams = section["continuation"]["families"]
    wide = [f["index"] for f in fams
            if f["lost"] is None and f["extrapolation"]["error"] > DEFAULT.J_rel * f["extrapolation"]["estimate"]]
    minima = cmp["verdicts"]["minima"]
    assert minima["verdict"] == "unresolved" and len(minima["reasons"]) == len(wide) == 1
    assert f"family {wide[0]}:" in minima["reasons"][0] and "error bar" in minima["reasons"][0]
    pair = cmp["bounded"]["pairs"][0]
    assert pair["costate_gap_away_from_junctions"] == 0.0 and pair["junctions"][-1]["distance"] == 0.0


def test_junction_times_beyond_their_error_bars_are_noted_not_judged(section):
    """Direct arcs ending 4e-3 earlier than the penalty's with error bars of 5e-4 (what an arc
    rule by a slack too tight for the interior point's gives near a junction, where the multiplier
    falls to 0): a note naming the distance, the verdicts unchanged."""
    d = _direct(section, 1e-9)
    sol = d["solutions"][0]
    sol["bounds"]["arcs"] = [{**a, "t_end": a["t_end"] - 4e-3, "t_start_err": 5e-4, "t_end_err": 5e-4}
                             for a in sol["bounds"]["arcs"]]
    cmp = _judge(section, d)
    assert cmp["verdicts"]["global"]["verdict"] == "agree"
    assert cmp["bounded"]["pairs"][0]["junctions"][-1]["distance"] == pytest.approx(4e-3, rel=1e-9)
    assert len(cmp["notes"]) == 1 and "junction times lie up to 0.004" in cmp["notes"][0]


def test_the_verdict_disagrees_beyond_the_bars(section):
    cmp = _judge(section, _direct(section, 1e-9, J_shift=1e-5))  # ten times J_rel, far beyond the bars
    assert cmp["verdicts"]["global"]["verdict"] == "disagree"
    assert cmp["verdict"] == "disagree"


def test_a_direct_J_below_the_penalty_lower_bound_disagrees(section):
    J_pen = section["extremals"][0]["J"]
    d = _direct(section, 1e-9)
    d["solutions"][0]["J"] = J_pen * (1 - 1e-4)
    cmp = _judge(section, d)
    assert cmp["verdicts"]["global"]["verdict"] == "disagree"
    assert "lower bound" in cmp["verdicts"]["global"]["reasons"][0]


@pytest.mark.parametrize("J_rel_est, tol", [
    (1e-9, Tolerances(J_rel=1e-9)),  # the extrapolation's bar (2.8e-8 relative) exceeds the tolerance
    (1e-5, DEFAULT),  # the direct engine's own bar exceeds it
])
def test_the_verdict_is_unresolved_when_a_bar_exceeds_the_tolerance(section, J_rel_est, tol):
    cmp = _judge(section, _direct(section, J_rel_est), tol)
    g = cmp["verdicts"]["global"]
    assert g["verdict"] == "inconclusive" and g["reasons"][0].startswith("unresolved")


def test_a_family_without_a_direct_minimum_is_incomplete(section):
    cmp = _judge(section, _direct(section, 1e-9, families={section["continuation"]["best_family"]}))
    assert cmp["verdicts"]["global"]["verdict"] == "agree"
    assert cmp["verdicts"]["minima"]["verdict"] == "incomplete"


def test_a_lost_family_is_no_missing_minimum(section):
    """A family lost between two weights (its last J(w) short of the bound's) is no evidence of a
    bounded minimum the direct engine missed: the minima are unresolved, not incomplete."""
    import copy
    lost = copy.deepcopy(section)
    best = lost["continuation"]["best_family"]
    for f in lost["continuation"]["families"]:
        if f["index"] != best:
            f["lost"] = f["members"][-1]["weight"]
    cmp = _judge(lost, _direct(lost, 1e-9, families={best}))
    assert cmp["verdicts"]["minima"]["verdict"] == "unresolved"
    assert any("was lost at w =" in r for r in cmp["verdicts"]["minima"]["reasons"])


def test_a_not_comparable_section_is_inconclusive():
    r = solve_continuation(load_case(CASE, {"constraints.heading": [-1.5, 1.5]}), extrapolate=richardson).to_json()
    cmp = judge_bounded(r, {"success": True, "status": 0, "solutions": []}, DEFAULT, 1.4, 1.0)
    assert cmp["verdict"] == "inconclusive" and "not comparable" in cmp["verdicts"]["global"]["reasons"][0]


def test_tfcheck_run_on_a_heading_bounded_case_is_inconclusive_not_a_crash(tmp_path):
    from compare.run import run_case
    r = run_case(load_case(CASE, {"constraints.heading": [-1.5, 1.5]}), out_dir=tmp_path)
    assert r["verdict"] == "inconclusive" and r["indirect"]["status"] == NOT_COMPARABLE
    assert r["verdicts"]["global"]["reasons"][0].startswith("not comparable")
    assert "not comparable" in (tmp_path / "report.md").read_text()


@pytest.mark.slow
def test_run_case_on_a_bounded_case_runs_the_continuation(cont, tmp_path):
    """The harness's indirect section is the continuation's, stopped at the judge's J_rel / 10
    (compare.run.CONTINUATION_TOL_FRACTION), which this case meets at w = 1e4: the same numbers
    as the fixture's run over those weights."""
    from compare.run import run_case
    r = run_case(CASE, engine_options={"engines": ["indirect"]}, out_dir=tmp_path)
    c = r["indirect"]["continuation"]
    assert r["indirect"]["kind"] == "continuation" and r["indirect"]["status"] == RESOLVED
    assert c["tol"] == pytest.approx(DEFAULT.J_rel / 10) and c["weights"] == list(WEIGHTS)
    assert c["extrapolation"]["estimate"] == cont.extrapolation.estimate
    assert [e["J"] for e in r["indirect"]["extremals"]] == [e.J for e in cont.final.extremals]
    assert "Penalty continuation of |gamma| <= 0.2 rad" in (tmp_path / "report.md").read_text()
