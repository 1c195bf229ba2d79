"""Where a result came from: tool and dependency versions, machine, date."""
import datetime
import os
import platform
import sys


def provenance():
    from importlib.metadata import version
    import casadi
    import numpy
    import scipy
    from ocp import __version__
    return {
        "tool": "tfcheck", "tool_version": __version__,
        "python": sys.version.split()[0],
        "versions": {"casadi": casadi.__version__, "numpy": numpy.__version__,
                     "scipy": scipy.__version__,
                     "matplotlib": version("matplotlib")},  # its import (0.1-0.4 s) only when drawing
        "machine": {"platform": platform.platform(), "processor": platform.machine(),
                    "cpus": os.cpu_count()},
        "date": datetime.datetime.now(datetime.timezone.utc).replace(microsecond=0).isoformat(),
    }
