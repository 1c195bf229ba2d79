"""The necessary conditions along an Euler solution (any Trajectory of either shooter): the
costates of Eqs. (23)-(24), H (Eq. 19; 0 by Eq. 22) and H_chi (Eq. 21) with them, the
Euler-Lagrange residual (Eq. 20), Legendre-Clebsch (Eq. 31) and the switching function S
(Eq. 27) against the printed Eq. (28).

The costates are *defined* by H = 0 and H_chi = 0 (Eqs. 23-24 solve those two equations for
lambda_x, lambda_y), so those residuals are rounding-level on every path, extremal or not; the
Euler-Lagrange residual is what tells an extremal of the exact law from any other path (and what
exposes a wrong heading-rate law such as the printed Eq. 25).
"""
import ctypes
import functools

import casadi as ca
import numpy as np

from ocp import cbuild, model, paper
from ocp.variants import BASE


@functools.cache  # built once per process and formulation, not once per extremal
def _costate_rate_function(form=BASE):
    """SX Function (state (3), jet, K, V) -> d(lambda_x, lambda_y)/d(x, y, chi) (2x3): the
    costates of Eqs. (23)-(24) (:func:`ocp.model.costates`, for ``form``'s speed law and running
    cost; V is vmax) differentiated along the state."""
    X, Y, chi = ca.SX.sym("X"), ca.SX.sym("Y"), ca.SX.sym("chi")
    jet = ca.SX.sym("jet", len(model.JET_NAMES))
    K, V = ca.SX.sym("K"), ca.SX.sym("V")
    f = model.jet_fields(jet)
    g = ca.gradient(f.F(X, Y), ca.vertcat(X, Y))
    Va = model.speed(form, f.F(X, Y), V)  # vmax or Eq. (16)
    lam = ca.vertcat(*model.costates(K, f.M(X, Y), g[0], g[1], chi, Va, f.u(X, Y), f.v(X, Y), form))
    Jl = ca.substitute(ca.jacobian(lam, ca.vertcat(X, Y, chi)), ca.vertcat(X, Y), ca.DM.zeros(2))
    return ca.Function("costate_rate", [chi, jet, K, V], [Jl])


def _sx_check_functions(form=BASE):
    """The SX functions of the path checks, (diagnostics, costate_rate): the same for every case
    of one formulation, since the fields enter as the jet."""
    return model.diagnostics_function(form), _costate_rate_function(form)


def _map_evaluator(diagnostics, costate_rate):
    """``evaluate(states (3, n), jets (n, nj), K, V) -> ({output: (n,)}, costate rates (n, 2, 3))``
    by CasADi maps of the two functions."""
    def evaluate(states, jets, K, V):
        n = states.shape[1]
        out = diagnostics.map(n).call({"state": states, "jet": jets.T, "K": K, "V": V})
        d = {k: np.asarray(v, float).ravel() for k, v in out.items()}
        Jl = np.asarray(costate_rate.map(n)(states[2:3], jets.T, K, V), float)
        return d, Jl.reshape(2, n, 3).transpose(1, 0, 2)
    return evaluate


_LOOP_C = r"""
/* Both functions at every node: state (3, n) and jet (TF_NJ, n) column-major, K and V scalars;
   output o of diagnostics at node i in diag[o][i], the 2 x 3 costate rate (column-major) in
   rate[6 i .. 6 i + 5]: the layout of CasADi's maps of the two functions. */
int tf_checks(casadi_int n, const casadi_real* state, const casadi_real* jet, const casadi_real* K,
              const casadi_real* V, casadi_real** diag, casadi_real* rate) {
  const casadi_real* arg[TF_SZ_ARG];
  casadi_real* res[TF_SZ_RES];
  casadi_real w[TF_SZ_W + 1];
  casadi_int i, o;
  for (i = 0; i < n; ++i) {
    arg[0] = state + 3 * i; arg[1] = jet + TF_NJ * i; arg[2] = K; arg[3] = V;
    for (o = 0; o < TF_DIAG_NOUT; ++o) res[o] = diag[o] + i;
    if (diagnostics(arg, res, 0, w, 0)) return 1;
    arg[0] = state + 3 * i + 2;  /* chi */
    res[0] = rate + 6 * i;
    if (costate_rate(arg, res, 0, w, 0)) return 1;
  }
  return 0;
}
"""


def _loop_source(functions):
    """The C of both functions (CasADi's code generator) and of :data:`_LOOP_C`, or None when
    their signatures are not the ones the loop assumes (dense scalar diagnostics outputs, a dense
    2 x 3 costate rate, no integer work)."""
    diag, rate = functions
    nj = len(model.JET_NAMES)
    if (diag.n_in() != 4 or rate.n_in() != 4 or diag.nnz_in(0) != 3 or diag.nnz_in(1) != nj or rate.nnz_in(1) != nj
            or any(diag.nnz_out(o) != 1 for o in range(diag.n_out())) or rate.n_out() != 1
            or rate.sparsity_out(0).shape != (2, 3) or rate.nnz_out(0) != 6 or diag.sz_iw() or rate.sz_iw()):
        return None
    what = "the path checks' compiled code"
    head = (f"#define TF_NJ {nj}\n#define TF_DIAG_NOUT {diag.n_out()}\n"
            f"#define TF_SZ_ARG {max(diag.sz_arg(), rate.sz_arg())}\n#define TF_SZ_RES {max(diag.sz_res(), rate.sz_res())}\n"
            f"#define TF_SZ_W {max(diag.sz_w(), rate.sz_w())}\n")
    return cbuild.functions_source(functions, "conditions", what) + "\n" + head + _LOOP_C


_P = ctypes.POINTER(ctypes.c_double)


def _loop_evaluator(lib_path, names):
    """``evaluate`` (as :func:`_map_evaluator`) by the library's ``tf_checks``: one C call for
    every node, where a CasADi map cost about 2 us a node (two-hills' 45 checked paths, 10170
    nodes: 51 -> 4 ms for the two functions). ``names``: diagnostics' output names."""
    fn = ctypes.CDLL(str(lib_path)).tf_checks
    fn.restype = ctypes.c_int
    fn.argtypes = [ctypes.c_longlong, _P, _P, _P, _P, ctypes.POINTER(_P), _P]

    def evaluate(states, jets, K, V):
        n = states.shape[1]
        st, jt = np.asfortranarray(states, dtype=float), np.ascontiguousarray(jets, dtype=float)
        Kv, Vv = np.array([K], float), np.array([V], float)
        diag = np.empty((len(names), n))
        rate = np.empty(6 * n)
        rows = (_P * len(names))(*(diag[o].ctypes.data_as(_P) for o in range(len(names))))
        ptr = lambda a: a.ctypes.data_as(_P)  # noqa: E731
        if fn(n, ptr(st), ptr(jt), ptr(Kv), ptr(Vv), rows, ptr(rate)):
            raise RuntimeError("the path checks' compiled functions failed")
        # as the map's (2, 3 n) matrix, in its memory order: einsum's rounding depends on the layout
        return dict(zip(names, diag)), np.ascontiguousarray(rate.reshape(3 * n, 2).T).reshape(2, n, 3).transpose(1, 0, 2)
    return evaluate


COMPILED = cbuild.COMPILED  # the path checks' loop in C where a compiler is found; TFCHECK_COMPILED=0: CasADi maps


def check_evaluator(form=BASE, compiled=None):
    """How the path checks evaluate their two SX functions over nodes: with ``compiled`` (None:
    :data:`COMPILED`), one C loop over the functions' generated C (:func:`_loop_evaluator`;
    bitwise the SX functions' numbers, tested; one library for every case, remembered by
    :func:`ocp.cbuild.memo_library`, so a run loads it without generating its source), else (or
    where no compiler is found) CasADi maps of the SX functions."""
    return _check_evaluator(form, COMPILED if compiled is None else bool(compiled))


@functools.cache  # built (or loaded from the cache) once per process and formulation
def _check_evaluator(form, compiled):
    if compiled:
        what = "the path checks' compiled code"
        inputs = "path checks loop" + ("" if form.is_base else f"; {form!r}")
        lib = cbuild.memo_library(inputs, "conditions",
                                  lambda: _loop_source(_sx_check_functions(form)) or "",
                                  lambda src: cbuild.bitwise_library(src, "conditions", what) if src else None)
        if lib is not None:
            return _loop_evaluator(lib, model.DIAGNOSTICS_OUTPUTS)
    return _map_evaluator(*_sx_check_functions(form))


def path_checks(case, shooter, traj):
    """The necessary-condition checks along a Trajectory (nodes n): dict of numbers and lists.

    ``H``, ``H_chi``: H (Eq. 19) and H_chi (Eq. 21) at every node with the costates of
    Eqs. (23)-(24) (0 by Eqs. 21-22), their ``H_max_abs``, ``H_chi_max_abs``;
    ``euler_lagrange_max_abs``: max |d lambda/dt + dH/d(x, y)|
    (Eq. 20), d lambda/dt from the costates differentiated along the integrated state (this is
    where a wrong heading-rate law shows); ``H_chichi_min`` and ``legendre_clebsch`` (Eq. 31:
    H_chichi = (1-K) + K M > 0 without wind); ``S_min``/``S_max`` (Eq. 27) and
    ``vmax_optimal`` (S < 0 throughout: V = V_max by Eq. 26); ``S_eq28_printed_min/max`` (the
    printed Eq. 28, +((1-K)+KM)/V) and ``S_plus_eq28_max_abs`` = max |S + Eq. 28|;
    ``costates``: {t, lambda_x, lambda_y}."""
    return path_checks_many(case, shooter, [traj])[0]


def path_checks_many(case, shooter, trajs):
    """:func:`path_checks` of each Trajectory in ``trajs`` (each with at least one node), in one
    evaluation over all their nodes: every quantity is computed node by node, so each dict is
    the one path_checks gives alone (tested bitwise), but the fields' jet, the two compiled
    functions' maps and the right-hand side are called once instead of once a path (two-hills'
    36 fan paths: about 1 ms a path of per-call work saved)."""
    sizes = [tr.t.size for tr in trajs]
    x, y = np.concatenate([tr.x for tr in trajs]), np.concatenate([tr.y for tr in trajs])
    chi, J = np.concatenate([tr.chi for tr in trajs]), np.concatenate([tr.J for tr in trajs])
    states = np.vstack([x, y, chi])
    jets = model.fields_jet(case, x, y)
    d, Jl = check_evaluator(case.formulation)(states, jets, case.K, case.vmax)
    zd = shooter.rhs(np.vstack([x, y, chi, J]))
    lam_dot = np.einsum("nij,jn->in", Jl, zd[:3])
    el_all = np.abs(lam_dot - np.vstack([d["lam_x_dot"], d["lam_y_dot"]]))  # Eq. (20)
    S28_all = paper.switching_printed(case.K, jets[:, model.JET_NAMES.index("M")], case.vmax)  # Eq. (28) as printed
    energy = case.formulation.energy_speed
    checks, lo = [], 0
    for tr, size in zip(trajs, sizes):
        part = slice(lo, lo + size)
        lo += size
        H, H_chi, H_cc, S, S28 = d["H"][part], d["H_chi"][part], d["H_chichi"][part], d["S"][part], S28_all[part]
        checks.append({
            "H": H.tolist(),
            "H_max_abs": float(np.abs(H).max()),
            "H_chi": H_chi.tolist(),
            "H_chi_max_abs": float(np.abs(H_chi).max()),
            "euler_lagrange_max_abs": float(el_all[:, part].max()),
            "H_chichi_min": float(H_cc.min()),
            "legendre_clebsch": bool(H_cc.min() > 0),  # Eq. (31), strengthened form
            "S_min": float(S.min()), "S_max": float(S.max()),
            "S_sign": "negative" if S.max() < 0 else "positive" if S.min() > 0 else "mixed",
            "vmax_optimal": None if energy else bool(S.max() < 0),  # Eq. (26): V = V_max where S < 0
            #   (under Eq. 16 V is no control, so S decides nothing: None)
            "S_eq28_printed_min": float(S28.min()), "S_eq28_printed_max": float(S28.max()),
            "S_plus_eq28_max_abs": float(np.abs(S + S28).max()),
            "costates": {"t": tr.t.tolist(), "lambda_x": d["lam_x"][part].tolist(),
                         "lambda_y": d["lam_y"][part].tolist()},
        })
    return checks
