"""A run's key numbers, as regression baselines and sweep rows store them, and their comparison."""
import math

# Regression tolerances (`tfcheck check`, `--regression-tol NAME=VALUE`): a shift from the
# baseline beyond these is a regression. Named apart from the judge's agreement tolerances
# (`--tol`, compare.tolerances), which bound the engines' differences within one run. A
# baseline must survive harmless changes (compiler, BLAS, platform) yet catch real ones: a
# perturbation of 1e-6 relative in J is caught.
REGRESSION_TOL = {"J_shift_rel": 1e-7, "tf_shift_rel": 1e-6, "chi0_shift": 1e-6, "conjugate_time_shift_rel": 1e-4}
# the names baselines written before the rename used, read as the new ones
REGRESSION_TOL_OLD_NAMES = {"J_rel": "J_shift_rel", "tf_rel": "tf_shift_rel", "chi0_abs": "chi0_shift",
                            "conjugate_time_rel": "conjugate_time_shift_rel"}
VERDICT_KEYS = ("global", "minima", "referee")  # the verdicts a summary records beside the headline


def summarize(result):
    """The numbers of one ``result.json`` that a regression check compares: the headline
    verdict, each of the verdicts (global, minima, referee when it ran), and each engine's
    solutions."""
    out = {"case": result["case"]["name"], "verdict": result.get("verdict")}
    vs = result.get("verdicts") or {}
    if vs:
        out["verdicts"] = {k: vs[k]["verdict"] for k in VERDICT_KEYS if vs.get(k)}
    ind = result.get("indirect")
    if ind is not None:
        out["indirect"] = [{"J": e["J"], "tf": e["tf"], "chi0": e["chi0"], "local_min": e["local_min"],
                            "conjugate_time": (e["conjugate"] or {}).get("time")}
                           for e in ind.get("extremals", [])]
    d = result.get("direct")
    if d is not None:
        sols = [s for s in d.get("solutions", []) if s.get("success")]
        out["direct"] = [{"J": s["J"], "tf": s["tf"]} for s in sols]
    return out


def _rel(a, b):
    return abs(a - b) / max(abs(b), 1e-300)


def compare_summaries(new, old, tol=REGRESSION_TOL):
    """List of human-readable regressions of ``new`` against the baseline ``old`` (empty: none)."""
    name = old.get("case", "?")
    bad = []
    if new.get("verdict") != old.get("verdict"):
        bad.append(f"{name}: verdict {new.get('verdict')!r}, baseline {old.get('verdict')!r}")
    for k, v in (old.get("verdicts") or {}).items():  # baselines written before the three verdicts have none
        got = (new.get("verdicts") or {}).get(k)
        if got != v:
            bad.append(f"{name}: {k} verdict {got!r}, baseline {v!r}")
    for eng in ("indirect", "direct"):
        if (eng in old) != (eng in new):
            bad.append(f"{name}: {eng} engine {'missing' if eng in old else 'unexpected'}")
            continue
        if eng not in old:
            continue
        a, b = new[eng], old[eng]
        if len(a) != len(b):
            bad.append(f"{name}: {eng}: {len(a)} solutions, baseline {len(b)}")
        for i, (x, y) in enumerate(zip(a, b)):
            tag = f"{name}: {eng}[{i}]"
            for k, tk in (("J", "J_shift_rel"), ("tf", "tf_shift_rel")):
                d = _rel(x[k], y[k])
                if d > tol[tk]:
                    bad.append(f"{tag}.{k} = {x[k]:.12g}, baseline {y[k]:.12g} "
                               f"(relative shift {d:.2g} > {tk} = {tol[tk]:.2g})")
            if "chi0" in y:
                dchi = abs(math.remainder(x["chi0"] - y["chi0"], 2 * math.pi))
                if dchi > tol["chi0_shift"]:
                    bad.append(f"{tag}.chi0 = {x['chi0']:.12g}, baseline {y['chi0']:.12g} "
                               f"(shift {dchi:.2g} rad > chi0_shift = {tol['chi0_shift']:.2g})")
            if "local_min" in y and x["local_min"] != y["local_min"]:
                bad.append(f"{tag}.local_min = {x['local_min']}, baseline {y['local_min']}")
            ct, cb = x.get("conjugate_time"), y.get("conjugate_time")
            if (ct is None) != (cb is None):
                bad.append(f"{tag}.conjugate_time = {ct}, baseline {cb}")
            elif cb is not None and _rel(ct, cb) > tol["conjugate_time_shift_rel"]:
                bad.append(f"{tag}.conjugate_time = {ct:.12g}, baseline {cb:.12g} (relative shift "
                           f"{_rel(ct, cb):.2g} > conjugate_time_shift_rel = {tol['conjugate_time_shift_rel']:.2g})")
    return bad
