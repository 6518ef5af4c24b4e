"""Progress reporting owned by the core: plugins report, front ends render.

Long work (tracking, masking, optimising, exporting) receives an optional
:data:`ProgressCallback` and reports through a :class:`ProgressStage`::

    with ProgressStage(progress, "tracking", total=len(video)) as stage:
        for frame in video:
            ...
            stage.advance(points=n_visible)

The CLI turns updates into one rich progress bar per stage; library users pass any callable,
or nothing.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import TracebackType
from typing import Any


@dataclass(frozen=True)
class ProgressUpdate:
    """One report of progress.

    Attributes:
        stage: what is being done, e.g. ``"tracking"``; updates of one stage share it.
        completed: units done so far.
        total: units in all, or ``None`` when unknown.
        info: short live figures to show beside the bar (``{"loss": 0.31}``).
        done: True on the stage's last update.
        snapshot: where the stage can show its result as it stands, a function returning it
            (``dmt run``'s optimisation: the sketch animation now), to call only when wanted
            (a front end drawing the sketch as it forms every second or two); else None.
    """

    stage: str
    completed: float
    total: float | None = None
    info: Mapping[str, float | int | str] = field(default_factory=dict)
    done: bool = False
    snapshot: Callable[[], Any] | None = None


ProgressCallback = Callable[[ProgressUpdate], None]


def within(callback: ProgressCallback | None, stage: str) -> ProgressCallback | None:
    """``callback`` for work done inside ``stage``: its stages are reported as ``"stage:
    inner"`` (a masker that tracks reports ``masking: tracking``, not the run's ``tracking``)."""
    if callback is None:
        return None

    def inner(update: ProgressUpdate) -> None:
        callback(dataclasses.replace(update, stage=f"{stage}: {update.stage}"))

    return inner


class ProgressStage:
    """Counts the units of one stage and reports each step to a callback (which may be None)."""

    def __init__(
        self,
        callback: ProgressCallback | None,
        stage: str,
        total: float | None = None,
        snapshot: Callable[[], Any] | None = None,
    ) -> None:
        self.callback = callback
        self.stage = stage
        self.total = total
        self.snapshot = snapshot
        self.completed = 0.0

    def advance(self, amount: float = 1, **info: float | int | str) -> None:
        """Add ``amount`` completed units and report them with ``info``."""
        self.completed += amount
        self._send(info, done=False)

    def finish(self, **info: float | int | str) -> None:
        """Report the stage as done."""
        self._send(info, done=True)

    def _send(self, info: Mapping[str, float | int | str], done: bool) -> None:
        if self.callback is not None:
            update = ProgressUpdate(
                self.stage, self.completed, self.total, dict(info), done, self.snapshot
            )
            self.callback(update)

    def __enter__(self) -> ProgressStage:
        self._send({}, done=False)
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        if kind is None:
            self.finish()
