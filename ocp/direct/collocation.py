"""Orthogonal-collocation coefficients on one interval, named as in the maths.

On the unit interval tau in [0, 1] the state is the Lagrange polynomial through the roots
``tau = [0, tau_1, ..., tau_d]`` (tau_0 = 0 the interval start, tau_1..tau_d the collocation
points). With ell_r the Lagrange basis polynomials of those d + 1 roots:

* ``C[r, j] = ell_r'(tau_j)``    (j = 1..d): the state derivative at collocation point j is
  sum_r C[r, j] X_r / h, with h the interval length;
* ``D[r] = ell_r(1)``: the state at the interval end, sum_r D[r] X_r (continuity);
* ``B[j] = integral_0^1 m_j(tau) d tau`` (j = 1..d) with m_j the Lagrange basis of the d
  collocation points alone: the Gauss-Legendre / Gauss-Radau quadrature weights (exact to
  degree 2d-1 / 2d-2); ``B[0] = 0``. For d >= 2 this equals the integral of ell_j, the
  construction of CasADi's example (whose ell_0 then integrates to zero); for Radau with d = 1
  it is the correct weight 1 at tau = 1 where integrating ell_1 would give 1/2.

This is CasADi's ``docs/examples/python/direct_collocation.py`` construction. Legendre
(Gauss-Legendre) points are the roots of P_d on (0, 1); Radau (Gauss-Radau IIA) points include
tau_d = 1. Order of accuracy on smooth problems (Hairer & Wanner, Solving ODEs II, Sec. IV.5;
Kameswaran & Biegler, Comput. Optim. Appl. 41, 2008): states at the mesh points O(h^{2d}) for
Legendre and O(h^{2d-1}) for Radau, and so is the cost (a quadrature of those), which is what
the convergence-order test measures.
"""
import numpy as np
from numpy.polynomial import legendre as npleg
from numpy.polynomial import polynomial as nppoly

from .options import TRANSCRIPTIONS, WITH_DEGREE, check_method


def collocation_points(scheme, d):
    """The d collocation points tau_1 < ... < tau_d in (0, 1] of ``scheme``, one of
    :data:`~ocp.direct.options.WITH_DEGREE` (see module doc; checked by
    :func:`~ocp.direct.options.check_method`)."""
    if scheme in TRANSCRIPTIONS and scheme not in WITH_DEGREE:
        raise ValueError(f"{scheme} is a fixed stencil without collocation points (those are {', '.join(WITH_DEGREE)})")
    d = check_method(scheme, d)
    if scheme == "legendre":
        # roots of the Legendre polynomial P_d on [-1, 1], mapped to (0, 1)
        r = npleg.legroots([0] * d + [1])
    else:
        # Radau IIA: the roots of P_d - P_{d-1} on [-1, 1], which include s = 1 (tau_d = 1)
        c = np.zeros(d + 1)
        c[d], c[d - 1] = 1.0, -1.0
        r = npleg.legroots(c)
    return np.sort((np.real(r) + 1.0) / 2.0)


class Coefficients:
    """The collocation matrices of one scheme and degree: ``tau`` (d+1,), ``C`` (d+1, d),
    ``D`` (d+1,), ``B`` (d+1,), and the control-interpolation weights (see :meth:`control_weights`).
    """

    def __init__(self, scheme, d):
        self.scheme, self.d = scheme, int(d)
        self.tau_c = collocation_points(scheme, d)  # collocation points tau_1..tau_d
        self.tau = np.concatenate([[0.0], self.tau_c])  # tau_0 = 0 and the collocation points
        d = self.d
        self.C = np.zeros((d + 1, d))
        self.D = np.zeros(d + 1)
        self.B = np.zeros(d + 1)
        for r in range(d + 1):
            ell = self._lagrange(self.tau, r)
            self.D[r] = nppoly.polyval(1.0, ell)
            dell = nppoly.polyder(ell)
            for j in range(1, d + 1):
                self.C[r, j - 1] = nppoly.polyval(self.tau[j], dell)
        for j in range(d):
            im = nppoly.polyint(self._lagrange(self.tau_c, j))
            self.B[j + 1] = nppoly.polyval(1.0, im) - nppoly.polyval(0.0, im)

    @staticmethod
    def _lagrange(nodes, r):
        """Power-series coefficients of the r-th Lagrange basis polynomial of ``nodes``."""
        p = np.array([1.0])
        for m, tm in enumerate(nodes):
            if m != r:
                p = nppoly.polymul(p, np.array([-tm, 1.0]) / (nodes[r] - tm))
        return p

    def control_weights(self, s):
        """Weights W (len(s), d) with u(s) = W @ u_c: the degree d-1 Lagrange polynomial through
        the d collocation-point controls, evaluated at interval fractions ``s`` (extrapolates
        outside [tau_1, tau_d], e.g. at s = 0)."""
        s = np.atleast_1d(np.asarray(s, float))
        W = np.zeros((s.size, self.d))
        for j in range(self.d):
            W[:, j] = nppoly.polyval(s, self._lagrange(self.tau_c, j))
        return W

    def state_weights(self, s):
        """Weights (len(s), d+1) with x(s) = W @ [X_0, X_1..X_d]: the state polynomial."""
        s = np.atleast_1d(np.asarray(s, float))
        W = np.zeros((s.size, self.d + 1))
        for r in range(self.d + 1):
            W[:, r] = nppoly.polyval(s, self._lagrange(self.tau, r))
        return W
