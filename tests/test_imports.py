"""The import graph of tfcheck's three packages: acyclic, and running one way.

The intended direction is ``compare -> indirect -> ocp`` (and ``compare -> ocp``): ``ocp`` is the
problem (case files, terrain, the model's equations) and the direct engine, ``indirect`` the
paper's engine built on the same model, ``compare`` the harness that runs both, judges and draws.
So ``ocp`` imports neither ``indirect`` nor ``compare``, and ``indirect`` does not import
``compare``. Every import counts, module-level and function-level alike (an import inside a
function is still a dependency, and a cycle behind one is still a cycle), including a
package's ``__init__``. The graph is read from the source with :mod:`ast`, so nothing is
imported to build it.
"""
import ast
import importlib
import subprocess
import sys

import pytest

from conftest import ROOT

PACKAGES = ("ocp", "indirect", "compare")


def _modules():
    """{dotted module name: path} of every module of the three packages."""
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


def _resolve(name, modules):
    """The module ``name`` names: itself, else the nearest enclosing module of ours (``from
    ocp.direct import solve_direct`` is an import of the package ``ocp.direct``)."""
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


def import_graph():
    """{module: set of modules of ours it imports}, from every import statement in its source."""
    modules = _modules()
    graph = {}
    for mod, path in modules.items():
        is_pkg = path.name == "__init__.py"
        package = mod if is_pkg else mod.rpartition(".")[0]
        deps = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")
                    base = base[:len(base) - (node.level - 1)]
                    stem = ".".join(base + ([node.module] if node.module else []))
                else:
                    stem = node.module
                # "from P import name": the submodule P.name if there is one, else P itself
                targets = [f"{stem}.{a.name}" if f"{stem}.{a.name}" in modules else stem for a in node.names]
            else:
                continue
            for t in targets:
                r = _resolve(t, modules)
                if r is not None and r != mod:
                    deps.add(r)
        graph[mod] = deps
    return graph


def find_cycle(graph):
    """One cycle of ``graph`` as a list of modules (first == last), or None."""
    state, stack = {}, []

    def visit(m):
        state[m] = "open"
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == "open":
                return stack[stack.index(n):] + [n]
            if n not in state:
                found = visit(n)
                if found:
                    return found
        stack.pop()
        state[m] = "done"
        return None

    for m in sorted(graph):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


def test_the_graph_finds_what_it_should():
    """The reader sees relative, absolute and function-level imports, and the cycle finder finds
    a planted cycle (so the tests below cannot pass by seeing nothing)."""
    g = import_graph()
    assert "ocp.model" in g["ocp.direct.pointwise"]  # "from .. import model"
    assert "ocp.io" in g["compare.run"]  # "from ocp.io import atomic_write_json"
    assert "ocp.provenance" in g["compare.run"]  # "from ocp.provenance import FORMAT_VERSION, provenance"
    assert "indirect.engine" in g["compare.run"]  # a function-level import
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_cycle():
    assert find_cycle(import_graph()) is None


@pytest.mark.parametrize("low, high", [("ocp", "indirect"), ("ocp", "compare"), ("indirect", "compare")])
def test_imports_run_one_way(low, high):
    """``low`` never imports ``high`` (see the module docstring for the direction)."""
    upward = sorted((m, d) for m, deps in import_graph().items() if m.split(".")[0] == low
                    for d in deps if d.split(".")[0] == high)
    assert upward == []


def test_public_entry_points():
    """The names the README uses, importable from the packages, and the very objects of the
    modules that define them."""
    from ocp import load_case
    from indirect import solve_indirect
    from ocp.direct import DirectProblem, solve_direct
    from compare import run_case
    assert load_case is importlib.import_module("ocp.case").load_case
    assert solve_indirect is importlib.import_module("indirect.engine").solve_indirect
    assert solve_direct is importlib.import_module("ocp.direct.driver").solve_direct
    assert DirectProblem is importlib.import_module("ocp.direct.transcription").DirectProblem
    assert run_case is importlib.import_module("compare.run").run_case
    with pytest.raises(AttributeError):
        importlib.import_module("ocp.direct").no_such_name


def test_the_direct_engine_imports_no_scipy():
    """Loading a spline case and solving it with solve_direct (multi-start, merge, the
    second-order check on the structured null space) imports no SciPy module at all, in a fresh
    interpreter: with SciPy 1.18 any submodule (scipy.sparse, scipy.linalg, ...) imports its
    array-API layer, 0.15-0.2 s of a run's start-up (ocp/direct/sparse.py, second_order.py)."""
    code = """if 1:
        import sys
        from ocp import load_case
        from ocp.direct import solve_direct
        r = solve_direct(load_case("two-hills"), intervals=20, refine=False)
        assert r.success and len(r.solutions) == 3, r
        assert all(s.reduced_hessian["null_space"] == "structured" for s in r.solutions)
        bad = sorted(m for m in sys.modules if m == "scipy" or m.startswith("scipy."))
        assert not bad, bad[:10]
    """
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-2000:]


@pytest.mark.slow
def test_a_whole_check_imports_no_scipy_submodule():
    """tfcheck run's work without the report -- both engines, the judge (its paths interpolated
    by ocp.bspline.interpolate_curve), result.json -- imports no SciPy submodule: only the
    version lookup's ``scipy`` package itself may be there (0.15 s of array-API layer otherwise).
    In a fresh interpreter."""
    code = """if 1:
        import sys, tempfile
        from ocp import load_case
        from compare import run_case
        r = run_case(load_case("two-hills"), out_dir=tempfile.mkdtemp(), report_options=None)
        assert r["verdict"] == "agree", r["reasons"]
        bad = sorted(m for m in sys.modules if m.startswith("scipy."))
        assert not bad, bad[:10]
    """
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-2000:]


def test_the_command_line_loads_without_numpy():
    """``import compare.cli`` (what the ``tfcheck`` entry point runs first) imports neither NumPy
    nor CasADi: the option tables it reads live in modules of constants (indirect.options,
    ocp.direct.options, compare.referee.options, compare.sweep.jobs), so ``tfcheck run`` starts its
    figure worker before anything heavy is imported (about 0.1 s earlier, which the figures of
    ``--engines indirect`` were waiting for)."""
    code = "import sys, compare.cli; print(sorted(m for m in ('numpy', 'casadi', 'scipy', 'matplotlib') if m in sys.modules))"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0 and r.stdout.strip() == "[]", (r.stdout, r.stderr[-1000:])
