"""The verdict vocabulary: the three verdicts a run reports apart, the headline they make, and its
exit code. A light module (no NumPy): the command line reads it before anything heavy.

- ``global``: do the two engines' best answers agree (cost, tf, path, costates), within
  tolerances the direct engine's own error estimate can meet? ``agree`` | ``disagree`` |
  ``inconclusive`` (an engine failed or found nothing; no global candidate; or the difference is
  below what the direct engine's estimated discretisation error can resolve).
- ``minima``: is the set of local minima the same on both sides? ``matched`` | ``incomplete``
  (one side has a minimum the other has not) | ``unresolved`` (a pair differs by less than the
  direct engine's estimated error can resolve) | ``disagree`` (a matched pair differs beyond
  tolerance although the direct engine resolved it) | ``inconclusive`` (nothing to compare).
- ``referee`` (with ``--referee``): the global value's own verdict, the referee's ``global``
  (confirmed / refuted / tie / unresolved / unavailable).

The headline ``verdict``: ``disagree`` when both engines produced answers that differ (global or
minima ``disagree``) or the referee refuted the candidate; else ``inconclusive`` when the global
verdict is; else ``agree``. ``--strict`` also fails an ``incomplete`` or ``unresolved`` minima
verdict (exit 3), for suites that require every minimum.
"""
GLOBAL_VALUES = ("agree", "disagree", "inconclusive")
MINIMA_VALUES = ("matched", "incomplete", "unresolved", "disagree", "inconclusive")
HEADLINE_VALUES = ("agree", "disagree", "inconclusive")
REFEREE_REFUTED = "refuted"

EXIT_AGREE, EXIT_DISAGREE, EXIT_INCONCLUSIVE = 0, 3, 5  # the command line's codes for the headline
STRICT_MINIMA = ("incomplete", "unresolved")  # minima verdicts that --strict turns into exit 3


def verdict(value, reasons=()):
    """One verdict: ``{"verdict": value, "reasons": [...]}``."""
    return {"verdict": value, "reasons": list(reasons)}


def headline(verdicts):
    """The headline verdict and its reasons (the deciding verdicts' reasons first) from
    ``{"global", "minima"[, "referee"]}``."""
    g, m, r = verdicts["global"], verdicts["minima"], verdicts.get("referee")
    refuted = r is not None and r["verdict"] == REFEREE_REFUTED
    if g["verdict"] == "disagree" or m["verdict"] == "disagree" or refuted:
        parts = [v for v in (g, m, r) if v is not None and v["verdict"] in ("disagree", REFEREE_REFUTED)]
        return "disagree", [x for v in parts for x in v["reasons"]]
    if g["verdict"] == "inconclusive":
        return "inconclusive", list(g["reasons"])
    return "agree", []


def exit_code(result, strict=False):
    """The exit code of a judged run's result dict (None verdict: one engine, exit 0)."""
    v = result.get("verdict")
    if v == "disagree":
        return EXIT_DISAGREE
    if v == "inconclusive":
        return EXIT_INCONCLUSIVE
    if strict and ((result.get("verdicts") or {}).get("minima") or {}).get("verdict") in STRICT_MINIMA:
        return EXIT_DISAGREE
    return EXIT_AGREE
