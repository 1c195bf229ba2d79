"""The second-order check of a direct solution: the reduced Hessian of the Lagrangian on the
null space of the active constraints (> 0: a strict local minimum; < 0: a saddle)."""
import numpy as np
import scipy.linalg
import scipy.sparse as sp

from .options import ACTIVE_BOUND_TOL, RANK_TOL, REDUCED_HESSIAN_MAX_VARIABLES


def reduced_hessian(prob, sol, K=None):
    """Second-order check at a solution: the Hessian of the Lagrangian f + nu^T g (in the
    scaled variables) projected on the null space of the active constraints (all equality
    constraints and the variable bounds within ACTIVE_BOUND_TOL). Returns a dict with
    ``min_eig`` (> 0: strict local minimum; < 0: saddle), ``max_eig``, ``rel_min_eig`` =
    min / max |eig|, ``n_negative`` and ``dim`` (the null-space dimension); or, above
    REDUCED_HESSIAN_MAX_VARIABLES variables, ``{"min_eig": None, "skipped": reason}``."""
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
    Hm = (Hu + sp.triu(Hu, 1).T).toarray()
    A = Afun(sol.w, p)[1].sparse().toarray()
    active = (np.abs(sol.w - prob.lbw) <= ACTIVE_BOUND_TOL) | (np.abs(sol.w - prob.ubw) <= ACTIVE_BOUND_TOL)
    E = np.eye(n)[active]
    Aa = np.vstack([A, E])
    # null space: the trailing columns of the complete QR of A^T (Householder, no pivoting:
    # the active Jacobian has full row rank at a regular solution; if the diagonal of R says
    # otherwise, fall back to the SVD)
    Q, R = scipy.linalg.qr(Aa.T, mode="full")
    diag = np.abs(np.diag(R))
    if diag.size and np.min(diag) > RANK_TOL * np.max(diag):
        Z = Q[:, Aa.shape[0]:]
    else:
        Z = scipy.linalg.null_space(Aa, rcond=RANK_TOL)
    if Z.shape[1] == 0:
        return {"min_eig": None, "skipped": "no free directions"}
    Hr = Z.T @ Hm @ Z
    Hr = 0.5 * (Hr + Hr.T)
    ev = scipy.linalg.eigvalsh(Hr)
    return {"min_eig": float(ev[0]), "max_eig": float(ev[-1]),
            "rel_min_eig": float(ev[0] / np.max(np.abs(ev))), "n_negative": int(np.sum(ev < 0)),
            "dim": int(Z.shape[1]), "active_bounds": int(active.sum()), "intervals": prob.N,
            "degree": prob.d}
