"""The study's benchmark runs and writes its files (timings reported, not asserted)."""
import json

import pytest

from compare.bench.study import run
from ocp.provenance import FORMAT_VERSION


@pytest.mark.slow  # the bench's quick run: one study of two transcriptions
def test_run_quick_writes_the_study_s_time_beside_its_floor(tmp_path):
    out = run(tmp_path, quick=True)
    data = json.loads((tmp_path / "bench-study.json").read_text())
    assert data == json.loads(json.dumps(out)) and data["schema_version"] == FORMAT_VERSION
    assert 0 < data["floor_solves"]["median_s"] < data["wall"]["median_s"]
    by = {o["transcription"]: o for o in data["orders"]}
    assert abs(by["trapezoidal"]["J_order"] - 2) <= 0.3 and abs(by["hermite-simpson"]["J_order"] - 4) <= 0.3
    assert "| wall s | floor: timed solves s | meets target |" in (tmp_path / "bench-study.md").read_text()
