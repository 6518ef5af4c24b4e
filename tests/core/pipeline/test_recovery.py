"""Never lose work to a NaN: non-finite steps are undone, retried more gently, and a run that
keeps failing stops with its last good state saved and the reason recorded."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from dmt_core import get_plugin
from dmt_core.data.video import Video
from dmt_core.errors import DmtError
from dmt_core.pipeline import OptimisationStopped, Plugins, RunConfig, run
from dmt_core.pipeline.optimise.loop import MAX_FAILED_STEPS
from dmt_core.pipeline.settings.run_config import OutputSettings
from dmt_core.plugin.interfaces import BaseLoss
from dmt_core.testing import samples


class PoisonedLoss(BaseLoss):
    """The geometric loss, but NaN on the calls listed in ``bad`` (0-based), or from ``after``
    on."""

    name = "poisoned"
    summary = "the geometric loss, NaN on chosen calls (test)"

    def __init__(self, bad: set[int] = frozenset(), after: int | None = None) -> None:
        super().__init__()
        self.inner = get_plugin("loss", "geometric")
        self.bad, self.after, self.calls = bad, after, 0

    def __call__(self, context) -> torch.Tensor:
        value = self.inner(context)
        call, self.calls = self.calls, self.calls + 1
        if call in self.bad or (self.after is not None and call >= self.after):
            return value * float("nan")
        return value


def plugins(loss: PoisonedLoss, tracks_file: Path) -> Plugins:
    return Plugins(
        tracker=get_plugin("tracker", "lk"),
        masker=get_plugin("masker", "none"),
        encoder=get_plugin("encoder", "kornia"),
        rasterizer=get_plugin("rasterizer", "soft"),
        exporters=(get_plugin("exporter", "dmt"),),
        losses={"geometric": loss},
    )


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    frames, _ = samples.write_demo_clip(tmp_path_factory.mktemp("clip"), frames=6, size=64)
    return frames


# batch 4 frames, chunk 2: two loss calls per iteration. A constant step size and one encoder
# size: a run of 3 steps is the first 3 of one of 6 (the fall and the coarse steps are placed
# by the iterations).
CONFIG = RunConfig(
    iterations=6,
    strokes=3,
    size=48,
    batch_frames=4,
    weights={"geometric": 1.0},
    rate_decay=1.0,
    coarse_size=0,
)


def test_a_nan_step_is_undone_and_retried_with_a_smaller_step(clip: Path, tmp_path: Path):
    loss = PoisonedLoss(bad={4})  # the first chunk of the third iteration
    result = run(Video.open(clip), tmp_path / "out", plugins(loss, clip), CONFIG)
    record = result.record
    assert len(record["losses"]) == 6 and record["stopped"] is None
    assert record["events"] == [
        {"iteration": 2, "event": "non-finite loss or gradient", "learning_rate": 0.5}
    ]
    assert all(np.isfinite(row["total"]) for row in record["losses"])
    assert np.isfinite(result.animation.coefficients).all()


def test_repeated_failures_stop_with_the_last_good_state_saved(clip: Path, tmp_path: Path):
    out = tmp_path / "out"
    good_run = run(
        Video.open(clip),
        tmp_path / "good",
        plugins(PoisonedLoss(), clip),
        RunConfig(**{**CONFIG.as_dict(), "iterations": 3}),
    )
    with pytest.raises(OptimisationStopped, match="non-finite steps in a row at iteration 3"):
        run(Video.open(clip), out, plugins(PoisonedLoss(after=6), clip), CONFIG)
    record = json.loads((out / "run.json").read_text())
    assert len(record["losses"]) == 3 and len(record["events"]) == MAX_FAILED_STEPS
    assert "kept the last good state" in record["stopped"]
    from dmt_core import SketchAnimation

    saved = SketchAnimation.load(out / "animation.dmt")
    # The last good state is exactly where an unpoisoned 3-iteration run ends.
    np.testing.assert_array_equal(saved.coefficients, good_run.animation.coefficients)


def test_the_cli_says_what_happened(clip: Path, tmp_path: Path, monkeypatch) -> None:
    from click.testing import CliRunner

    from dmt_cli.main import cli
    from dmt_plugins.losses import terms

    original = terms.GeometricLoss.__call__
    monkeypatch.setattr(
        terms.GeometricLoss, "__call__", lambda self, context: original(self, context) * np.nan
    )
    out = tmp_path / "out"
    args = [
        "run",
        str(clip),
        "-o",
        str(out),
        "--iterations",
        "3",
        "--strokes",
        "2",
        "--size",
        "32",
        "-q",
        "--exporter",
        "dmt",
    ]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 1, result.output
    assert "optimisation stopped" in result.output and "--lr" in result.output
    assert (out / "animation.dmt").is_file() and (out / "run.json").is_file()


def test_a_resumed_run_takes_a_new_learning_rate_and_keeps_its_lowering(clip: Path, tmp_path):
    out = tmp_path / "out"
    first = RunConfig(**{**CONFIG.as_dict(), "iterations": 4})
    every_two = OutputSettings(checkpoint_every=2)
    run(Video.open(clip), out, plugins(PoisonedLoss(bad={4}), clip), first, every_two)
    # Halved once at iteration 2 (1.0 -> 0.5); resumed at twice the rate, the step is 2 x 0.5,
    # and a failure in the resumed run halves that again.
    again = RunConfig(**{**CONFIG.as_dict(), "learning_rate": 2.0})
    resumed = OutputSettings(resume=True, force=True)
    result = run(Video.open(clip), out, plugins(PoisonedLoss(bad={0}), clip), again, resumed)
    assert result.record["events"][-1] == {
        "iteration": 4,
        "event": "non-finite loss or gradient",
        "learning_rate": 0.5,
    }
    with pytest.raises(DmtError, match=r"made otherwise \(config.strokes: 3 -> 4\)"):
        run(
            Video.open(clip),
            out,
            plugins(PoisonedLoss(), clip),
            RunConfig(**{**CONFIG.as_dict(), "strokes": 4}),
            resumed,
        )
