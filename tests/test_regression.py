"""The project's own regression check: `tfcheck check` on shipped cases against the stored
baseline (tests/data/baseline.json, written by `tfcheck check ... --update-baseline`)."""
import json
import subprocess
import sys

import pytest

from conftest import ROOT

pytestmark = pytest.mark.slow  # every shipped case end to end, in a subprocess

BASELINE = ROOT / "tests" / "data" / "baseline.json"
CASES = sorted(json.loads(BASELINE.read_text())["cases"])


def test_shipped_cases_match_the_baseline():
    r = subprocess.run([sys.executable, "-m", "compare.cli", "check", *CASES, "--baseline", str(BASELINE)],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"{len(CASES)} case(s) checked, 0 regression(s)" in r.stdout


def test_a_perturbed_baseline_is_caught(tmp_path):
    """Perturb one stored J by 1e-6 relative: the same run now exits 3 naming it."""
    data = json.loads(BASELINE.read_text())
    data["cases"]["flat"]["indirect"][0]["J"] *= 1 + 1e-6
    bad = tmp_path / "baseline.json"
    bad.write_text(json.dumps(data))
    r = subprocess.run([sys.executable, "-m", "compare.cli", "check", "flat", "--baseline", str(bad)],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 3
    assert "REGRESSION flat: indirect[0].J" in r.stdout
