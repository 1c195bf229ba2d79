"""The necessary conditions along an Euler solution (any Trajectory of either shooter): the
costates of Eqs. (23)-(24), H (Eq. 19; 0 by Eq. 22) and H_chi (Eq. 21) with them, the
Euler-Lagrange residual (Eq. 20), Legendre-Clebsch (Eq. 31) and the switching function S
(Eq. 27) against the printed Eq. (28).

The costates are *defined* by H = 0 and H_chi = 0 (Eqs. 23-24 solve those two equations for
lambda_x, lambda_y), so those residuals are rounding-level on every path, extremal or not; the
Euler-Lagrange residual is what tells an extremal of the exact law from any other path (and what
exposes a wrong heading-rate law such as the printed Eq. 25).
"""
import functools

import casadi as ca
import numpy as np

from ocp import cbuild, model, paper


@functools.cache  # built once per process, not once per extremal
def _costate_rate_function():
    """SX Function (state (3), jet, K, V) -> d(lambda_x, lambda_y)/d(x, y, chi) (2x3): the
    costates of Eqs. (23)-(24) (:func:`ocp.model.costates`) differentiated along the state."""
    X, Y, chi = ca.SX.sym("X"), ca.SX.sym("Y"), ca.SX.sym("chi")
    jet = ca.SX.sym("jet", len(model.JET_NAMES))
    K, V = ca.SX.sym("K"), ca.SX.sym("V")
    f = model.jet_fields(jet)
    g = ca.gradient(f.F(X, Y), ca.vertcat(X, Y))
    lam = ca.vertcat(*model.costates(K, f.M(X, Y), g[0], g[1], chi, V, f.u(X, Y), f.v(X, Y)))
    Jl = ca.substitute(ca.jacobian(lam, ca.vertcat(X, Y, chi)), ca.vertcat(X, Y), ca.DM.zeros(2))
    return ca.Function("costate_rate", [chi, jet, K, V], [Jl])


@functools.cache  # built (or loaded from the cache) once per process
def _check_functions():
    """(diagnostics, costate_rate) as ``casadi.external`` of their generated C
    (:func:`ocp.cbuild.compile_functions`: bitwise the SX functions' numbers, tested; the same
    library for every case, since the fields enter as the jet), else the SX functions (no
    compiler, or ``TFCHECK_COMPILED=0``). On two-hills' 45 checked paths: 2.3 -> 1.2 ms at 500
    nodes, and their maps built in microseconds instead of 0.3-0.4 ms). The library is
    remembered (:func:`ocp.cbuild.memo_library`), so a run loads it without generating its
    source (11 ms)."""
    if not cbuild.COMPILED:
        return _sx_check_functions()
    what = "the path checks' compiled code"
    lib = cbuild.memo_library("path checks", "conditions",
                              lambda: cbuild.functions_source(_sx_check_functions(), "conditions", what),
                              lambda src: cbuild.bitwise_library(src, "conditions", what))
    if lib is None:
        return _sx_check_functions()
    return tuple(ca.external(name, str(lib)) for name in CHECK_FUNCTIONS)


CHECK_FUNCTIONS = ("diagnostics", "costate_rate")  # the names of _sx_check_functions' functions


def _sx_check_functions():
    """The SX functions of the path checks (the same for every case: the fields enter as the
    jet)."""
    return model.diagnostics_function(), _costate_rate_function()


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
    n = traj.t.size
    states = np.vstack([traj.x, traj.y, traj.chi])
    jets = model.fields_jet(case, traj.x, traj.y)
    diagnostics, costate_rate = _check_functions()
    diag = diagnostics.map(n)
    out = diag.call({"state": states, "jet": jets.T, "K": case.K, "V": case.vmax})
    d = {k: np.asarray(v, float).ravel() for k, v in out.items()}
    zd = shooter.rhs(np.vstack([traj.x, traj.y, traj.chi, traj.J]))
    Jl = np.asarray(costate_rate.map(n)(traj.chi[None, :], jets.T, case.K, case.vmax), float)
    Jl = Jl.reshape(2, n, 3).transpose(1, 0, 2)
    lam_dot = np.einsum("nij,jn->in", Jl, zd[:3])
    el = np.abs(lam_dot - np.vstack([d["lam_x_dot"], d["lam_y_dot"]])).max()  # Eq. (20)
    M = jets[:, model.JET_NAMES.index("M")]
    S28 = np.array([paper.switching_printed(case.K, m, case.vmax) for m in M])  # Eq. (28) as printed
    return {
        "H": d["H"].tolist(),
        "H_max_abs": float(np.abs(d["H"]).max()),
        "H_chi": d["H_chi"].tolist(),
        "H_chi_max_abs": float(np.abs(d["H_chi"]).max()),
        "euler_lagrange_max_abs": float(el),
        "H_chichi_min": float(d["H_chichi"].min()),
        "legendre_clebsch": bool(d["H_chichi"].min() > 0),  # Eq. (31), strengthened form
        "S_min": float(d["S"].min()), "S_max": float(d["S"].max()),
        "S_sign": "negative" if d["S"].max() < 0 else "positive" if d["S"].min() > 0 else "mixed",
        "vmax_optimal": bool(d["S"].max() < 0),  # Eq. (26): V = V_max where S < 0
        "S_eq28_printed_min": float(S28.min()), "S_eq28_printed_max": float(S28.max()),
        "S_plus_eq28_max_abs": float(np.abs(d["S"] + S28).max()),
        "costates": {"t": traj.t.tolist(), "lambda_x": d["lam_x"].tolist(), "lambda_y": d["lam_y"].tolist()},
    }
