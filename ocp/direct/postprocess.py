"""Post-processing of one direct solve: the solution's path at the nodes, the costates from the
collocation multipliers (lambda = nu J_s / (L_s h B_j), see :mod:`ocp.direct.transcription`), H, H_chi, S and
H_chichi along them (Eqs. 19, 21, 27, 30), and the a posteriori defect (RK4 through each interval).

Each function takes the :class:`~ocp.direct.transcription.DirectProblem` that was solved."""
import math

import casadi as ca
import numpy as np

from .options import DEFECT_SUBSTEPS
from .result import DirectSolution


def make_solution(prob, w, lam_g, lam_x, K, success, status, message, iters, solve_time, viol, label):
    """The :class:`DirectSolution` of ``prob`` at the scaled decision vector ``w`` with IPOPT's
    multipliers ``lam_g``, ``lam_x``; the other arguments are recorded as they are."""
    lay, N, d, co, case = prob.layout, prob.N, prob.d, prob.coef, prob.case
    blk = lay.unpack(w)
    tf = float(blk["tf_s"][0, 0] * prob.tf_s)
    X = prob.origin[:, None] + prob.L_s * blk["X"]
    Xc = prob.origin[:, None] + prob.L_s * blk["Xc"]
    chi = blk["U"][0]
    V = blk["U"][1] * case.vmax if prob.speed_control else np.full(N * d, case.vmax)
    # controls at the interval starts from each interval's control polynomial
    W0 = co.control_weights(0.0)[0]
    chi0 = chi.reshape(N, d) @ W0
    V0 = V.reshape(N, d) @ W0
    vel, L = (np.asarray(a) for a in prob.dynamics.map(N * d)(Xc[0], Xc[1], chi, V, K))
    J = float(tf * (1.0 / N) * L.ravel() @ np.tile(co.B[1:], N))
    # the path at the nodes in time order: interval starts (for Radau only t = 0, since
    # there each interval start is the previous interval's tau = 1 collocation point),
    # collocation points, and for Legendre the end of the last interval
    radau = prob.scheme == "radau"
    starts = [0] if radau else list(range(N))
    t_s = np.concatenate([prob.tau_start[starts], prob.tau_coll] + ([] if radau else [[1.0]]))
    We = co.control_weights(1.0)[0]
    end = [] if radau else [[X[0, N]], [X[1, N]], [chi[-d:] @ We], [V[-d:] @ We]]
    cols = [np.concatenate([X[0, starts], Xc[0]] + end[0:1]),
            np.concatenate([X[1, starts], Xc[1]] + end[1:2]),
            np.concatenate([chi0[starts], chi] + end[2:3]),
            np.concatenate([V0[starts], V] + end[3:4])]
    order = np.argsort(t_s, kind="stable")
    t_nodes = t_s[order] * tf
    x_nodes, y_nodes, c_nodes, v_nodes = (c[order] for c in cols)
    path = {"t": np.array(t_nodes), "x": np.array(x_nodes), "y": np.array(y_nodes),
            "chi": np.array(c_nodes), "V": np.array(v_nodes)}
    # costates from the collocation multipliers (:mod:`ocp.direct.transcription`)
    a, b = prob._g_rows["coll"]
    nu = lam_g[a:b].reshape(2, N * d, order="F")
    Bw = np.tile(co.B[1:], N)
    lam = nu * prob.J_s / (prob.L_s * (1.0 / N) * Bw[None, :])
    t_coll = prob.tau_coll * tf
    costates = {"t": t_coll, "lambda_x": lam[0], "lambda_y": lam[1]}
    H, H_chi, S, H_cc = (np.asarray(r).ravel() for r in
                   prob.diagnostics.map(N * d)(Xc[0], Xc[1], chi, V, K, lam[0], lam[1]))
    defect, integ_err = a_posteriori_defect(prob, X, chi, V, tf, K)
    return DirectSolution(
        J=J, tf=tf, success=success, status=status, message=message, iterations=iters,
        solve_time=solve_time, constraint_violation=viol, collocation=prob.scheme, degree=d,
        intervals=N, speed_control=prob.speed_control, path=path, costates=costates,
        hamiltonian=H, h_chi=H_chi, switching=S, h_chichi=H_cc, defect=defect,
        defect_max=float(np.max(defect)) if np.all(np.isfinite(defect)) else math.nan,
        defect_integration_error=integ_err, vmax=case.vmax, guess=label, w=w, lam_g=lam_g, lam_x=lam_x)

def a_posteriori_defect(prob, X, chi, V, tf, K):
    """A posteriori accuracy: RK4 through each interval from the collocation state at its
    start, with the collocation control polynomial, against the collocation state at its end.
    Returns the per-interval distance (length units) and the RK4 error estimate."""
    N, d = prob.N, prob.d
    args = (X[:, :N], chi.reshape(N, d).T, V.reshape(N, d).T, tf / N, K)
    with np.errstate(all="ignore"):
        z_fine = np.asarray(rk4(prob, DEFECT_SUBSTEPS)(*args))
        z_coarse = np.asarray(rk4(prob, DEFECT_SUBSTEPS // 2)(*args))
    defect = np.hypot(*(z_fine - X[:, 1:]))
    err = np.max(np.hypot(*(z_fine - z_coarse))) / 15.0
    return defect, float(err) if np.isfinite(err) else math.nan

def rk4(prob, m):
    """``casadi.Function`` mapped over the N intervals: m classical RK4 substeps of the
    dynamics from z (2,) over one interval of duration dt, with the control polynomial
    through the d collocation values chi_c, V_c (see Coefficients.control_weights)."""
    key = ("rk4", m)
    if key not in prob._cache:
        d = prob.d
        z0, chic, Vc = ca.MX.sym("z", 2), ca.MX.sym("chi_c", d), ca.MX.sym("V_c", d)
        dt, K = ca.MX.sym("dt"), ca.MX.sym("K")
        Wc = prob.coef.control_weights(np.linspace(0.0, 1.0, 2 * m + 1))  # ends and midpoints
        f = lambda z, i: prob.dynamics(z[0], z[1], ca.dot(ca.DM(Wc[i]), chic),  # noqa: E731
                                       ca.dot(ca.DM(Wc[i]), Vc), K)[0]
        z, hs = z0, dt / m
        for q in range(m):
            k1 = f(z, 2 * q)
            k2 = f(z + 0.5 * hs * k1, 2 * q + 1)
            k3 = f(z + 0.5 * hs * k2, 2 * q + 1)
            k4 = f(z + hs * k3, 2 * q + 2)
            z = z + hs / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        prob._cache[key] = ca.Function("rk4", [z0, chic, Vc, dt, K], [z]).map(prob.N)
    return prob._cache[key]
