"""The README's Python examples run (as Dymos's test_readme does): every ```python block, each in a
fresh interpreter from the repository's root, so none can go stale. A block whose code says
"# aborts" (the CasADi defect's reproducer) must end the interpreter by a signal, as it claims."""
import re
import subprocess
import sys

import pytest

from conftest import ROOT

BLOCKS = re.findall(r"^```python\n(.*?)^```$", (ROOT / "README.md").read_text(), re.M | re.S)


def test_the_readme_has_its_python_examples():
    assert len(BLOCKS) >= 3  # the indirect engine, the direct engine, the CasADi reproducer


@pytest.mark.parametrize("code", [pytest.param(b, marks=pytest.mark.slow) if "solve_" in b else b
                                  for b in BLOCKS], ids=[f"block{i}" for i in range(len(BLOCKS))])
def test_a_readme_example_runs(code):
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=600)
    if "# aborts" in code:
        assert r.returncode < 0, (r.returncode, r.stderr[-2000:])  # killed by SIGABRT, as the README says
    else:
        assert r.returncode == 0, r.stderr[-2000:]
