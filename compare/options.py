"""The options of a run (:func:`compare.run.run_case`), as three named, frozen objects, one
concept each, every field checked when the object is made (CaseError naming the field), so that
a run holding them has nothing left to refuse once an engine starts:

- :class:`EngineOptions`: which engines run, each one's options (``indirect``: those of
  :func:`indirect.solve_indirect`, ``heading_rate`` among them; ``direct``: those of
  :func:`ocp.direct.solve_direct`) and the time limit they run within;
- :class:`ReportOptions`: the report and figures written beside ``result.json``: their formats,
  their resolution and the figure worker that draws them;
- :class:`RefereeOptions`: the global referee: its grid, whether its geodesic seeds the indirect
  scan and starts the direct engine.

A plain dict becomes one by ``from_dict`` (its keys are the fields), the one path from the
command line's arguments (which relabels each field by its flag), from a sweep job and from a
caller's dict; :meth:`EngineOptions.of` and the others take an object or a dict alike."""
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from types import MappingProxyType

from ocp.errors import CaseError
from ocp.options import check_options

from .engines import ENGINES, check_engines


class _Options:
    """What the three share: ``FIELD``, the name of :func:`~compare.run.run_case`'s argument that
    holds one, which prefixes the fields in errors (``engine_options.direct: ...``)."""
    FIELD = ""

    @classmethod
    def from_dict(cls, values, labels=None):
        """``cls(**values)``, the keys checked against its fields (CaseError naming an unknown
        one); a CaseError's field renamed by ``labels`` ({field: label}: the command line's flags)."""
        if not isinstance(values, Mapping):
            raise TypeError(f"{cls.__name__}.from_dict takes a dict, got {type(values).__name__}")
        try:
            check_options(values, [f.name for f in fields(cls)], what="option", error=CaseError,
                          field_prefix=f"{cls.FIELD}.")
            return cls(**values)
        except CaseError as err:
            if labels and err.field in labels:
                raise CaseError(labels[err.field], err.message) from None
            raise

    @classmethod
    def of(cls, value):
        """``value`` if it is one, else :meth:`from_dict` of it (a dict)."""
        if isinstance(value, cls):
            return value
        if isinstance(value, Mapping):
            return cls.from_dict(value)
        raise TypeError(f"{cls.FIELD} takes a {cls.__name__} or a dict of its fields, got {type(value).__name__}")


def _engine_check(name, options, where):
    """``options`` of engine ``name`` checked by the engine's own table, without solving
    (ValueError there: CaseError naming ``where``)."""
    if name == "indirect":  # solve_indirect's options, and the penalty continuation's on a bounded case
        from indirect.continuation import checked_options
    else:
        from ocp.direct.driver import checked_options
    try:
        checked_options(dict(options))
    except ValueError as exc:
        raise CaseError(where, str(exc)) from None


@dataclass(frozen=True)
class EngineOptions(_Options):
    """``engines``: the engines that run (names of :data:`compare.engines.ENGINES`; both by
    default, judged when both run). ``indirect``, ``direct``: their options, checked against the
    engines' own tables (:data:`indirect.engine.OPTIONS`; :func:`ocp.direct.driver.checked_options`)
    for the engines that run, read-only mappings. ``time_limit``: seconds the engines may take
    together (None: no limit), run in a child process stopped at it (:mod:`compare.timed`)."""
    FIELD = "engine_options"

    engines: tuple = ENGINES
    indirect: Mapping = field(default_factory=dict)
    direct: Mapping = field(default_factory=dict)
    time_limit: float | None = None

    def __post_init__(self):
        put = object.__setattr__
        put(self, "engines", check_engines(self.engines, f"{self.FIELD}.engines"))
        for name in ENGINES:
            opts = getattr(self, name)
            if not isinstance(opts, Mapping):
                raise CaseError(f"{self.FIELD}.{name}", f"must be a dict of solve_{name}'s options, "
                                                        f"got {type(opts).__name__}")
            if name == "indirect":  # an old option name as its new one, said once here
                from indirect.options import renamed
                try:
                    opts = renamed(opts, f"{self.FIELD}.indirect")
                except ValueError as exc:
                    raise CaseError(f"{self.FIELD}.indirect", str(exc)) from None
            if name in self.engines and opts:  # no options: the engine's defaults
                _engine_check(name, opts, f"{self.FIELD}.{name}")
            put(self, name, MappingProxyType(dict(opts)))
        if self.time_limit is not None:
            from .timed import check_time_limit
            put(self, "time_limit", check_time_limit(self.time_limit, f"{self.FIELD}.time_limit"))

    @property
    def heading_rate(self):
        """The indirect engine's heading-rate law ("exact" unless ``indirect`` names one)."""
        from indirect.engine import OPTIONS
        return self.indirect.get("heading_rate", OPTIONS["heading_rate"])

    @property
    def both(self):
        """Whether both engines run (and so are judged)."""
        return set(ENGINES) <= set(self.engines)


@dataclass(frozen=True)
class ReportOptions(_Options):
    """``formats``: the figures' file formats (of :data:`compare.figures.options.FORMATS`, PNG first);
    ``dpi``: PNG resolution (None: :data:`compare.figures.options.DPI`); ``worker``: a
    :class:`compare.figures.worker.FigureWorker` drawing the figures in its child process (None:
    drawn in this one, the same files)."""
    FIELD = "report_options"

    formats: tuple = ("png",)
    dpi: int | None = None
    worker: object = None

    def __post_init__(self):
        from compare.figures.options import check_dpi, check_formats
        object.__setattr__(self, "formats", check_formats(self.formats, f"{self.FIELD}.formats"))
        check_dpi(self.dpi, f"{self.FIELD}.dpi")


@dataclass(frozen=True)
class RefereeOptions(_Options):
    """``grid``: points on the longer axis of the referee's fine grid (at least
    :data:`compare.referee.options.MIN_GRID`; whether memory holds it is checked against the case
    when the referee starts); ``seed``: the geodesic's heading joins the indirect engine's scan (off:
    the method that judges the global candidate has not helped find it); ``start_direct``: the
    geodesic is one more start of the direct engine."""
    FIELD = "referee_options"

    grid: int | None = None  # None: compare.referee.options.DEFAULT_GRID
    seed: bool = False
    start_direct: bool = True

    def __post_init__(self):
        from compare.referee.options import DEFAULT_GRID, check_points
        object.__setattr__(self, "grid", check_points(DEFAULT_GRID if self.grid is None else self.grid,
                                                      f"{self.FIELD}.grid"))
        for name in ("seed", "start_direct"):
            if not isinstance(getattr(self, name), bool):
                raise CaseError(f"{self.FIELD}.{name}", f"must be true or false, got {getattr(self, name)!r}")
