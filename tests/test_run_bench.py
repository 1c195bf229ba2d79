"""The whole-check and sweep benchmarks (``tfcheck bench --engine run|sweep``) write what the README
says, with the ratios computed from their own samples. Slow (they run the CLI in child processes)."""
import json
import statistics

import pytest

from compare.bench import commands as bench


@pytest.mark.slow
def test_quick_run_bench_writes_ratios_and_phases(tmp_path):
    out = bench.run_bench(tmp_path, quick=True, case="flat")
    r = out["results"]
    assert json.loads((tmp_path / "bench-run.json").read_text()) == json.loads(json.dumps(out))
    base = statistics.median(r["import_baseline"]["samples"])
    for k, v in r["runs"].items():
        assert v["ratio"] == pytest.approx(statistics.median(v["samples"]) / base)
        assert v["target_ratio"] == bench.TARGET_RATIOS[k] and v["meets_target"] == (v["ratio"] <= v["target_ratio"])
    assert set(r["phases"]) == {"import", "case", "indirect", "direct", "overlap", "engines", "judge", "json",
                                "figures", "other"}
    ph = r["phases"]
    assert all(v["median_s"] > 0 for k, v in ph.items() if k not in ("other", "overlap"))  # none on one core
    # one repeat: the engines' wall time is the two engines' less the seconds they shared, and
    # the shared seconds lie within each (the direct engine starts with the indirect one)
    assert ph["engines"]["median_s"] == pytest.approx(ph["indirect"]["median_s"] + ph["direct"]["median_s"]
                                                      - ph["overlap"]["median_s"])
    assert ph["overlap"]["median_s"] <= min(ph["indirect"]["median_s"], ph["direct"]["median_s"])
    md = (tmp_path / "bench-run.md").read_text()
    assert "tfcheck run flat --out D --engines indirect" in md and "ratio to the import" in md


@pytest.mark.slow
def test_quick_run_bench_against_a_revision(tmp_path):
    """The whole check of this tfcheck and of the committed HEAD (a temporary worktree, its own
    processes) in the same repeats, side by side: each side's median its own samples', their
    ratio that of the medians, the commit the one HEAD names, the worktree gone afterwards."""
    import subprocess
    from conftest import ROOT
    from ocp.provenance import FORMAT_VERSION
    out = bench.run_bench(tmp_path, quick=True, case="flat", against="HEAD")
    assert out["schema_version"] == FORMAT_VERSION and out["provenance"]["machine"]["cpus"] >= 1
    r = out["results"]
    a = r["against"]
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    assert a["commit"] == head and set(a["runs"]) == set(r["runs"]) == set(bench.VARIANTS)
    for k, v in a["runs"].items():
        assert v["median_s"] == statistics.median(v["samples"]) and v["repeats"] == 1
        assert v["this_over_against"] == pytest.approx(r["runs"][k]["median_s"] / v["median_s"])
    md = (tmp_path / "bench-run.md").read_text()
    assert f"## Against HEAD ({head[:10]})" in md and "| this / the revision |" in md
    worktrees = subprocess.run(["git", "worktree", "list"], cwd=ROOT, capture_output=True, text=True).stdout
    assert "tfcheck-against-" not in worktrees


@pytest.mark.slow
def test_quick_sweep_bench_projects_1000_cases(tmp_path):
    out = bench.sweep_bench(tmp_path, quick=True)
    r = out["results"]
    assert r["jobs"] == 4 and sum(r["verdicts"].values()) == 4
    assert r["projected"]["wall_s"] == pytest.approx(r["wall_s"] / 4 * 1000)
    assert "projected, 1000 cases" in (tmp_path / "bench-sweep.md").read_text()
