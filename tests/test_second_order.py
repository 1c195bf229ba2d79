"""ocp.direct.second_order, the reduced Hessian in CasADi and NumPy, against the same steps in
SciPy (SuperLU, scipy.linalg.qr with pivoting, the generalized eigh) and its pieces against
SciPy's and LAPACK's own: the same eigenvalues to rounding, the same null-space dimension,
count of negative eigenvalues and method."""
import casadi as ca
import numpy as np
import pytest
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ocp import load_case
from ocp.direct import DirectProblem
from ocp.direct import second_order as so
from ocp.direct.options import ACTIVE_BOUND_TOL, RANK_TOL

# The two paths differ by rounding only: another sparse LU (csparse on the simulation block with
# block elimination, against SuperLU on the basis block), the Hessian product summed in another
# order, Cholesky and a blocked triangular inverse against sygv. Measured on the extreme
# eigenvalues: 2-3e-15 relative here (two-hills and the sphere at N = 100), at most 1.2e-14 on
# the three minima of solve_direct(two-hills) and 7.5e-14 with Hermite-Simpson: 1e-12 is above
# all of them, and far below any difference that could change a sign or a verdict.
EIG_REL = 1e-12
# The pieces on random well-conditioned matrices (condition <= 1e3) of size <= 300: rounding of
# a few hundred operations on numbers of order 1, relative to the largest result.
PIECE_REL = 1e-12


def scipy_reduced_hessian(prob, sol):
    """The reduced Hessian as ocp.direct.second_order computed it with SciPy (structured null
    space only): the reference."""
    Hfun, Afun = prob.second_order_functions
    p = np.array([prob.case.K, 1.0])
    Hu = sp.csc_matrix(Hfun(sol.w, p, 1.0, sol.lam_g).sparse())
    H = (Hu + sp.triu(Hu, 1).T).tocsc()
    A = sp.csc_matrix(Afun(sol.w, p)[1].sparse())
    active = (np.abs(sol.w - prob.lbw) <= ACTIVE_BOUND_TOL) | (np.abs(sol.w - prob.ubw) <= ACTIVE_BOUND_TOL)
    off = prob.layout.offsets
    states = np.r_[np.arange(*off["X"]), np.arange(*off["Xc"])]
    assert not active[states].any()
    free = np.setdiff1d(np.flatnonzero(~active), states)
    a, b = prob.g_rows["bc"]
    goal = np.arange(a + 2, b)
    sim = np.setdiff1d(np.arange(A.shape[0]), goal)
    y = spla.splu(A[sim][:, states].tocsc()).solve(A[goal][:, states].toarray().T, trans="T")
    S = A[goal][:, free].toarray() - y.T @ A[sim][:, free]
    _, R, piv = scipy.linalg.qr(S, pivoting=True, mode="economic")
    extra = free[np.sort(piv[:goal.size])]
    basis, rest = np.r_[states, extra], np.setdiff1d(free, extra)
    ZB = spla.splu(A[:, basis].tocsc()).solve(A[:, rest].toarray())
    Z = np.zeros((prob.layout.n, rest.size))
    Z[basis] = -ZB
    Z[rest, np.arange(rest.size)] = 1.0
    Hr = Z.T @ (H @ Z)
    ev = scipy.linalg.eigh(0.5 * (Hr + Hr.T), Z.T @ Z, eigvals_only=True)
    return {"min_eig": ev[0], "max_eig": ev[-1], "n_negative": int(np.sum(ev < 0)), "dim": rest.size,
            "null_space": "structured", "extra": extra}


@pytest.fixture(scope="module", params=["two-hills", "sphere"])
def solved(request):
    """(problem, solution) at N = 100 (1103 variables: the size the check runs on in solve_direct)."""
    P = DirectProblem(load_case(request.param), intervals=100)
    sol = P.solve()
    assert sol.success
    so.reduced_hessian(P, sol)  # builds P.second_order_functions, which the tests call too
    return P, sol


def test_reduced_hessian_is_the_scipy_one(solved):
    P, sol = solved
    ours = so.reduced_hessian(P, sol)
    ref = scipy_reduced_hessian(P, sol)
    assert ours["null_space"] == ref["null_space"] == "structured"
    assert ours["dim"] == ref["dim"] == P.layout.n - P.ng and ours["n_negative"] == ref["n_negative"] == 0
    for key in ("min_eig", "max_eig"):
        assert abs(ours[key] - ref[key]) <= EIG_REL * abs(ref[key]), key


def test_structured_null_space_is_the_dense_qr_one(solved):
    """The structured basis and the orthonormal one of the dense QR give the same pencil
    eigenvalues, and Z spans the null space of the active Jacobian (A Z = 0 to rounding)."""
    P, sol = solved
    p = np.array([P.case.K, 1.0])
    A = P.second_order_functions[1](sol.w, p)[1]
    active = np.zeros(P.layout.n, bool)
    idx, Zi, nb = so.structured_null_space(P, A, active)
    assert np.array_equal(Zi[nb:], np.eye(Zi.shape[1])) and np.unique(idx).size == idx.size
    Z = np.zeros((P.layout.n, Zi.shape[1]))
    Z[idx] = Zi
    Ad = so.dense_array(A)
    assert np.max(np.abs(Ad @ Z)) < 1e-12 * np.max(np.abs(Z)) * np.max(np.abs(Ad))
    Q = so.dense_null_space(Ad, active)
    assert Q.shape == Z.shape and np.max(np.abs(Q.T @ Q - np.eye(Q.shape[1]))) < 1e-13
    H = P.second_order_functions[0](sol.w, p, 1.0, sol.lam_g)
    H = H + ca.triu(H, False).T
    ev_z = so.pencil_eigenvalues(Z.T @ so.symmetric_times(H, Z), Z.T @ Z)
    ev_q = np.linalg.eigvalsh(Q.T @ so.symmetric_times(H, Q))
    assert np.max(np.abs(ev_z - ev_q)) <= EIG_REL * np.max(np.abs(ev_q))


def test_a_state_at_a_bound_or_a_singular_block_takes_the_dense_path(solved):
    """A state at an active bound, or a simulation block without the start rows (singular),
    gives no structured null space; the dense QR then is the orthonormal null space."""
    P, sol = solved
    A = P.second_order_functions[1](sol.w, np.array([P.case.K, 1.0]))[1]
    active = np.zeros(P.layout.n, bool)
    active[P.layout.offsets["X"][0] + 7] = True
    assert so.structured_null_space(P, A, active) is None
    a, _ = P.g_rows["bc"]
    singular = ca.mtimes(ca.diag(ca.DM(np.r_[np.ones(a), 0.0, 0.0, 1.0, 1.0])), A)  # start rows zeroed
    assert so.structured_null_space(P, singular, np.zeros(P.layout.n, bool)) is None
    Ad = so.dense_array(A)
    Q = so.dense_null_space(Ad, active)
    assert Q.shape[1] == P.layout.n - P.ng - 1 and np.max(np.abs(Ad @ Q)) < 1e-12 * np.max(np.abs(Ad))


def test_pivots_are_lapacks():
    """Column-pivoted QR of 2 x n matrices: the pivots of LAPACK's dgeqp3 (scipy.linalg.qr) and
    its |diag R|, also with a duplicated column and a zero column."""
    rng = np.random.default_rng(5)
    for k in range(50):
        S = rng.normal(size=(2, 40)) * rng.uniform(0.1, 10.0, 40)
        if k % 5 == 0:
            S[:, 3] = S[:, 17]  # a tie, broken by the first index as in idamax
            S[:, 9] = 0.0
        _, R, piv = scipy.linalg.qr(S, pivoting=True, mode="economic")
        ours, rdiag = so.pivoted_columns(S)
        assert ours.tolist() == piv[:2].tolist()
        np.testing.assert_allclose(rdiag, np.abs(np.diag(R)), rtol=PIECE_REL)
    _, rdiag = so.pivoted_columns(np.outer([1.0, 2.0], [3.0, -1.0, 0.5]))  # rank one
    assert rdiag[1] <= RANK_TOL * rdiag[0]


def test_pencil_eigenvalues_are_sygvs():
    rng = np.random.default_rng(6)
    for n in (3, 64, 65, 299):  # one block, the block size, just above it, the two-hills size
        B = rng.normal(size=(n + 40, n))
        M = np.eye(n) + B.T @ B / n
        Hr = rng.normal(size=(n, n))
        Hr = Hr + Hr.T
        ref = scipy.linalg.eigh(Hr, M, eigvals_only=True)
        assert np.max(np.abs(so.pencil_eigenvalues(Hr, M) - ref)) <= PIECE_REL * np.max(np.abs(ref))
        L = np.linalg.cholesky(M)
        Li = so.lower_inverse(L)
        assert np.array_equal(Li, np.tril(Li)) and np.max(np.abs(Li @ L - np.eye(n))) < PIECE_REL


def test_lu_solve_and_the_symmetric_product():
    """CasADi's sparse LU against a dense solve, and the symmetric sparse product against
    scipy's, on a sparse matrix with one dense row and column (as tf's in the Hessian)."""
    rng = np.random.default_rng(7)
    n, k = 120, 30
    A = sp.random(n, n, density=0.03, random_state=8, format="csc") + sp.identity(n) * 4.0
    A = sp.csc_matrix(A)
    B = sp.random(n, k, density=0.05, random_state=9, format="csc")
    Adm, Bdm = ca.DM(A), ca.DM(B)
    X = so.lu_solve(Adm, Bdm)
    ref = np.linalg.solve(A.toarray(), B.toarray())
    assert np.max(np.abs(X - ref)) <= PIECE_REL * np.max(np.abs(ref))
    H = A + A.T
    H = H.tolil()
    H[0, :] = rng.normal(size=n)
    H[:, 0] = H[0, :].T.toarray()
    H = sp.csc_matrix(H)
    assert np.diff(H.indptr)[0] > so.DENSE_ROW_ENTRIES
    Z = rng.normal(size=(n, k))
    ref = H @ Z
    assert np.max(np.abs(so.symmetric_times(ca.DM(H), Z) - ref)) <= PIECE_REL * np.max(np.abs(ref))
    Z[n - k:] = np.eye(k)  # the structured null space's form: its entries there are placed
    ref = H @ Z
    assert np.max(np.abs(so.symmetric_times(ca.DM(H), Z, n - k) - ref)) <= PIECE_REL * np.max(np.abs(ref))
    with pytest.raises(RuntimeError):
        so.lu_solve(ca.DM(sp.csc_matrix(np.diag([1.0, 0.0, 2.0]))), ca.DM(np.eye(3)))
