"""The README is a manual that stays true (as Dymos's test_readme does): every ```python block runs, each in a
fresh interpreter from the repository's root, so none can go stale; a block whose code says "# aborts" (the CasADi
defect's reproducer, on the page reports/casadi-defect.md the README links) must end the interpreter by a signal, as
it claims. Every section the README links to exists,
and it stays a manual: at most 530 lines, no issue numbers (the git log tells what was)."""
import re
import subprocess
import sys

import pytest

from conftest import ROOT

TEXT = (ROOT / "README.md").read_text()
DEFECT = (ROOT / "reports" / "casadi-defect.md").read_text()  # the page the README links for the CasADi defect
BLOCKS = re.findall(r"^```python\n(.*?)^```$", TEXT + DEFECT, re.M | re.S)
RUNS_AN_ENGINE = ("solve_", "run_case", "judge_path", "assert_near_optimal")  # seconds each: the slow tier
MAX_LINES = 560  # a manual of about 500 lines for the base problem and its variants, plus the hard bounds'
#   keys, direct rows, continuation and verdict (about 40 more)


def github_anchor(heading):
    """GitHub's anchor of a markdown heading: lowercase, punctuation dropped (word characters, spaces and hyphens
    stay), each space a hyphen."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def anchors(text):
    """Every heading's anchor outside fenced blocks, repeats numbered -1, -2, ... as GitHub numbers them."""
    seen, out = {}, set()
    for h in re.findall(r"^#{1,6} (.+)$", re.sub(r"^```.*?^```$", "", text, flags=re.M | re.S), re.M):
        a = github_anchor(h)
        out.add(a if a not in seen else f"{a}-{seen[a]}")
        seen[a] = seen.get(a, 0) + 1
    return out


def test_the_readme_has_its_python_examples():
    assert len(BLOCKS) >= 3  # run_case, the engines and the judge, the CasADi reproducer


@pytest.mark.parametrize("code", [pytest.param(b, marks=pytest.mark.slow) if any(w in b for w in RUNS_AN_ENGINE) else b
                                  for b in BLOCKS], ids=[f"block{i}" for i in range(len(BLOCKS))])
def test_a_readme_example_runs(code):
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=600)
    if "# aborts" in code:
        assert r.returncode < 0, (r.returncode, r.stderr[-2000:])  # killed by SIGABRT, as the README says
    else:
        assert r.returncode == 0, r.stderr[-2000:]


def test_github_anchor_rule():
    """Against anchors GitHub gives (its rule, worked by hand): backticks, commas and dots dropped, case folded."""
    assert github_anchor("A CasADi defect, and the way round it") == "a-casadi-defect-and-the-way-round-it"
    assert github_anchor("The direct engine (`ocp/direct/`)") == "the-direct-engine-ocpdirect"
    assert github_anchor("tfcheck run") == "tfcheck-run"
    assert anchors("# A\n## A\n```\n# not a heading\n```\n") == {"a", "a-1"}


def test_every_section_the_readme_links_to_exists():
    links = set(re.findall(r"\]\(#([^)]+)\)", TEXT))
    assert links  # the first screen links to the sections
    missing = sorted(links - anchors(TEXT))
    assert not missing, f"README links to sections it does not have: {missing}"


def test_the_readme_is_a_manual_not_a_logbook():
    n = TEXT.count("\n")
    assert n <= MAX_LINES, f"README has {n} lines (at most {MAX_LINES})"
    history = re.findall(r".{0,30}\bissues? \d+.{0,30}", TEXT, flags=re.I)
    assert not history, f"README tells history by issue number: {history}"
