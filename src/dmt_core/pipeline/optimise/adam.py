"""Adam on the one tensor the optimisation steps, written out.

The arithmetic is that of ``torch.optim.Adam``'s single-tensor path (no weight decay, no
amsgrad), so a step gives the same numbers (tested against it). Written here because
``torch.optim``'s first optimiser imports ``torch._dynamo``: 1.5-2 s of every run's start on
this 2-core machine, more than a draft's whole optimisation (docs/pipeline.md). The state is
plain tensors, which is also what a checkpoint holds.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class AdamState:
    """Adam's moments and step count; moments None before the first step."""

    steps: int
    exp_avg: torch.Tensor | None
    exp_avg_sq: torch.Tensor | None


class Adam:
    """Adam (Kingma and Ba) on ``parameter``; ``lr`` may be changed between steps."""

    def __init__(
        self,
        parameter: torch.Tensor,
        lr: float,
        betas: tuple[float, float] = (0.9, 0.999),
        eps: float = 1e-8,
    ) -> None:
        self.parameter, self.lr, self.betas, self.eps = parameter, lr, betas, eps
        self.steps = 0
        self.exp_avg: torch.Tensor | None = None
        self.exp_avg_sq: torch.Tensor | None = None

    def zero_grad(self) -> None:
        self.parameter.grad = None

    @torch.no_grad()
    def step(self, scale: float = 1.0) -> None:
        """One step along ``parameter.grad``, its size ``scale`` x ``lr`` (a schedule's)."""
        grad = self.parameter.grad
        if grad is None:
            return
        if self.exp_avg is None or self.exp_avg_sq is None:
            self.exp_avg = torch.zeros_like(self.parameter)
            self.exp_avg_sq = torch.zeros_like(self.parameter)
        beta1, beta2 = self.betas
        self.steps += 1
        self.exp_avg.lerp_(grad, 1 - beta1)
        self.exp_avg_sq.mul_(beta2).addcmul_(grad, grad, value=1 - beta2)
        step_size = self.lr * scale / (1 - beta1**self.steps)
        denom = (self.exp_avg_sq.sqrt() / (1 - beta2**self.steps) ** 0.5).add_(self.eps)
        self.parameter.addcdiv_(self.exp_avg, denom, value=-step_size)

    def state(self) -> AdamState:
        """A copy of the moments and step count (the learning rate is the caller's)."""
        return AdamState(self.steps, _copy(self.exp_avg), _copy(self.exp_avg_sq))

    def load(self, state: AdamState) -> None:
        """Put back a :meth:`state` (copied, so the state can be loaded again)."""
        self.steps = state.steps
        self.exp_avg, self.exp_avg_sq = _copy(state.exp_avg), _copy(state.exp_avg_sq)


def _copy(tensor: torch.Tensor | None) -> torch.Tensor | None:
    return None if tensor is None else tensor.detach().clone()
