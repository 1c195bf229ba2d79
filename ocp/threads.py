"""One BLAS thread for a block of dense linear algebra (NumPy's and SciPy's OpenBLAS).

OpenBLAS runs a dense product or factorisation on every core, its threads spinning while they
wait; on a machine whose cores are busy with other work that makes a small problem slower, not
faster (measured on this 2-core machine under load: the direct engine's reduced Hessian at N = 100
took 0.9-12 s with two BLAS threads and 0.10-0.25 s with one), and the rounding of a threaded
product depends on the thread count, so a result would depend on the machine. Inside
:func:`single_threaded_blas` every OpenBLAS library loaded in this process runs one thread; the
previous counts are restored after it. Libraries are found in ``/proc/self/maps`` (Linux); where
that or OpenBLAS's ``*_set_num_threads`` is missing it does nothing (a different BLAS, another
platform)."""
import contextlib
import ctypes
import threading

_NAMES = (("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
          ("scipy_openblas_get_num_threads", "scipy_openblas_set_num_threads"),
          ("openblas_get_num_threads64_", "openblas_set_num_threads64_"),
          ("openblas_get_num_threads", "openblas_set_num_threads"))


def openblas_controls():
    """(get, set) function pairs of every OpenBLAS library mapped into this process."""
    try:
        with open("/proc/self/maps") as fh:
            paths = sorted({line.split()[-1] for line in fh if "openblas" in line and "/" in line})
    except OSError:
        return []
    out = []
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for get, put in _NAMES:
            if hasattr(lib, get) and hasattr(lib, put):
                out.append((getattr(lib, get), getattr(lib, put)))
                break
    return out


_LOCK = threading.Lock()
_state = {"depth": 0, "restore": []}  # blocks open in this process, and the counts to restore


@contextlib.contextmanager
def single_threaded_blas():
    """Run the block with one OpenBLAS thread in every loaded OpenBLAS; restore the counts after.

    The thread count is a process-wide setting, and :func:`ocp.direct.driver.solve_direct` runs
    blocks like this on two threads at once: the first block to open saves the counts and sets
    one thread, the last to close restores them (a per-block save and restore would let one
    thread's exit restore the threaded BLAS while the other is still inside, whose rounding then
    depended on the interleaving: the two-thread solve_direct differed from the one-thread one in
    the last digits of a reduced-Hessian eigenvalue)."""
    with _LOCK:
        if _state["depth"] == 0:
            controls = openblas_controls()
            _state["restore"] = [(put, get()) for get, put in controls]
            for _, put in controls:
                put(1)
        _state["depth"] += 1
    try:
        yield
    finally:
        with _LOCK:
            _state["depth"] -= 1
            if _state["depth"] == 0:
                for put, n in _state["restore"]:
                    put(n)
                _state["restore"] = []
