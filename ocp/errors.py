"""Domain errors. The library raises these; only the CLI turns them into a message and exit code 2."""


class CaseError(ValueError):
    """Bad input in a case file or option: ``field`` names where, ``message`` says what is wrong.

    ``str(err)`` is the one-line message the CLI prints, e.g.
    ``two-hills.toml: vehicle.vmin: must satisfy 0 < vmin <= vmax (got vmin=2.0, vmax=1.0)``.
    """

    def __init__(self, field, message, source=None):
        self.field = field
        self.message = message
        self.source = source
        super().__init__(self._text())

    def _text(self):
        prefix = f"{self.source}: " if self.source else ""
        return f"{prefix}{self.field}: {self.message}"

    def with_source(self, source):
        return CaseError(self.field, self.message, source)
