"""The figure worker (compare.figures.worker): a child process draws a case's figures bytewise as
this process would, under the names known before drawing; when the child is gone the figures are
drawn here all the same; an interrupted run leaves no child behind. And result.json encoded member
by member is the bytes of the one-shot encoder."""
import json
import math

import numpy as np

from compare.figures import case as figures
from compare.figures.worker import FigureWorker
from ocp.io import dumps_json, encode_members, join_members
from test_figures import DPI, fake_result


def _files(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if not p.name.startswith(".")}


def test_the_child_draws_what_this_process_draws(tmp_path):
    result = fake_result()
    here, there = tmp_path / "here", tmp_path / "there"
    here.mkdir()
    expected = figures.draw_case(result, here, ("png", "svg"), DPI)
    assert figures.figure_names(result, ("png", "svg")) == expected  # known before drawing
    calls = []
    with FigureWorker() as worker:
        got = worker.draw_case(result, there, ("png", "svg"), DPI, meanwhile=lambda: calls.append(1))
        assert worker.fell_back == 0
    assert got == expected
    assert calls == [1]  # called once, while the child drew
    assert _files(there) == _files(here)  # PNG and SVG bytewise the same
    assert set(_files(there)) == {n for names in expected.values() for n in names}


def test_a_dead_child_means_drawing_here(tmp_path):
    result = fake_result(conj=())
    here, there = tmp_path / "here", tmp_path / "there"
    expected = figures.draw_case(result, here, ("png",), DPI)
    calls = []
    with FigureWorker() as worker:
        worker.process.kill()
        worker.process.wait()
        got = worker.draw_case(result, there, ("png",), DPI, meanwhile=lambda: calls.append(1))
        assert worker.fell_back == 1
        assert worker.process is None  # ended, not retried
    assert got == expected
    assert _files(there) == _files(here)


def test_leaving_on_an_error_ends_the_child():
    worker = FigureWorker()
    proc = worker.process
    try:
        with worker:
            raise KeyboardInterrupt
    except KeyboardInterrupt:
        pass
    assert proc.poll() is not None


def test_members_joined_are_the_one_shot_bytes():
    obj = {"b": [1.5, float("nan"), 2], "a": {"z": np.arange(3.0), "y": (1, None, True)}, "é": "ü",
           "timings": {"figures": 0.25}, "c": [math.inf, -0.0, 1e-300], "n": np.float64(3.25)}
    early = encode_members(obj, [k for k in obj if k != "timings"])
    joined = join_members({**early, **encode_members(obj, ["timings"])})
    assert joined == dumps_json(obj, compact=True)
    assert json.loads(joined)["b"] == [1.5, None, 2]


def test_figures_drawn_ahead_are_those_of_the_whole_result(tmp_path):
    """The indirect engine's figures drawn ahead from a partial result (the case, the indirect
    section and figure_data: what tfcheck run has while the direct engine finishes) are the files
    drawn from the whole result, and draw_case draws only the rest."""
    full = fake_result()
    partial = {"case": full["case"], "indirect": full["indirect"], "figure_data": full["figure_data"]}
    stems = [s for _, s, _ in figures.case_figures(partial) if s.startswith(figures.INDIRECT_STEMS)]
    assert "determinant" in stems  # (the fake has no altitude figure)
    here, there = tmp_path / "here", tmp_path / "there"
    expected = figures.draw_case(full, here, ("png",), DPI)
    with FigureWorker() as worker:
        worker.draw_ahead(partial, there, ("png",), DPI, stems)
        got = worker.draw_case(full, there, ("png",), DPI)
        assert worker.fell_back == 0
    assert got == expected and list(got) == list(expected)
    assert _files(there) == _files(here)
    only = figures.draw_case(full, tmp_path / "rest", ("png",), DPI, skip=stems)
    assert set(only) == set(expected) - {t for t, s, _ in figures.case_figures(full) if s in stems}
