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


def test_versions_are_importlib_metadata_s_without_importing_the_packages():
    """provenance() reads the versions of packages not yet imported from their dist-info folders:
    the same strings as importlib.metadata, and neither SciPy, matplotlib nor importlib.metadata is
    imported for it (a run of the indirect engine needs none of them)."""
    import subprocess
    import sys
    code = ("import json, sys; from ocp.provenance import provenance; v = provenance()['versions']; "
            "print(json.dumps([v, sorted(m for m in ('scipy', 'matplotlib', 'importlib.metadata') if m in sys.modules)]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    versions, imported = json.loads(out)
    from importlib.metadata import version
    assert versions == {name: version(name) for name in versions}
    assert imported == []


def test_every_json_writer_stamps_the_one_format_version(tmp_path):
    """A bench's data without the format version and provenance is refused by the one writer of
    bench files; stamped, it is written as given. No source of the three packages names another
    version field ("format_version")."""
    import pytest
    from conftest import ROOT
    from ocp.io import write_bench
    from ocp.provenance import stamp
    with pytest.raises(ValueError, match="schema_version"):
        write_bench(tmp_path, "bench-x", {"bench": "x", "schema_version": 1}, "# x\n")
    assert not (tmp_path / "bench-x.json").exists()
    data = stamp({"bench": "x"})
    write_bench(tmp_path, "bench-x", data, "# x\n")
    assert json.loads((tmp_path / "bench-x.json").read_text()) == json.loads(json.dumps(data))
    assert data["schema_version"] == FORMAT_VERSION and data["provenance"]["tool"] == "tfcheck"
    sources = [p for pkg in ("ocp", "indirect", "compare") for p in (ROOT / pkg).rglob("*.py")]
    assert [str(p) for p in sources if '"format_version"' in p.read_text()] == []
