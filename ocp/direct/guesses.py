"""Initial guesses of the direct engine: the straight line, paths bent to either side (the
multi-start), and any given path, solution, extremal or trajectory as one path dict."""
import math

import numpy as np

from .options import BEND_AMOUNTS, GUESS_MARGIN, SKEW_PEAKS
from .result import DirectSolution

def straight_line_guess(case, n=101):
    """The straight segment start -> goal flown at the case's largest airspeed
    (:attr:`~ocp.case.Case.max_speed`): a path dict (t, x, y, chi)."""
    return bent_guess(case, 0.0, n=n)


def bent_guess(case, amount, peak=0.5, n=101):
    """A path bent to one side of the straight line: r(s) = start + s d + amount |d| sin(pi s^q) n
    with n the left normal of d (amount > 0 bends toward +y for d along +x) and q chosen so the
    bulge peaks at s = ``peak`` (q = 1 for 0.5); clipped into the extent; flown at the case's
    largest airspeed (:attr:`~ocp.case.Case.max_speed`). chi from the flat-terrain relation
    (x_dot, y_dot) ~ V (cos chi, -sin chi) (Eqs. 11-12)."""
    if not 0.0 < peak < 1.0:
        raise ValueError(f"peak must lie in (0, 1), got {peak!r}")
    p0, p1 = np.asarray(case.start, float), np.asarray(case.goal, float)
    d = p1 - p0
    dist = float(np.hypot(*d))
    nrm = np.array([-d[1], d[0]]) / dist if dist > 0 else np.array([0.0, 1.0])
    s = np.linspace(0.0, 1.0, n)
    q = math.log(0.5) / math.log(peak)
    bulge = amount * dist * np.sin(np.pi * s ** q)
    r = p0[None, :] + s[:, None] * d[None, :] + bulge[:, None] * nrm[None, :]
    (x0, x1), (y0, y1) = case.extent
    mx, my = GUESS_MARGIN * (x1 - x0), GUESS_MARGIN * (y1 - y0)
    r[:, 0] = np.clip(r[:, 0], x0 + mx, x1 - mx)
    r[:, 1] = np.clip(r[:, 1], y0 + my, y1 - my)
    r[0], r[-1] = p0, p1
    seg = np.hypot(*np.diff(r, axis=0).T)
    t = np.concatenate([[0.0], np.cumsum(seg)]) / case.max_speed
    dr = np.gradient(r, s, axis=0)
    chi = np.unwrap(-np.arctan2(dr[:, 1], dr[:, 0]))  # Eq. (12): positive chi turns toward -y
    label = "straight" if not amount else f"bent {amount:+g}" + ("" if peak == 0.5 else f" peak {peak:g}")
    return {"t": t, "x": r[:, 0], "y": r[:, 1], "chi": chi, "label": label}


def multistart_guesses(case, amounts=BEND_AMOUNTS, skew_peaks=SKEW_PEAKS):
    """The straight line; paths bent to either side by each of ``amounts`` (fractions of |d|);
    and bent by the largest amount with the bulge's peak at each of ``skew_peaks``."""
    out = [straight_line_guess(case)]
    for a in amounts:
        out += [bent_guess(case, a), bent_guess(case, -a)]
    if amounts:
        a = max(amounts)
        for p in skew_peaks:
            out += [bent_guess(case, a, p), bent_guess(case, -a, p)]
    return out


def as_path(guess):
    """A guess as a path dict {t, x, y, chi[, V], label[, costates]} with increasing t.

    Accepted: a :class:`DirectSolution` (its path, and its costates when it converged); an
    indirect ``Extremal`` (anything with ``path`` and ``costates`` dicts); an indirect
    ``Trajectory`` (anything with t, x, y, chi arrays); or a dict with keys t, x, y, chi and
    optionally V and ``costates`` = {t, lambda_x, lambda_y}. With costates the solve runs in
    IPOPT's warm-start mode with multipliers built from them
    (:meth:`~ocp.direct.transcription.DirectProblem.initial_multipliers`)."""
    if isinstance(guess, DirectSolution):
        g = dict(guess.path, label=f"refined from N={guess.intervals} d={guess.degree}")
        if guess.success:
            g["costates"] = guess.costates
        return g
    if not isinstance(guess, dict) and hasattr(guess, "path") and hasattr(guess, "costates"):
        g = dict(guess.path, label="extremal")
        if guess.costates:
            g["costates"] = guess.costates
        return as_path(g)
    if hasattr(guess, "t") and hasattr(guess, "chi") and not isinstance(guess, dict):  # a Trajectory
        return {"t": np.asarray(guess.t), "x": np.asarray(guess.x), "y": np.asarray(guess.y),
                "chi": np.asarray(guess.chi), "label": "trajectory"}
    if not isinstance(guess, dict):
        raise ValueError("a guess is a dict with keys t, x, y, chi (and optionally V, costates), "
                         f"a DirectSolution, an Extremal or a Trajectory, got {type(guess).__name__}")
    missing = [k for k in ("t", "x", "y", "chi") if k not in guess]
    if missing:
        raise ValueError(f"a guess path needs keys t, x, y, chi; missing {', '.join(missing)}")
    g = {k: np.asarray(guess[k], float) for k in ("t", "x", "y", "chi")}
    if "V" in guess:
        g["V"] = np.asarray(guess["V"], float)
    n = g["t"].size
    if n < 2 or any(v.shape != (n,) for v in g.values()):
        raise ValueError("a guess path needs at least 2 points and arrays of equal length")
    if not np.all(np.diff(g["t"]) > 0):
        raise ValueError("a guess path's t must increase strictly")
    g["label"] = str(guess.get("label", "given path"))
    cs = guess.get("costates")
    if cs is not None:
        try:
            c = {k: np.asarray(cs[k], float) for k in ("t", "lambda_x", "lambda_y")}
        except (KeyError, TypeError):
            raise ValueError("a guess's costates need keys t, lambda_x, lambda_y") from None
        if c["t"].size < 2 or any(v.shape != c["t"].shape for v in c.values()) or np.any(np.diff(c["t"]) < 0):
            raise ValueError("a guess's costates need at least 2 points, equal lengths and sorted t")
        g["costates"] = c
    return g
