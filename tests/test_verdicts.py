"""The three verdicts (global, minima, headline) and their exit codes, each made to happen by a
real case, not by patching the judge; a start that raises; the sweep summary's reasons; the
Python API's case-name path."""
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from compare.judging.verdicts import EXIT_DISAGREE, EXIT_INCONCLUSIVE, exit_code, headline, verdict
from ocp.case import load_case

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "compare.cli"]
# two-hills with its goal moved to (0.9, 0.2): four direct minima, the fourth (J = 2.0198) refined
# to 800 intervals before its path and |H| estimates meet the judge's tolerances (at 200
# intervals its path lies 3.3e-6 of the diagonal from its extremal, its own estimate 1.1e-5)
LOW_GOAL = {"goal": [0.9, 0.2]}


def test_headline_from_the_verdicts():
    agree, m = verdict("agree"), verdict("matched")
    assert headline({"global": agree, "minima": m}) == ("agree", [])
    assert headline({"global": agree, "minima": verdict("incomplete", ["x"])}) == ("agree", [])
    assert headline({"global": agree, "minima": verdict("disagree", ["d"])}) == ("disagree", ["d"])
    assert headline({"global": verdict("inconclusive", ["i"]), "minima": m}) == ("inconclusive", ["i"])
    assert headline({"global": agree, "minima": m, "referee": verdict("refuted", ["r"])}) == ("disagree", ["r"])
    # strict: an incomplete set of minima fails a suite that requires every minimum
    r = {"verdict": "agree", "verdicts": {"minima": {"verdict": "incomplete"}}}
    assert exit_code(r) == 0 and exit_code(r, strict=True) == EXIT_DISAGREE
    assert exit_code({"verdict": "inconclusive"}) == EXIT_INCONCLUSIVE


def test_a_start_that_raises_is_dropped_and_the_others_run():
    """A guess the problem cannot take (t not increasing, as the referee's geodesic once gave)
    is one failed attempt with its exception as message and a warning; the other starts
    converge as they would alone."""
    from ocp.direct import solve_direct, straight_line_guess
    case = load_case("flat")
    good = straight_line_guess(case)
    bad = {"t": [0.0, 0.5, 0.5, 1.0], "x": [0.1, 0.3, 0.5, 0.9], "y": [0.5] * 4, "chi": [0.0] * 4,
           "label": "repeated t"}
    res = solve_direct(case, guesses=[bad, good], intervals=10, refine=False, second_order=False)
    alone = solve_direct(case, guesses=[good], intervals=10, refine=False, second_order=False)
    assert res.success and res.attempts[0]["status"] == "raised"
    assert res.attempts[0]["message"] == "ValueError: a guess path's t must increase strictly"
    assert res.warnings == ["start 0 (repeated t) raised ValueError: a guess path's t must increase strictly: "
                            "dropped, the other starts ran"]
    assert res.solutions[0].J == alone.solutions[0].J
    only_bad = solve_direct(case, guesses=[bad], intervals=10, refine=False, second_order=False)
    assert not only_bad.success and "1 raised" in only_bad.message and math.isnan(only_bad.solutions[0].J)


def test_the_sweep_summary_shows_the_verdicts_and_the_first_reason(tmp_path):
    from compare.sweep.summary import write_summary
    from ocp.case import SHIPPED_DIR
    case = str(SHIPPED_DIR / "two-hills.toml")
    rows = [{"key": "k1", "label": "two-hills goal=[0.9, 0.2]", "case": case, "K": 0.99, "goal": [0.9, 0.2],
             "status": "done", "verdict": "agree", "verdicts": {"global": "agree", "minima": "unresolved"},
             "reason": "direct 3 vs extremal 5: path = 3.29e-06 > 1e-06 | pipe", "summary": {}},
            {"key": "k2", "label": "two-hills goal=[0.9, 0.9]", "case": case, "K": 0.99, "goal": [0.9, 0.9],
             "status": "error", "message": "boom", "summary": {}}]
    write_summary(rows, tmp_path)
    md = (tmp_path / "summary.md").read_text()
    assert ("| [two-hills goal=[0.9, 0.2]](jobs/k1/) | two-hills | 0.99 | [0.9, 0.2] | done | agree | agree | "
            "unresolved |  |  |  | direct 3 vs extremal 5: path = 3.29e-06 > 1e-06 / pipe |") in md
    assert md.rstrip().endswith("| boom |")
    import csv
    got = list(csv.DictReader((tmp_path / "summary.csv").open()))
    assert got[0]["minima"] == "unresolved" and got[0]["reason"].startswith("direct 3 vs extremal 5")


@pytest.mark.slow  # whole cases
def test_a_secondary_minimum_is_refined_until_resolved():
    """The low goal's fourth minimum: refined past 200 intervals until its own estimates meet
    the tolerances, it agrees with its extremal; the run agrees (it said "disagree" when the
    refinement stopped on J alone)."""
    from compare.run import run_case
    r = run_case(load_case("two-hills", LOW_GOAL), report_options=None)
    assert r.verdict == "agree" and r.verdicts.global_.verdict == "agree"
    assert r.verdicts.minima.verdict == "matched", r.verdicts.minima.reasons
    fourth = r.direct.solutions[3]
    assert fourth["intervals"] > 200 and fourth["error_estimate"]["path"] <= 1e-6


@pytest.mark.slow  # whole cases
def test_a_coarse_mesh_cap_leaves_a_pair_unresolved_not_disagreeing(tmp_path):
    """The same case with the mesh capped at 200 intervals: the fourth pair differs beyond the
    path tolerance but its own estimate cannot resolve it: minima "unresolved", the global
    answer agrees, exit 0; --strict fails it (exit 3)."""
    spec = tmp_path / "low.toml"
    src = (ROOT / "ocp" / "cases" / "two-hills.toml").read_text().replace("goal = [0.9, 0.45]", "goal = [0.9, 0.2]")
    spec.write_text(src)
    from compare.run import run_case
    r = run_case(spec, report_options=None, engine_options={"direct": {"max_intervals": 200}})
    assert r.verdict == "agree" and r.verdicts.minima.verdict == "unresolved"
    (why,) = r.verdicts.minima.reasons
    assert why.startswith("direct 3 vs extremal 5: path = 3.") and "own estimate of its error is 1." in why
    assert exit_code(r) == 0 and exit_code(r, strict=True) == EXIT_DISAGREE


@pytest.mark.slow  # whole cases
def test_a_search_that_misses_a_minimum_makes_the_minima_incomplete():
    """A scan of 4 headings on the first closest approach only misses the extremal over the
    northern hill that the direct engine finds from its cold starts: minima "incomplete", naming
    the direct minimum, its J and where it passes; the global answer still agrees."""
    from compare.run import run_case
    r = run_case("two-hills", report_options=None, engine_options={"indirect": {"n_scan": 4, "approaches": 1}})
    assert r.verdict == "agree" and r.verdicts.minima.verdict == "incomplete"
    assert any(m.startswith("direct 2 (J = 1.3501137") and "is a minimum with no indirect extremal" in m
               for m in r.verdicts.minima.reasons)


@pytest.mark.slow  # a whole case
def test_a_direct_minimum_that_is_no_extremal_makes_the_minima_unresolved_not_incomplete():
    """two-hills-flight-path-excess: three direct minima (J = 3.613, 3.650, 3.811) have no
    indirect extremal, but |H| stays about 2 along them until their refinement stalls at N = 200
    (an extremal has H = 0, Eq. 22; the tolerance is 1e-5 of the integrand): no evidence of an
    extremal the scan missed. The minima are "unresolved", each line naming its |H|; the matched
    ones agree."""
    from compare.run import run_case
    r = run_case("two-hills-flight-path-excess", report_options=None)
    assert r.verdict == "agree" and r.verdicts.global_.verdict == "agree"
    assert r.verdicts.minima.verdict == "unresolved", r.verdicts.minima.reasons
    lines = [m for m in r.verdicts.minima.reasons if "is not resolved as one: max |H| = " in m]
    assert [m.split(" (J = ")[1][:5] for m in lines] == ["3.612", "3.649", "3.811"]
    assert all("N = 200" in m for m in lines), lines
    assert all(float(m.split("max |H| = ")[1].split(" ")[0]) > 1.0 for m in lines)
    assert not any("is a minimum with no indirect extremal" in m for m in r.verdicts.minima.reasons)


@pytest.mark.slow  # a whole case through the command line
def test_an_engine_that_converges_nowhere_is_inconclusive_with_exit_5(tmp_path):
    """IPOPT allowed one iteration: no start converges, nothing can be compared. The reason
    names the engine, its status, and how the starts ended."""
    from compare.run import run_case
    r = run_case("flat", report_options=None, engine_options={"direct": {"max_iter": 1}})
    assert r.verdict == "inconclusive" and exit_code(r) == EXIT_INCONCLUSIVE
    assert r.reasons == ["the direct engine found no converged solution (status -1: no start converged: the "
                         "solutions listed are the last iterates of the failed solves (12 starts: 12 "
                         "Maximum_Iterations_Exceeded))"]


@pytest.mark.slow  # a whole case through the command line
def test_the_run_line_names_the_three_verdicts(tmp_path):
    p = subprocess.run(CLI + ["run", "two-hills", "--out", str(tmp_path), "--no-report"], capture_output=True,
                       text=True, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    assert "verdict AGREE (global agree, minima matched)" in p.stdout.splitlines()[0]
    res = json.loads((tmp_path / "result.json").read_text())
    assert res["warnings"] == [] and len(res["notes"]) == 5  # the five extremals with a conjugate point
    assert "notes: 5" in p.stderr


def test_run_case_refuses_what_is_not_a_case():
    from compare.run import run_case
    with pytest.raises(TypeError, match="run_case takes a Case .* got int"):
        run_case(3)


@pytest.mark.parametrize("kw, needle", [
    ({"engine_options": {"direct": {"intervalz": 3}}},
     "engine_options.direct: solve_direct: unknown option 'intervalz' (did you mean 'intervals'?)"),
    ({"engine_options": {"direct": {"degree": 9}}},
     "engine_options.direct: degree must be an integer in [1, 7] for legendre, got 9"),
    ({"engine_options": {"indirect": {"heading_rate": "bogus"}}},
     "engine_options.indirect: unknown heading_rate 'bogus'"),
    # the heading-rate law has one place, among the indirect engine's options: beside them it is unknown
    ({"engine_options": {"heading_rate": "paper", "indirect": {"heading_rate": "exact"}}},
     "engine_options.heading_rate: unknown option 'heading_rate'"),
    ({"engine_options": {"engines": ["indirect", "indirect"]}}, "engine_options.engines: names an engine twice"),
    ({"engine_options": {"engines": []}}, "engine_options.engines: must be a non-empty list"),
    ({"report_options": {"formats": ["png", "bmp"]}}, "report_options.formats: unknown format 'bmp'"),
    ({"report_options": {"dpi": 5}}, "report_options.dpi: must be an integer in [20, 1200], got 5"),
    ({"referee_options": {"grid": 5}}, "referee_options.grid: must be an integer >= 41, got 5"),
    ({"referee_options": {"sead": True}}, "referee_options.sead: unknown option 'sead' (did you mean 'seed'?)"),
])
def test_every_option_is_checked_before_either_engine_starts(monkeypatch, tmp_path, kw, needle):
    """A bad option of either engine, of the report or of the referee is bad input, one line
    naming the field, before anything runs or is written: not one engine's failure (status -9)
    after the other has run."""
    import indirect.engine
    import ocp.direct
    from compare.run import run_case
    from ocp.errors import CaseError

    def must_not_run(*a, **k):
        raise AssertionError("an engine ran")
    monkeypatch.setattr(indirect.engine, "solve_indirect", must_not_run)
    monkeypatch.setattr(ocp.direct, "solve_direct", must_not_run)
    out = tmp_path / "out"
    with pytest.raises(CaseError) as err:
        run_case("flat", out_dir=out, **kw)
    assert str(err.value).startswith(needle) and "\n" not in str(err.value)
    assert not out.exists()


def test_the_options_are_frozen_and_their_dicts_read_only():
    """An options object is checked once, when made: it cannot be changed after."""
    import dataclasses

    from compare.options import EngineOptions
    opts = EngineOptions.from_dict({"engines": ["indirect"], "indirect": {"n_scan": 90}})
    assert opts.engines == ("indirect",) and opts.indirect["n_scan"] == 90
    with pytest.raises(dataclasses.FrozenInstanceError):
        opts.engines = ("direct",)
    with pytest.raises(TypeError):
        opts.indirect["n_scan"] = 4
    assert EngineOptions.of(opts) is opts


def test_engine_options_take_an_old_indirect_option_name_as_its_new_one_once():
    from compare.options import EngineOptions
    from indirect.options import RenamedOptionWarning
    with pytest.warns(RenamedOptionWarning, match="engine_options.indirect: option 'scan_scheme' is renamed") as got:
        opts = EngineOptions(indirect={"scan_scheme": "adaptive"})
    assert dict(opts.indirect) == {"scan_integrator": "adaptive"} and len(got) == 1


def test_the_sweep_map_keys_reasons_by_kind():
    """The map's shapes are kinds of reason, not lines: the same stop on different solutions,
    or the same check at other numbers, is one entry of the key."""
    from compare.sweep.summary import reason_kind
    a = reason_kind("direct 3: IPOPT stopped at its acceptable level (Solved_To_Acceptable_Level), not at its tolerance")
    b = reason_kind("direct 3, 4, 5: IPOPT stopped at its acceptable level (Solved_To_Acceptable_Level), not")
    assert a == b == "IPOPT stopped at its acceptable level"
    assert reason_kind("direct 4 vs extremal 11: path = 1.42e-06 > 1e-06, the direct engine's own estimate of its "
                       "error is 3.36e-06") == "path beyond tolerance, unresolved"
    assert reason_kind("exceeded the time limit of 60 s") == "exceeded the time limit of # s"
