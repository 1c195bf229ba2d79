"""Sparse constant matrices of the direct engine, in compressed columns, as NumPy arrays.

The direct engine's constant matrices (a transcription's defect, continuity and boundary rows,
:meth:`ocp.direct.schemes.Scheme.linear_structure`, and the index maps that assemble IPOPT's
derivatives from per-point values, :class:`ocp.direct.pointwise.PointwiseNLP`) are built from
triplets (row, column, value) and handed to CasADi as ``casadi.DM``. :class:`CSC` does for them
what ``scipy.sparse.csc_matrix((vals, (rows, cols)), shape)`` did, without importing SciPy (with
SciPy 1.18 any of its submodules imports its array-API layer, which touches every NumPy
attribute and so imports numpy.f2py, numpy.testing, numpy.random, numpy.ma...: 0.15-0.2 s of a
``tfcheck run``'s start-up). The result is scipy's canonical form to the bit: columns in order,
rows sorted within each column, duplicates summed in the order they were given, explicit zeros
kept (they are structural nonzeros of CasADi's patterns, so the NLP's sparsity and IPOPT's
iterates are those of the SciPy form; ``tests/test_sparse.py`` compares both).
"""
import numpy as np


class CSC:
    """An (nrow, ncol) sparse matrix in compressed columns, from triplets: entry k is
    ``vals[k]`` at (``rows[k]``, ``cols[k]``).

    ``indptr`` (ncol + 1,), ``indices`` (nnz,) and ``data`` (nnz,): column j holds the rows
    ``indices[indptr[j]:indptr[j + 1]]``, sorted, each once, with values ``data[...]``.
    Duplicates are summed left to right in their given order (scipy's coo -> csc conversion is a
    stable counting sort by column, and its sort within a column an insertion sort up to 16
    entries, so its order too; the engine's matrices have no duplicates at all); a single entry
    is copied, so its bits (a -0.0 too) are kept; zero values stay entries."""

    def __init__(self, rows, cols, vals, shape):
        rows, cols = np.asarray(rows, np.int64).ravel(), np.asarray(cols, np.int64).ravel()
        vals = np.asarray(vals, float).ravel()
        self.shape = (int(shape[0]), int(shape[1]))
        if not rows.size == cols.size == vals.size:
            raise ValueError(f"triplets of unequal lengths {rows.size}, {cols.size}, {vals.size}")
        if rows.size and (rows.min() < 0 or rows.max() >= self.shape[0] or cols.min() < 0
                          or cols.max() >= self.shape[1]):
            raise ValueError(f"an index lies outside the shape {self.shape}")
        order = np.lexsort((rows, cols))  # by column, then row; stable: ties keep their order
        r, c, v = rows[order], cols[order], vals[order]
        first = np.ones(r.size, bool)
        first[1:] = (r[1:] != r[:-1]) | (c[1:] != c[:-1])
        start = np.flatnonzero(first)
        self.data = v[start].copy()
        dup = np.flatnonzero(~first)
        if dup.size:  # np.add.at adds in index order: ((a + b) + c), as scipy's csr_sum_duplicates
            np.add.at(self.data, np.cumsum(first)[dup] - 1, v[dup])
        self.indices = r[start]
        self.indptr = np.concatenate([[0], np.cumsum(np.bincount(c[start], minlength=self.shape[1]))])

    @property
    def nnz(self):
        """Stored entries (explicit zeros included)."""
        return self.data.size

    def columns(self):
        """The column of every stored entry (nnz,), in storage order."""
        return np.repeat(np.arange(self.shape[1]), np.diff(self.indptr))

    def triplets(self):
        """(rows, cols, data) of the stored entries in storage order (column-major), as scipy's
        ``tocoo`` of a canonical csc matrix."""
        return self.indices, self.columns(), self.data

    def __matmul__(self, X):
        """The product with a dense X (ncol,) or (ncol, k): each output row accumulated from 0
        over the stored entries in storage order, y_i += a_ij x_j, as scipy's csc_matvec(s)."""
        X = np.asarray(X, float)
        if X.shape[0] != self.shape[1]:
            raise ValueError(f"shapes {self.shape} and {X.shape} do not multiply")
        out = np.zeros((self.shape[0],) + X.shape[1:])
        j = self.columns()
        prod = self.data.reshape((-1,) + (1,) * (X.ndim - 1)) * X[j]
        np.add.at(out, self.indices, prod)
        return out

    def toarray(self):
        """The dense (nrow, ncol) array."""
        out = np.zeros(self.shape)
        out[self.indices, self.columns()] = self.data
        return out

    def dm(self):
        """The matrix as a ``casadi.DM`` on the same pattern (casadi.Sparsity from the
        compressed columns; explicit zeros stay structural nonzeros)."""
        import casadi as ca
        pattern = ca.Sparsity(self.shape[0], self.shape[1], self.indptr.tolist(), self.indices.tolist())
        return ca.DM(pattern, self.data.tolist())

