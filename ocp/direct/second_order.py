"""The second-order check of a direct solution: the reduced Hessian of the Lagrangian on the
null space of the active constraints (> 0: a strict local minimum; < 0: a saddle).

The null space is built from the structure of the transcription: given the controls and tf, the
start condition, the collocation and the continuity rows determine every state (the square
block A_s0 of the Jacobian on the states is a simulation's Jacobian), and the two goal rows then
fix two more variables. So a basis B (all states and the two free variables that the goal rows
depend on most, by column-pivoted QR of their reduced rows) makes A_B square and nonsingular, and
Z = [-A_B^-1 A_N; I] spans the null space (one sparse LU of A_s0, CasADi's csparse with partial
pivoting, and block elimination of the goal rows: :func:`structured_null_space`). Z is not
orthonormal: the eigenvalues of the reduced Hessian with an orthonormal basis Q = Z R^-1 are
those of the pencil (Z^T H Z, Z^T Z), which is what is solved, as LAPACK's sygv does (Cholesky
Z^T Z = L L^T, then the symmetric eigenvalues of L^-1 Z^T H Z L^-T; the same numbers as the dense
QR to rounding: measured 1e-15 relative on two-hills and the sphere). When a state is at an
active bound (a path on the terrain's edge) or a factor is singular, the dense QR of the whole
active Jacobian is used instead. Dense steps run with one BLAS thread (:mod:`ocp.threads`).

With the exterior penalty's slack (:mod:`ocp.direct.pointwise`), g also has the inequality rows
s_p - (+-gamma_p - gamma_max) >= 0. The null space is that of the equality rows and the active
slack rows (:func:`_slack_rows`): the null space of the equality rows without the slack
variables (which they do not contain), extended by s_p = -(row's other terms) for each active row
and by a free direction for each slack whose rows are both inactive.

With hard bounds (``[constraints]``), the null space is that of the equality rows and the
strongly active bounds alone (multiplier above STRONGLY_ACTIVE_REL of the largest): the rows
sin(gamma_p) = +-sin(gamma_max) join the goal rows in the block elimination, a heading bound fixes
its chi. A weakly active bound (near a junction, multiplier ~0) is left free: the subspace is then
larger than the critical cone, so a positive reduced Hessian is still sufficient for a strict
local minimum (Nocedal & Wright, Thm. 12.6), only more demanding.

Only CasADi and NumPy are used: SciPy's sparse and dense linear algebra (SuperLU, ``qr``,
``eigh``, ``null_space``), used here before, cost every run 0.15-0.2 s of imports (SciPy 1.18's
array-API layer, see :mod:`ocp.direct.sparse`), more than the check itself (0.02-0.03 s at N = 100).
"""
import threading

import casadi as ca
import numpy as np

from ..threads import single_threaded_blas
from .options import ACTIVE_BOUND_TOL, RANK_TOL, REDUCED_HESSIAN_MAX_VARIABLES, STRONGLY_ACTIVE_REL

LU_SOLVER = "csparse"  # CasADi's sparse LU for the null space: two-hills at N = 100, the 802 x 802
#   simulation block and its 301 right-hand sides in 3-4 ms (SuperLU's two factorizations and
#   solves took 6-7 ms); measured against SuperLU on the 804 x 804 basis block, 5e-14 relative
#   ("qr" took as long and agreed to 3e-12 only; "mumps" took 27 ms)
DENSE_ROW_ENTRIES = 32  # rows of the Hessian with more entries (tf's, one per point) are multiplied
#   as one dense row each, the others (2-4 entries) in batches (a speed choice; no result depends on it)
PRODUCT_BATCH = 128  # rows of the Hessian product per batch: its gathered rows of Z then stay under
#   1.3 MB (all 900 at once, 8.6 MB, cost 4-6 ms more in page faults than the arithmetic; a speed choice)
TRIANGULAR_BLOCK = 64  # the blocked inverse of a lower-triangular factor inverts blocks up to this
#   size directly (a speed choice: NumPy has no triangular solver; the result is the same to rounding)
_PLUGIN_LOCK = threading.Lock()  # CasADi's LU plugin is loaded by the first Linsol, on one thread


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
    if prob.second_order_functions is None:  # the solver's own exact derivatives
        slv = prob.cold_solver or prob.warm_solver()
        prob.second_order_functions = (slv.get_function("nlp_hess_l"), slv.get_function("nlp_jac_g"))
    Hfun, Afun = prob.second_order_functions
    p = np.array([Kv, 1.0])
    Hu = Hfun(sol.w, p, 1.0, sol.lam_g)  # upper triangle of the Hessian (casadi.DM)
    H = Hu + ca.triu(Hu, False).T
    A = Afun(sol.w, p)[1]
    active = (np.abs(sol.w - prob.lbw) <= ACTIVE_BOUND_TOL) | (np.abs(sol.w - prob.ubw) <= ACTIVE_BOUND_TOL)
    if prob.heading_bounds is not None:  # a heading bound joins the null space when strongly active
        chi_vars = _chi_variables(prob)
        active[chi_vars] &= _strong(sol.lam_x[chi_vars])
    slack = _slack_rows(prob, sol, A) if prob.slack else None
    extra = ()
    if prob.bound:  # the equality rows and the strongly active rows of the flight-path bound
        a, b = prob.g_rows["bound"]
        lam = sol.lam_g[a:b]
        sg = prob.sin_gamma(prob.layout.unpack(sol.w))
        on = (np.abs(np.abs(sg) - prob.ubg[a]) <= ACTIVE_BOUND_TOL) & _strong(lam)
        A = A[list(range(a)) + (a + np.flatnonzero(on)).tolist(), :]
        extra = tuple(range(a, A.shape[0]))
    left_out = active.copy()
    if slack is not None:  # the equality rows first, the slack variables left out (added back below)
        A = A[:prob.g_rows["slack"][0], :]
        left_out[np.arange(*prob.layout.offsets["S"])] = True
    with single_threaded_blas():
        got = structured_null_space(prob, A, left_out, extra)
        if got is not None:  # Z on the variables idx = (basis, rest) only: [Z_B; I]
            idx, Z, nb = got
            if slack is not None:
                idx, Z, nb = _with_slack(idx, Z, nb, *slack)
            method, H = "structured", H[idx.tolist(), idx.tolist()]
        else:
            Z, nb, method = dense_null_space(dense_array(A), left_out), None, "dense QR"
            if slack is not None:
                Z = _dense_with_slack(Z, *slack)
        if Z.shape[1] == 0:
            return {"min_eig": None, "skipped": "no free directions"}
        HZ = symmetric_times(H, Z, nb)
        if nb is None:
            Hr, M = Z.T @ HZ, Z.T @ Z
        else:  # Z^T X = Z_B^T X_B + X_rest: a quarter fewer products
            ZB = Z[:nb]
            Hr = ZB.T @ HZ[:nb] + HZ[nb:]
            M = ZB.T @ ZB
            M[np.diag_indices_from(M)] += 1.0
        ev = pencil_eigenvalues(0.5 * (Hr + Hr.T), M)
    out = {"min_eig": float(ev[0]), "max_eig": float(ev[-1]),
           "rel_min_eig": float(ev[0] / np.max(np.abs(ev))), "n_negative": int(np.sum(ev < 0)),
           "dim": int(Z.shape[1]), "active_bounds": int(active.sum()), "intervals": prob.N,
           "degree": prob.d, "null_space": method}
    if slack is not None:
        out["active_slack_rows"] = int(slack[0].size)
    if prob.bound:
        out["strongly_active_bound_rows"] = len(extra)
    return out


def _strong(lam):
    """Which multipliers of a bound's rows (or variables) are strongly active: above
    STRONGLY_ACTIVE_REL times their largest (none when all are zero)."""
    lam = np.abs(np.asarray(lam, float))
    top = float(np.max(lam)) if lam.size else 0.0
    return lam > STRONGLY_ACTIVE_REL * top if top > 0 else np.zeros(lam.size, bool)


def _chi_variables(prob):
    """The decision-vector indices of every chi: the layout's own blocks unpacked from the indices."""
    return prob.controls_at(prob.layout.unpack(np.arange(prob.layout.n, dtype=float)))[0].astype(int)


def _slack_rows(prob, sol, A):
    """The exterior penalty's slack rows s_p - (+-gamma_p - gamma_max) >= 0 (ocp.direct.pointwise)
    at ``sol`` as (the slack variables of the active rows (k,), those rows' Jacobian (k, n)
    without their s column, the free slack variables). A row is active when its value is within
    ACTIVE_BOUND_TOL of 0, the variable bounds' rule (IPOPT's interior point ends ~1e-9 off an
    active row; an inactive one is off by its point's band margin): an active row is an equality
    of the null space, s_p = +-gamma_p - gamma_max, which fixes s_p (at most one row per point is
    active, since gamma_max > 0); a slack whose two rows are inactive is a free direction (the
    Hessian couples it to nothing: 2 w_e tf h w_p / J_s alone on its diagonal). Weakly active rows
    (near the band edge, s_p and its multiplier both ~0) count as active when within the tolerance."""
    a, b = prob.g_rows["slack"]
    svars = np.arange(*prob.layout.offsets["S"])
    rows = np.flatnonzero(prob.slack_rows(prob.layout.unpack(sol.w)).ravel(order="F") <= ACTIVE_BOUND_TOL)
    fixed = svars[rows // 2]  # row 2 p + i of the block is point p's
    Ar = dense_array(A[(a + rows).tolist(), :])
    Ar[np.arange(rows.size), fixed] = 0.0  # the s column (its coefficient 1): the eliminated variable
    return fixed, Ar, np.setdiff1d(svars, fixed)


def _with_slack(idx, Z, nb, fixed, Ar, free):
    """The structured null space (idx, Z, nb) of the equality rows, the slack variables left out,
    extended by the slack (:func:`_slack_rows`): the rows of the fixed slacks, -Ar Z, join the
    basis rows; each free slack adds a column of the identity. The rows from the new nb on are
    again the identity."""
    k, f = Z.shape[1], free.size
    Zs = -(Ar[:, idx] @ Z)
    out = np.zeros((nb + fixed.size + k + f, k + f))
    out[:nb, :k], out[nb:nb + fixed.size, :k] = Z[:nb], Zs
    out[nb + fixed.size:, :] = np.eye(k + f)
    return np.r_[idx[:nb], fixed, idx[nb:], free], out, nb + fixed.size


def _dense_with_slack(Z, fixed, Ar, free):
    """The dense null space Z (n, k) of the equality rows (the slack variables at zero rows)
    extended by the slack as :func:`_with_slack` does."""
    Z = np.hstack([Z, np.zeros((Z.shape[0], free.size))])
    Z[fixed] = -(Ar @ Z)
    Z[free, Z.shape[1] - free.size + np.arange(free.size)] = 1.0
    return Z


def structured_null_space(prob, A, active, extra=()):
    """The states-plus-two basis (module docstring) as (idx, Z, nb): Z (len(idx), k) spans the
    null space on the variables idx = (basis, rest), its first nb rows Z_B = -A_B^-1 A_N, the
    rest the identity (every other variable is at an active bound: its row of the full Z is 0);
    None when a state is at an active bound or a factor is singular. ``A``: the Jacobian
    (casadi.DM); ``extra``: its rows beyond the transcription's (the strongly active rows of the
    flight-path bound), eliminated with the goal rows.

    One sparse LU, of the simulation block A_s0 (start, collocation and continuity rows on the
    states): W = A_s0^-1 A_sf, the states' response to every free variable f; the goal rows
    reduced to the free variables are then S = A_gf - A_gs W (2, free), its pivoted columns e the
    two extra basis variables, and block elimination gives A_B^-1 A_N on the rest r:
    X_e = S_e^-1 S_r for the extras and X_s = W_r - W_e X_e for the states."""
    off = prob.layout.offsets
    states = np.r_[np.arange(*off["X"]), np.arange(*off["Xc"])]
    if active[states].any():
        return None
    free = np.setdiff1d(np.flatnonzero(~active), states)  # tf, the controls not at a bound
    a, b = prob.g_rows["bc"]
    goal = np.arange(a + 2, b).tolist() + list(extra)
    sim = np.setdiff1d(np.arange(A.shape[0]), goal).tolist()
    st, fr = states.tolist(), free.tolist()
    try:
        W = lu_solve(A[sim, st], A[sim, fr])
    except RuntimeError:  # csparse: "factorization failed due to matrix being singular"
        return None
    if not np.all(np.isfinite(W)):
        return None
    S = np.array(A[goal, fr]) - np.array(A[goal, st]) @ W
    piv, rdiag = pivoted_columns(S)
    if np.min(rdiag) <= RANK_TOL * np.max(rdiag):
        return None
    e = np.sort(piv)
    r = np.setdiff1d(np.arange(free.size), e)
    X_e = np.linalg.solve(S[:, e], S[:, r])
    ns, k = states.size, r.size
    Z = np.empty((ns + e.size + k, k))
    np.matmul(W[:, e], X_e, out=Z[:ns])
    Z[:ns] -= W[:, r]  # -X_s
    np.negative(X_e, out=Z[ns:ns + e.size])
    Z[ns + e.size:] = np.eye(k)
    return np.r_[states, free[e], free[r]], Z, ns + e.size


def dense_null_space(A, active):
    """An orthonormal null space of the active Jacobian [A; E] (E: the active bounds' rows): the
    trailing columns of the complete QR of its transpose (Householder, no pivoting: the active
    Jacobian has full row rank at a regular solution; if the diagonal of R says otherwise, the
    right singular vectors of the singular values at or below RANK_TOL times the largest)."""
    n = A.shape[1]
    Aa = np.vstack([A, np.eye(n)[active]])
    Q, R = np.linalg.qr(Aa.T, mode="complete")
    diag = np.abs(np.diag(R))
    if diag.size and np.min(diag) > RANK_TOL * np.max(diag):
        return Q[:, Aa.shape[0]:]
    _, s, Vt = np.linalg.svd(Aa, full_matrices=True)
    rank = int(np.sum(s > RANK_TOL * s.max())) if s.size else 0
    return Vt[rank:].T


def _linsol(name, sparsity):
    """A casadi.Linsol of :data:`LU_SOLVER` for ``sparsity``, created under a lock: the first one
    loads CasADi's plugin, and solve_direct runs this check on two threads."""
    with _PLUGIN_LOCK:
        return ca.Linsol(name, LU_SOLVER, sparsity)


def dense_array(M):
    """A casadi.DM as a dense NumPy array, from its compressed columns (NumPy's conversion of a
    DM goes entry by entry: 40 ms for a 804 x 1103 Jacobian)."""
    s = M.sparsity()
    out = np.zeros(M.shape)
    out[np.asarray(s.row(), int), np.repeat(np.arange(M.shape[1]), np.diff(s.colind()))] = M.nonzeros()
    return out


def lu_solve(A, B):
    """A^-1 B (n, k) for a square sparse casadi.DM ``A`` and a casadi.DM ``B``, by CasADi's
    sparse LU (:data:`LU_SOLVER`), written by CasADi straight into a NumPy array's memory
    (``Function.buffer``; converting a DM of 804 x 299 to NumPy takes 12 ms, the solve 3 ms):
    a view, the transpose of a C-contiguous (k, n) array. RuntimeError when A is singular."""
    As, Bs = ca.MX.sym("A", A.sparsity()), ca.MX.sym("B", B.sparsity())
    X = _linsol("basis", A.sparsity()).solve(As, Bs, False)
    fun = ca.Function("lu_solve", [As, Bs], [ca.densify(X)])
    out = np.empty((B.shape[1], A.shape[0]))  # CasADi's column-major X (n, k) is this (k, n) array
    a, b = np.array(A.nonzeros()), np.array(B.nonzeros())
    buf, run = fun.buffer()
    buf.set_arg(0, memoryview(a))
    buf.set_arg(1, memoryview(b))
    buf.set_res(0, memoryview(out))
    run()
    return out.T


def symmetric_times(H, Z, nb=None):
    """H @ Z for a symmetric sparse casadi.DM ``H`` (n, n) and a dense ``Z`` (n, k) whose rows
    from ``nb`` on (default: none) are the identity, as the structured null space's are. Row i
    of the product sums column i's entries (a column of H is its row) times the rows of Z they
    name: an entry naming an identity row is placed, not multiplied; rows with more than
    DENSE_ROW_ENTRIES other entries (tf's) are one dense row times Z each; the rest are batches
    of (1, w) @ (w, k) products, w their largest count (shorter rows padded with zero weights),
    PRODUCT_BATCH rows a batch."""
    n, k = Z.shape
    nb = n if nb is None else nb
    s = H.sparsity()
    colind, row, val = np.asarray(s.colind()), np.asarray(s.row()), np.asarray(H.nonzeros())
    col = np.repeat(np.arange(n), np.diff(colind))  # the product row each entry adds to
    out = np.zeros((n, k))
    ident = row >= nb
    out[col[ident], row[ident] - nb] = val[ident]  # one entry per (product row, identity row)
    col, row, val = col[~ident], row[~ident], val[~ident]  # the rest: columns sorted, as CSC
    counts = np.bincount(col, minlength=n)
    start = np.cumsum(counts) - counts
    for i in np.flatnonzero(counts > DENSE_ROW_ENTRIES):
        h = np.zeros(nb)
        h[row[start[i]:start[i] + counts[i]]] = val[start[i]:start[i] + counts[i]]
        out[i] += h @ Z[:nb]
    light = np.flatnonzero((counts > 0) & (counts <= DENSE_ROW_ENTRIES))
    if light.size:
        t = np.arange(counts[light].max())
        used = t[None, :] < counts[light][:, None]
        e = np.where(used, start[light][:, None] + t[None, :], 0)  # padding: entry 0, weight 0
        weights, rows = np.where(used, val[e], 0.0)[:, None, :], row[e]
        for b in range(0, light.size, PRODUCT_BATCH):
            sl = slice(b, b + PRODUCT_BATCH)
            out[light[sl]] += (weights[sl] @ Z[rows[sl]])[:, 0]
    return out


def pivoted_columns(S):
    """The pivots of a column-pivoted QR of ``S`` (m, n), m <= n, and |diag R| (m,): at each step
    the column of largest norm orthogonal to the columns already chosen (the first of equal
    ones), as LAPACK's dgeqp3 chooses them (it updates the norms; these are recomputed)."""
    R = np.array(S, float)
    piv, rdiag = [], []
    for _ in range(R.shape[0]):
        norms = np.sqrt(np.einsum("ij,ij->j", R, R))
        norms[piv] = -1.0
        j = int(np.argmax(norms))
        piv.append(j)
        rdiag.append(norms[j])
        if norms[j] > 0:
            q = R[:, j] / norms[j]
            R = R - np.outer(q, q @ R)  # Gram-Schmidt step: the rest made orthogonal to column j
    return np.array(piv, int), np.array(rdiag)


def lower_inverse(L):
    """The inverse of a lower-triangular ``L`` by blocks, inv([[A, 0], [C, D]]) =
    [[A^-1, 0], [-D^-1 C A^-1, D^-1]] (LAPACK's trtri; NumPy has no triangular solver), blocks
    of up to TRIANGULAR_BLOCK inverted directly."""
    n = L.shape[0]
    if n <= TRIANGULAR_BLOCK:
        return np.tril(np.linalg.inv(L))
    h = n // 2
    Ai, Di = lower_inverse(L[:h, :h]), lower_inverse(L[h:, h:])
    out = np.zeros_like(L)
    out[:h, :h], out[h:, h:] = Ai, Di
    out[h:, :h] = -(Di @ L[h:, :h]) @ Ai
    return out


def pencil_eigenvalues(Hr, M):
    """The eigenvalues (ascending) of the symmetric-definite pencil (Hr, M), Hr v = lambda M v,
    as LAPACK's sygv: M = L L^T (Cholesky), then those of the symmetric C = L^-1 Hr L^-T. With
    L^-1 = [[A, 0], [B, D]] by halves, only C's lower blocks are formed (the eigensolver reads
    the lower triangle; the upper is their mirror), skipping the zero block: 5/8 of the
    products of two full ones."""
    Li = lower_inverse(np.linalg.cholesky(M))
    h = Li.shape[0] // 2
    A, B, D = Li[:h, :h], Li[h:, :h], Li[h:, h:]
    top, bottom = A @ Hr[:h], B @ Hr[:h] + D @ Hr[h:]  # the rows of L^-1 Hr
    C = np.empty_like(Hr)
    C[:h, :h] = top[:, :h] @ A.T
    C[h:, :h] = bottom[:, :h] @ A.T
    C[h:, h:] = bottom[:, :h] @ B.T + bottom[:, h:] @ D.T
    C[:h, h:] = C[h:, :h].T
    return np.linalg.eigvalsh(C)
