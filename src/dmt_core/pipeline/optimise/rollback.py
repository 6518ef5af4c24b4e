"""What the loop goes back to: the last good state a non-finite step is undone to
(:class:`Snapshot`), and the loop between two iterations that an interrupt goes back to
(:class:`StepBoundary`), so that a checkpoint written at any moment resumes to exactly the
uninterrupted result."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch

from dmt_core.pipeline.optimise.adam import Adam, AdamState


@dataclass(frozen=True)
class Snapshot:
    """The coefficients, Adam's state and its learning rate at one moment (copies)."""

    coefficients: torch.Tensor
    adam: AdamState
    learning_rate: float

    @classmethod
    def of(cls, parameters: torch.Tensor, optimiser: Adam) -> Snapshot:
        return cls(parameters.detach().clone(), optimiser.state(), optimiser.lr)

    def restore(self, parameters: torch.Tensor, optimiser: Adam) -> None:
        """Put ``parameters`` and ``optimiser`` back as they were."""
        with torch.no_grad():
            parameters.copy_(self.coefficients)
        optimiser.load(self.adam)
        optimiser.lr = self.learning_rate


@dataclass(frozen=True)
class StepBoundary:
    """The loop between two iterations, as of the last
    :meth:`~dmt_core.pipeline.optimise.loop.Optimisation.accept` or
    :meth:`~dmt_core.pipeline.optimise.loop.Optimisation.rollback`: what an interrupt anywhere
    else goes back to (not to be confused with the sketch having *settled*,
    :attr:`~dmt_core.pipeline.optimise.schedule.Outcome.settled`)."""

    snapshot: Snapshot
    rng: tuple[Any, torch.Tensor]  # the loop's generator, torch's generator
    iteration: int
    events: int
    failures: int
    checks: int  # how many of Outcome.checks
    settle_start: int  # Settling.start
    settled: str | None  # Outcome.settled
    settled_at: int | None  # Outcome.settled_at
