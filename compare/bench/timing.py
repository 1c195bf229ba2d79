"""Timing for the benchmarks (``tfcheck bench``): medians over repeats, as pyperf reports them."""
import statistics
import time

import numpy as np


def timed(fn, repeats):
    """Run ``fn`` ``repeats`` times: (last result, summary in seconds: ``median_s``, ``min_s``,
    ``max_s``, ``iqr_s`` (inter-quartile range), ``repeats`` and the raw ``samples`` in seconds)."""
    ts, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return out, summary(ts)


def summary(ts):
    """The summary of :func:`timed` for recorded samples ``ts`` (seconds)."""
    q = np.percentile(ts, [25, 75]) if len(ts) > 1 else (ts[0], ts[0])
    return {"median_s": statistics.median(ts), "min_s": min(ts), "max_s": max(ts),
            "iqr_s": float(q[1] - q[0]), "repeats": len(ts), "samples": ts}
