"""ocp.threads.single_threaded_blas when two threads use it at once (solve_direct's two workers)."""
import threading

import numpy as np  # noqa: F401 -- loads NumPy's OpenBLAS, whose thread count is under test
import pytest
import scipy.linalg  # noqa: F401 -- and SciPy's

from ocp import threads


def _counts():
    return [get() for get, _ in threads.openblas_controls()]


def test_overlapping_blocks_keep_one_blas_thread_until_the_last_one_closes():
    """Thread A opens a block, B opens one, A closes its block while B is still inside: B must
    still run one BLAS thread (a per-block save and restore gave it A's saved, threaded count
    back), and after B closes the counts are those from before either block."""
    controls = threads.openblas_controls()
    if not controls:
        pytest.skip("no OpenBLAS library loaded in this process")
    for _, put in controls:
        put(2)
    before = _counts()
    if all(n == 1 for n in before):
        pytest.skip("OpenBLAS runs one thread on this machine: nothing to tell apart")
    a_in, b_in, a_out = threading.Event(), threading.Event(), threading.Event()
    seen = {}

    def a():
        with threads.single_threaded_blas():
            a_in.set()
            b_in.wait(10)
        a_out.set()

    def b():
        a_in.wait(10)
        with threads.single_threaded_blas():
            b_in.set()
            a_out.wait(10)
            seen["inside"] = _counts()

    ta, tb = threading.Thread(target=a), threading.Thread(target=b)
    ta.start(), tb.start()
    ta.join(20), tb.join(20)
    assert seen["inside"] == [1] * len(controls)
    assert _counts() == before
