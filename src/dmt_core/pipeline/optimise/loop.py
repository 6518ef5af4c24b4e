"""The optimisation loop (paper 4.5): Adam on trajectory coefficients.

:class:`Optimisation` is the loop as an object: ``step`` tries one iteration, ``accept`` or
``rollback`` settle it, ``state`` is everything a checkpoint needs, and ``run`` drives them with
progress, checkpoints and interruption. What it minimises is the
:class:`~dmt_core.pipeline.optimise.objective.Objective`; when it respawns, refines, settles and
ends is the :class:`~dmt_core.pipeline.optimise.schedule.Schedule`; what it goes back to is in
:mod:`~dmt_core.pipeline.optimise.rollback`.
"""

from __future__ import annotations

import copy
import logging
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from dmt_core.errors import DmtError
from dmt_core.pipeline.optimise.adam import Adam
from dmt_core.pipeline.optimise.augment import random_homographies
from dmt_core.pipeline.optimise.checkpoint import (
    LoopState,
    load_checkpoint,
    restore,
    save_checkpoint,
)
from dmt_core.pipeline.optimise.objective import Objective, Problem
from dmt_core.pipeline.optimise.rollback import Snapshot, StepBoundary
from dmt_core.pipeline.optimise.schedule import Outcome, Schedule
from dmt_core.pipeline.optimise.settling import rate_factor
from dmt_core.pipeline.settings.run_config import CHECKPOINT_EVERY, RunConfig
from dmt_core.progress import ProgressCallback, ProgressStage

__all__ = ["Interrupted", "Optimisation", "OptimisationResult", "Outcome", "Problem"]

#: Non-finite steps in a row after which the optimisation stops (each halves the step size).
MAX_FAILED_STEPS = 5
LOGGER = logging.getLogger("dmt.optimise")


class Interrupted(DmtError):
    """The run was stopped; its state is in the checkpoint."""

    def __init__(self, iteration: int, checkpoint: Path) -> None:
        self.iteration = iteration
        super().__init__(
            f"interrupted after iteration {iteration}; state saved in {str(checkpoint)!r}: "
            "run the same command with --resume to continue"
        )


@dataclass(frozen=True)
class OptimisationResult:
    """coefficients: (S, P, n + 1, 2) optimised; history: one record per accepted iteration
    (each loss, ``total``, ``cached_frames``, ``seconds`` and the time split, the settle
    check's ``check_s`` included); outcome: see :class:`Outcome`."""

    coefficients: np.ndarray
    history: list[dict[str, float]]
    outcome: Outcome


class Optimisation:
    """Adam on a :class:`Problem` for at most ``config.iterations`` steps, fewer once the
    sketch settles (the :class:`~dmt_core.pipeline.optimise.schedule.Schedule`): then any
    strokes that are dots start again as spares first, and once it settles with none the loop
    stops, after the step size has fallen where ``config.rate_decay`` says so.

    A step whose loss or gradient is not finite is undone (:meth:`rollback`): the last good
    coefficients and Adam state come back, the learning rate halves, and the step is tried again
    on new frames; after ``MAX_FAILED_STEPS`` such steps in a row the loop stops and keeps the
    last good state.

    With ``checkpoint``, the state is saved there every ``checkpoint_every`` iterations and when
    the run is interrupted (Ctrl-C, or SIGTERM turned into KeyboardInterrupt by the CLI), which
    then raises :class:`Interrupted`. ``identity`` is what a checkpoint must match to be resumed
    (default: the configuration); :meth:`resume` refuses one made otherwise.
    """

    def __init__(
        self,
        problem: Problem,
        config: RunConfig,
        checkpoint: Path | None = None,
        checkpoint_every: int = CHECKPOINT_EVERY,
        identity: Mapping[str, Any] | None = None,
    ) -> None:
        self.problem, self.config = problem, config
        self.checkpoint, self.checkpoint_every = checkpoint, checkpoint_every
        self.identity = dict(identity) if identity is not None else config.as_dict()
        self.generator = np.random.default_rng(config.seed)
        torch.manual_seed(config.seed)
        self.parameters = torch.tensor(
            problem.coefficients, dtype=torch.float32, device=config.device, requires_grad=True
        )
        self.optimiser = Adam(self.parameters, lr=config.learning_rate)
        self.objective = Objective(problem, config, self.parameters)
        self.iteration = 0
        self.history: list[dict[str, float]] = []
        self.outcome = Outcome()
        self.failures = 0
        self.schedule = Schedule(config, self.objective, self.optimiser, self.outcome)
        self._good = Snapshot.of(self.parameters, self.optimiser)
        self._boundary = self._mark_boundary()

    def step(self) -> dict[str, Any]:
        """One iteration on a random batch of frames: losses, backward, Adam (if finite).
        Returns its record; ``record["finite"]`` says whether to :meth:`accept` it."""
        began = time.perf_counter()
        objective = self.objective
        count = min(self.config.batch_frames, objective.frame_count)
        batch = np.sort(self.generator.choice(objective.frame_count, size=count, replace=False))
        self.optimiser.zero_grad()
        homographies = None
        if objective.views.views:
            # Drawn from the loop's generator so that a resumed run sees the same views.
            seed = int(self.generator.integers(2**62))
            homographies = random_homographies(
                objective.views.views,
                (objective.size, objective.size),
                objective.views,
                torch.Generator().manual_seed(seed),
            )
        record, split = objective.backward(batch, homographies, self.schedule.coarse())
        grad = self.parameters.grad
        record["finite"] = bool(
            np.isfinite(record["total"]) and grad is not None and torch.isfinite(grad).all()
        )
        if record["finite"]:
            factor = rate_factor(self.iteration, self.schedule.fall(), self.config.rate_decay)
            self.optimiser.step(factor)
            record["finite"] = bool(torch.isfinite(self.parameters).all())
        record["seconds"] = time.perf_counter() - began
        record.update(split)
        return record

    def accept(self, record: dict[str, Any]) -> None:
        """Keep a finite step: it joins the history, the schedule does what is due after it,
        and it becomes the last good state."""
        record.pop("finite", None)
        self.failures = 0
        self.history.append(record)
        self.iteration += 1
        record["check_s"] = self.schedule.after_step(self.iteration)
        record["seconds"] += record["check_s"]
        self._good = Snapshot.of(self.parameters, self.optimiser)
        self._boundary = self._mark_boundary()  # last: an interrupt before it undoes this step

    def rollback(self) -> bool:
        """Undo a non-finite step: the last good state with half the learning rate. Returns
        False (and sets ``outcome.stopped``) after ``MAX_FAILED_STEPS`` in a row."""
        self.failures += 1
        self._good.restore(self.parameters, self.optimiser)
        self.optimiser.lr *= 0.5
        rate = self.optimiser.lr
        # With the halved rate, so failures in a row compound.
        self._good = Snapshot.of(self.parameters, self.optimiser)
        self.outcome.events.append(
            {
                "iteration": self.iteration,
                "event": "non-finite loss or gradient",
                "learning_rate": rate,
            }
        )
        self._boundary = self._mark_boundary()
        if self.failures < MAX_FAILED_STEPS:
            return True
        self.outcome.stopped = (
            f"{self.failures} non-finite steps in a row at iteration {self.iteration} "
            f"(learning rate down to {rate:.3g}); kept the last good state"
        )
        return False

    def state(self) -> LoopState:
        """The loop's whole state between two iterations (what a checkpoint holds)."""
        settling = self.schedule.settling
        return LoopState(
            iteration=self.iteration,
            coefficients=self.parameters,
            optimiser=self.optimiser,
            generator=self.generator,
            history=self.history,
            events=self.outcome.events,
            failures=self.failures,
            rate_setting=self.config.learning_rate,
            settle_start=settling.start,
            checks=self.outcome.checks,
            settled=self.outcome.settled,
            settled_at=self.outcome.settled_at,
            settle_threshold=settling.threshold,
        )

    def resume(self) -> None:
        """Continue from the checkpoint (refused if it was made with another identity)."""
        if self.checkpoint is None:
            raise DmtError("resume needs a checkpoint path")
        saved = load_checkpoint(self.checkpoint, self.identity)
        self.iteration, self.history = restore(
            saved, self.parameters, self.optimiser, self.generator
        )
        outcome, settling = self.outcome, self.schedule.settling
        outcome.events.extend(saved.get("events", []))
        self.failures = int(saved.get("failures", 0))
        # In place: the settling shares the list.
        outcome.checks[:] = [(int(i), float(v)) for i, v in saved.get("checks", [])]
        settling.start = int(saved.get("settle_start", 0))
        outcome.settled = saved.get("settled")
        settled_at = saved.get("settled_at")
        if settled_at is None and outcome.settled:  # saved before the step size fell
            settled_at = self.iteration
        outcome.settled_at = None if settled_at is None else int(settled_at)
        made_with = saved.get("settle_threshold")
        if outcome.settled and made_with is not None and settling.threshold < made_with:
            # A lower threshold than it settled under: it has not settled by this one.
            outcome.settled, outcome.settled_at = None, None
            settling.restart()
        self._good = Snapshot.of(self.parameters, self.optimiser)
        self._boundary = self._mark_boundary()

    def current(self) -> np.ndarray:
        """A copy of the coefficients as they are now, (S, P, n + 1, 2)."""
        return self.parameters.detach().cpu().numpy().copy()

    def run(self, progress: ProgressCallback | None = None) -> OptimisationResult:
        """Step until ``config.iterations`` are accepted, the sketch settles or the loop gives
        up; each progress update's ``snapshot`` returns :meth:`current`."""
        with ProgressStage(
            progress, "optimising", total=self.config.iterations, snapshot=self.current
        ) as stage:
            if self.iteration:
                stage.advance(self.iteration)
            try:
                while self.iteration < self.schedule.last_step():
                    record = self.step()
                    if not record["finite"]:
                        if not self.rollback():
                            break
                        continue
                    self.accept(record)
                    stage.advance(loss=round(record["total"], 5))
                    if self.checkpoint is not None and self.iteration % self.checkpoint_every == 0:
                        save_checkpoint(self.checkpoint, self.state(), self.identity)
            except KeyboardInterrupt:
                self._save_interrupted()
        if self.outcome.settled:
            LOGGER.info(self.outcome.settled)
        return OptimisationResult(
            self.parameters.detach().cpu().numpy(), self.history, self.outcome
        )

    def _save_interrupted(self) -> None:
        """Save the loop as it was at the last step boundary (:class:`StepBoundary`), wherever
        the interrupt came, so that resuming gives exactly the uninterrupted result; then raise
        :class:`Interrupted`."""
        if self.checkpoint is None:
            raise KeyboardInterrupt
        self.go_back(self._boundary)
        save_checkpoint(self.checkpoint, self.state(), self.identity)
        raise Interrupted(self.iteration, self.checkpoint) from None

    def go_back(self, boundary: StepBoundary) -> None:
        """Put the loop back as it was at ``boundary`` (:meth:`_mark_boundary`)."""
        boundary.snapshot.restore(self.parameters, self.optimiser)
        self.generator.bit_generator.state, rng = boundary.rng
        torch.set_rng_state(rng)
        self.iteration, self.failures = boundary.iteration, boundary.failures
        self.schedule.settling.start = boundary.settle_start
        self.outcome.settled, self.outcome.settled_at = boundary.settled, boundary.settled_at
        del self.outcome.checks[boundary.checks :]
        del self.history[boundary.iteration :]  # a step accepted after the boundary
        del self.outcome.events[boundary.events :]
        self._good, self._boundary = boundary.snapshot, boundary

    def _mark_boundary(self) -> StepBoundary:
        rng = (copy.deepcopy(self.generator.bit_generator.state), torch.get_rng_state())
        return StepBoundary(
            snapshot=self._good,
            rng=rng,
            iteration=self.iteration,
            events=len(self.outcome.events),
            failures=self.failures,
            checks=len(self.outcome.checks),
            settle_start=self.schedule.settling.start,
            settled=self.outcome.settled,
            settled_at=self.outcome.settled_at,
        )
