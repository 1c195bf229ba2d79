"""Convergence orders of a study's error sequences: the order between every pair of successive
meshes, and a fitted order only over the sequence's asymptotic range.

For errors e_k on meshes N_k (increasing) the successive order of the pair (k, k+1) is

    p_k = log(e_k / e_{k+1}) / log(N_{k+1} / N_k),

which is the method's order p once the leading term C h^p dominates. The **asymptotic range**
is the rule by which a fitted order is quoted at all (:func:`asymptotic_range`):

1. a row counts only if IPOPT solved it to its tolerance (not "acceptable", not failed), on the
   truth's minimum, with an error at least :data:`FLOOR_MARGIN` times the error's floor (rounding,
   or the truth's own error);
2. the range is a run of successive counted meshes, at least :data:`MIN_RANGE_MESHES` of them,
   whose successive orders are all positive and agree within :data:`ORDER_BAND` (largest minus
   smallest);
3. of several such runs the longest is taken, and of equally long ones the finest.

The fitted order is the least-squares slope of -log(e) on log(N) over that range. Without a
range the order is None and the reason says which condition failed (too few counted meshes, or
successive orders that disagree: the pre-asymptotic rows of a high degree, or the oscillation of a
spline terrain whose third derivative jumps at its knots).

Theory (:func:`theory`), h = 1/N: J and tf at the order of the discretisation with its
transformed adjoint [1, 2]; the path at its worst node (collocation polynomial between mesh
points, [3]); costates as the study reads them (:mod:`ocp.direct.schemes`).

[1] W. W. Hager, Runge-Kutta methods in optimal control and the transformed adjoint system,
    Numer. Math. 87 (2000) 247-282.
[2] J. F. Bonnans, J. Laurent-Varin, Computation of order conditions for symplectic partitioned
    Runge-Kutta schemes with application to optimal control, Numer. Math. 103 (2006) 1-10.
[3] E. Hairer, S. P. Norsett, G. Wanner, Solving Ordinary Differential Equations I, 2nd ed.,
    Springer 1993, Thm. II.7.10 (the collocation polynomial is O(h^(d+1)) between mesh points).
[4] E. Hairer, C. Lubich, G. Wanner, Geometric Numerical Integration, 2nd ed., Springer 2006,
    Sec. II.2 and VI.4 (Lobatto IIIA-IIIB and the trapezoid/Stormer-Verlet pair: symplectic, orders
    4 and 2).
"""
import math
from dataclasses import dataclass

import numpy as np

ORDER_BAND = 0.3  # successive orders inside the asymptotic range agree to within this (max - min):
#   measured on two-hills-flank (closed form) the clean ranges spread 0.00-0.25; the pre-asymptotic
#   rows of Legendre d = 3 (1.7, 8.9, 5.2) and the spline's rising and falling errors lie far outside
FLOOR_MARGIN = 10  # a counted error is at least this many times its floor: within a decade of the
#   floor, rounding of the solvers bends the successive orders (Legendre d = 2 on zermelo-shear:
#   4.01, 4.34, 0.36 from 2e-12 down to 7.5e-14)
MIN_RANGE_MESHES = 3  # at least three meshes, i.e. two successive orders that can agree

REFERENCES = {
    "hager2000": "Hager, Numer. Math. 87 (2000) 247-282",
    "bonnans2006": "Bonnans & Laurent-Varin, Numer. Math. 103 (2006) 1-10",
    "hnw1993": "Hairer, Norsett & Wanner, Solving ODEs I (1993), Thm. II.7.10",
    "hlw2006": "Hairer, Lubich & Wanner, Geometric Numerical Integration (2006), Sec. II.2, VI.4",
}


def ipopt_outcome(status):
    """"solved" (IPOPT's Solve_Succeeded: its tolerances met), "acceptable" (only its looser
    acceptable level: Solved_To_Acceptable_Level) or "failed": only "solved" rows are counted."""
    return {"Solve_Succeeded": "solved", "Solved_To_Acceptable_Level": "acceptable"}.get(status, "failed")


def counted(row):
    """Whether a study row enters the fits: IPOPT solved it to its tolerance, on the truth's minimum."""
    return ipopt_outcome(row["status"]) == "solved" and bool(row["same_minimum"])


@dataclass
class MethodRows:
    """One transcription's (and degree's) rows of a study, sorted by N, with their N, whether each
    is :func:`counted`, and the theory orders (:func:`theory`)."""
    transcription: str
    degree: object
    rows: list
    N: list
    counted: list
    theory: dict


def method_rows(rows):
    """The study's rows grouped by (transcription, degree), in the order first seen (:class:`MethodRows`)."""
    from ocp.direct.schemes import theory_orders
    out = []
    for t, d in dict.fromkeys((r["transcription"], r["degree"]) for r in rows):
        sel = sorted((r for r in rows if (r["transcription"], r["degree"]) == (t, d)), key=lambda r: r["intervals"])
        out.append(MethodRows(t, d, sel, [r["intervals"] for r in sel], [counted(r) for r in sel],
                              theory(t, d, *theory_orders(t, d))))
    return out


def successive_orders(N, err):
    """p_k between meshes k and k+1 (module docstring); None where an error is not finite and positive."""
    out = []
    for (n0, e0), (n1, e1) in zip(zip(N, err), list(zip(N, err))[1:]):
        ok = all(isinstance(e, (int, float)) and math.isfinite(e) and e > 0 for e in (e0, e1))
        out.append(math.log(e0 / e1) / math.log(n1 / n0) if ok else None)
    return out


def asymptotic_range(N, err, floor, usable=None):
    """The asymptotic range of the sequence ``err`` on meshes ``N`` (increasing) and the order
    fitted over it (module docstring). ``floor``: a number or one per mesh; ``usable``: a bool
    per mesh (IPOPT solved it, on the truth's minimum), default all. Returns {order, N_range,
    points, reason} (order and N_range None, with the reason, when there is no range)."""
    N = [int(n) for n in N]
    err = [float(e) for e in err]
    floor = np.broadcast_to(np.asarray(floor, float), (len(N),))
    usable = [True] * len(N) if usable is None else [bool(c) for c in usable]
    use = [i for i in range(len(N)) if usable[i] and math.isfinite(err[i]) and err[i] >= FLOOR_MARGIN * floor[i]]
    if len(use) < MIN_RANGE_MESHES:
        return {"order": None, "N_range": None, "points": len(use),
                "reason": f"{len(use)} of {len(N)} meshes solved on the truth's minimum with an error at least "
                          f"{FLOOR_MARGIN}x above the floor: fewer than {MIN_RANGE_MESHES}"}
    p = successive_orders([N[i] for i in use], [err[i] for i in use])
    best = None  # (meshes, last index into use, first index)
    for last in range(1, len(use)):
        first = last
        while first > 0 and p[first - 1] is not None and p[first - 1] > 0:
            window = p[first - 1:last]
            if max(window) - min(window) > ORDER_BAND:
                break
            first -= 1
        size = last - first + 1
        if size >= MIN_RANGE_MESHES and (best is None or size >= best[0]):
            best = (size, last, first)
    if best is None:
        rising = any(q is not None and q <= 0 for q in p)
        shown = ", ".join("-" if q is None else f"{q:.2f}" for q in p)
        return {"order": None, "N_range": None, "points": len(use),
                "reason": f"no {MIN_RANGE_MESHES} successive meshes whose orders agree within {ORDER_BAND:g} "
                          f"(successive orders {shown})"
                          + ("; the error rises between some meshes" if rising else "")}
    _, last, first = best
    sel = use[first:last + 1]
    slope = -np.polyfit(np.log([N[i] for i in sel]), np.log([err[i] for i in sel]), 1)[0]
    return {"order": float(slope), "N_range": [N[sel[0]], N[sel[-1]]], "points": len(sel), "reason": None}


def theory(transcription, degree, order_J, order_path):
    """The theoretical orders of J, tf, the path and the costates, with their sources; None where
    the literature gives none (the reason in ``*_source``). ``order_J``, ``order_path`` are the
    scheme's own (:func:`ocp.direct.schemes.theory_orders`)."""
    if transcription == "radau":
        tf, tf_src = None, ("none known: Radau IIA has order 2d - 1, but the order of its pair with the "
                            f"transformed adjoint is not established for the control problem ({REFERENCES['hager2000']}; "
                            f"{REFERENCES['bonnans2006']})")
        cs, cs_src = None, ("none known: the transformed adjoint of Radau IIA is not a collocation method, so "
                            f"{REFERENCES['hnw1993']} does not apply to its stage values")
    else:
        tf, tf_src = order_J, ("the order of the scheme with its transformed adjoint (symplectic pair) at mesh "
                               f"points, tf being a parameter of the transcribed problem: {REFERENCES['hager2000']}; "
                               f"{REFERENCES['bonnans2006']}")
        if transcription == "legendre":
            cs, cs_src = degree + 1, ("the adjoint of Gauss collocation is Gauss collocation again (symplectic), "
                                      f"its stage values O(h^(d+1)): {REFERENCES['hnw1993']}")
        else:
            cs, cs_src = order_J, f"step values of the symplectic pair: {REFERENCES['hlw2006']}"
    return {"J": order_J, "path": order_path, "tf": tf, "tf_source": tf_src, "costate": cs, "costate_source": cs_src}
