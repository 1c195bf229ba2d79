"""The four transcriptions of the direct engine against independent values: their convergence
orders in J and in the path on the closed-form zermelo-shear case (Bryson & Ho Sec. 2.7, the
oracle in compare/judging/oracles.py), their costate estimates against the closed form and against the
indirect engine's costates (Eqs. 23-24, exact to ~1e-12), and the KKT identity behind the
estimates (H_chi = 0 at every control point)."""
import math

import numpy as np
import pytest

from compare.judging import oracles
from ocp.case import load_case
from ocp.direct import DirectProblem, solve_direct, straight_line_guess
from ocp.direct.options import TRANSCRIPTIONS
from ocp.direct.schemes import theory_orders

ORDER_TOL = 0.15  # |fitted - theory| allowed; measured within 0.05 on these meshes (below): the
#   pre-asymptotic error terms, a third of the tolerance
H_CHI_ABS = 1e-9  # H_chi at the control points: zero by the KKT conditions to IPOPT's tolerance


def zermelo_shear():
    c = load_case("zermelo-shear")
    return c, oracles.zermelo_shear(c.start, c.goal, c.vmax, float(c.wind_u(0.0, 1.0)))


def zermelo_path(case, o, s):
    """The closed-form path at time fractions s (Bryson & Ho: tan theta = tan theta0 - shear t,
    H = 0 gives V sec theta + shear y = C; x from the integral in compare.judging.oracles.zermelo_shear)."""
    sh, V = float(case.wind_u(0.0, 1.0)), case.vmax
    th0 = -o["chi0"]
    th = np.arctan(np.tan(th0) - sh * s * o["tf"])
    C = sh * case.start[1] + V / math.cos(th0)
    G = lambda a: (V / 2) * (np.log(1 / np.cos(a) + np.tan(a)) - np.tan(a) / np.cos(a)) + C * np.tan(a)  # noqa: E731
    return np.vstack([case.start[0] - (G(th) - G(th0)) / sh, (C - V / np.cos(th)) / sh])


def zermelo_costates(case, o, s):
    """x does not appear in H, so lambda_x is constant, -cos(theta0) / (V + shear y0 cos theta0)
    (H = 0 at t = 0); H_theta = 0 gives lambda_y = lambda_x tan(theta) = lambda_x (tan theta0 -
    shear t) (with chi = -theta, Eq. 12)."""
    sh, th0 = float(case.wind_u(0.0, 1.0)), -o["chi0"]
    lx = -math.cos(th0) / (case.vmax + sh * case.start[1] * math.cos(th0))
    return np.vstack([np.full_like(s, lx), lx * (math.tan(th0) - sh * s * o["tf"])])


def errors(case, o, sol):
    """(J error, path error / diagonal, costate error) against the closed form at every node."""
    s = sol.path["t"] / sol.tf
    path = np.max(np.hypot(*(np.vstack([sol.path["x"], sol.path["y"]]) - zermelo_path(case, o, s))))
    lam = np.vstack([sol.costates["lambda_x"], sol.costates["lambda_y"]])
    lam_err = np.max(np.abs(lam - zermelo_costates(case, o, sol.costates["t"] / sol.tf)))
    return abs(sol.J - o["J"]) / o["J"], path / case.diagonal, lam_err


def fitted(Ns, e):
    return -np.polyfit(np.log(Ns), np.log(e), 1)[0]


# measured fitted orders (J, path) over these meshes: trapezoidal 1.96 / 1.97, hermite-simpson
# 4.00 / 3.96, legendre d=2 4.00 / 2.97, radau d=2 3.00 / 2.97; errors above the rounding floors
# (J 1e-12, path 1e-10) on every mesh listed
@pytest.mark.parametrize("name, d, Ns", [
    ("trapezoidal", None, (8, 16, 32, 64)), ("hermite-simpson", None, (4, 8, 16)),
    ("legendre", 2, (4, 8, 16, 32)), ("radau", 2, (4, 8, 16, 32))])
def test_orders_in_J_and_path_on_zermelo_shear(name, d, Ns):
    c, o = zermelo_shear()
    eJ, ep = [], []
    for N in Ns:
        s = DirectProblem(c, transcription=name, degree=d, intervals=N).solve()
        assert s.success, s.status
        e = errors(c, o, s)
        eJ.append(e[0])
        ep.append(e[1])
    thJ, thp = theory_orders(name, d)
    assert abs(fitted(Ns, eJ) - thJ) < ORDER_TOL, (eJ, fitted(Ns, eJ))
    assert abs(fitted(Ns, ep) - thp) < ORDER_TOL, (ep, fitted(Ns, ep))


@pytest.mark.parametrize("name, Ns, order", [("trapezoidal", (8, 16, 32, 64), 2), ("hermite-simpson", (4, 8, 16), 4)])
def test_costate_estimates_converge_to_the_closed_form(name, Ns, order):
    """lambda from the multipliers by state stationarity at the nodes (the boundary multipliers
    at the ends) and Hermite interpolation at the midpoints (ocp.direct.schemes): order 2
    (trapezoid) and 4 (Hermite-Simpson) at every node against the closed form (measured 1.96
    and 3.97; on a curved costate too: test_node_costates_have_the_schemes_order)."""
    c, o = zermelo_shear()
    e = [errors(c, o, DirectProblem(c, transcription=name, intervals=N).solve())[2] for N in Ns]
    assert abs(fitted(Ns, e) - order) < ORDER_TOL, e


@pytest.mark.parametrize("name", TRANSCRIPTIONS)
def test_every_transcription_has_every_comparison_column(name):
    """H_chi = 0 at every control point (Eq. 21; for collocation the costate estimate is built
    from the control's KKT condition; for the node-control schemes the node costates come from
    the state's, which agrees with it at interior nodes here, where lambda is linear in t, but
    not at the trapezoid's end nodes, whose controls are O(h) off), H = 0 (Eq. 22) to the
    discretisation error, the a posteriori defect, and the JSON a result.json holds."""
    c, o = zermelo_shear()
    s = DirectProblem(c, transcription=name, intervals=16).solve()
    assert s.success
    inner = slice(1, -1) if name == "trapezoidal" else slice(None)  # its end controls are O(h) off
    assert np.max(np.abs(s.h_chi[inner])) < H_CHI_ABS
    assert s.hamiltonian_max_abs < 1e-4
    assert s.costates["t"].size == s.hamiltonian.size == s.h_chichi.size == s.switching.size
    assert np.all(np.isfinite(s.defect)) and s.defect.size == 16 and s.defect_max < 1e-3
    assert s.defect_integration_error < 0.1 * s.defect_max
    j = s.to_json()
    for k in ("J", "tf", "path", "costates", "hamiltonian_max_abs", "defect_max", "transcription", "degree"):
        assert k in j
    assert j["transcription"] == name
    assert (j["degree"] is None) == (name in ("trapezoidal", "hermite-simpson"))  # the fixed stencils


@pytest.mark.parametrize("name", ["trapezoidal", "hermite-simpson"])
def test_costates_against_the_indirect_engine(name):
    """The multiplier costates against the indirect engine's (Eqs. 23-24 along the extremal)."""
    from indirect.engine import solve_indirect
    c, _ = zermelo_shear()
    e = solve_indirect(c, fan=False, conjugate=False, bisection=False).extremals[0]
    s = DirectProblem(c, transcription=name, intervals=32).solve()
    ti = np.asarray(e.costates["t"]) / e.tf
    for k in ("lambda_x", "lambda_y"):  # both are linear in t here: interpolation is exact
        ref = np.interp(s.costates["t"] / s.tf, ti, np.asarray(e.costates[k]))
        tol = 1e-4 if name == "trapezoidal" else 1e-9  # measured 2.0e-5 and 4.9e-11
        assert np.max(np.abs(s.costates[k] - ref)) < tol


def test_solve_direct_takes_every_transcription():
    """The whole driver (multi-start, refinement to 1e-8, second order) on each new
    transcription reaches the closed form."""
    c, o = zermelo_shear()
    for name in ("trapezoidal", "hermite-simpson"):
        r = solve_direct(c, transcription=name, intervals=16, guesses=[straight_line_guess(c)])
        s = r.solutions[0]
        assert r.success and s.transcription == name
        tol = 1e-7 if name == "trapezoidal" else 1e-10  # refine_tol 1e-8 on |dJ|/J; order 2 vs 4
        assert abs(s.J - o["J"]) < tol * o["J"], (name, s.J - o["J"], s.intervals)
        assert s.is_local_min


def test_bad_transcription_and_degree_options():
    c, _ = zermelo_shear()
    with pytest.raises(ValueError, match="unknown transcription 'simpson'"):
        DirectProblem(c, transcription="simpson")
    with pytest.raises(ValueError, match=r"^degree must be an integer in \[1, 7\] for legendre, got 9$"):
        DirectProblem(c, transcription="legendre", degree=9)
    with pytest.raises(ValueError, match=r"^degree given \(3\), but trapezoidal has none"):
        solve_direct(c, transcription="trapezoidal", degree=3)
    with pytest.raises(ValueError, match="refine_by"):
        solve_direct(c, transcription="trapezoidal", refine_by="degree")


@pytest.mark.slow
def test_node_costates_have_the_schemes_order():
    """On two-hills with its closed-form terrain (costates curved in t) against the indirect
    engine's costates: Hermite-Simpson order 4 (measured 3.87, 3.99 over N = 16-64; its
    control-stationarity combination, a stage value of the adjoint, is order 2 there: 4.0e-3,
    1.1e-3, 2.7e-4), the trapezoid order 2 (1.90, 2.00)."""
    from compare.study.convergence import Truth
    c = load_case("two-hills", {"terrain.exact": True})
    truth = Truth(c)
    g = {k: np.asarray(truth.extremal.path[k]) for k in ("t", "x", "y", "chi")}
    for name, order in (("trapezoidal", 2), ("hermite-simpson", 4)):
        Ns = (16, 32, 64)
        e = [truth.errors(DirectProblem(c, transcription=name, intervals=N).solve(guess=g))["costate_error"] for N in Ns]
        assert abs(fitted(Ns, e) - order) < 0.2, (name, e)


@pytest.mark.parametrize("name", TRANSCRIPTIONS)
@pytest.mark.parametrize("speed_control", [False, True])
def test_linear_structure_reproduces_the_nlp(name, speed_control):
    """Scheme.linear_structure, the transcription as constant data (g = G w + E vec(q_v),
    f = c . q_L with the model q at each control point), equals the NLP the engine builds, at a
    random point: g to 2.2e-14 (rows of size 1/h), f to 4.4e-16 measured."""
    import casadi as ca
    c = load_case("two-hills")
    P = DirectProblem(c, transcription=name, intervals=7, speed_control=speed_control)
    G, E, cq, index, g_rows = P.tr.linear_structure(P.N, P.layout.offsets, P.nu, P.J_s)
    assert g_rows == P.g_rows
    w = np.random.default_rng(1).uniform(0.1, 0.9, P.layout.n)
    p = np.array([c.K, 0.9])
    f_nlp, g_nlp = (np.asarray(v).ravel() for v in ca.Function("fg", [P.nlp["x"], P.nlp["p"]],
                                                                 [P.nlp["f"], P.nlp["g"]])(w, p))
    Z, tf = w[index], w[0] * P.tf_s
    V = (Z[:, 3] if speed_control else np.full(len(Z), p[1])) * c.vmax
    vel, L = (np.asarray(a) for a in P.dynamics.map(len(Z))(P.origin[0] + P.L_s * Z[:, 0],
                                                            P.origin[1] + P.L_s * Z[:, 1], Z[:, 2], V, c.K))
    assert np.max(np.abs(G @ w + E @ (tf * vel / P.L_s).reshape(-1, order="F") - g_nlp)) < 1e-13
    assert abs(cq @ (tf * L.ravel()) - f_nlp[0]) < 1e-14


# ------------------------------------------------------------------ the registry and its one check
def _sweep_spec(tmp_path, text):
    from compare.sweep.runner import load_spec
    p = tmp_path / "spec.toml"
    p.write_text(f'cases = ["flat"]\n[options]\n{text}\n')
    return load_spec(p)


@pytest.mark.parametrize("transcription, degree, reason", [
    ("legendre", 9, "must be an integer in [1, 7] for legendre, got 9"),
    ("radau", 0, "must be an integer in [1, 7] for radau, got 0"),
    ("trapezoidal", 2, "given (2), but trapezoidal has none (only legendre and radau take one)"),
    ("hermite-simpson", 3, "given (3), but hermite-simpson has none (only legendre and radau take one)"),
])
def test_every_entry_point_refuses_a_bad_degree_with_the_same_reason(tmp_path, transcription, degree, reason):
    """solve_direct, DirectProblem, the study's options and the sweep's spec answer one bad
    (transcription, degree) with one reason, each naming its own field: they share one check."""
    from compare.study.convergence import check_options
    from ocp.errors import CaseError
    c = load_case("flat")
    for call in (lambda: solve_direct(c, transcription=transcription, degree=degree),
                 lambda: DirectProblem(c, transcription=transcription, degree=degree)):
        with pytest.raises(ValueError) as err:
            call()
        assert str(err.value) == f"degree {reason}"
    if transcription in ("legendre", "radau"):  # the study's and the sweep's degrees are a list for those
        with pytest.raises(CaseError) as err:
            check_options([transcription], [degree], [8])
        assert (err.value.field, err.value.message) == ("--degrees", reason)
        with pytest.raises(CaseError) as err:
            _sweep_spec(tmp_path, f'transcription = "{transcription}"\ndegree = {degree}')
        assert (err.value.field, err.value.message) == ("sweep.options.degree", reason)


def test_the_default_degree_is_given_only_to_the_transcriptions_that_take_one():
    """Without a degree legendre and radau solve at the default (their J order 2d, 2d - 1 at
    d = 3: 6 and 5), the fixed stencils at none (orders 2 and 4); a trapezoidal sweep over
    degrees drops the degree instead of refusing it (the product of the axes)."""
    from ocp.direct.options import check_method
    assert [check_method(t) for t in ("trapezoidal", "hermite-simpson", "legendre", "radau")] == [None, None, 3, 3]
    assert [theory_orders(t)[0] for t in ("trapezoidal", "hermite-simpson", "legendre", "radau")] == [2, 4, 6, 5]
    c, _ = zermelo_shear()
    assert DirectProblem(c, transcription="radau", intervals=4).d == 3
    assert DirectProblem(c, transcription="hermite-simpson", intervals=4).d is None


def test_the_old_flag_is_an_alias_that_says_its_new_name(capsys):
    """``tfcheck run --collocation`` sets ``--transcription``, with one line on stderr; the
    help of ``run`` and ``study`` prints the registry's defaults and ranges."""
    from compare.cli import build_parser
    args = build_parser().parse_args(["run", "flat", "--out", "x", "--collocation", "radau"])
    assert args.transcription == "radau"
    err = capsys.readouterr().err
    assert err == "tfcheck: warning: --collocation is renamed --transcription (the old name still works)\n"
    assert build_parser().parse_args(["run", "flat", "--out", "x"]).transcription is None  # the engine's default
    import contextlib
    import io
    for cmd, needles in (("run", ["--transcription", "(default: legendre)", "in [1, 7] (default: 3)", "(default: 50)"]),
                         ("study", ["legendre and radau, in [1, 7] (default: 3)"])):
        text = io.StringIO()
        with contextlib.redirect_stdout(text), pytest.raises(SystemExit):
            build_parser().parse_args([cmd, "--help"])
        flat = " ".join(text.getvalue().split())
        assert "--collocation" not in flat and all(n in flat for n in needles), (cmd, flat)
