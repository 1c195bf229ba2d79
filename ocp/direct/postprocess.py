"""Post-processing of one direct solve: the solution's path at the nodes, the costates from the
defect multipliers (lambda = nu J_s / (L_s h B_j) for collocation; every transcription's rule in
:meth:`ocp.direct.schemes.Scheme.costates`), H, H_chi, S and H_chichi at the control points
(Eqs. 19, 21, 27, 30), and the a posteriori defect (RK4 through each interval with the
interval's control polynomial).

Each function takes the :class:`~ocp.direct.transcription.DirectProblem` that was solved."""
import math

import casadi as ca
import numpy as np

from . import compiled as compiled_code
from .bounds import bounds_report
from .options import COMPILED, DEFECT_SUBSTEPS
from .result import DirectSolution


def make_solution(prob, w, lam_g, lam_x, K, success, status, message, iters, solve_time, viol, label):
    """The :class:`DirectSolution` of ``prob`` at the scaled decision vector ``w`` with IPOPT's
    multipliers ``lam_g``, ``lam_x``; the other arguments are recorded as they are."""
    lay, N, tr, case = prob.layout, prob.N, prob.tr, prob.case
    blk = lay.unpack(w)
    tf = float(blk["tf_s"][0, 0] * prob.tf_s)
    X = prob.origin[:, None] + prob.L_s * blk["X"]
    Xp = prob.positions_at_controls(blk)
    chi, Vs = prob.controls_at(blk)
    V = Vs * case.vmax if prob.speed_control else np.full(chi.size, case.vmax)
    vel, L = (np.asarray(a) for a in prob.dynamics.map(chi.size)(Xp[0], Xp[1], chi, V, K))
    if prob.coef is not None:
        J = float(tf * (1.0 / N) * L.ravel() @ np.tile(prob.coef.B[1:], N))
        path = collocation_path(prob, X, Xp, chi, V, tf)
    else:  # every state point is a control point: the nodes and the own points (midpoints)
        J = float(tf * (1.0 / N) * L.ravel() @ tr.weights(N))
        order = np.argsort(prob.tau_ctrl, kind="stable")
        path = {"t": prob.tau_ctrl[order] * tf, "x": Xp[0, order], "y": Xp[1, order],
                "chi": chi[order], "V": V[order]}
    # costates from the defect multipliers (module docstring, ocp.direct.schemes)
    a, b = prob.g_rows["coll"]
    nu = lam_g[a:b].reshape(2, -1, order="F")
    a, b = prob.g_rows["bc"]
    jac = None
    if tr.node_controls:  # the nodes' costates by state stationarity need the model's Jacobians there
        jac = (tf, *node_jacobians(prob, X, chi[:N + 1], V[:N + 1], K))
    lam = tr.costates(nu, N, prob.J_s, prob.L_s, lam_g[a:b], jac)
    H, H_chi, S, H_cc = (np.asarray(r).ravel() for r in
                         prob.diagnostics.map(chi.size)(Xp[0], Xp[1], chi, V, K, lam[0], lam[1]))
    if case.formulation.energy_speed:  # the airspeed the model flew (Eq. 16), not the unused input
        form = case.formulation
        path["V"] = np.sqrt(2.0 * form.gravity * (form.energy - np.asarray(case.F(path["x"], path["y"]), float)))
    order = np.argsort(prob.tau_ctrl, kind="stable")  # the identity for collocation
    costates = {"t": prob.tau_ctrl[order] * tf, "lambda_x": lam[0, order], "lambda_y": lam[1, order]}
    ic = tr.interval_controls(N)  # (N, q): each interval's control points
    return DirectSolution(
        J=J, tf=tf, success=success, status=status, message=message, iterations=iters,
        solve_time=solve_time, constraint_violation=viol, transcription=prob.transcription, degree=prob.d,
        intervals=N, speed_control=prob.speed_control, path=path, costates=costates,
        hamiltonian=H[order], h_chi=H_chi[order], switching=S[order], h_chichi=H_cc[order],
        defect_of=lambda: a_posteriori_defect(prob, X, chi[ic].T, V[ic].T, tf, K), vmax=case.vmax,
        guess=label, w=w, lam_g=lam_g, lam_x=lam_x, bounds=bounds_report(prob, blk, lam_g, lam_x, tf))


def collocation_path(prob, X, Xc, chi, V, tf):
    """The collocation path at the nodes in time order: interval starts (for Radau only
    t = 0, since there each interval start is the previous interval's tau = 1 collocation
    point), collocation points, and for Legendre the end of the last interval; chi and V at
    interval starts and the end from each interval's control polynomial."""
    N, d, co = prob.N, prob.d, prob.coef
    W0 = co.control_weights(0.0)[0]
    chi0 = chi.reshape(N, d) @ W0
    V0 = V.reshape(N, d) @ W0
    radau = prob.transcription == "radau"
    starts = [0] if radau else list(range(N))
    t_s = np.concatenate([prob.tau_start[starts], prob.tau_coll] + ([] if radau else [[1.0]]))
    We = co.control_weights(1.0)[0]
    end = [] if radau else [[X[0, N]], [X[1, N]], [chi[-d:] @ We], [V[-d:] @ We]]
    cols = [np.concatenate([X[0, starts], Xc[0]] + end[0:1]),
            np.concatenate([X[1, starts], Xc[1]] + end[1:2]),
            np.concatenate([chi0[starts], chi] + end[2:3]),
            np.concatenate([V0[starts], V] + end[3:4])]
    order = np.argsort(t_s, kind="stable")
    x_nodes, y_nodes, c_nodes, v_nodes = (c[order] for c in cols)
    return {"t": np.array(t_s[order] * tf), "x": np.array(x_nodes), "y": np.array(y_nodes),
            "chi": np.array(c_nodes), "V": np.array(v_nodes)}


def node_jacobians(prob, X, chi, V, K):
    """(f_x (n, 2, 2), L_x (2, n)): d(x_dot, y_dot) / d(x, y) and dL / d(x, y) (Eqs. 11-12, 15,
    17) at the points X (2, n) with controls chi, V (n,), by AD of the engine's dynamics."""
    n = X.shape[1]
    key = ("node_jacobians", n)
    if key not in prob.mapped:
        x, y, c, v, k = (ca.MX.sym(s) for s in ("x", "y", "chi", "V", "K"))
        vel, L = prob.dynamics(x, y, c, v, k)
        z = ca.vertcat(x, y)
        f = ca.Function("node_jacobians", [x, y, c, v, k], [ca.jacobian(vel, z), ca.gradient(L, z)])
        prob.mapped[key] = f.map(n)
    fx, Lx = (np.asarray(o) for o in prob.mapped[key](X[0], X[1], chi, V, K))
    return fx.reshape(2, n, 2).transpose(1, 0, 2), Lx


def a_posteriori_defect(prob, X, chi, V, tf, K):
    """A posteriori accuracy: RK4 through each interval from the state at its start, with
    the interval's control polynomial (``chi``, ``V``: (q, N), each interval's control
    values), against the state at its end. Returns the per-interval distance (length
    units) and the RK4 error estimate. ``K`` is not used: the velocity does not depend on it
    (the argument stays so that the defect is a function of the solution's own data)."""
    N = prob.N
    with np.errstate(all="ignore"):
        z_fine, z_coarse = (_rk4_intervals(prob, m, X[:, :N], chi, V, tf / N)
                            for m in (DEFECT_SUBSTEPS, DEFECT_SUBSTEPS // 2))
    defect = np.hypot(*(z_fine - X[:, 1:]))
    err = np.max(np.hypot(*(z_fine - z_coarse))) / 15.0
    return defect, float(err) if np.isfinite(err) else math.nan


def _rk4_intervals(prob, m, z0, chi_c, V_c, dt):
    """m classical RK4 substeps of the dynamics on every interval at once, from the states z0
    (2, N) over duration dt, with the control polynomial through each interval's q control
    values ``chi_c``, ``V_c`` (q, N) (Scheme.control_weights): the controls at each substep's
    start, middle and end are computed here and fed to :func:`rk4_step` repeated by
    ``mapaccum``, or to its compiled form (:mod:`ocp.direct.compiled`, the same operations:
    11.5 -> 2 ms at N = 100) where a C compiler and the case allow."""
    Wc = prob.tr.control_weights(np.linspace(0.0, 1.0, 2 * m + 1))  # ends and midpoints, (2m+1, q)
    stages = lambda u: np.hstack([np.stack([Wc[2 * j] @ u, Wc[2 * j + 1] @ u, Wc[2 * j + 2] @ u])  # noqa: E731
                                  for j in range(m)])  # (3, m N): substep j in columns j N ... j N + N - 1
    chi3, V3 = stages(chi_c), stages(V_c)
    compiled = compiled_code.kernel(prob.points) if COMPILED else None
    if compiled is not None:  # the same operations in C (ocp.direct.compiled): bitwise the same
        return compiled(z0, chi3, V3, dt / m)
    z = np.asarray(rk4_step(prob, m)(z0, chi3, V3, dt / m))
    return z[:, -prob.N:]


def rk4_step(prob, m):
    """``casadi.Function`` of one RK4 substep of the dynamics on all N intervals at once,
    z (2, N) -> z + hs (k1 + 2 k2 + 2 k3 + k4) / 6, with the controls at the substep's start,
    middle and end as the rows of chi (3, N) and V (3, N); repeated m times by ``mapaccum``.
    Built once per case, N and m (kept by the case's point model, shared by every problem and
    thread of the case: building it took about 20 ms, more than evaluating it), on the velocity
    alone (the point model's ``velocity``: the dynamics' own expressions without L)."""
    N, points = prob.N, prob.points
    key = ("rk4", N, m)
    if key not in points.cache:
        if ("rk4", N) not in points.cache:
            z, chi, V = ca.MX.sym("z", 2, N), ca.MX.sym("chi", 3, N), ca.MX.sym("V", 3, N)
            hs = ca.MX.sym("hs")
            vel = points.mapped(points.velocity, N)
            f = lambda zz, i: vel(zz[0, :], zz[1, :], chi[i, :], V[i, :])  # noqa: E731
            k1 = f(z, 0)
            k2 = f(z + 0.5 * hs * k1, 1)
            k3 = f(z + 0.5 * hs * k2, 1)
            k4 = f(z + hs * k3, 2)
            points.cache[("rk4", N)] = ca.Function("rk4_step", [z, chi, V, hs],
                                                   [z + hs / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
        points.cache[key] = points.cache[("rk4", N)].mapaccum(m)
    return points.cache[key]
