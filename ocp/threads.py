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

_NAMES = (("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
          ("scipy_openblas_get_num_threads", "scipy_openblas_set_num_threads"),
          ("openblas_get_num_threads64_", "openblas_set_num_threads64_"),
          ("openblas_get_num_threads", "openblas_set_num_threads"))


def _openblas_controls():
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


@contextlib.contextmanager
def single_threaded_blas():
    """Run the block with one OpenBLAS thread in every loaded OpenBLAS; restore the counts after."""
    controls = _openblas_controls()
    before = [get() for get, _ in controls]
    for _, put in controls:
        put(1)
    try:
        yield
    finally:
        for (_, put), n in zip(controls, before):
            put(n)
