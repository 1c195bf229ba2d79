"""ocp.cbuild.memo_library: a library built from generated C is found again without generating the
source, for the same inputs and the same engine code only; the indirect kernel on a remembered
library loads exactly the library its generated source builds."""
from pathlib import Path

import pytest

from ocp import cbuild


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("TFCHECK_CACHE", str(tmp_path))
    return tmp_path


def _fake_build(cache, made):
    """A build that writes a file named by the source, as build_library names libraries."""
    def build(source):
        lib = cache / f"lib-{abs(hash(source)) % 10**8}.so"
        lib.write_text(source)
        made.append(source)
        return lib
    return build


def _counted_source(text, calls):
    """A source generator returning ``text`` that notes each call in ``calls``."""
    def source():
        calls.append(1)
        return text
    return source


def test_the_same_inputs_skip_the_source(cache):
    made, sources = [], []
    source = _counted_source("int f(void) { return 1; }", sources)
    build = _fake_build(cache, made)
    a = cbuild.memo_library("inputs A", "t", source, build)
    b = cbuild.memo_library("inputs A", "t", source, build)
    assert a == b and a.is_file() and len(sources) == 1 and len(made) == 1
    cbuild.memo_library("inputs B", "t", source, build)  # other inputs: generated again
    assert len(sources) == 2
    cbuild.memo_library("inputs A", "t", source, build, flags=("-O3",))  # other flags: again
    assert len(sources) == 3


def test_other_engine_code_or_a_lost_library_means_generating_again(cache, monkeypatch):
    made, sources = [], []
    source = _counted_source("int g(void) { return 2; }", sources)
    build = _fake_build(cache, made)
    lib = cbuild.memo_library("inputs", "t", source, build)
    monkeypatch.setattr(cbuild, "generator_digest", lambda: "another version of the engines")
    cbuild.memo_library("inputs", "t", source, build)
    assert len(sources) == 2
    monkeypatch.undo()
    monkeypatch.setenv("TFCHECK_CACHE", str(cache))
    lib.unlink()  # the note names a library that is gone
    again = cbuild.memo_library("inputs", "t", source, build)
    assert len(sources) == 3 and again.is_file()


def test_a_failed_build_is_not_remembered(cache):
    calls = []
    assert cbuild.memo_library("x", "t", lambda: calls.append(1) or "src", lambda src: None) is None
    assert cbuild.memo_library("x", "t", lambda: calls.append(1) or "src", lambda src: None) is None
    assert len(calls) == 2
    assert not (cache / "memo").exists() or not any((cache / "memo").iterdir())


def test_the_digest_covers_the_engines_sources():
    root = Path(cbuild.__file__).resolve().parent.parent
    files = [f for pkg in ("ocp", "indirect") for f in (root / pkg).rglob("*")
             if f.suffix in (".py", ".c") and "__pycache__" not in f.parts]
    assert any(f.name == "kernel.c" for f in files) and any(f.name == "model.py" for f in files)
    assert len(cbuild.generator_digest()) == 64


def test_the_remembered_kernel_is_the_generated_one(cache):
    from indirect import kernel
    from ocp.case import load_case
    case = load_case("two-hills")
    try:
        generated = kernel.build_library(kernel.generate_source(case))
    except kernel.CompilerNotFoundError:
        pytest.skip("no C compiler")
    assert kernel.kernel_library(case) == generated  # first: generates, builds, notes
    assert kernel.kernel_library(case) == generated  # then: from the note
    other = load_case("two-hills-k0")  # another spline case: the same source, the same library
    assert kernel.kernel_library(other) == generated
    assert kernel.kernel_library(case, "paper") != generated
