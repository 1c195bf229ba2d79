"""One format version and one provenance for every JSON file tfcheck writes."""
import json

from ocp.provenance import BASELINE_OLDEST, FORMAT_HISTORY, FORMAT_VERSION, provenance


def test_the_format_history_runs_from_1_to_the_current_version():
    assert sorted(FORMAT_HISTORY) == list(range(1, FORMAT_VERSION + 1))
    assert all(isinstance(v, str) and v for v in FORMAT_HISTORY.values())
    assert 1 <= BASELINE_OLDEST <= FORMAT_VERSION


def test_provenance_is_json_with_the_versions_machine_and_date():
    p = json.loads(json.dumps(provenance()))
    assert p["tool"] == "tfcheck" and set(p["versions"]) == {"casadi", "numpy", "scipy", "matplotlib"}
    assert p["machine"]["cpus"] >= 1 and p["date"].endswith("+00:00")
