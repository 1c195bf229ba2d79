"""The harness's matching, flags and verdict, on synthetic engine outputs with known answers."""
import numpy as np
import pytest

from compare.judging.judge import judge
from compare.judging.match import path_distance
from ocp.curves import resample_by_arclength
from compare.tolerances import DEFAULT, Tolerances
from harness_fakes import RESOLVED, arc, direct_solution, extremal
from ocp.errors import CaseError

L_REF = np.sqrt(2.0)
CONJ = {"time": 0.7, "x": 0.6, "y": 0.3}


def test_resampling_is_by_arclength():
    # a polyline with unevenly spaced nodes along a straight segment resamples to even points
    x = [0.0, 0.1, 0.15, 1.0]
    p = resample_by_arclength(x, [0.0] * 4, n=5)
    np.testing.assert_allclose(p[:, 0], [0, 0.25, 0.5, 0.75, 1.0], atol=1e-15)


def test_path_distance_independent_of_sampling():
    a, b = arc(0.1, n=40), arc(0.1, n=400)
    assert path_distance(a, b) < 1e-3  # the same curve, different nodes: only chord error
    assert path_distance(arc(0.0), arc(0.1)) == pytest.approx(0.1, rel=2e-2)


def test_agree_when_best_direct_is_global_candidate():
    ind = {"extremals": [extremal(1.0, 0.1), extremal(1.2, -0.15, conjugate=CONJ)]}
    dr = {"solutions": [direct_solution(1.0 + 1e-9, 0.1)],
          "warm_starts": [{"extremal": 0, "solution_index": 0, "success": True},
                          {"extremal": 1, "solution_index": 0, "success": True}]}
    r = judge(ind, dr, DEFAULT, L_REF)
    assert r["verdict"] == "agree", r["reasons"]
    assert r["verdicts"] == {"global": {"verdict": "agree", "reasons": []},
                             "minima": {"verdict": "matched", "reasons": []}}
    assert r["global_candidate"]["extremal"] == 0 and r["global_candidate"]["direct_best_is_it"]
    (c,) = r["flags"]["conjugate_point"]
    assert c["extremal"] == 1 and c["held_by_direct"] is False and c["direct_leaves_for_cheaper"] is True
    # a conjugate point on an extremal that is not the global candidate explains, it does not warn
    assert r["warnings"] == [] and any("leaves it for a cheaper path" in n for n in r["notes"])


def test_disagree_when_direct_best_is_not_global():
    ind = {"extremals": [extremal(1.0, 0.1), extremal(1.2, -0.15)]}
    dr = {"solutions": [direct_solution(1.2, -0.15)]}
    r = judge(ind, dr, DEFAULT, L_REF)
    assert r["verdict"] == "disagree" and r["verdicts"]["global"]["verdict"] == "disagree"
    assert any("is not the global candidate" in s for s in r["reasons"])
    # and the extremal the direct engine lacks makes the set of minima incomplete, named with its J
    m = r["verdicts"]["minima"]
    assert m["verdict"] == "incomplete" and "extremal 0 (J = 1" in m["reasons"][0]


def test_unmatched_direct_minimum_makes_the_minima_incomplete():
    """A direct minimum no extremal matches, beside an agreeing global pair: the global answer
    agrees, the set of minima is incomplete (exit 0 unless --strict)."""
    ind = {"extremals": [extremal(1.0, 0.1)]}
    dr = {"solutions": [direct_solution(1.0, 0.1), direct_solution(1.1, -0.3)]}
    r = judge(ind, dr, DEFAULT, L_REF)
    assert r["verdict"] == "agree" and r["verdicts"]["global"]["verdict"] == "agree"
    assert r["flags"]["unmatched_direct"] == [{"index": 1, "J": 1.1}]
    (why,) = r["verdicts"]["minima"]["reasons"]
    assert r["verdicts"]["minima"]["verdict"] == "incomplete"
    assert why.startswith("direct 1 (J = 1.1, through (x, y) = (") and "no indirect extremal" in why


def test_disagree_on_a_resolved_pair_beyond_tolerance():
    ind = {"extremals": [extremal(1.0, 0.1)]}
    dr = {"solutions": [direct_solution(1.0 + 1e-5, 0.1)]}
    r = judge(ind, dr, DEFAULT, L_REF)
    assert r["verdict"] == "disagree"
    (p,) = r["flags"]["pair_disagreement"]
    assert p["failed"][0].startswith("J_rel = 1e-05")
    # the same run with a looser, user-set tolerance agrees
    loose = DEFAULT.with_overrides(["J_rel=1e-3"])
    assert judge(ind, dr, loose, L_REF)["verdict"] == "agree"


def test_a_difference_the_direct_estimate_cannot_resolve_is_unresolved_not_a_disagreement():
    """The same J difference as above, but the direct solution's own estimate of its J error
    (3e-5) exceeds the tolerance: the global pair is inconclusive, a secondary one unresolved."""
    coarse = dict(RESOLVED, J_rel=3e-5, at_cap=True)
    ind = {"extremals": [extremal(1.0, 0.1)]}
    r = judge(ind, {"solutions": [direct_solution(1.0 + 1e-5, 0.1, estimate=coarse)]}, DEFAULT, L_REF)
    assert r["verdict"] == "inconclusive" and r["verdicts"]["global"]["verdict"] == "inconclusive"
    assert "own estimate of its error is 3e-05" in r["verdicts"]["global"]["reasons"][0]
    assert r["flags"]["pair_disagreement"] == [] and len(r["flags"]["pair_unresolved"]) == 1
    ind2 = {"extremals": [extremal(0.9, 0.3), extremal(1.0, 0.1)]}
    r2 = judge(ind2, {"solutions": [direct_solution(0.9, 0.3), direct_solution(1.0 + 1e-5, 0.1, estimate=coarse)]},
               DEFAULT, L_REF)
    assert r2["verdict"] == "agree" and r2["verdicts"]["minima"]["verdict"] == "unresolved"
    assert r2["warnings"][0].startswith("direct 1 vs extremal 1 is unresolved: J_rel = 1e-05 > 1e-06")


def test_path_and_costate_differences_are_measured():
    lam = (np.full(60, -1.0), np.full(60, 0.2))
    ind = {"extremals": [extremal(1.0, 0.1, costates=lam)]}
    lam_d = (np.full(80, -1.0 - 2e-3), np.full(80, 0.2))
    dr = {"solutions": [direct_solution(1.0, 0.1 + 1e-3, costates=lam_d)]}
    r = judge(ind, dr, DEFAULT, L_REF)
    d = r["pairs"][0]["differences"]
    assert d["path"] == pytest.approx(1e-3 / L_REF, rel=0.05)
    assert d["costate_rel"] == pytest.approx(2e-3, rel=1e-9)
    assert r["verdict"] == "disagree"  # path 7e-4 > 1e-6 and costates 2e-3 > 1e-3, both resolved


def test_warning_flags_do_not_change_verdict():
    ind = {"extremals": [extremal(1.0, 0.1), extremal(1.3, -0.2)]}
    dr = {"solutions": [direct_solution(1.0, 0.1, eig=-0.01)],
          "warm_starts": [{"extremal": 1, "solution_index": 0, "success": True}]}
    r = judge(ind, dr, DEFAULT, L_REF)
    assert r["verdict"] == "agree", r["reasons"]
    assert r["flags"]["reduced_hessian_not_pd"][0]["min_eig"] == -0.01
    assert r["flags"]["direct_cannot_hold"][0]["extremal"] == 1
    assert r["verdicts"]["minima"]["verdict"] == "incomplete"  # extremal 1 is a minimum the direct engine lacks


def test_an_engine_that_found_nothing_is_inconclusive_naming_it():
    r = judge({"extremals": [], "status": -1, "message": "no bracket"},
              {"solutions": [direct_solution(1.0, 0.0, success=False)], "status": -1, "message": "no start converged"},
              DEFAULT, L_REF)
    assert r["verdict"] == "inconclusive"
    assert r["verdicts"]["global"]["verdict"] == r["verdicts"]["minima"]["verdict"] == "inconclusive"
    assert r["reasons"] == ["the indirect engine found no extremal to the goal (status -1: no bracket)",
                            "the direct engine found no converged solution (status -1: no start converged)"]


def test_tolerance_overrides_are_checked():
    with pytest.raises(CaseError, match="did you mean 'J_rel'"):
        Tolerances().with_overrides(["J_rell=1"])
    with pytest.raises(CaseError, match="must be a number"):
        Tolerances().with_overrides(["J_rel=abc"])
    assert Tolerances().with_overrides(["path=0.5"]).path == 0.5


def test_hamiltonian_residual_is_a_warning():
    ind = {"extremals": [extremal(1.0, 0.1)]}
    sol = direct_solution(1.0, 0.1)
    sol["hamiltonian_max_abs"] = 3e-4
    r = judge(ind, {"solutions": [sol]}, DEFAULT, L_REF)
    assert r["verdict"] == "agree"
    (h,) = r["flags"]["hamiltonian_residual"]
    assert h["exceeded"] == ["hamiltonian_direct = 0.0003 > 1e-05"]
    assert any("Hamiltonian residual" in w for w in r["warnings"])


def test_a_nearby_cheaper_direct_minimum_is_not_matched():
    """A rough DEM's situation: a direct minimum 1.4 % of the diagonal from the cheapest extremal
    (within match_path) with J 0.1 % below every extremal's is another local minimum -- "a direct
    minimum with no indirect counterpart" -- not a pair that disagrees in J (paired by path alone,
    it would read "direct 0 vs extremal 0: J_rel = 0.001 > 1e-06")."""
    ind = {"extremals": [extremal(1.0, 0.1), extremal(1.2, -0.15)]}
    sol = direct_solution(0.999, 0.1 + 0.02)
    assert path_distance(sol["path"], ind["extremals"][0]["path"]) / L_REF < DEFAULT.match_path
    r = judge(ind, {"solutions": [sol]}, DEFAULT, L_REF)
    assert r["verdict"] == "disagree" and r["flags"]["pair_disagreement"] == []
    assert r["flags"]["unmatched_direct"] == [{"index": 0, "J": 0.999}]
    assert any(s.startswith("the direct engine's best solution (direct 0, J = 0.999, with no indirect counterpart) "
                            "is not the global candidate, extremal 0 (J = 1)") for s in r["reasons"])
    assert "direct 0 (J = 0.999 (cheaper than every extremal)" in r["verdicts"]["minima"]["reasons"][0]
    # the same path at the extremal's J to within match_J_rel is a pair (whose J_rel is then judged)
    near = direct_solution(1.0 * (1 + 0.5 * DEFAULT.match_J_rel), 0.1 + 0.02)
    r = judge(ind, {"solutions": [near]}, DEFAULT, L_REF)
    assert r["pairs"][0]["extremal"] == 0 and r["flags"]["unmatched_direct"] == []


def _capped(J, bulge, converged=False):
    s = direct_solution(J, bulge)
    s["refine_converged"] = converged
    s["mesh"] = [{"intervals": n, "success": True, "rel_change": None if n == 50 else 1e-6}
                 for n in (50, 100, 200, 400, 800)]
    return s


def test_most_solutions_at_the_mesh_cap_say_the_terrain_is_under_resolved():
    ind = {"extremals": [extremal(1.0, 0.1), extremal(1.2, -0.15)]}
    dr = {"solutions": [_capped(1.0, 0.1), _capped(1.2, -0.15)],
          "options": {"refine_by": "intervals", "max_intervals": 800}}
    r = judge(ind, dr, DEFAULT, L_REF)
    assert r["flags"]["under_resolved"] == {"capped": 2, "solutions": 2, "cap": "max_intervals = 800",
                                            "transcription": None}
    (w,) = [w for w in r["warnings"] if "under-resolved" in w]
    assert w.startswith("2 of 2 direct solutions stopped at the mesh cap (max_intervals = 800) "
                        "before meeting their refinement targets")
    assert "terrain.smooth" in w and "terrain.stride" in w
    dr["options"]["transcription"] = "trapezoidal"  # order 2: the cap is the transcription's
    (w,) = [w for w in judge(ind, dr, DEFAULT, L_REF)["warnings"] if "mesh cap" in w]
    assert "trapezoidal transcription is order 2" in w and "under-resolved" not in w
    dr["solutions"][1] = _capped(1.2, -0.15, converged=True)  # one of two is not "most"
    assert judge(ind, dr, DEFAULT, L_REF)["flags"]["under_resolved"] is None


def test_each_path_is_resampled_once(monkeypatch):
    """The judge takes every path's resampled curve from one cache (compare.judging.match.Curves): as many
    resamplings as distinct paths, and the pair distances those of path_distance, computed apart."""
    import compare.judging.match as match
    ind = {"extremals": [extremal(1.0, 0.1), extremal(1.2, -0.15, conjugate=CONJ), extremal(1.3, 0.3)]}
    sols = [direct_solution(1.0 + 1e-9, 0.1), direct_solution(1.3 + 1e-9, 0.3)]
    dr = {"solutions": sols, "warm_starts": [{"extremal": 0, "solution_index": 0, "success": True},
                                             {"extremal": 1, "solution_index": 0, "success": True},
                                             {"extremal": 2, "solution_index": 1, "success": True}]}
    expected = [path_distance(sols[0]["path"], ind["extremals"][0]["path"]) / L_REF,
                path_distance(sols[1]["path"], ind["extremals"][2]["path"]) / L_REF]
    calls = []
    real = match.path_curve
    monkeypatch.setattr(match, "path_curve", lambda p, *a: calls.append(id(p)) or real(p, *a))
    r = judge(ind, dr, DEFAULT, L_REF)
    assert sorted(calls) == sorted({id(p["path"]) for p in ind["extremals"] + sols})
    assert [p["differences"]["path"] for p in r["pairs"]] == expected
    filled = match.Curves()
    filled.fill(e["path"] for e in ind["extremals"])  # ahead, as run_case does
    calls.clear()
    assert judge(ind, dr, DEFAULT, L_REF, curves=filled) == r
    assert len(calls) == len(sols)  # only the direct paths were left


def test_acceptable_level_stops_warn_with_their_mesh():
    ind = {"extremals": [extremal(1.0, 0.1)]}
    sol = direct_solution(1.0, 0.1)
    sol["status"], sol["intervals"] = "Solved_To_Acceptable_Level", 800
    r = judge(ind, {"solutions": [sol]}, DEFAULT, L_REF)
    assert r["verdict"] == "agree"
    assert r["warnings"] == ["direct 0: IPOPT stopped at its acceptable level (Solved_To_Acceptable_Level), not at its "
                             "tolerance, on the finest mesh (N = 800)"]


def test_the_under_resolved_remedy_follows_the_terrain_kind():
    """Smoothing and thinning apply to lattices read from a file; an analytic terrain's spline is
    refined by its closed form or a finer spacing."""
    ind = {"extremals": [extremal(1.0, 0.1), extremal(1.2, -0.15)]}
    dr = {"solutions": [_capped(1.0, 0.1), _capped(1.2, -0.15)], "options": {"refine_by": "intervals",
                                                                           "max_intervals": 800}}
    (grid,) = [w for w in judge(ind, dr, DEFAULT, L_REF, terrain_kind="grid")["warnings"] if "under-resolved" in w]
    (expr,) = [w for w in judge(ind, dr, DEFAULT, L_REF, terrain_kind="expression")["warnings"] if "under-resolved" in w]
    assert "terrain.smooth" in grid and "terrain.exact" not in grid
    assert "terrain.exact = true" in expr and "terrain.spacing" in expr and "terrain.smooth" not in expr
