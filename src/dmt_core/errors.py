"""The exceptions dmt raises for problems a user can fix.

Every error here carries a message meant to be shown as one line: what went wrong, where, and what
to do. The CLI prints it without a traceback; library users catch :class:`DmtError`.
"""

from __future__ import annotations

from collections.abc import Sequence


class DmtError(Exception):
    """Base class of every error dmt raises on purpose."""


class ShapeError(DmtError, ValueError):
    """An array or tensor does not have the shape (or dtype) an API expects.

    Args:
        what: the name of the argument or field, e.g. ``"Tracks.positions"``.
        expected: the expected shape as symbols or sizes, e.g. ``("T", "N", 2)``.
        actual: the shape that was given.
        detail: an optional extra sentence.
    """

    def __init__(
        self,
        what: str,
        expected: Sequence[object],
        actual: Sequence[int],
        detail: str = "",
    ) -> None:
        self.what = what
        self.expected = tuple(expected)
        self.actual = tuple(actual)
        exp = "(" + ", ".join(str(e) for e in self.expected) + ")"
        act = "(" + ", ".join(str(a) for a in self.actual) + ")"
        message = f"{what}: expected shape {exp}, got {act}"
        if detail:
            message += f": {detail}"
        super().__init__(message)


class FormatError(DmtError, ValueError):
    """A file exists but its contents are not what its format promises."""


class InputError(DmtError, ValueError):
    """An input file or directory is missing, unreadable or unsuitable."""


class PluginError(DmtError):
    """A plugin could not be found, loaded or configured."""


class UnknownPluginError(PluginError, LookupError):
    """No plugin of the requested type has the requested name."""

    def __init__(self, plugin_type: str, name: str, available: Sequence[str]) -> None:
        self.plugin_type = plugin_type
        self.name = name
        self.available = tuple(available)
        names = ", ".join(self.available) if self.available else "none installed"
        super().__init__(f"unknown {plugin_type} {name!r}; available: {names} (see `dmt plugins`)")


class PluginConflictError(PluginError):
    """Two distributions register a plugin of the same type under the same name."""


class OptionError(PluginError, ValueError):
    """A plugin option key is unknown or its value cannot be used.

    Attributes:
        key: the option concerned, where one is (so a command can name its own flag).
        source: the layer of settings it came from, where known (``"command line"``,
            ``"config 'run.toml'"``: :class:`dmt_core.pipeline.settings.selection.Layer`).
        table: the table of that layer (``"run"``, ``"tracker"``), where known.
    """

    def __init__(
        self,
        message: str,
        key: str | None = None,
        source: str | None = None,
        table: str | None = None,
    ) -> None:
        super().__init__(message)
        self.key, self.source, self.table = key, source, table

    def located(self) -> str:
        """The message, after its layer and table where they are known (``config 'run.toml'
        [run]: ...``)."""
        where = " ".join(filter(None, [self.source, f"[{self.table}]" if self.table else ""]))
        return f"{where}: {self}" if self.source else str(self)


class OutputExistsError(DmtError, FileExistsError):
    """An output path exists and overwriting was not requested."""

    def __init__(self, path: object) -> None:
        super().__init__(f"output {str(path)!r} already exists; pass --force to overwrite it")


def os_error_message(error: OSError) -> str:
    """An operating system error in one line: what failed and on which file."""
    where = f" {error.filename!r}" if error.filename else ""
    return f"{error.strerror or error}{':' if where else ''}{where}"
