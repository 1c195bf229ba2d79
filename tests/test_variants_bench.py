"""The variants' whole-check bench (``tfcheck bench --engine variants``): which cases it times and
the files it writes (timings reported, not asserted)."""
import json
import statistics

import pytest

from compare.bench import variants as bench
from ocp.provenance import FORMAT_VERSION


def test_the_variants_of_two_hills_are_the_shipped_ones():
    """The shipped variants on two-hills' terrain: constant energy at K = 0.99 and K = 0, the
    flight-path penalty, its hard bound at K = 0.99 and K = 0 and its exterior form; two-hills'
    other cases (k0, flank, threat, wind) pose the base problem and are not timed."""
    assert bench.variant_cases() == ["two-hills-energy", "two-hills-energy-k0", "two-hills-flight-path",
                                     "two-hills-flight-path-bound", "two-hills-flight-path-bound-k0",
                                     "two-hills-flight-path-excess"]


@pytest.mark.slow  # one repeat of two whole checks in child processes (and their untimed warm runs)
def test_quick_variants_bench_writes_ratios_and_where_the_time_went(tmp_path):
    out = bench.run(tmp_path, quick=True, base="plane-k0", cases=["flight-path-plane"])
    data = json.loads((tmp_path / "bench-variants.json").read_text())
    assert data == json.loads(json.dumps(out)) and data["schema_version"] == FORMAT_VERSION
    r = data["results"]
    assert set(r["cases"]) == {"plane-k0", "flight-path-plane"} and r["base"] == "plane-k0" and r["target_ratio"] == 1.5
    base = statistics.median(r["cases"]["plane-k0"]["samples"])
    for n, v in r["cases"].items():
        assert v["ratio"] == pytest.approx(statistics.median(v["samples"]) / base)
        assert v["meets_target"] == (v["ratio"] <= 1.5)
        w = v["work"]
        assert w["indirect_counts"]["extremals"] >= 1 and w["direct"]["starts"] >= 1
        assert 0 < w["direct"]["starts_ipopt_s"] and set(w["engines_s"]) >= {"indirect", "direct"}
    assert r["cases"]["flight-path-plane"]["variants"] == ["flight_path"]
    md = (tmp_path / "bench-variants.md").read_text()
    assert "`tfcheck run flight-path-plane --out D`" in md and "## Where the time goes" in md
