"""``tfcheck study``: the fitted orders, the exclusion of rows on another minimum, the files it
writes and its bad input."""
import json
import math

import numpy as np
import pytest

from compare.cli import main
from compare.study.convergence import FLOORS, fit_order, orders


def _rows(name, d, Ns, C, p, other=()):
    """Rows with J_error = C N^-p exactly (and path_error = C N^-(p - 1)), the N in ``other``
    on another minimum with a wild error."""
    out = []
    for N in Ns:
        far = N in other
        out.append({"transcription": name, "degree": d, "intervals": N, "success": True, "same_minimum": not far,
                    "J_error": 0.3 if far else C * N ** -p, "path_error": 0.2 if far else C * N ** -(p - 1),
                    "costate_error": C * N ** -(p - 1)})
    return out


def test_fit_recovers_an_exact_power_law_and_stops_at_the_floor():
    N = np.array([8, 16, 32, 64, 128])
    e = 1e-3 * N ** -4.0  # 2.4e-7 ... 3.7e-12: the N = 128 row (3.7e-12) is above 1e-12
    p, rng, n = fit_order(N, e, FLOORS["J_error"])
    assert p == pytest.approx(4.0, abs=1e-12) and rng == [8, 128] and n == 5
    e[-2:] = [5e-13, 7e-13]  # two rows at rounding level: left out
    p, rng, n = fit_order(N, e, FLOORS["J_error"])
    assert p == pytest.approx(4.0, abs=1e-12) and rng == [8, 32] and n == 3
    assert fit_order(N, np.full(5, 1e-14), FLOORS["J_error"]) == (None, None, 0)


def test_a_row_on_another_minimum_is_excluded_from_the_fit():
    rows = _rows("trapezoidal", None, (8, 16, 32, 64), 1e-2, 2, other=(16,))
    o = orders(rows)[0]
    assert o["J_order"] == pytest.approx(2.0, abs=1e-12) and o["path_order"] == pytest.approx(1.0, abs=1e-12)
    assert o["rows_excluded"] == 1 and o["J_points"] == 3 and o["J_theory"] == 2 and o["path_theory"] == 2
    # mixed in, the wild row would have bent the slope
    naive = -np.polyfit(np.log([8, 16, 32, 64]), np.log([r["J_error"] for r in rows]), 1)[0]
    assert abs(naive - 2.0) > 0.5


@pytest.mark.parametrize("args, needle", [
    (["--transcriptions", "trapezoidal,simpson"], "--transcriptions: unknown transcription 'simpson'"),
    (["--intervals", "8,0,16"], "--intervals: must be integers >= 1, got 0"),
    (["--intervals", "8,x"], "--intervals: must be a comma list of integers, got 'x'"),
    (["--degrees", "0"], "--degrees: must be an integer in [1, 7] for legendre, got 0"),
    (["--degrees", "8"], "--degrees: must be an integer in [1, 7] for legendre, got 8"),
])
def test_bad_input_is_one_line_and_exit_2_before_anything_runs(tmp_path, capsys, args, needle):
    out = tmp_path / "study"
    assert main(["study", "zermelo-shear", "--out", str(out), *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err and "Traceback" not in err
    assert not out.exists()  # nothing written, not even the folder


@pytest.mark.slow
def test_study_end_to_end_on_zermelo_shear(tmp_path):
    """The command on a shipped closed-form case: study.json (versioned, sorted keys), study.md,
    two PNGs; J_error recomputed from each row's J and the truth's J; the truth is the closed
    form to 1e-12; the fitted orders are theory's within 0.15 where the errors are above the floors."""
    from compare.judging import oracles
    from ocp.case import load_case
    out = tmp_path / "s"
    assert main(["study", "zermelo-shear", "--out", str(out), "--intervals", "4,8,16,32",
                 "--degrees", "2"]) == 0
    text = (out / "study.json").read_text()
    st = json.loads(text)
    from ocp.provenance import FORMAT_VERSION
    assert st["schema_version"] == FORMAT_VERSION and list(st) == sorted(st)
    for k in ("case", "truth", "rows", "orders", "indirect", "provenance"):
        assert k in st
    o = oracles.for_case(load_case("zermelo-shear"))
    assert abs(st["truth"]["J"] - o["J"]) < 1e-12 * o["J"] and st["truth"]["source"] == "indirect"
    assert len(st["rows"]) == 4 * 4
    for r in st["rows"]:
        for k in ("transcription", "degree", "intervals", "variables", "J", "tf", "J_error", "tf_error",
                  "path_error", "costate_error", "hamiltonian_max_abs", "solve_time", "iterations", "status",
                  "same_minimum"):
            assert k in r
        assert r["same_minimum"] and r["success"]
        assert r["J_error"] == pytest.approx(abs(r["J"] - st["truth"]["J"]) / st["truth"]["J"], rel=1e-9, abs=1e-16)
        assert (r["degree"] is None) == (r["transcription"] in ("trapezoidal", "hermite-simpson"))
    by = {(x["transcription"], x["degree"]): x for x in st["orders"]}
    for key, (pJ, pp) in {("trapezoidal", None): (2, 2), ("hermite-simpson", None): (4, 4),
                          ("legendre", 2): (4, 3), ("radau", 2): (3, 3)}.items():
        assert abs(by[key]["J_order"] - pJ) < 0.15 and abs(by[key]["path_order"] - pp) < 0.15, by[key]
        assert by[key]["J_theory"] == pJ and by[key]["path_theory"] == pp
    km = [r for r in st["indirect"]["rows"] if r["scheme"] == "kutta-merson"]
    ad = [r for r in st["indirect"]["rows"] if r["scheme"] == "adaptive"]
    assert km and ad and all(r["success"] for r in km + ad)
    assert abs(st["indirect"]["order"]["J_order"] - 4) < 0.3  # Merson's method is fourth order
    md = (out / "study.md").read_text()
    assert "truth" in md and "| trapezoidal |" in md and "theory" in md
    for f in st["figures"].values():
        assert (out / f).stat().st_size > 10000 and f in md


@pytest.mark.slow
def test_a_forced_row_on_the_mirror_minimum_is_marked_and_left_out(tmp_path):
    """One hill on the start-goal line: two mirror minima with the same J. A solve started on the
    side away from the truth lands on the other one: its J error is rounding-level (equal J)
    but its path is far, so it is marked other and the fit is the same as without it."""
    from compare.study.convergence import Truth, direct_row
    from ocp.case import parse_case
    from ocp.direct import bent_guess
    c = parse_case({"name": "one-hill", "K": 0.99, "start": [0.1, 0.5], "goal": [0.9, 0.5],
                    "vehicle": {"vmax": 1.0},
                    "terrain": {"kind": "gaussians", "extent": [[0, 1], [0, 1]], "spacing": 0.02, "base": 1.0,
                                "exact": True, "hills": [{"height": 0.6, "x": 0.5, "y": 0.5, "sigma2": 0.03}]}})
    truth = Truth(c)
    side = 1.0 if np.mean(truth.extremal.path["y"]) > 0.5 else -1.0
    rows = [direct_row(c, truth, "hermite-simpson", None, N) for N in (8, 16, 32)]
    forced = direct_row(c, truth, "hermite-simpson", None, 24, guess=bent_guess(c, -0.3 * side))
    assert all(r["same_minimum"] for r in rows)
    assert not forced["same_minimum"] and forced["success"] and forced["path_error"] > 0.02
    assert forced["J_error"] < 1e-4  # the mirror image costs the same, to the discretisation error
    with_it, without = orders(rows + [forced])[0], orders(rows)[0]
    assert with_it["J_order"] == without["J_order"] and with_it["rows_excluded"] == 1
    assert math.isfinite(without["J_order"])
