"""The optimisation's own Adam takes torch.optim.Adam's steps, to the bit."""

from __future__ import annotations

import torch

from dmt_core.pipeline.optimise.adam import Adam


def test_steps_are_torch_adams_including_a_changed_rate_and_a_reload() -> None:
    generator = torch.Generator().manual_seed(0)
    start = torch.randn(5, 4, 3, 2, generator=generator)
    ours = start.clone().requires_grad_(True)
    theirs = start.clone().requires_grad_(True)
    adam = Adam(ours, lr=1.0)
    reference = torch.optim.Adam([theirs], lr=1.0, foreach=False)
    for step in range(30):
        target = torch.randn(start.shape, generator=generator)
        for parameter, optimiser in ((ours, adam), (theirs, reference)):
            optimiser.zero_grad()
            ((parameter - target) ** 2 * (1 + step)).sum().backward()
            optimiser.step()
        if step == 10:  # a rollback: half the rate
            adam.lr *= 0.5
            reference.param_groups[0]["lr"] *= 0.5
        if step == 20:  # a checkpoint reloaded
            adam.load(adam.state())
        assert torch.equal(ours, theirs), step
    assert adam.steps == 30


def test_no_gradient_no_step() -> None:
    parameter = torch.ones(3, requires_grad=True)
    adam = Adam(parameter, lr=1.0)
    adam.step()
    assert adam.steps == 0 and torch.equal(parameter, torch.ones(3))


def test_a_scaled_step_is_a_step_at_the_scaled_rate() -> None:
    generator = torch.Generator().manual_seed(1)
    start = torch.randn(4, 2, generator=generator)
    target = torch.randn(4, 2, generator=generator)
    ours, theirs = (start.clone().requires_grad_(True) for _ in range(2))
    scaled, plain = Adam(ours, lr=1.0), Adam(theirs, lr=0.25)
    for parameter, adam, scale in ((ours, scaled, 0.25), (theirs, plain, 1.0)):
        ((parameter - target) ** 2).sum().backward()
        adam.step(scale)
    assert torch.equal(ours, theirs)
