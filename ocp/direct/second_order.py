"""The second-order check of a direct solution: the reduced Hessian of the Lagrangian on the
null space of the active constraints (> 0: a strict local minimum; < 0: a saddle).

The null space is built from the structure of the transcription: given the controls and tf, the
start condition, the collocation and the continuity rows determine every state (the square
block A_s0 of the Jacobian on the states is a simulation's Jacobian), and the two goal rows then
fix two more variables. So a basis B (all states and the two free variables that the goal rows
depend on most, by column-pivoted QR of their reduced rows) makes A_B square and nonsingular, and
Z = [-A_B^-1 A_N; I] spans the null space (sparse LU, SuperLU). Z is not orthonormal: the
eigenvalues of the reduced Hessian with an orthonormal basis Q = Z R^-1 are those of the pencil
(Z^T H Z, Z^T Z), which is what is solved (the same numbers as the dense QR to rounding:
measured 1e-15 relative on two-hills and the sphere). When a state is at an active bound (a path
on the terrain's edge) or a factor is singular, the dense QR of the whole active Jacobian is used
instead. Dense steps run with one BLAS thread (:mod:`ocp.threads`)."""
import numpy as np
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..threads import single_threaded_blas
from .options import ACTIVE_BOUND_TOL, RANK_TOL, REDUCED_HESSIAN_MAX_VARIABLES


def reduced_hessian(prob, sol, K=None):
    """Second-order check at a solution: the Hessian of the Lagrangian f + nu^T g (in the
    scaled variables) projected on the null space of the active constraints (all equality
    constraints and the variable bounds within ACTIVE_BOUND_TOL). Returns a dict with
    ``min_eig`` (> 0: strict local minimum; < 0: saddle), ``max_eig``, ``rel_min_eig`` =
    min / max |eig|, ``n_negative``, ``dim`` (the null-space dimension) and ``null_space`` (the
    method: "structured" or "dense QR"); or, above REDUCED_HESSIAN_MAX_VARIABLES variables,
    ``{"min_eig": None, "skipped": reason}``."""
    n = prob.layout.n
    if n > REDUCED_HESSIAN_MAX_VARIABLES:
        return {"min_eig": None, "skipped": f"{n} variables > {REDUCED_HESSIAN_MAX_VARIABLES}"}
    Kv = prob.case.K if K is None else float(K)
    if prob._second_order_functions is None:  # the solver's own exact derivatives
        slv = prob._cold_solver or prob._warm()
        prob._second_order_functions = (slv.get_function("nlp_hess_l"), slv.get_function("nlp_jac_g"))
    Hfun, Afun = prob._second_order_functions
    p = np.array([Kv, 1.0])
    Hu = sp.csc_matrix(Hfun(sol.w, p, 1.0, sol.lam_g).sparse())  # upper triangle of the Hessian
    H = (Hu + sp.triu(Hu, 1).T).tocsc()
    A = sp.csc_matrix(Afun(sol.w, p)[1].sparse())
    active = (np.abs(sol.w - prob.lbw) <= ACTIVE_BOUND_TOL) | (np.abs(sol.w - prob.ubw) <= ACTIVE_BOUND_TOL)
    with single_threaded_blas():
        Z, method = _structured_null_space(prob, A, active)
        if Z is None:
            Z, method = _dense_null_space(A.toarray(), active), "dense QR"
        if Z.shape[1] == 0:
            return {"min_eig": None, "skipped": "no free directions"}
        Hr = Z.T @ (H @ Z)
        Hr = 0.5 * (Hr + Hr.T)
        ev = scipy.linalg.eigh(Hr, Z.T @ Z, eigvals_only=True)
    return {"min_eig": float(ev[0]), "max_eig": float(ev[-1]),
            "rel_min_eig": float(ev[0] / np.max(np.abs(ev))), "n_negative": int(np.sum(ev < 0)),
            "dim": int(Z.shape[1]), "active_bounds": int(active.sum()), "intervals": prob.N,
            "degree": prob.d, "null_space": method}


def _structured_null_space(prob, A, active):
    """(Z, "structured") from the states-plus-two basis (module docstring), or (None, None) when
    a state is at an active bound or a factor is singular."""
    off = prob.layout.offsets
    states = np.r_[np.arange(*off["X"]), np.arange(*off["Xc"])]
    if active[states].any():
        return None, None
    free = np.setdiff1d(np.flatnonzero(~active), states)  # tf, the controls not at a bound
    a, b = prob._g_rows["bc"]
    goal = np.arange(a + 2, b)
    sim = np.setdiff1d(np.arange(A.shape[0]), goal)
    try:
        lu = spla.splu(A[sim][:, states].tocsc())
        # the goal rows reduced to the free variables: A_gu - A_gs A_s0^-1 A_s0u, by one
        # transposed solve with the two goal rows as right-hand sides
        y = lu.solve(A[goal][:, states].toarray().T, trans="T")
        S = A[goal][:, free].toarray() - y.T @ A[sim][:, free]
        _, R, piv = scipy.linalg.qr(S, pivoting=True, mode="economic")
        if np.min(np.abs(np.diag(R))) <= RANK_TOL * np.max(np.abs(np.diag(R))):
            return None, None
        extra = free[np.sort(piv[:goal.size])]
        basis, rest = np.r_[states, extra], np.setdiff1d(free, extra)
        ZB = spla.splu(A[:, basis].tocsc()).solve(A[:, rest].toarray())
    except RuntimeError:  # SuperLU: "Factor is exactly singular"
        return None, None
    if not np.all(np.isfinite(ZB)):
        return None, None
    Z = np.zeros((prob.layout.n, rest.size))
    Z[basis] = -ZB
    Z[rest, np.arange(rest.size)] = 1.0
    return Z, "structured"


def _dense_null_space(A, active):
    """An orthonormal null space of the active Jacobian [A; E] (E: the active bounds' rows): the
    trailing columns of the complete QR of its transpose (Householder, no pivoting: the active
    Jacobian has full row rank at a regular solution; if the diagonal of R says otherwise, the
    SVD)."""
    n = A.shape[1]
    Aa = np.vstack([A, np.eye(n)[active]])
    Q, R = scipy.linalg.qr(Aa.T, mode="full")
    diag = np.abs(np.diag(R))
    if diag.size and np.min(diag) > RANK_TOL * np.max(diag):
        return Q[:, Aa.shape[0]:]
    return scipy.linalg.null_space(Aa, rcond=RANK_TOL)
