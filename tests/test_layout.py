"""The layout of the harness: ``compare/``'s import graph against the map of layers in its
``__init__`` docstring (lowest first; a module imports only from its own layer or below), no
cycle, a few top-level modules, wings whose ``__init__.py`` imports nothing; and every package
directory listed in ``pyproject.toml`` (a wheel without a wing must fail here, not at a user's).

The graph is that of ``tests/test_imports.py`` (read from the source with :mod:`ast`,
function-level imports included); the checker is tested on synthetic graphs first, so that the
tests on the real one cannot pass by seeing nothing."""
import ast
import re
import shutil
import subprocess
import sys
import tomllib
import zipfile

import pytest

from conftest import ROOT
from test_imports import find_cycle, import_graph

MAX_TOP_LEVEL = 10  # compare/'s top-level modules (beside its wings), the "about ten" of the layout
LAYER_LINE = re.compile(r"^(\d+)\. ([a-z_]+(?:, [a-z_]+)*):")


def layer_map(doc):
    """{unit: layer} from the numbered lines ``N. a, b: ...`` of ``doc``."""
    out = {}
    for line in doc.splitlines():
        m = LAYER_LINE.match(line)
        if m:
            for unit in m.group(2).split(", "):
                out[unit] = int(m.group(1))
    return out


def unit_of(module):
    """The unit of a module of compare: its wing (``compare.sweep.runner`` -> ``sweep``), its own
    name at the top (``compare.run`` -> ``run``), ``compare`` for the package itself."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def layering_errors(graph, layers):
    """Every arrow of ``graph`` (modules of compare and what they import) that breaks ``layers``:
    an import upward, or a unit the map does not place; and a cycle between units."""
    errors, units = [], {}
    for mod, deps in sorted(graph.items()):
        if unit_of(mod) not in layers:
            errors.append(f"{mod}: its unit {unit_of(mod)!r} is in no layer of the map")
            continue
        for dep in sorted(deps):
            if dep.split(".")[0] != "compare" or unit_of(dep) == unit_of(mod):
                continue
            units.setdefault(unit_of(mod), set()).add(unit_of(dep))
            if unit_of(dep) in layers and layers[unit_of(dep)] > layers[unit_of(mod)]:
                errors.append(f"{mod} (layer {layers[unit_of(mod)]}) imports {dep} (layer {layers[unit_of(dep)]}): upward")
    cycle = find_cycle({u: units.get(u, set()) & set(layers) for u in layers})
    if cycle:
        errors.append(f"the units import each other: {' -> '.join(cycle)}")
    return errors


def _compare_graph():
    return {m: {d for d in deps if d.split(".")[0] == "compare"}
            for m, deps in import_graph().items() if m.split(".")[0] == "compare"}


def _layers():
    return layer_map(ast.get_docstring(ast.parse((ROOT / "compare" / "__init__.py").read_text())))


def test_the_checker_finds_an_upward_import_a_unit_cycle_and_an_unplaced_module():
    layers = {"low": 0, "mid": 1, "high": 2}
    good = {"compare.high.a": {"compare.mid", "compare.low.b", "ocp.model"}, "compare.mid": {"compare.low.b"},
            "compare.low.b": {"compare.low.c"}, "compare.low.c": set()}
    assert layering_errors(good, layers) == []
    upward = dict(good, **{"compare.low.c": {"compare.high.a"}})
    errs = layering_errors(upward, layers)
    assert errs[0] == "compare.low.c (layer 0) imports compare.high.a (layer 2): upward"
    assert errs[-1] == "the units import each other: high -> low -> high"
    level = {"compare.x": {"compare.y"}, "compare.y": {"compare.x"}}  # one layer, but a cycle
    assert layering_errors(level, {"x": 0, "y": 0}) == ["the units import each other: x -> y -> x"]
    assert layering_errors({"compare.new": set()}, layers) == ["compare.new: its unit 'new' is in no layer of the map"]
    assert layer_map("x\n0. a, b: low\n   more\n1. c: high\n") == {"a": 0, "b": 0, "c": 1}


def test_the_harness_follows_its_map():
    """Every module of compare/ in a layer of compare/__init__'s map, no import upward, no cycle
    between modules or between units; the map names at least the eight units of the layout, so
    an emptied docstring cannot pass."""
    layers = _layers()
    assert {"engines", "judging", "figures", "referee", "report", "run", "sweep", "cli"} <= set(layers)
    graph = _compare_graph()
    assert layering_errors(graph, layers) == []
    assert find_cycle(graph) is None
    assert "compare.judging.judge" in graph["compare.run"]  # the graph sees the harness's arrows


def test_a_few_top_level_modules_and_wings_that_import_nothing():
    top = sorted(p.stem for p in (ROOT / "compare").glob("*.py") if p.stem != "__init__")
    assert len(top) <= MAX_TOP_LEVEL, top
    wings = sorted(p.parent for p in (ROOT / "compare").glob("*/__init__.py"))
    assert len(wings) >= 6
    for init in wings:
        tree = ast.parse((init / "__init__.py").read_text())
        imports = [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))]
        assert imports == [], f"{init.name}/__init__.py imports {ast.unparse(imports[0])}"
        assert ast.get_docstring(tree), f"{init.name}/__init__.py says nothing of its wing"


def _package_dirs():
    return sorted(".".join(p.parent.relative_to(ROOT).parts)
                  for top in ("ocp", "indirect", "compare") for p in (ROOT / top).rglob("__init__.py"))


def test_pyproject_lists_every_package():
    """Every directory with an ``__init__.py`` under ocp/, indirect/ and compare/ is in
    ``[tool.setuptools] packages`` (which lists them explicitly), and nothing else is."""
    listed = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    assert sorted(listed) == _package_dirs()
    assert {"compare.bench", "ocp.direct"} <= set(listed)


@pytest.mark.slow
def test_the_wheel_holds_every_package(tmp_path):
    """``pip wheel --no-deps`` of the source tree (a copy: the build leaves its build/ folder
    there) holds every package's ``__init__.py`` and the case files."""
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(".git", "build", "*.egg-info", "__pycache__", ".ci-venv*",
                                                             "reports", ".pytest_cache"))
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path), str(src)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    (wheel,) = tmp_path.glob("tfcheck-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    missing = [p for p in _package_dirs() if p.replace(".", "/") + "/__init__.py" not in names]
    assert missing == []
    assert "ocp/cases/two-hills.toml" in names and "indirect/kernel.c" in names


def test_the_code_tells_what_is_not_which_issue_made_it():
    """No module, test or configuration file names an issue of the tracker by its number: the
    code says what is, the git log what was."""
    import re
    pattern = re.compile(r"\bissues? +\d+", re.IGNORECASE)
    found = []
    for folder in ("ocp", "indirect", "compare", "tests"):
        for p in sorted((ROOT / folder).rglob("*.py")):
            for i, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1):
                if pattern.search(line) and "pattern = re.compile" not in line:
                    found.append(f"{p.relative_to(ROOT)}:{i}: {line.strip()[:80]}")
    for name in ("pyproject.toml", ".ci/run"):
        text = (ROOT / name).read_text(encoding="utf-8")
        found += [f"{name}: {m.group(0)}" for m in pattern.finditer(text)]
    assert found == []
