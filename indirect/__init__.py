"""tfcheck's indirect engine: the paper's adjoint-control shooting on chi(0).

``from indirect import solve_indirect`` (:func:`indirect.engine.solve_indirect`) is loaded on
first use, so that ``import indirect`` stays light."""
__all__ = ["solve_indirect"]


def __getattr__(name):
    if name == "solve_indirect":
        from .engine import solve_indirect
        return solve_indirect
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
