"""Matching direct minima to indirect extremals and measuring each pair's differences.

Paths are compared as curves (:mod:`ocp.curves`: interpolated densely in t, resampled by arc
length onto the same number of points). Costates are compared at equal normalised time t / tf.
"""
import math

import numpy as np

from ocp.curves import RESAMPLE_POINTS, costate_gap, curve_distance, path_curve


def path_distance(a, b, n=RESAMPLE_POINTS, curves=None):
    """Largest distance between corresponding arc-length points of two paths (dicts with t, x, y),
    each first interpolated densely in t (:func:`ocp.curves.densify`); ``curves``: a :class:`Curves` to take
    them from."""
    curve = curves or (lambda p: path_curve(p, n))
    return curve_distance(curve(a), curve(b))


class Curves:
    """``curves(path)``: :func:`path_curve` of a path dict, computed once per dict (the judge
    compares each path with several others: two-hills' 13 paths were resampled 39 times).
    ``fill(paths)`` computes some ahead (the extremals', while the direct engine finishes). A dict
    is known by its identity, so it must not change while the cache is used."""

    def __init__(self, n=RESAMPLE_POINTS):
        self.n, self._memo = n, {}

    def __call__(self, path):
        hit = self._memo.get(id(path))
        if hit is None or hit[0] is not path:  # (the path is kept: its id cannot be reused meanwhile)
            hit = self._memo[id(path)] = (path, path_curve(path, self.n))
        return hit[1]

    def fill(self, paths):
        for p in paths:
            self(p)


def _rel(a, b):
    return abs(a - b) / max(abs(b), 1e-300)


def costate_difference(direct_sol, extremal):
    """max |lambda_direct - lambda_indirect| / max |lambda_indirect| at equal t/tf, or None when
    either side has no costates."""
    dc = direct_sol.get("costates")
    ic = extremal.get("costates") or extremal.get("checks", {}).get("costates")
    if not dc or not ic or not dc.get("t") or "lambda_x" not in ic:
        return None
    ti = np.asarray(ic.get("t", extremal["path"]["t"]), float)
    if ti.size < 2 or len(ic["lambda_x"]) != ti.size:
        return None
    sd = np.asarray(dc["t"], float) / max(float(direct_sol["tf"]), 1e-300)
    return costate_gap(sd, (dc["lambda_x"], dc["lambda_y"]), ti / ti[-1], (ic["lambda_x"], ic["lambda_y"]))


def compare_pair(direct_sol, extremal, L_ref, curves=None):
    """The measured differences of one matched pair (all relative, see :mod:`compare.tolerances`)."""
    return {
        "J_rel": _rel(float(direct_sol["J"]), float(extremal["J"])),
        "tf_rel": _rel(float(direct_sol["tf"]), float(extremal["tf"])),
        "path": path_distance(direct_sol["path"], extremal["path"], curves=curves) / L_ref,
        "costate_rel": costate_difference(direct_sol, extremal),
        "hamiltonian_direct": direct_sol.get("hamiltonian_max_abs"),
        "hamiltonian_indirect": (extremal.get("checks") or {}).get("H_max_abs"),
    }


def is_same_solution(sol, extremal, distance, match_path, match_J_rel):
    """Whether a direct solution at path ``distance`` (/ L_ref) from ``extremal`` is that extremal:
    both its path within ``match_path`` and its J within ``match_J_rel`` (J is stationary on an
    extremal, so the same solution found two ways differs in J only at second order in the path)."""
    return distance <= match_path and _rel(float(sol["J"]), float(extremal["J"])) <= match_J_rel


def match_solutions(direct_solutions, extremals, L_ref, match_path, match_J_rel=math.inf, curves=None):
    """Pair each converged direct solution with the nearest (in path) indirect extremal that is
    the same solution by :func:`is_same_solution`, or None: a path near an extremal's at a
    clearly different cost is another stationary path, not this one. Returns a list parallel to
    ``direct_solutions`` of extremal indices or None. ``curves``: a :class:`Curves`."""
    curves = curves or Curves()
    out = []
    ex_curves = [curves(ex["path"]) for ex in extremals]
    for sol in direct_solutions:
        if not sol.get("success", False) or not sol.get("path"):
            out.append(None)
            continue
        best, best_d = None, np.inf
        curve = curves(sol["path"])
        for i, c in enumerate(ex_curves):
            d = curve_distance(curve, c) / L_ref
            if d < best_d and is_same_solution(sol, extremals[i], d, match_path, match_J_rel):
                best, best_d = i, d
        out.append(best)
    return out
