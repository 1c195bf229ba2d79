import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the tests also run from a plain checkout
os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture
def write_case(tmp_path):
    """Write a case file from TOML text and return its path."""
    def _write(text, name="case.toml"):
        p = tmp_path / name
        p.write_text(text)
        return p
    return _write


BASE_CASE = """
K = 0.5
start = [0.1, 0.5]
goal = [0.9, 0.45]
[vehicle]
vmax = 1.0
[terrain]
kind = "gaussians"
extent = [[0.0, 1.0], [0.0, 1.0]]
spacing = 0.05
base = 1.0
hills = [ { height = 0.6, x = 0.5, y = 0.45, sigma2 = 0.03 } ]
"""
