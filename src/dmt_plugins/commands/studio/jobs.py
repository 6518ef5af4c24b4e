"""The studio's runs: queued, one at a time, each a plain ``dmt run`` through the library.

A run is the library's :func:`~dmt_core.pipeline.runner.run_selection` on the clip and its
masks, with the options the page gave (a ``[run]`` table) resolved by the same
:func:`~dmt_core.pipeline.settings.selection.resolve` the command line uses before it is queued (an
unknown option is refused at once). One worker thread takes the runs in order, so a clip never
has two at once and the two cores are not shared. While a run optimises, its progress keeps the
loss curve and the latest snapshot of the sketch
(:attr:`dmt_core.progress.ProgressUpdate.snapshot`);
stopping it raises the interrupt the optimisation already turns into a checkpoint, so it can be
resumed. A failed run keeps its one-line error; the server goes on.
"""

from __future__ import annotations

import itertools
import queue
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dmt_core.errors import DmtError, InputError
from dmt_core.pipeline.output.run_folder import ANIMATION_NAME, CHECKPOINT_NAME
from dmt_core.pipeline.settings.selection import MaskInput, RunSelection, resolve, run_layers
from dmt_core.progress import ProgressUpdate
from dmt_plugins.commands.studio.workspace import Clip, NotFound

#: The ``[run]`` settings the page sets (what a reopened run shows of its options).
PAGE_OPTIONS = (
    "quality",
    "strokes",
    "iterations",
    "learning_rate",
    "size",
    "crop",
    "loop",
    "fps",
)


@dataclass
class Run:
    """One run and what the page shows of it; ``state`` is queued, running, stopped, done or
    failed."""

    id: str
    clip: Clip
    options: dict[str, Any]
    folder: Path
    state: str = "queued"
    stage: str = ""
    iteration: int = 0
    iterations: int = 0
    losses: list[float] = field(default_factory=list)
    error: str = ""
    snapshot: Callable[[], Any] | None = None
    stop_asked: threading.Event = field(default_factory=threading.Event)

    def describe(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "clip": self.clip.id,
            "clip_name": self.clip.name,
            "options": self.options,
            "state": self.state,
            "stage": self.stage,
            "iteration": self.iteration,
            "iterations": self.iterations,
            "losses": self.losses,
            "error": self.error,
            "outputs": sorted(p.name for p in self.folder.glob("sketch*"))
            if self.folder.is_dir()
            else [],
        }


#: How errors name the page's options (a :class:`Layer`'s source).
PAGE = "the page's options"


def run_selection_of(
    options: dict[str, Any], resume: bool = False, masks: Path | None = None
) -> RunSelection:
    """The run's settings and plugins from the page's options (a ``[run]`` table, as a config
    file's), resolved as the command line's are: checked now. ``masks``: the clip's masks
    folder, where it has one.

    Raises:
        OptionError: an unknown option or a value its field cannot take.
    """
    tables = {"run": dict(options), "output": {"resume": resume}}
    return resolve(run_layers(tables, given_source=PAGE), MaskInput(folder=masks))


def resumed_options(run: Run, changes: dict[str, Any]) -> dict[str, Any]:
    """``run``'s options with ``changes``, checked: only settings a resumed run may change.

    Raises:
        DmtError: a change to another setting (it would make another run), or a bad value.
    """
    from dmt_core.pipeline.optimise.checkpoint import unresumable
    from dmt_core.pipeline.settings.run_config import RESUMABLE

    if not isinstance(changes, dict):
        raise InputError("options must be an object of dmt run settings")
    options = {**run.options, **changes}
    before, after = run_selection_of(run.options).config, run_selection_of(options).config
    changed = unresumable({"config": before.as_dict()}, {"config": after.as_dict()})
    fixed = sorted({change.path.split(".")[1] for change in changed})  # config.NAME[.KEY]
    if fixed:
        raise InputError(
            f"{', '.join(fixed)} shape{'s' if len(fixed) == 1 else ''} the sketch, so "
            f"{run.id} cannot resume with another; start a new run (a resumed run may change "
            f"{', '.join(sorted(RESUMABLE))})"
        )
    return options


class Runs:
    """The queue of runs and the thread that works through it."""

    def __init__(
        self, work: Path, reopen: Callable[[str], Clip] | None = None, close_wait: float = 3.0
    ) -> None:
        self.work, self.close_wait = work, close_wait
        self.runs: dict[str, Run] = {}
        self._queue: queue.Queue[Run] = queue.Queue()
        if reopen is not None:
            self._reopen_finished(reopen)
        last = max((int(key.split("-")[1]) for key in self.runs), default=0)
        self._numbers = itertools.count(last + 1)
        self._worker = threading.Thread(target=self._work, name="dmt-studio-runs", daemon=True)
        self._worker.start()

    def _reopen_finished(self, reopen: Callable[[str], Clip]) -> None:
        """The runs an earlier session finished in the work folder, with their options (the
        ones the page sets, from run.json) and outputs; runs of clips no longer served are
        left out."""
        import json

        from dmt_core.data.animation import SketchAnimation

        for record_path in sorted((self.work / "runs").glob("run-*/run.json")):
            folder = record_path.parent
            try:
                record = json.loads(record_path.read_text())
                source = SketchAnimation.load(folder / ANIMATION_NAME).metadata["source"]
                clip = reopen(source)
            except (DmtError, OSError, KeyError, ValueError):
                continue
            config = record["config"]
            options = {key: config[key] for key in PAGE_OPTIONS if key in config}
            losses = [round(float(h["total"]), 5) for h in record.get("losses", [])]
            iterations = int(config.get("iterations", len(losses)))
            self.runs[folder.name] = Run(
                folder.name,
                clip,
                options,
                folder,
                state="done",
                iteration=len(losses),
                iterations=iterations,
                losses=losses,
            )

    def submit(self, clip: Clip, options: dict[str, Any]) -> Run:
        """Queue a run of ``clip`` with ``options`` (checked first: :func:`run_selection_of`)."""
        if not clip.has_masks:
            raise DmtError("pick the object first: the clip has no masks yet")
        run_selection_of(options)
        key = f"run-{next(self._numbers):03d}"
        run = Run(key, clip, dict(options), self.work / "runs" / key)
        self.runs[key] = run
        self._queue.put(run)
        return run

    def resume(self, run: Run, changes: dict[str, Any] | None = None) -> Run:
        """Queue a stopped run again, or a finished one for more iterations; it continues from
        its checkpoint with ``changes`` to the settings a resumed run may change
        (:data:`~dmt_core.pipeline.settings.run_config.RESUMABLE`).

        Raises:
            DmtError: the run is neither stopped nor done, a finished run is not asked for more
                iterations, or a change is to a setting that shapes the sketch (start a new
                run for that).
        """
        options = resumed_options(run, changes or {})
        if run.state not in ("stopped", "done"):
            raise DmtError(f"{run.id} is {run.state}; only a stopped or finished run resumes")
        if run.state == "done" and int(options.get("iterations", 0)) <= run.iteration:
            raise DmtError(
                f"{run.id} has done its {run.iteration} iterations; ask for more to go on"
            )
        run.options = options
        run.state, run.error = "queued", ""
        run.stop_asked.clear()
        self._queue.put(run)
        return run

    def close(self) -> None:
        """Stop every queued and running run (a running one checkpoints at its next step, as
        the page's stop does) and wait up to ``close_wait`` seconds (3 by default: a step
        takes a fraction of one) for the running one to: called when the server shuts down
        (Ctrl-C, SIGTERM)."""
        import time

        for run in list(self.runs.values()):
            if run.state in ("queued", "running"):
                run.stop_asked.set()
        deadline = time.monotonic() + self.close_wait
        while time.monotonic() < deadline and any(
            run.state == "running" for run in list(self.runs.values())
        ):
            time.sleep(0.05)

    def get(self, key: str) -> Run:
        try:
            return self.runs[key]
        except KeyError:
            raise NotFound(f"no run {key!r}") from None

    def _work(self) -> None:
        while True:
            run = self._queue.get()
            if run.stop_asked.is_set():
                run.state = "stopped"
                continue
            self._execute(run)

    def _execute(self, run: Run) -> None:
        from dmt_core.pipeline.optimise.loop import Interrupted
        from dmt_core.pipeline.runner import run_selection

        # A stopped run queued again continues from its checkpoint (a run stopped before it
        # optimised has none and starts again).
        resume = (run.folder / CHECKPOINT_NAME).exists()
        run.state = "running"
        try:
            selection = run_selection_of(run.options, resume, run.clip.masks_folder)
            run_selection(
                run.clip.path,
                run.folder,
                selection,
                progress=lambda update: self._progress(run, update),
            )
        except (Interrupted, KeyboardInterrupt):  # stopped: in the optimisation, or before it
            run.state = "stopped"
        except DmtError as error:
            run.state, run.error = "failed", str(error)
        except Exception as error:  # a bug must not stop the server: the page shows it
            run.state, run.error = "failed", f"{type(error).__name__}: {error}"
        else:
            run.state = "done"
        run.snapshot = None

    def _progress(self, run: Run, update: ProgressUpdate) -> None:
        if update.stage == "optimising":  # the snapshot first: the page asks once it sees this
            run.snapshot = update.snapshot
            run.iteration, run.iterations = int(update.completed), int(update.total or 0)
            if "loss" in update.info:
                run.losses.append(float(update.info["loss"]))
        run.stage = update.stage
        if run.stop_asked.is_set():
            raise KeyboardInterrupt  # the optimisation checkpoints and raises Interrupted
