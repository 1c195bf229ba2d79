"""ocp.direct.sparse.CSC, the direct engine's sparse constants without SciPy, against
scipy.sparse: the same compressed columns bit for bit, so the same CasADi patterns (explicit
zeros included), the same NLP and the same IPOPT iterates."""
import casadi as ca
import numpy as np
import pytest
import scipy.sparse as sp

from ocp import load_case
from ocp.direct import DirectProblem
from ocp.direct import pointwise, schemes
from ocp.direct.schemes import TRANSCRIPTIONS
from ocp.direct.sparse import CSC


class ScipyCSC:
    """An independent construction: scipy's csc_matrix of the triplets, canonical (duplicates
    summed, rows sorted), with CSC's interface, so the engine can be built either way."""

    def __init__(self, rows, cols, vals, shape):
        self.A = sp.csc_matrix((np.asarray(vals, float), (rows, cols)), shape=shape)
        self.A.sum_duplicates()
        self.A.sort_indices()
        self.shape = self.A.shape

    def triplets(self):
        coo = self.A.tocoo()
        return coo.row, coo.col, coo.data

    def __matmul__(self, X):
        return self.A @ X

    def dm(self):
        A = self.A
        return ca.DM(ca.Sparsity(A.shape[0], A.shape[1], A.indptr.tolist(), A.indices.tolist()), A.data.tolist())


def _pattern(dm):
    """(shape, colind, row, value bits) of a DM: equal only if the DMs are the same bit for bit."""
    s = dm.sparsity()
    return (dm.shape, s.colind(), s.row(), np.array(dm.nonzeros()).tobytes())


def _random_triplets(seed, shape=(14, 11), nnz=140):
    """Triplets with duplicates (up to 6 of an entry, so scipy's in-column sort, an insertion
    sort up to 16 entries, keeps their order), explicit zeros, negative zeros and empty rows and
    columns."""
    rng = np.random.default_rng(seed)
    rows = rng.integers(0, shape[0] - 2, nnz)  # the last two rows stay empty
    cols = rng.integers(0, shape[1], nnz)
    cols[cols == 5] = 6  # column 5 stays empty
    vals = rng.normal(size=nnz) * 10.0 ** rng.integers(-1, 2, nnz)  # sums that round differently in another order
    vals[::11], vals[5::13] = 0.0, -0.0
    keep = np.ones(nnz, bool)
    for k, (r, c) in enumerate(zip(rows, cols)):  # at most 6 copies of an entry, at most 16 a column
        keep[k] = np.sum((rows[:k][keep[:k]] == r) & (cols[:k][keep[:k]] == c)) < 6 \
            and np.sum(cols[:k][keep[:k]] == c) < 16
    return rows[keep], cols[keep], vals[keep], shape


@pytest.mark.parametrize("seed", range(12))
def test_csc_is_scipys_canonical_csc_bit_for_bit(seed):
    """Compressed columns, the DM (pattern and value bits, zeros and -0.0 kept), the triplets
    in storage order and the products with a vector and a matrix: all equal to scipy's."""
    rows, cols, vals, shape = _random_triplets(seed)
    ours, ref = CSC(rows, cols, vals, shape), ScipyCSC(rows, cols, vals, shape)
    assert np.any(np.bincount(np.ravel_multi_index((rows, cols), shape)) > 2)  # duplicates are summed
    assert ours.indptr.tolist() == ref.A.indptr.tolist()
    assert ours.indices.tolist() == ref.A.indices.tolist()
    assert ours.data.tobytes() == ref.A.data.tobytes()
    assert _pattern(ours.dm()) == _pattern(ref.dm())
    assert np.sum(ours.data == 0) > 0 and np.any(np.signbit(ours.data[ours.data == 0]))
    for a, b in zip(ours.triplets(), ref.triplets()):
        assert np.asarray(a).tobytes() == np.asarray(b, dtype=np.asarray(a).dtype).tobytes()
    x = np.random.default_rng(seed).normal(size=(shape[1], 3))
    assert (ours @ x).tobytes() == (ref @ x).tobytes()
    assert (ours @ x[:, 0]).tobytes() == (ref @ x[:, 0]).tobytes()
    assert np.array_equal(ours.toarray(), ref.A.toarray())


def test_csc_refuses_bad_triplets():
    with pytest.raises(ValueError, match="unequal"):
        CSC([0, 1], [0], [1.0], (2, 2))
    with pytest.raises(ValueError, match="outside"):
        CSC([2], [0], [1.0], (2, 2))
    with pytest.raises(ValueError, match="multiply"):
        CSC([0], [0], [1.0], (2, 2)) @ np.ones(3)


def _build(monkeypatch, kind, **options):
    """A DirectProblem of two-hills whose sparse constants are built by ``kind``, with its
    transcription's G and E (as ``kind``) attached."""
    monkeypatch.setattr(schemes, "CSC", kind)
    monkeypatch.setattr(pointwise, "CSC", kind)
    P = DirectProblem(load_case("two-hills"), **options)
    P.G, P.E = P.tr.linear_structure(P.N, P.layout.offsets, P.nu, P.J_s)[:2]
    return P


@pytest.mark.parametrize("name", TRANSCRIPTIONS)
@pytest.mark.parametrize("speed_control", [False, True])
def test_the_nlp_is_the_one_scipy_built(monkeypatch, name, speed_control):
    """Every transcription's G and E and IPOPT's three derivative functions (their sparsity,
    and their values at a random point bit for bit) are those of the SciPy construction;
    Hermite-Simpson's zero in its Hermite row stays a structural entry of E."""
    ours, ref = (_build(monkeypatch, kind, transcription=name, intervals=7, speed_control=speed_control)
                 for kind in (CSC, ScipyCSC))
    assert _pattern(ours.G.dm()) == _pattern(ref.G.dm()) and _pattern(ours.E.dm()) == _pattern(ref.E.dm())
    if name == "hermite-simpson":
        assert np.sum(ours.E.data == 0) == 2 * 7  # A[1, 1] = 0: both components of every interval
    rng = np.random.default_rng(2)
    w, p = rng.uniform(0.1, 0.9, ours.layout.n), np.array([0.99, 0.9])
    lam = [0.7, rng.normal(size=ours.ng)]
    for key in ("grad_f", "jac_g", "hess_lag"):
        f, g = ours.derivatives[key], ref.derivatives[key]
        args = [w, p] + (lam if key == "hess_lag" else [])
        out_f, out_g = f.call(args), g.call(args)
        assert [_pattern(a) for a in out_f] == [_pattern(b) for b in out_g], key


@pytest.mark.parametrize("name", ["legendre", "hermite-simpson"])
def test_the_iterates_are_those_of_the_scipy_construction(monkeypatch, name):
    """One solve from the straight line on either construction: the same iteration count and
    the same solution, bit for bit."""
    sols = [_build(monkeypatch, kind, transcription=name, intervals=20).solve() for kind in (CSC, ScipyCSC)]
    assert sols[0].success and sols[0].iterations == sols[1].iterations
    assert sols[0].w.tobytes() == sols[1].w.tobytes() and sols[0].lam_g.tobytes() == sols[1].lam_g.tobytes()


@pytest.mark.parametrize("name", ["trapezoidal", "hermite-simpson"])
def test_stage_costates_are_the_scipy_products(monkeypatch, name):
    """The control-stationarity costates of the node-control schemes (sum nu A / (h w_p), a
    product with the sparse A of the defect rows) bit for bit as with scipy's product."""
    out = []
    for kind in (CSC, ScipyCSC):
        monkeypatch.setattr(schemes, "CSC", kind)
        tr = schemes.make_scheme(name)
        nu = np.random.default_rng(4).normal(size=(2, tr.A.shape[0] * 9))
        out.append(tr.costates(nu, 9, 1.3, 0.7).tobytes())
    assert out[0] == out[1]
