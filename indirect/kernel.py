"""The compiled Euler-solution integrator of the indirect engine.

An :class:`EulerKernel` integrates Euler solutions of the terrain-following problem -- the state
(x, y, chi) of Eqs. (11), (12) and a heading-rate law, with V = vmax (Eqs. 26-28) and the running
cost J of Eq. (17) -- from chosen initial headings chi(0), entirely in compiled code:

* the model comes from CasADi code generation of the shared expressions:
  :func:`ocp.model.euler_rhs_function` (``heading_rate="exact"``) or
  :func:`ocp.paper.paper_rhs_function` (``"paper"``, Eq. 25 as printed), the variational
  right-hand side :func:`ocp.model.variational_rhs_function`, the wind jets and, for closed-form
  (``exact``) surfaces, the surface jets;
* spline surfaces are evaluated by the hand-written bicubic B-spline evaluator of
  ``indirect/kernel.c`` (value and partials to third order in one pass) on the knots and
  coefficients of :class:`ocp.terrain.Surface` -- the same spline scipy evaluates;
* the integrator loops and the event location are in ``indirect/kernel.c``: the fixed-step
  Kutta-Merson integrator (the paper's; 4th order, measured) and an adaptive Dormand-Prince 5(4)
  pair whose steps end on the spline's knot lines (across them the right-hand side, which holds
  second partials, has kinks: unaligned steps lose the order and make the miss noisy at ~5e-9);
  events are bracketed on the cubic Hermite interpolant of each step and refined on true steps
  of the integrator, so an event state is as accurate as a step end.

The C translation unit is generated per case, compiled once with the system C compiler (``$CC``
or ``gcc``/``cc``) and cached on disk under ``$TFCHECK_CACHE`` (default ``~/.cache/tfcheck``),
keyed by the SHA-256 of its text, built atomically (a temporary name, then a rename) so that
parallel processes never load a half-written library.

Conventions (as in :mod:`ocp.model`): lengths in the case's unit, time in length / speed units,
chi in radians, chi = 0 toward +x, a positive chi turns toward -y (Eq. 12). Events and the signed
miss distance are those of :mod:`indirect.trajectory`.
"""
import ctypes
import dataclasses
import math
import os
import threading
from pathlib import Path

import casadi as ca
import numpy as np

from ocp import cbuild, model, paper
from ocp.cbuild import NATIVE_FLAG, CompilerNotFoundError  # noqa: F401 -- the error is part of this module's API
from ocp.options import check_choice
from ocp.terrain import SPLINE_DEGREE
from ocp.variants import EXCESS_PIECES

from .options import DEFAULT_HEADING_RATE
from .shooter import Shooter
from .trajectory import (DEFAULT_ATOL, DEFAULT_RTOL, DEFAULT_STEPS, HEADING_RATES, INTEGRATORS, LEGENDRE_FAILS,
                         LEGENDRE_MARGIN, STATUSES, Approach, Trajectory, check_stop_after, stop_count)

_INTEGRATOR_CODES = {"kutta-merson": 0, "adaptive": 1}

# First trial step of the adaptive integrator, as a fraction of T_ref (the controller adapts it).
ADAPTIVE_FIRST_STEP = 1e-3
# Step budget per trajectory (the adaptive integrator's accepted plus rejected steps; Kutta-Merson
# steps, at most those that reach t_max): a trajectory that hits it ends as "failed" with the
# reason "the step budget was exhausted". 1e6 steps are about 2 s of one core (two-hills: ~2 us
# a Kutta-Merson step); the shipped cases' trajectories take at most a few thousand.
MAX_STEPS = 1_000_000
MAX_APPROACHES = 64  # closest approaches recorded per trajectory (all are counted)
# Rows of the shared path buffer allocated per trajectory at first (it grows on demand).
# Batches without paths (scans, searches) run on this many threads: each heading is independent
# and computed by the same code, so the results are bitwise those of one thread. Set
# TFCHECK_THREADS to override (1: no threads).
THREADS = max(1, int(os.environ.get("TFCHECK_THREADS", "0")) or (os.cpu_count() or 1))
THREAD_MIN_HEADINGS = 4  # below this a batch runs on the calling thread only
PATH_ROWS_GUESS = 256
PATH_ROWS_MAX = 1 << 21  # rows of one path buffer (a larger fan runs in several compiled calls)
# IEEE results: no -ffast-math, and no contraction into fused multiply-adds (ISO C mode implies
# it; stated explicitly), so -march=native only vectorises and the numbers are bitwise those of
# a portable build (measured: identical paths; ~30 % faster fans). A library built with
# -march=native runs only on CPUs like the one that built it, so the cache key includes the CPU.
COMPILE_FLAGS = ("-O3", "-std=c99", "-ffp-contract=off", "-fPIC", "-shared", "-pthread")
# NATIVE_FLAG (ocp.cbuild): -march=native, dropped if the compiler rejects it
KERNEL_WHAT = "the compiled Euler kernel"
KERNEL_WITHOUT = "indirect.reference (scipy) works without one"

_REASONS = {0: "", 1: "the state or its rate became non-finite",
            2: "the adaptive step size underflowed", 3: "the step budget was exhausted",
            4: "stopped by an interrupt",
            5: LEGENDRE_FAILS}
KERNEL_C = Path(__file__).with_name("kernel.c")




# ------------------------------------------------------------------ ctypes mirrors of kernel.c
class _Spline(ctypes.Structure):
    _fields_ = [("tx", ctypes.POINTER(ctypes.c_double)), ("ty", ctypes.POINTER(ctypes.c_double)),
                ("c", ctypes.POINTER(ctypes.c_double)), ("ntx", ctypes.c_long), ("nty", ctypes.c_long),
                ("pp", ctypes.POINTER(ctypes.c_double)), ("gx", ctypes.c_double), ("gy", ctypes.c_double)]


class _Model(ctypes.Structure):
    _fields_ = [("F", _Spline), ("M", _Spline), ("K", ctypes.c_double), ("V", ctypes.c_double),
                ("goal", ctypes.c_double * 2), ("xmin", ctypes.c_double), ("xmax", ctypes.c_double),
                ("ymin", ctypes.c_double), ("ymax", ctypes.c_double)]


class _Options(ctypes.Structure):
    _fields_ = [("integrator", ctypes.c_int), ("variational", ctypes.c_int),
                ("stop_after", ctypes.c_int), ("max_approaches", ctypes.c_int),
                ("dt", ctypes.c_double), ("t_max", ctypes.c_double), ("rtol", ctypes.c_double),
                ("atol", ctypes.c_double), ("max_steps", ctypes.c_long), ("stop", ctypes.POINTER(ctypes.c_int))]


def _ptr(a, ctype=ctypes.c_double):
    return a.ctypes.data_as(ctypes.POINTER(ctype))


_D, _I, _L = (ctypes.POINTER(t) for t in (ctypes.c_double, ctypes.c_int, ctypes.c_long))
_MODEL, _OPTIONS = ctypes.POINTER(_Model), ctypes.POINTER(_Options)
# Every function of kernel.c that Python calls: (restype, argtypes), as declared there
SIGNATURES = {
    "tf_spline_prepare": (None, [ctypes.POINTER(_Spline)]),
    "tf_run": (ctypes.c_int, [_MODEL, _OPTIONS, _D, ctypes.c_int, _D, _D, ctypes.c_long, _L, _L, _I, _I, _L,
                              _I, _D, _D]),
    "tf_run_threads": (ctypes.c_int, [_MODEL, _OPTIONS, _D, ctypes.c_int, _D, _I, _L, _I, _I, _L, _I, _D, _D,
                                      ctypes.c_int]),
    "tf_eval_fields": (None, [_MODEL, ctypes.c_int, _D, ctypes.c_int, _D]),
    "tf_eval_spline": (None, [_MODEL, ctypes.c_int, ctypes.c_int, _D, _D]),
    "tf_eval_rhs": (None, [_MODEL, ctypes.c_int, ctypes.c_int, _D, _D]),
    "tf_struct_sizes": (None, [_L]),
    "tf_guard": (None, [_I]),
}
STRUCTS = (_Spline, _Model, _Options)  # the C structures' ctypes mirrors, in the order tf_struct_sizes reports them


def load_library(path):
    """The compiled kernel at ``path`` with every function's ``restype`` and ``argtypes``
    declared (:data:`SIGNATURES`), after checking that the C structures have the sizes of their
    ctypes mirrors (RuntimeError naming the first that differs)."""
    lib = ctypes.CDLL(str(path))
    for name, (restype, argtypes) in SIGNATURES.items():
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = restype, argtypes
    check_struct_sizes(lib, path)
    return lib


def check_struct_sizes(lib, path, structs=STRUCTS):
    """RuntimeError naming the first of ``structs`` (the ctypes mirrors, in the order the
    library's ``tf_struct_sizes`` reports its C structures) whose size is not the C one."""
    sizes = np.zeros(len(structs), np.int64)
    lib.tf_struct_sizes(_ptr(sizes, ctypes.c_long))
    for struct, size in zip(structs, sizes.tolist()):
        if ctypes.sizeof(struct) != size:
            raise RuntimeError(f"{path}: the C structure of {struct.__name__} has {size} bytes, its ctypes "
                               f"mirror in indirect/kernel.py {ctypes.sizeof(struct)}: they must be changed together")


# ------------------------------------------------------------------ code generation
def _surface_jet_function(expr, order, name):
    """``Function(name, [x, y], [jet])`` of a closed form: (S, Sx, Sy, Sxx, Sxy, Syy) and, for
    ``order=3``, (Sxxx, Sxxy, Sxyy, Syyy), by CasADi AD (the layout of :data:`ocp.model.JET3_NAMES`)."""
    xs, ys = ca.SX.sym("x"), ca.SX.sym("y")
    e = ca.SX(expr(xs, ys))
    ex, ey = ca.jacobian(e, xs), ca.jacobian(e, ys)
    exx, exy, eyy = ca.jacobian(ex, xs), ca.jacobian(ex, ys), ca.jacobian(ey, ys)
    outs = [e, ex, ey, exx, exy, eyy]
    if order == 3:
        outs += [ca.jacobian(exx, xs), ca.jacobian(exx, ys), ca.jacobian(exy, ys), ca.jacobian(eyy, ys)]
    return ca.Function(name, [xs, ys], [ca.densify(ca.vertcat(*outs))])


def _renamed(fun, name):
    args = [ca.SX.sym(f"a{i}", fun.sparsity_in(i)) for i in range(fun.n_in())]
    # dense outputs: generated C writes only structural nonzeros
    return ca.Function(name, args, [ca.densify(o) for o in fun.call(args)], {"cse": True})


def _m_kind(case):
    if case.M is case.F:
        return 0
    return 1 if case.M.kind == "spline" else 2


def generate_source(case, heading_rate=DEFAULT_HEADING_RATE):
    """The C translation unit of the kernel for ``case``: a configuration block, the CasADi C of
    the model functions, then ``kernel.c``. Returns the text (deterministic for a given case)."""
    form = case.formulation
    rhs = model.euler_rhs_function(form=form) if heading_rate == "exact" else paper.paper_rhs_function()
    funs = [_renamed(rhs, "tfg_rhs"), _renamed(model.variational_rhs_function(rhs), "tfg_var")]
    if form.has_penalty:  # H_chichi can reach 0: the kernel stops there (TF_LEGENDRE)
        diag = model.diagnostics_function(form)
        args = [ca.SX.sym(diag.name_in(i), diag.sparsity_in(i)) for i in range(4)]
        hcc = diag.call(dict(zip(model.DIAGNOSTICS_INPUTS, args)))["H_chichi"]
        funs.append(ca.Function("tfg_hcc", args, [ca.densify(hcc)], {"cse": True}))
    if form.has_kink:  # the band edge |gamma| = max: the adaptive integrator steps mode by mode (TF_BAND)
        funs.append(_renamed(model.band_edge_function(form), "tfg_band"))
        for mode, tag in EXCESS_PIECES.items():  # kernel.c's band modes 1, 2, 3
            piece = model.euler_rhs_function(form=dataclasses.replace(form, excess_mode=mode))
            funs += [_renamed(piece, f"tfg_rhs_{tag}"), _renamed(model.variational_rhs_function(piece), f"tfg_var_{tag}")]
    xs, ys = ca.SX.sym("x"), ca.SX.sym("y")
    wu = _surface_jet_function(case.wind_u, 2, "u")(xs, ys)
    wv = _surface_jet_function(case.wind_v, 2, "v")(xs, ys)
    funs.append(ca.Function("tfg_wind", [xs, ys], [ca.densify(ca.vertcat(wu, wv))]))
    f_exact = case.F.kind == "exact"
    if f_exact:
        funs.append(_surface_jet_function(case.F.expr, 3, "tfg_Fjet"))
    m_kind = _m_kind(case)
    if m_kind == 2:
        funs.append(_surface_jet_function(case.M.expr, 2, "tfg_Mjet"))
    cg = ca.CodeGenerator("tfg", {"with_header": False, "casadi_real": "double"})
    for f in funs:
        cg.add(f)
    sz_w = max(int(f.sz_w()) for f in funs)
    variant = "" if form.is_base else f", {form!r}"
    head = (f"/* tfcheck kernel, heading rate {heading_rate!r}{variant}; generated by indirect/kernel.py with"
            f" CasADi {ca.__version__} */\n#define _POSIX_C_SOURCE 200809L\n"
            f"#define TF_F_EXACT {int(f_exact)}\n#define TF_M_KIND {m_kind}\n#define TFG_SZ_W {sz_w}\n"
            + (f"#define TF_LEGENDRE 1\n#define TF_LEGENDRE_MARGIN {LEGENDRE_MARGIN!r}\n" if form.has_penalty else "")
            + (f"#define TF_BAND 1\n#define TF_SIN_MAX {math.sin(form.excess_max)!r}\n" if form.has_kink else ""))
    return head + cg.dump() + "\n" + KERNEL_C.read_text()


def kernel_library(case, heading_rate=DEFAULT_HEADING_RATE):
    """:func:`build_library` of :func:`generate_source`, the source generated only when needed.
    A case whose terrain and masking enter as data (a spline F; M = F or a spline) and that has
    no wind has one source per heading-rate law, masking kind and formulation (whose constants,
    E, g and the penalties' weights, are in the code), so its library is remembered
    (:func:`ocp.cbuild.memo_library`: keyed by those and by the engines' code) and loaded
    without generating the source (24 ms a run); closed forms are code, generated every time."""
    if case.F.kind == "exact" or _m_kind(case) == 2 or case.has_wind:
        return build_library(generate_source(case, heading_rate))
    form = "" if case.formulation.is_base else f"; {case.formulation!r}"  # its constants are in the code
    return cbuild.memo_library(f"heading rate {heading_rate}; masking kind {_m_kind(case)}{form}", "kernel",
                               lambda: generate_source(case, heading_rate), build_library,
                               (*COMPILE_FLAGS, NATIVE_FLAG))


def find_compiler():
    """The C compiler command (:func:`ocp.cbuild.find_compiler`); raises
    :class:`CompilerNotFoundError` naming what is missing."""
    return cbuild.find_compiler(KERNEL_WHAT, KERNEL_WITHOUT)


def build_library(source):
    """Path of the shared library compiled from ``source`` with :data:`COMPILE_FLAGS` and
    :data:`NATIVE_FLAG` (without it if the compiler rejects it), cached by
    :func:`ocp.cbuild.build_library`. Raises :class:`CompilerNotFoundError`, or RuntimeError with
    the compiler's output if compilation fails."""
    return cbuild.build_library(source, (*COMPILE_FLAGS, NATIVE_FLAG), "kernel", COMPILE_FLAGS,
                                KERNEL_WHAT, KERNEL_WITHOUT)


# ------------------------------------------------------------------ the kernel
class EulerKernel(Shooter):
    """Compiled Euler solutions of one case (a :class:`~indirect.shooter.Shooter`).

    Parameters
    ----------
    case : ocp.case.Case
    heading_rate : ``"exact"`` (chi_dot by CasADi AD on the model, winds included) or
        ``"paper"`` (Eq. 25 as printed; no winds in chi_dot).

    Attributes
    ----------
    T_ref : |goal - start| / vmax, the time of the straight flight; the Kutta-Merson step is
        ``T_ref / steps``.
    start, goal : arrays (2,); extent : ((xmin, xmax), (ymin, ymax)); V : vmax.
    max_steps : the step budget of each trajectory (default :data:`MAX_STEPS`; settable).
    """

    name = "kernel"

    def __init__(self, case, heading_rate=DEFAULT_HEADING_RATE):
        check_choice(heading_rate, HEADING_RATES, "heading rate")
        self.case = case
        self.heading_rate = heading_rate
        self.T_ref = math.hypot(case.goal[0] - case.start[0], case.goal[1] - case.start[1]) / case.max_speed
        if not self.T_ref > 0:
            raise ValueError("start and goal coincide: T_ref = |goal - start| / vmax is zero")
        self.library_path = kernel_library(case, heading_rate)
        self._lib = load_library(self.library_path)
        self._keep = []
        self._model = _Model()
        self._model.F = self._spline(case.F)
        self._model.M = self._spline(case.M) if case.M is not case.F else _Spline()
        self._model.K, self._model.V = case.K, case.vmax
        self._model.goal[0], self._model.goal[1] = case.goal
        (self._model.xmin, self._model.xmax), (self._model.ymin, self._model.ymax) = case.extent
        self._start = np.array(case.start, float)
        # the attributes the search code reads from either shooter (indirect.reference has them)
        self.start = self._start.copy()
        self.goal = np.array(case.goal, float)
        self.extent = case.extent
        self.V = case.vmax  # V = V_max is optimal (Eqs. 26-28)
        self.max_steps = MAX_STEPS

    def _spline(self, surface):
        s = _Spline()
        if surface.kind != "spline":
            return s
        assert SPLINE_DEGREE == 3
        tx, ty = np.ascontiguousarray(surface.tx), np.ascontiguousarray(surface.ty)
        c = np.ascontiguousarray(surface.c, dtype=float)
        pp = np.empty(16 * (tx.size - 7) * (ty.size - 7))  # filled by tf_spline_prepare
        self._keep += [tx, ty, c, pp]
        s.tx, s.ty, s.c, s.pp = _ptr(tx), _ptr(ty), _ptr(c), _ptr(pp)
        s.ntx, s.nty = tx.size, ty.size
        s.gx = (tx.size - 7) / (tx[-4] - tx[3])
        s.gy = (ty.size - 7) / (ty[-4] - ty[3])
        self._lib.tf_spline_prepare(ctypes.byref(s))
        return s

    # -------------------------------------------------------------- options
    def _options(self, integrator, steps, stop, variational, t_max, rtol, atol):
        check_choice(integrator, INTEGRATORS, "integrator")
        if int(steps) < 1:
            raise ValueError(f"steps must be >= 1, got {steps}")
        t_max = self.case.tf_max if t_max is None else float(t_max)
        if not t_max > 0:
            raise ValueError(f"t_max must be > 0, got {t_max}")
        if not (rtol > 0 and atol > 0):
            raise ValueError(f"rtol and atol must be > 0, got {rtol}, {atol}")
        o = _Options()
        o.integrator = _INTEGRATOR_CODES[integrator]
        o.variational = int(bool(variational))
        o.stop_after = int(stop)  # the closest approach that ends a run (0: none)
        o.max_approaches = MAX_APPROACHES
        o.t_max, o.rtol, o.atol = t_max, float(rtol), float(atol)
        max_steps = int(self.max_steps)
        if max_steps < 1:
            raise ValueError(f"max_steps must be >= 1, got {self.max_steps}")
        if integrator == "kutta-merson":
            o.dt = self.T_ref / int(steps)
            o.max_steps = int(min(math.ceil(t_max / o.dt) + 2, max_steps))
        else:
            o.dt = ADAPTIVE_FIRST_STEP * self.T_ref
            o.max_steps = int(max_steps)
        return o

    def _call(self, fn, o, *args):
        """``fn(*args)`` (a compiled entry point taking the options ``o``), stopped by an
        interrupt: from Python's main thread the call runs under the kernel's interrupt guard
        (``tf_guard`` in kernel.c), so that SIGINT or SIGTERM sets ``o.stop``, the trajectories
        end within a step, and Python's handler (Ctrl-C's KeyboardInterrupt, the CLI's SIGTERM
        handler) raises here when the call returns. Other threads, to which Python never hands a
        signal, call in place; the stop flag is theirs too."""
        flag = ctypes.c_int(0)
        o.stop = ctypes.pointer(flag)
        if threading.current_thread() is not threading.main_thread():
            return fn(*args)
        self._lib.tf_guard(o.stop)
        try:
            out = fn(*args)
        finally:
            self._lib.tf_guard(None)
        if flag.value:  # a signal arrived: its handler runs now (and raises), the results are partial
            ctypes.pythonapi.PyErr_CheckSignals()
            raise KeyboardInterrupt
        return out

    def _run(self, chi0s, o, keep_paths, stop_each=None):
        chi0s = np.ascontiguousarray(np.atleast_1d(np.asarray(chi0s, float)))
        n = chi0s.size
        if stop_each is not None:
            stop_each = np.ascontiguousarray(stop_each, np.int32)
        width = 9 if o.variational else 5
        offset = np.zeros(n, np.int64)
        count = np.zeros(n, np.int64)
        status = np.full(n, -1, np.int32)
        reason = np.zeros(n, np.int32)
        nfev = np.zeros(n, np.int64)
        n_app = np.zeros(n, np.int32)
        app = np.full((n, MAX_APPROACHES, 5), np.nan)
        final = np.zeros((n, width))
        chunks = []  # (first heading, last heading + 1, buffer)
        if not keep_paths:
            threads = THREADS if n >= THREAD_MIN_HEADINGS else 1
            self._call(
                self._lib.tf_run_threads, o, ctypes.byref(self._model), ctypes.byref(o), _ptr(self._start),
                ctypes.c_int(n), _ptr(chi0s),
                None if stop_each is None else _ptr(stop_each, ctypes.c_int), _ptr(count, ctypes.c_long),
                _ptr(status, ctypes.c_int), _ptr(reason, ctypes.c_int),
                _ptr(nfev, ctypes.c_long), _ptr(n_app, ctypes.c_int), _ptr(app), _ptr(final), ctypes.c_int(threads))
            chunks.append((0, n, None))
            return dict(chi0=chi0s, offset=offset, count=count, status=status, reason=reason, nfev=nfev,
                        n_app=n_app, app=app, final=final, chunks=chunks, width=width)
        i0 = 0
        rows = min(max(PATH_ROWS_GUESS, min(o.max_steps + 2, 4096)) * max(n, 1), PATH_ROWS_MAX)
        while i0 < n:
            buf = np.empty((rows, width))
            done = self._call(
                self._lib.tf_run, o, ctypes.byref(self._model), ctypes.byref(o), _ptr(self._start), ctypes.c_int(n - i0),
                _ptr(chi0s[i0:]), _ptr(buf), ctypes.c_long(rows),
                _ptr(offset[i0:], ctypes.c_long), _ptr(count[i0:], ctypes.c_long),
                _ptr(status[i0:], ctypes.c_int), _ptr(reason[i0:], ctypes.c_int),
                _ptr(nfev[i0:], ctypes.c_long), _ptr(n_app[i0:], ctypes.c_int),
                _ptr(app[i0:]), _ptr(final[i0:]))
            if done == 0:
                rows *= 2  # one trajectory did not fit in an empty buffer
                continue
            chunks.append((i0, i0 + done, buf))
            i0 += done
        return dict(chi0=chi0s, offset=offset, count=count, status=status, reason=reason, nfev=nfev,
                    n_app=n_app, app=app, final=final, chunks=chunks, width=width)

    # -------------------------------------------------------------- public API
    def shoot(self, chi0, integrator="kutta-merson", steps=DEFAULT_STEPS, stop_at_closest=True,
              variational=False, t_max=None, rtol=DEFAULT_RTOL, atol=DEFAULT_ATOL, stop_after=None):
        """One Euler solution from ``chi0`` (rad): a :class:`~indirect.trajectory.Trajectory`.

        ``integrator``: ``"kutta-merson"`` (fixed step T_ref/steps, Merson's 4th-order 5-stage method;
        path nodes at t = i T_ref/steps exactly) or ``"adaptive"`` (Dormand-Prince 5(4), local
        error per step below rtol*|y| + atol in the RMS norm over (x, y, chi, J) -- the
        variations are integrated on the same steps but not error-controlled -- steps ending on
        spline knot lines).
        Runs until the first closest approach (if ``stop_at_closest``; the j-th with
        ``stop_after`` = j), leaving the terrain extent or ``t_max`` (default ``case.tf_max``).
        ``variational=True`` also integrates d(x, y, chi, J)/d chi0 and fills ``dxy_dchi0``
        (n, 2) and ``dchi_dchi0`` (n,)."""
        return self.fan([chi0], integrator=integrator, steps=steps, stop_at_closest=stop_at_closest,
                        variational=variational, t_max=t_max, rtol=rtol, atol=atol, stop_after=stop_after)[0]

    def fan(self, chi0s, integrator="kutta-merson", steps=DEFAULT_STEPS, stop_at_closest=True,
            variational=False, t_max=None, rtol=DEFAULT_RTOL, atol=DEFAULT_ATOL, stop_after=None):
        """Euler solutions from each heading of ``chi0s`` (shape (n,), rad), in one compiled call;
        the same options and results as :meth:`shoot` (bitwise the same numbers)."""
        o = self._options(integrator, steps, stop_count(stop_at_closest, stop_after, MAX_APPROACHES),
                          variational, t_max, rtol, atol)
        r = self._run(chi0s, o, keep_paths=True)
        for key in ("status", "n_app", "nfev", "chi0"):
            r[f"{key}_list"] = r[key].tolist()
        out = []
        for lo, hi, buf in r["chunks"]:
            for i in range(lo, hi):
                rows = buf[r["offset"][i]:r["offset"][i] + r["count"][i]]
                out.append(self._trajectory(r, i, rows, bool(o.variational)))
        return out

    def misses(self, chi0s, integrator="kutta-merson", steps=DEFAULT_STEPS, stop_at_closest=True,
               t_max=None, rtol=DEFAULT_RTOL, atol=DEFAULT_ATOL, approaches=1, stop_after=None):
        """A fast scan without paths: a dict of arrays over ``chi0s`` (shape (n,)):

        ``miss`` signed miss at the first closest approach (NaN if none; positive with the goal
        to the left of the path), ``t``, ``J``, ``x``, ``y`` at that approach (at termination if
        there is none, as :class:`indirect.reference.ReferenceShooter` does), ``status`` (int
        codes into :data:`indirect.trajectory.STATUSES`), ``n_approaches`` (closest approaches
        before termination: 0 or 1 with ``stop_at_closest``), ``t_end``, ``x_end``, ``y_end``,
        ``J_end`` at termination, and ``nfev`` (right-hand-side evaluations).

        With ``approaches`` = k > 1 (which needs ``stop_at_closest=False`` to see more than one),
        also ``approach_miss``, ``approach_t``, ``approach_x``, ``approach_y``, ``approach_J`` of
        shape (n, k): the first k closest approaches of each heading (NaN where there are fewer).
        ``stop_after`` = j ends each run at its j-th closest approach (status ``"closest"``;
        overrides ``stop_at_closest``): ``approaches=3, stop_after=3`` is the cheapest way to
        the first three approaches. An array of shape (n,) gives each heading its own j (one
        batch for headings that need different approaches)."""
        if not 1 <= int(approaches) <= MAX_APPROACHES:
            raise ValueError(f"approaches must be in [1, {MAX_APPROACHES}], got {approaches}")
        o = self._options(integrator, steps, int(bool(stop_at_closest)), False, t_max, rtol, atol)
        stop_each = None
        if stop_after is not None:
            stop_each = check_stop_after(stop_after, np.size(chi0s), MAX_APPROACHES)
            if stop_each.ndim == 0:
                o.stop_after, stop_each = int(stop_each), None
        r = self._run(chi0s, o, keep_paths=False, stop_each=stop_each)
        first = r["app"][:, 0, :]
        has = r["n_app"] > 0
        fin = r["final"]
        out = {"miss": np.where(has, first[:, 3], np.nan), "status": r["status"].astype(np.int64),
               "n_approaches": r["n_app"].astype(np.int64), "nfev": r["nfev"].copy()}
        for key, col_app, col_fin in (("t", 0, 0), ("x", 1, 1), ("y", 2, 2), ("J", 4, 4)):
            out[key] = np.where(has, first[:, col_app], fin[:, col_fin])
            out[f"{key}_end"] = fin[:, col_fin].copy()
        if approaches > 1:
            k = int(approaches)
            seen = np.arange(k)[None, :] < r["n_app"][:, None]
            for key, col in (("miss", 3), ("t", 0), ("x", 1), ("y", 2), ("J", 4)):
                out[f"approach_{key}"] = np.where(seen, r["app"][:, :k, col], np.nan)
        return out

    def _trajectory(self, r, i, rows, variational):
        status = STATUSES[r["status_list"][i]]
        k = r["n_app_list"][i]
        apps = [Approach(*row) for row in r["app"][i, :min(k, MAX_APPROACHES)].tolist()]  # (t, x, y, miss, J)
        cols = rows.T.copy()  # one allocation; t, x, y, chi, J are its rows
        t, x, y, chi, J = cols[:5]
        if status == "closest":  # the run ended at its last recorded approach
            a = apps[-1]
            which = "closest approach" if len(apps) == 1 else f"closest approach {len(apps)}"
            msg = f"{which} to the goal at t = {a.t:.12g}, signed miss {a.miss:.6g}"
        elif status == "left-terrain":
            msg = f"left the terrain extent at t = {t[-1]:.12g}, (x, y) = ({x[-1]:.9g}, {y[-1]:.9g})"
        elif status == "time-limit":
            msg = f"reached the time limit t = {t[-1]:.12g}"
        else:
            msg = f"integration failed at t = {t[-1]:.12g}: {_REASONS[int(r['reason'][i])]}"
        if k > MAX_APPROACHES:
            msg += f" ({k} closest approaches, the first {MAX_APPROACHES} recorded)"
        return Trajectory(chi0=r["chi0_list"][i], t=t, x=x, y=y, chi=chi, J=J, status=status,
                          message=msg, approaches=apps,
                          dxy_dchi0=cols[5:7].T.copy() if variational else None,
                          dchi_dchi0=cols[7] if variational else None,
                          nfev=r["nfev_list"][i], shooter=self)

    # -------------------------------------------------------------- compiled pieces, for tests
    def fields(self, x, y, order=3):
        """The :data:`ocp.model.JET3_NAMES` jet (shape (n, 28)) of the case's fields at points, as
        the compiled kernel sees them (``order=2`` zeroes F's third partials)."""
        xy = np.ascontiguousarray(np.column_stack([np.ravel(x), np.ravel(y)]), float)
        out = np.empty((xy.shape[0], len(model.JET3_NAMES)))
        self._lib.tf_eval_fields(ctypes.byref(self._model), ctypes.c_int(xy.shape[0]), _ptr(xy),
                                 ctypes.c_int(order), _ptr(out))
        return out

    def spline_jet(self, x, y, which="F"):
        """The compiled bicubic evaluator on surface ``which`` ("F" or "M", a spline): shape
        (n, 10) = (S, Sx, Sy, Sxx, Sxy, Syy, Sxxx, Sxxy, Sxyy, Syyy)."""
        surf = self.case.F if which == "F" else self.case.M
        if surf.kind != "spline":
            raise ValueError(f"surface {which} is not a spline")
        xy = np.ascontiguousarray(np.column_stack([np.ravel(x), np.ravel(y)]), float)
        out = np.empty((xy.shape[0], 10))
        self._lib.tf_eval_spline(ctypes.byref(self._model), ctypes.c_int(0 if which == "F" else 1),
                                 ctypes.c_int(xy.shape[0]), _ptr(xy), _ptr(out))
        return out

    def rhs(self, states, variational=False):
        """The compiled right-hand side at states, one state a column (:class:`~indirect.shooter.Shooter`):
        shape (4,) or (4, n) -> the same shape (x_dot, y_dot, chi_dot, J_dot), or with
        ``variational`` (8,) or (8, n), including A d(x, y, chi)/d chi0."""
        z = np.asarray(states, float)
        w = 8 if variational else 4
        y = np.ascontiguousarray(z.reshape(w, -1).T)  # the C side wants one state a row
        out = np.empty_like(y)
        self._lib.tf_eval_rhs(ctypes.byref(self._model), ctypes.c_int(int(variational)),
                              ctypes.c_int(y.shape[0]), _ptr(y), _ptr(out))
        return out.T.reshape(z.shape)
