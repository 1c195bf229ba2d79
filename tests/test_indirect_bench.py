"""The indirect benchmark harness runs and writes its files (no wall-clock thresholds here:
timings are reported, not asserted)."""
import json

import pytest

from compare.bench.indirect import run
from ocp.provenance import FORMAT_VERSION


@pytest.mark.slow  # the bench's quick run
def test_run_quick_writes_sorted_json_and_markdown(tmp_path):
    out = run(tmp_path, quick=True)
    text = (tmp_path / "bench-indirect.json").read_text()
    data = json.loads(text)
    assert text == json.dumps(data, sort_keys=True, indent=1) + "\n"
    assert data == json.loads(json.dumps(out))
    r = data
    assert {"one_extremal", "fan_1000", "all_extremals", "convergence"} <= set(r)
    a = r["all_extremals"]
    assert len(a["extremals"]) == 9 and len(a["adaptive_refinement"]["extremals"]) == 9
    assert data["schema_version"] == FORMAT_VERSION and data["provenance"]["machine"]["cpus"]
    assert r["fan_1000"]["statuses"]["left-terrain"] == 1000
    md = (tmp_path / "bench-indirect.md").read_text()
    for needle in ("| one extremal, 100 KM steps", "| fan of 1000 headings", "| all extremals to the goal",
                   "Against solve_ivp per shot (the plain baseline), scaled:", "Kutta-Merson convergence"):
        assert needle in md
