"""The early steps encode at a smaller size (``--coarse-size``), until the sketch first settles
or half the steps have passed; the check loss is always the full encoder's."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import torch

from dmt_core import get_plugin
from dmt_core.pipeline.optimise import schedule, settling
from dmt_core.pipeline.optimise.loop import Optimisation, Problem
from dmt_core.pipeline.optimise.schedule import REFINED
from dmt_core.pipeline.optimise.threads import torch_threads
from dmt_core.pipeline.runner import coarse_encoder
from dmt_core.pipeline.settings.run_config import RunConfig
from dmt_core.plugin.interfaces import Encoding
from tests.support.problems import flat_config, square_problem

SETTLE_WINDOW, SETTLE_EVERY = 100, 25


@pytest.fixture(autouse=True)
def short_window(monkeypatch) -> Iterator[None]:
    monkeypatch.setattr(settling, "SETTLE_WINDOW", SETTLE_WINDOW)
    monkeypatch.setattr(settling, "SETTLE_EVERY", SETTLE_EVERY)
    with torch_threads(1):
        yield


class Counted:
    """An encoder that counts the images it encodes with and without gradients."""

    def __init__(self, encoder: Any) -> None:
        self.encoder, self.learning, self.checking = encoder, 0, 0

    def __getattr__(self, name: str) -> Any:
        return getattr(self.encoder, name)

    def encode(self, images: torch.Tensor) -> Encoding:
        if torch.is_grad_enabled():
            self.learning += len(images)
        else:
            self.checking += len(images)
        return self.encoder.encode(images)

    def encode_targets(self, images: torch.Tensor) -> Encoding:
        return self.encoder.encode_targets(images)


def problem() -> tuple[Problem, Counted, Counted]:
    plain = square_problem()
    full = Counted(get_plugin("encoder", "kornia", size=64))
    small = Counted(full.encoder.at_size(32))
    return dataclasses.replace(plain, encoder=full, coarse_encoder=small), full, small


def refined_at(events: list[dict]) -> list[int]:
    return [event["iteration"] for event in events if event["event"] == REFINED]


def test_the_first_half_of_the_steps_encode_small_then_full() -> None:
    problem_, full, small = problem()
    result = Optimisation(problem_, flat_config(40, 0)).run()
    assert refined_at(result.outcome.events) == [20]
    assert small.learning == 20 and full.learning == 20


def test_a_sketch_settled_at_the_small_size_goes_on_at_full_size() -> None:
    """At a constant step size the first settling refines instead of stopping (the window
    starts again); the check loss is the full encoder's throughout."""
    problem_, full, small = problem()
    result = Optimisation(problem_, flat_config(900, 0.01)).run()
    first = SETTLE_EVERY + SETTLE_WINDOW
    assert refined_at(result.outcome.events) == [first]
    again = first + SETTLE_WINDOW + SETTLE_EVERY  # the window covered again after the restart
    assert len(result.history) == again and result.outcome.settled_at == again
    assert small.learning == first and full.learning == again - first
    assert small.checking == 0 and full.checking > 0


def test_a_sketch_settled_at_the_small_size_falls_at_full_size(monkeypatch) -> None:
    monkeypatch.setattr(settling, "FALL_STEPS", 40)
    problem_, full, small = problem()
    result = Optimisation(problem_, flat_config(900, 0.01, rate_decay=0.1)).run()
    first = SETTLE_EVERY + SETTLE_WINDOW
    assert refined_at(result.outcome.events) == [first] and result.outcome.settled_at == first
    assert len(result.history) == first + 40
    assert small.learning == first and full.learning == 40


def test_the_fall_is_at_full_size_where_the_sketch_never_settled(monkeypatch) -> None:
    monkeypatch.setattr(settling, "FALL_STEPS", 40)
    monkeypatch.setattr(schedule, "COARSE_SHARE", 0.9)
    problem_, full, small = problem()
    result = Optimisation(problem_, flat_config(200, 0, rate_decay=0.1)).run()
    # The fall over the last 40 steps begins before COARSE_SHARE (180) is reached.
    assert refined_at(result.outcome.events) == [160]
    assert small.learning == 160 and full.learning == 40


def test_the_coarse_encoder_is_the_encoder_smaller_or_none() -> None:
    kornia = get_plugin("encoder", "kornia")
    assert coarse_encoder(kornia, RunConfig(coarse_size=0)) is None
    assert coarse_encoder(kornia, RunConfig(coarse_size=224)) is None  # not smaller
    smaller = coarse_encoder(kornia, RunConfig(coarse_size=128))
    assert smaller is not None and smaller.input_size == (128, 128)
    clip_like = get_plugin("encoder", "kornia")
    clip_like.at_size = lambda size: None  # an encoder of one size
    assert coarse_encoder(clip_like, RunConfig(coarse_size=128)) is None
    with pytest.raises(ValueError, match="coarse_size must be 0"):
        RunConfig(coarse_size=16)


def test_dmt_run_records_when_it_went_to_full_size(tmp_path: Path) -> None:
    from click.testing import CliRunner

    from dmt_cli.main import cli
    from dmt_core.testing import samples

    frames, masks = samples.write_demo_clip(tmp_path / "clip", frames=6, size=64)
    out = tmp_path / "out"
    args = ["run", frames, "--masks", masks, "-o", out, "--strokes", "3", "--size", "48"]
    args += ["--iterations", "30", "--settle", "0", "--coarse-size", "64", "--exporter", "dmt"]
    result = CliRunner().invoke(cli, [str(a) for a in [*args, "-q"]])
    assert result.exit_code == 0, result.output
    record = json.loads((out / "run.json").read_text())
    assert refined_at(record["events"]) == [15] and len(record["losses"]) == 30
