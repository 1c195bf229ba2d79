"""tfcheck's problem model (case files, terrain, the paper's equations) and its direct engine
(:mod:`ocp.direct`).

``from ocp import load_case`` is loaded on first use, so that ``import ocp`` (and the command
line's first imports) stay light."""
__version__ = "0.1.0"
__all__ = ["load_case"]


def __getattr__(name):
    if name == "load_case":
        from .case import load_case
        return load_case
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
