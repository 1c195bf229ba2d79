"""The code meets its linter configuration (pyproject.toml's [tool.ruff]): `ruff check` is clean."""
import subprocess
import sys

from conftest import ROOT


def test_ruff_check_is_clean():
    r = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "."], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-2000:]
