"""Rendering the core's progress updates as rich progress bars on stderr."""

from __future__ import annotations

from collections.abc import Callable
from contextvars import ContextVar
from types import TracebackType
from typing import Any

from dmt_core.progress import ProgressCallback, ProgressUpdate

#: Where a quiet command's progress goes instead of nowhere: set by a program running dmt
#: commands in-process (``dmt batch``'s workers report each clip's iterations through it).
forwarded_progress: ContextVar[ProgressCallback | None] = ContextVar(
    "forwarded_progress", default=None
)


def quiet_option() -> Callable[[Any], Any]:
    """``-q/--quiet``: the option every command with a progress display takes."""
    import click

    return click.option("-q", "--quiet", is_flag=True, help="No progress display.")


class RichProgress:
    """A context manager yielding a progress callback (``None`` when quiet).

    One bar per stage, in the order stages first report; live figures from ``info`` are shown
    after the bar (``loss 0.312``).
    """

    def __init__(self, quiet: bool = False) -> None:
        self.quiet = quiet
        self._progress: Any = None
        self._tasks: dict[str, Any] = {}

    def __enter__(self) -> ProgressCallback | None:
        if self.quiet:
            return forwarded_progress.get()
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self._progress = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            TimeRemainingColumn(),
            TextColumn("{task.fields[info]}"),
            console=Console(stderr=True),
        )
        self._progress.start()
        return self._update

    def _update(self, update: ProgressUpdate) -> None:
        task = self._tasks.get(update.stage)
        info = "  ".join(f"{k} {_fmt(v)}" for k, v in update.info.items())
        if task is None:
            task = self._progress.add_task(update.stage, total=update.total, info=info)
            self._tasks[update.stage] = task
        total = update.completed if update.done and update.total is None else update.total
        self._progress.update(task, completed=update.completed, total=total, info=info)

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        if self._progress is not None:
            self._progress.stop()


def _fmt(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)
