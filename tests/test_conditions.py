"""The path checks' compiled loop (indirect.conditions.check_evaluator: CasADi's C of the
diagnostics and costate-rate SX functions called node by node from one C loop) gives the CasADi
maps' numbers bitwise, path_checks gives the same dict either way, and checking many paths at
once gives each path's own dict."""
import json

import numpy as np
import pytest

from indirect import conditions, search
from indirect.kernel import EulerKernel
from ocp import model
from ocp.case import load_case


@pytest.mark.parametrize("name", ["two-hills", "two-hills-wind", "sphere"])
def test_compiled_checks_are_the_sx_maps_bitwise(name):
    compiled, sx = conditions.check_evaluator(), conditions.check_evaluator(compiled=False)
    assert compiled.__qualname__.startswith("_loop_evaluator"), "no compiler here: the test needs gcc"
    case = load_case(name)
    rng = np.random.default_rng(4)
    (x0, x1), (y0, y1) = case.extent
    n = 257
    x, y, chi = rng.uniform(x0, x1, n), rng.uniform(y0, y1, n), rng.uniform(-np.pi, np.pi, n)
    args = (np.vstack([x, y, chi]), model.fields_jet(case, x, y), case.K, case.vmax)
    (got, got_rate), (want, want_rate) = compiled(*args), sx(*args)
    assert set(got) == set(want) == set(model.DIAGNOSTICS_OUTPUTS)
    for k in want:
        assert np.array_equal(got[k], want[k]), k
    assert np.array_equal(got_rate, want_rate) and got_rate.shape == (n, 2, 3)
    assert np.abs(want_rate).max() > 0 and np.abs(want["H_chichi"]).max() > 0  # not vacuous


def test_path_checks_the_same_compiled_or_not(monkeypatch):
    case = load_case("two-hills")
    k = EulerKernel(case)
    tr = k.shoot(0.8081473909)
    compiled = conditions.path_checks(case, k, tr)
    monkeypatch.setattr(conditions, "COMPILED", False)
    assert conditions.path_checks(case, k, tr) == compiled


def test_many_paths_at_once_are_each_path_alone():
    case = load_case("two-hills")
    k = EulerKernel(case)
    trajs = [tr for tr in k.fan(search.scan_headings(12), stop_at_closest=False) if tr.t.size > 1]
    trajs.append(k.shoot(0.8081473909))
    sizes = {tr.t.size for tr in trajs}
    assert len(trajs) >= 10 and len(sizes) > 3  # paths of different lengths
    many = conditions.path_checks_many(case, k, trajs)
    assert json.dumps(many) == json.dumps([conditions.path_checks(case, k, tr) for tr in trajs])
