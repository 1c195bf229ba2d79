"""Where a file came from, and which format it is in: one function and one version number for
every JSON file tfcheck writes (``result.json``, regression baselines, ``study.json``,
``report.json``, ``laws-<case>.json``, every ``bench-*.json``, ``tfcheck judge``'s
``result.json`` and ``tfcheck references``' ``<case>.json``), as pyperf keeps its format
versions.

Each file carries ``"schema_version": FORMAT_VERSION`` and ``"provenance": provenance()``
(:func:`stamp` adds both; :func:`ocp.io.write_bench` refuses a bench's data without them)."""
import datetime
import os
import platform
import sys

# The formats so far, oldest first: version -> what changed (the files each change touched).
FORMAT_HISTORY = {
    1: "result.json, baselines (schema_version) and the benches (format_version) as first written",
    2: "result.json: figure_data (the terrain map, the altitude along each extremal, H's scale) and "
       "closed_form added; figures lists every file of every format",
    3: "result.json: indirect.status failures negative (-1 no bracket, -2 none reaches the goal; were "
       "1, 2), an engine section the harness wrote -9 raised / -10 crashed / -11 timed out (were "
       "'internal-error', 'timeout'); indirect.tolerances added (miss_tol and goal_tol moved there "
       "from indirect.options); direct.tolerances named as ocp.direct.DirectTolerances' fields "
       "(were upper-case module constants, defaults only); comparison.pairs and flags without "
       "'origin' (always 'direct'). Benches: schema_version (was format_version) and provenance "
       "(were machine and versions). Baselines: provenance added, read as before. report.json and "
       "laws-<case>.json: this version (were 1)",
    4: "the direct engine's method named transcription (was collocation): result.json's "
       "direct.options.transcription, every direct solution's transcription and "
       "comparison.flags.under_resolved.transcription; direct.options.degree None for trapezoidal and "
       "hermite-simpson, which have none (was 3, unused). Sweeps: the method axis transcription. Readers "
       "of version 3 rename the key (tfcheck report --from); baselines read as before. bench-run.json, "
       "bench-sweep.json and bench-figures.json: schema_version and provenance (were format_version 1, "
       "date_utc, machine, versions); report.json and laws-<case>.json: provenance added",
    5: "result.json: the run's own success, status and message by the engines' convention (status 0 "
       "complete, -11 stopped at the time limit; was the text 'complete' or 'timeout'); the indirect "
       "engine's integrators named integrator and scan_integrator (were scheme and scan_scheme): "
       "indirect.integrator, indirect.options, indirect.brackets[].integrator and each extremal's "
       "checks.bisection.integrator. study.json: the indirect rows' and the truth's integrator. Sweeps: "
       "the method axis integrator. Readers of versions 2-4 convert them (tfcheck report --from, "
       "tfcheck judge --from)",
}
FORMAT_VERSION = max(FORMAT_HISTORY)
BASELINE_OLDEST = 1  # the oldest format whose baselines read the same as this one's


def _cpu_model():
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


DEPENDENCIES = ("casadi", "numpy", "scipy", "matplotlib")  # the versions every file records


def installed_version(name):
    """The version of the installed distribution ``name``, without importing it: ``__version__`` of
    the module when it is already imported, else the version in the name of its
    ``<name>-<version>.dist-info`` folder on ``sys.path`` (what ``importlib.metadata`` finds there
    first), else ``importlib.metadata.version``. A run of the indirect engine imports neither SciPy
    nor matplotlib, and ``importlib.metadata`` alone took 15 ms of it (with its email and zip
    parsers) and ``import scipy`` 7 ms."""
    mod = sys.modules.get(name)
    if getattr(mod, "__version__", None):
        return mod.__version__
    prefix = name.replace("-", "_").lower() + "-"
    for entry in sys.path:
        try:
            names = os.listdir(entry or ".")
        except OSError:
            continue
        for folder in names:
            if folder.lower().startswith(prefix) and folder.endswith(".dist-info"):
                return folder[len(prefix):-len(".dist-info")]
    from importlib.metadata import version
    return version(name)


def stamp(data):
    """``data`` (a dict) with the format version and the provenance added: what every JSON file
    tfcheck writes carries."""
    return {**data, "schema_version": FORMAT_VERSION, "provenance": provenance()}


def provenance():
    """Tool and dependency versions, machine (platform, CPU model, core count, load average) and
    the date (UTC, ISO 8601), as a JSON-ready dict."""
    from . import __version__
    return {
        "tool": "tfcheck", "tool_version": __version__,
        "python": sys.version.split()[0],
        "versions": {name: installed_version(name) for name in DEPENDENCIES},
        "machine": {"platform": platform.platform(), "processor": platform.machine(),
                    "cpu": _cpu_model(), "cpus": os.cpu_count(),
                    "loadavg": list(os.getloadavg()) if hasattr(os, "getloadavg") else None},
        "date": datetime.datetime.now(datetime.timezone.utc).replace(microsecond=0).isoformat(),
    }
