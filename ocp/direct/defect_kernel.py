"""The a posteriori defect's RK4 in compiled code: one C function shared by every case whose
velocity is the same code (spline terrains; the cell table, breakpoints and path are data).

:func:`ocp.direct.postprocess.a_posteriori_defect` integrates RK4 through every interval at
DEFECT_SUBSTEPS and half as many substeps: 192 N evaluations of the velocity (Eqs. 11-12, 15),
each after a cell lookup. In CasADi's virtual machines that costs about 0.6 us an evaluation
(the SX velocity alone 117 instructions at about 3 ns), 11.5 ms at N = 100. Here the same
arithmetic runs compiled: the velocity at one point is the case's own SX function
(:attr:`ocp.direct.pointwise.PointModel.velocity`) generated to C by CasADi, the loop and the
knot search are :data:`_DRIVER_C`, which repeats the MX form's operations in its order (RK4
stages, the lookup's cell: the largest breakpoint <= the coordinate, as ``casadi.low``), built
with -ffp-contract=off, so the result is the MX form's bitwise (tested). The velocity code does
not depend on the terrain's values (they are an argument), so every spline case without wind
shares one library; a wind's expression is code, so each wind compiles once. Libraries are
cached under ``$TFCHECK_CACHE`` (default ``~/.cache/tfcheck``) by the SHA-256 of their source
and flags. Without a C compiler (``$CC``, ``gcc`` or ``cc``), or when compilation fails, or for
a case this does not cover (closed-form terrain; a separate spline masking), :func:`kernel`
returns None and the caller runs the MX form: the same numbers, slower.
"""
import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
import threading
from pathlib import Path

import casadi as ca
import numpy as np

from ..terrain import CELL_WIDTH

COMPILE_FLAGS = ("-O2", "-std=c99", "-ffp-contract=off", "-fPIC", "-shared")  # no FMA contraction:
#   the compiled operations round as CasADi's virtual machines do (bitwise equal, tested)

_DRIVER_C = r"""
/* RK4 through every interval: m substeps of z' = velocity(z, chi(t), V(t)) from z0[:, k], the
   controls at each substep's start, middle and end given (chi3, V3: (3, m N) column-major,
   substep j of interval k in column j N + k), the terrain row of each stage point's knot cell
   read from the cell table (ncells x TF_CELL_WIDTH, row-major): the operations of
   ocp.direct.postprocess.rk4_step in its order. */
static casadi_int tf_cell(const casadi_real* b, casadi_int nb, casadi_real x) {
  /* casadi_low's binary search: the largest i in [0, nb - 2] with b[i] <= x (0 below b[0]) */
  casadi_int start, stop, pivot;
  if (nb < 2 || x < b[1]) return 0;
  if (x > b[nb - 1]) return nb - 2;
  start = 0; stop = nb - 1;
  while (1) {
    pivot = (stop + start) / 2;
    if (x < b[pivot]) {
      if (pivot == stop) return pivot;
      stop = pivot;
    } else {
      if (pivot == start) return pivot;
      start = pivot;
    }
  }
}

static int tf_vel(casadi_real x, casadi_real y, casadi_real chi, casadi_real V, const casadi_real* table,
                  const casadi_real* bx, casadi_int nbx, const casadi_real* by, casadi_int nby,
                  casadi_real* out, casadi_real* w) {
  const casadi_real* arg[TF_SZ_ARG];
  casadi_real* res[TF_SZ_RES];
  casadi_int cell = tf_cell(bx, nbx, x) * (nby - 1) + tf_cell(by, nby, y);
  arg[0] = &x; arg[1] = &y; arg[2] = &chi; arg[3] = &V; arg[4] = table + TF_CELL_WIDTH * cell;
  res[0] = out;
  return velocity(arg, res, 0, w, 0);
}

int tf_rk4(casadi_int N, casadi_int m, const casadi_real* z0, const casadi_real* chi3, const casadi_real* V3,
           casadi_real hs, const casadi_real* table, const casadi_real* bx, casadi_int nbx,
           const casadi_real* by, casadi_int nby, casadi_real* zout) {
  casadi_real w[TF_SZ_W + 1], k1[2], k2[2], k3[2], k4[2], z[2], zt[2];
  casadi_real h2 = 0.5 * hs, h6 = hs / 6;
  casadi_int k, j, i;
  for (k = 0; k < N; ++k) {
    z[0] = z0[2 * k]; z[1] = z0[2 * k + 1];
    for (j = 0; j < m; ++j) {
      const casadi_real* c = chi3 + 3 * (j * N + k);
      const casadi_real* v = V3 + 3 * (j * N + k);
      if (tf_vel(z[0], z[1], c[0], v[0], table, bx, nbx, by, nby, k1, w)) return 1;
      for (i = 0; i < 2; ++i) zt[i] = z[i] + h2 * k1[i];
      if (tf_vel(zt[0], zt[1], c[1], v[1], table, bx, nbx, by, nby, k2, w)) return 1;
      for (i = 0; i < 2; ++i) zt[i] = z[i] + h2 * k2[i];
      if (tf_vel(zt[0], zt[1], c[1], v[1], table, bx, nbx, by, nby, k3, w)) return 1;
      for (i = 0; i < 2; ++i) zt[i] = z[i] + hs * k3[i];
      if (tf_vel(zt[0], zt[1], c[2], v[2], table, bx, nbx, by, nby, k4, w)) return 1;
      for (i = 0; i < 2; ++i) z[i] = z[i] + h6 * (((k1[i] + 2 * k2[i]) + 2 * k3[i]) + k4[i]);
    }
    zout[2 * k] = z[0]; zout[2 * k + 1] = z[1];
  }
  return 0;
}
"""


def cache_dir():
    """Where compiled libraries are kept: ``$TFCHECK_CACHE`` or ``~/.cache/tfcheck``."""
    d = os.environ.get("TFCHECK_CACHE")
    return Path(d) if d else Path.home() / ".cache" / "tfcheck"


def _source(points):
    """The C source for the point model's velocity, or None when the model is not covered (the
    velocity must read exactly one cell row: a spline terrain whose masking is the terrain or a
    closed form)."""
    v = points.velocity
    if points.nrows != 1 or v.n_in() != 5 or v.nnz_in(4) != CELL_WIDTH or v.sz_iw() != 0:
        return None
    cg = ca.CodeGenerator("tf_defect", {"with_header": False})
    cg.add(v)
    head = (f"/* tfcheck a posteriori defect, generated by ocp/direct/defect_kernel.py with CasADi {ca.__version__} */\n"
            f"#define TF_CELL_WIDTH {CELL_WIDTH}\n#define TF_SZ_ARG {max(v.sz_arg(), 5)}\n"
            f"#define TF_SZ_RES {max(v.sz_res(), 1)}\n#define TF_SZ_W {v.sz_w()}\n")
    return head + cg.dump() + _DRIVER_C


def _build(source):
    """Path of the shared library of ``source`` (cached by the SHA-256 of source and flags; built
    in a temporary directory and renamed into place, so parallel builders never clash), or None
    without a compiler or when compilation fails."""
    key = hashlib.sha256("\0".join([source, *COMPILE_FLAGS]).encode()).hexdigest()[:24]
    d = cache_dir()
    lib = d / f"defect-{key}.so"
    if lib.is_file():
        return lib
    cands = [os.environ["CC"]] if os.environ.get("CC") else ["gcc", "cc"]
    cc = next((p for p in map(shutil.which, cands) if p), None)
    if cc is None:
        return None
    try:
        d.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=d, prefix=".build-") as tmp:
            src, out = Path(tmp) / "defect.c", Path(tmp) / "defect.so"
            src.write_text(source)
            res = subprocess.run([cc, *COMPILE_FLAGS, "-o", str(out), str(src), "-lm"], capture_output=True, text=True)
            if res.returncode != 0:
                return None
            os.replace(out, lib)
    except OSError:
        return None
    return lib


_LIBS = {}  # source hash -> the loaded tf_rk4 (or None: not buildable), per process
_LOCK = threading.Lock()
_P = ctypes.POINTER(ctypes.c_double)


def kernel(points):
    """``tf_rk4`` of the point model's velocity as a Python callable
    ``(z0 (2, N), chi3 (3, m N), V3 (3, m N), hs, surface) -> z (2, N)``, or None (see the module
    docstring: the caller then runs the MX form)."""
    if "defect_kernel" in points.cache:
        return points.cache["defect_kernel"]
    src = _source(points)
    fn = None
    if src is not None:
        key = hashlib.sha256(src.encode()).hexdigest()
        with _LOCK:
            if key not in _LIBS:
                lib = _build(src)
                f = None
                if lib is not None:
                    f = ctypes.CDLL(str(lib)).tf_rk4
                    f.restype = ctypes.c_int
                    f.argtypes = [ctypes.c_longlong, ctypes.c_longlong, _P, _P, _P, ctypes.c_double, _P, _P,
                                  ctypes.c_longlong, _P, ctypes.c_longlong, _P]
                _LIBS[key] = f
            fn = _LIBS[key]
    if fn is not None:
        surface = points.surfaces[0]
        bx, by, rows = (np.ascontiguousarray(a, dtype=float) for a in surface.cell_table())

        def run(z0, chi3, V3, hs):
            N, m = z0.shape[1], chi3.shape[1] // z0.shape[1]
            z0, chi3, V3 = (np.asfortranarray(a, dtype=float) for a in (z0, chi3, V3))
            z = np.empty((2, N), order="F")
            ptr = lambda a: a.ctypes.data_as(_P)  # noqa: E731
            if fn(N, m, ptr(z0), ptr(chi3), ptr(V3), float(hs), ptr(rows), ptr(bx), bx.size, ptr(by), by.size, ptr(z)):
                z[:] = np.nan
            return z
        points.cache["defect_kernel"] = run
    else:
        points.cache["defect_kernel"] = None
    return points.cache["defect_kernel"]
