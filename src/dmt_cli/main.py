"""The ``dmt`` command group and its error handling."""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import threading
from collections.abc import Iterator
from typing import Any

import click

from dmt_cli.builtins import BUILTIN_COMMANDS, builtin_command, shadowing_problem
from dmt_core import __version__
from dmt_core.errors import DmtError, OptionError, UnknownPluginError, os_error_message


class DmtGroup(click.Group):
    """Turns dmt's own errors into one-line messages (``--debug`` shows the traceback), and
    adds the commands plugins register (``dmt_register_commands``) beside the builtins.

    User mistakes about plugins or options exit with 2 (usage), runtime failures with 1.
    """

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted({*self.commands, *_plugin_commands()})

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        """A builtin, or a stand-in for a plugin's command that knows only its summary (so
        that ``dmt --help`` imports no plugin module)."""
        if cmd_name in self.commands:
            return self.commands[cmd_name]
        summary = _plugin_commands().get(cmd_name)
        if summary is None:
            return None
        return click.Command(cmd_name, short_help=summary, help=summary)

    def resolve_command(
        self, ctx: click.Context, args: list[str]
    ) -> tuple[str | None, click.Command | None, list[str]]:
        name, command, rest = super().resolve_command(ctx, args)
        if name is not None and name not in self.commands:
            command = _load_plugin_command(name)
        return name, command, rest

    def invoke(self, ctx: click.Context) -> Any:
        try:
            with _sigterm_as_interrupt(), notes_on_stderr():
                return super().invoke(ctx)
        except KeyboardInterrupt:
            if _debug(ctx):
                raise
            raise InterruptedByUser() from None
        except (UnknownPluginError, OptionError) as error:
            if _debug(ctx):
                raise
            message = error.located() if isinstance(error, OptionError) else str(error)
            raise click.UsageError(message) from None
        except DmtError as error:
            if _debug(ctx):
                raise
            raise click.ClickException(str(error)) from None
        except OSError as error:
            if _debug(ctx):
                raise
            raise click.ClickException(os_error_message(error)) from None


class InterruptedByUser(click.ClickException):
    """Ctrl-C or SIGTERM outside the optimisation (which checkpoints and says how to resume)."""

    exit_code = 130

    def __init__(
        self,
        message: str = "interrupted; nothing was written (outputs appear only when complete): "
        "run the command again",
    ) -> None:
        super().__init__(message)


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM is handled like Ctrl-C while a command runs: a run checkpoints, others stop
    without leaving partial files."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


class _NoteLine(logging.Handler):
    """A note (dmt_core.notes) as one line on stderr: ``note: ...`` or ``warning: ...``."""

    def emit(self, record: logging.LogRecord) -> None:
        label = "note" if record.levelno < logging.WARNING else "warning"
        click.echo(f"{label}: {record.getMessage()}", err=True)


@contextlib.contextmanager
def notes_on_stderr() -> Iterator[None]:
    """While the block runs, each note is one line on stderr, once: a command run inside
    another (a program calling the CLI in-process) adds no second handler, and the previous
    state (level, propagation to a root handler) comes back after it."""
    logger = logging.getLogger("dmt")
    if any(isinstance(h, _NoteLine) for h in logger.handlers):
        yield
        return
    handler = _NoteLine(logging.INFO)
    previous = logger.level, logger.propagate
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    logger.propagate = False  # said once, not again by a root handler
    try:
        yield
    finally:
        logger.removeHandler(handler)
        logger.setLevel(previous[0])
        logger.propagate = previous[1]


def _debug(ctx: click.Context) -> bool:
    return bool((ctx.obj or {}).get("debug")) or os.environ.get("DMT_DEBUG", "") not in ("", "0")


@click.group(cls=DmtGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, "--version", prog_name="dmt")
@click.option("--debug", is_flag=True, help="Show full tracebacks for errors.")
@click.pass_context
def cli(ctx: click.Context, debug: bool) -> None:
    """Turn an object video or a 3D animation into a vector sketch animation."""
    ctx.ensure_object(dict)
    ctx.obj["debug"] = debug


def _plugin_commands() -> dict[str, str]:
    """Name -> summary of the commands plugins registered (not shadowing a builtin)."""
    from dmt_core.plugin.registry import COMMAND, default_registry

    records = default_registry().records(COMMAND)
    return {r.name: r.summary for r in records if shadowing_problem(r.name) is None}


def _load_plugin_command(name: str) -> click.Command:
    """The plugin's real command, imported now; one line if it is broken."""
    from dmt_core.errors import PluginError
    from dmt_core.plugin.registry import default_registry

    try:
        return default_registry().command(name)
    except PluginError as error:
        raise click.ClickException(f"command {name!r}: {error}") from None


def _register_commands() -> None:
    for name in BUILTIN_COMMANDS:
        cli.add_command(builtin_command(name), name)


_register_commands()


#: FFmpeg's own log level inside OpenCV (read when cv2 loads its FFmpeg backend): quiet, so a
#: damaged video gets dmt's one line, not FFmpeg's as well (``--debug`` keeps them).
FFMPEG_QUIET = {"OPENCV_FFMPEG_LOGLEVEL": "-8"}


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point."""
    words = sys.argv[1:] if argv is None else argv
    if "--debug" not in words and os.environ.get("DMT_DEBUG", "") in ("", "0"):
        for key, value in FFMPEG_QUIET.items():
            os.environ.setdefault(key, value)
    cli.main(args=argv, prog_name="dmt")


if __name__ == "__main__":  # pragma: no cover
    main(sys.argv[1:])
