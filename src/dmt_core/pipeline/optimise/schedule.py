"""When the loop does what, step by step: strokes that shrank into dots start again as spares
(at :data:`RESPAWN_AT`, and when the sketch settles with dots), the encoder goes from its early
smaller input to full size (at ``COARSE_SHARE`` of the steps, or when the sketch settles), and
once the sketch has settled (:mod:`~dmt_core.pipeline.optimise.settling`) the step size falls
and the loop ends."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from dmt_core.motion.bezier import dot_strokes, stroke_samples
from dmt_core.pipeline.optimise.adam import Adam
from dmt_core.pipeline.optimise.objective import Objective
from dmt_core.pipeline.optimise.settling import Settling, fall, last_step
from dmt_core.pipeline.settings.run_config import COARSE_SHARE, RunConfig

#: Shares of the iterations after which strokes that shrank into dots
#: (:func:`~dmt_core.motion.bezier.dot_strokes`) start again as the next spare strokes: a
#: dot draws nothing, and the losses would not move it anywhere else.
RESPAWN_AT = (1 / 3, 2 / 3)
#: The event a respawn records in ``Outcome.events`` (how a resumed loop counts spares used).
RESPAWNED = "dots started again"
#: The event of the step after which the early steps' smaller encoder gave way to the full one.
REFINED = "encoder at full size"


@dataclass
class Outcome:
    """How the loop ended: ``events`` (non-finite steps recovered from, with the iteration and
    the reduced learning rate; strokes started again), ``stopped`` (why it gave up early, or
    None), ``checks`` (iteration, check loss) pairs (:mod:`~dmt_core.pipeline.optimise.settling`),
    ``settled`` (why it stopped before its last iteration with the sketch done, or None) and
    ``settled_at`` (the step it settled at, before any fall of the step size, or None)."""

    events: list[dict[str, Any]] = field(default_factory=list)
    stopped: str | None = None
    checks: list[tuple[int, float]] = field(default_factory=list)
    settled: str | None = None
    settled_at: int | None = None


class Schedule:
    """The loop's schedule over ``config.iterations`` steps; it records what it did in
    ``outcome`` (events, checks, when and why the sketch settled), which is all its state
    besides ``settling``'s window."""

    def __init__(
        self, config: RunConfig, objective: Objective, optimiser: Adam, outcome: Outcome
    ) -> None:
        self.config, self.objective, self.optimiser = config, objective, optimiser
        self.outcome = outcome
        self.settling = Settling(config.settle, outcome.checks)

    def coarse(self) -> bool:
        """Whether the steps encode at the early steps' smaller size (``coarse_size``)."""
        return self.objective.problem.coarse_encoder is not None and not any(
            event["event"] == REFINED for event in self.outcome.events
        )

    def fall(self) -> tuple[int, int] | None:
        """The steps over which the step size falls
        (:func:`~dmt_core.pipeline.optimise.settling.fall`)."""
        config = self.config
        return fall(self.outcome.settled_at, config.iterations, config.rate_decay)

    def last_step(self) -> int:
        """The step the loop ends after, as things stand."""
        config = self.config
        return last_step(self.outcome.settled_at, config.iterations, config.rate_decay)

    def after_step(self, iteration: int) -> float:
        """What is due once step ``iteration`` is accepted: respawns, refining, the settle
        check. Returns the seconds the settle check took (its share of the step)."""
        span = self.fall()
        # While the step size falls, no stroke starts again (it would have no time to find
        # its place) and the sketch has nothing left to settle.
        steady = span is None or iteration < span[0]
        if steady and iteration in {round(f * self.config.iterations) for f in RESPAWN_AT}:
            self.respawn(iteration)
        # Full size for the fall at the latest (from COARSE_SHARE without it).
        if self.coarse() and (
            not steady or iteration >= round(COARSE_SHARE * self.config.iterations)
        ):
            self._refine(iteration)
        clock = time.perf_counter()
        if steady:
            self._check_settled(iteration)
        return time.perf_counter() - clock

    def _check_settled(self, iteration: int) -> None:
        """Where a check is due, compute the check loss; where the sketch has settled, start
        its dots again, or (none) go to full size where it is not and end the loop (after
        the fall of the step size, where there is one, at full size) with the reason; at a
        constant step size it must settle at full size first."""
        if not self.settling.due(iteration):
            return
        fell = self.settling.observe(iteration, self.objective.check_loss())
        if fell is None or not self.settling.settled(fell):
            return
        if self.respawn(iteration):
            return
        if self.coarse():
            self._refine(iteration)
            if self.fall() is None:
                self.settling.restart()
                return
        self.outcome.settled_at = iteration
        checked = len(self.objective.check_frames)
        self.outcome.settled = self.settling.message(iteration, fell, checked, self.fall())

    def _refine(self, iteration: int) -> None:
        """From the next step on, encode at full size (the check loss already is: the sketch
        is measured the same way before and after)."""
        self.outcome.events.append({"iteration": iteration, "event": REFINED})
        self.objective.drop_coarse_cache()

    def respawn(self, iteration: int) -> bool:
        """Give each stroke that is a dot now the next spare's coefficients, and forget its
        Adam momentum (its step sizes stay: they are of the right scale); the settling
        window starts again. Returns whether any stroke was started again."""
        objective = self.objective
        spares = objective.problem.spares
        used = sum(len(e["strokes"]) for e in self.outcome.events if e["event"] == RESPAWNED)
        if spares is None or used >= len(spares):
            return False
        with torch.no_grad():
            points = objective.points_at(objective.times).cpu().numpy()
        widths = objective.widths.cpu().numpy()
        dots = np.flatnonzero(dot_strokes(stroke_samples(points), widths))[: len(spares) - used]
        if not len(dots):
            return False
        parameters = objective.parameters
        with torch.no_grad():
            parameters[dots] = torch.as_tensor(
                spares[used : used + len(dots)], dtype=parameters.dtype, device=parameters.device
            )
            if self.optimiser.exp_avg is not None:
                self.optimiser.exp_avg[dots] = 0
        self.outcome.events.append(
            {"iteration": iteration, "event": RESPAWNED, "strokes": dots.tolist()}
        )
        self.settling.restart()
        return True
