"""A run stops once its sketch settles: the check loss no longer falls (``--settle``)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from dmt_core.pipeline.optimise import settling
from dmt_core.pipeline.optimise.adam import Adam
from dmt_core.pipeline.optimise.checkpoint import save_checkpoint
from dmt_core.pipeline.optimise.loop import Interrupted, Optimisation
from dmt_core.pipeline.optimise.settling import Settling, check_frames, fall, last_step, rate_factor
from dmt_core.pipeline.optimise.threads import torch_threads
from dmt_core.pipeline.settings.run_config import SETTLE_FRAMES
from tests.support.problems import flat_config, square_problem

#: A shorter window and checks than the run's (the rule is the same; the loop reads them from
#: settling), so the loops here take hundreds of steps, not thousands.
SETTLE_WINDOW, SETTLE_EVERY, FALL_STEPS = 100, 25, 50


@pytest.fixture(autouse=True)
def short_window(monkeypatch) -> Iterator[None]:
    """The test window, and one thread as a run computes (``--threads 1``: a second thread
    only spins on a busy machine)."""
    monkeypatch.setattr(settling, "SETTLE_WINDOW", SETTLE_WINDOW)
    monkeypatch.setattr(settling, "SETTLE_EVERY", SETTLE_EVERY)
    monkeypatch.setattr(settling, "FALL_STEPS", FALL_STEPS)
    with torch_threads(1):
        yield


def test_check_frames_spread_over_the_clip_at_a_fixed_count() -> None:
    assert check_frames(3).tolist() == [0, 1, 2]
    long = check_frames(400)
    assert len(long) == SETTLE_FRAMES and long[0] == 0 and long[-1] == 399


def test_a_falling_loss_goes_on_a_flat_one_settles_and_a_restart_forgets() -> None:
    settling = Settling(threshold=0.01)
    steps = range(SETTLE_EVERY, SETTLE_EVERY + SETTLE_WINDOW + 1, SETTLE_EVERY)
    fell = [settling.observe(step, 1.0 - 0.02 * n) for n, step in enumerate(steps)]
    assert fell[:-1] == [None] * (len(fell) - 1)  # the window is not covered yet
    assert not settling.settled(fell[-1]) and fell[-1] > 0.01
    flat = Settling(threshold=0.01)
    fell = [flat.observe(step, 0.5) for step in steps]
    assert flat.settled(fell[-1])
    flat.restart()
    assert flat.observe(steps[-1] + SETTLE_EVERY, 0.5) is None


def test_the_rate_falls_after_the_sketch_settles_or_over_the_last_steps() -> None:
    assert fall(None, 900, 1.0) is None and fall(300, 900, 1.0) is None
    assert fall(300, 900, 0.1) == (300, 300 + FALL_STEPS)
    assert fall(None, 900, 0.1) == (900 - FALL_STEPS, 900)
    assert fall(880, 900, 0.1) == (880, 900)  # never past --iterations
    assert fall(None, 20, 0.1) == (10, 20)  # a short run falls over its second half
    span = (300, 350)
    assert [rate_factor(i, span, 0.1) for i in (0, 299)] == [1.0, 1.0]
    assert abs(rate_factor(324, span, 0.1) - 0.55) < 1e-12
    assert abs(rate_factor(349, span, 0.1) - 0.1) < 1e-12
    assert rate_factor(899, None, 0.1) == 1.0
    assert last_step(None, 900, 0.1) == 900
    assert last_step(300, 900, 1.0) == 300 and last_step(300, 900, 0.1) == 300 + FALL_STEPS


STOP = SETTLE_EVERY + SETTLE_WINDOW  # the first step the window is covered at


def test_a_sketch_that_no_longer_changes_stops_early_and_says_so() -> None:
    result = Optimisation(square_problem(), flat_config(900, 0.01)).run()
    assert len(result.history) == STOP
    assert result.outcome.settled is not None
    assert result.outcome.settled.startswith(f"stopped at step {STOP}: the loss on 6 check")
    checked = list(range(SETTLE_EVERY, STOP + 1, SETTLE_EVERY))
    assert [step for step, _ in result.outcome.checks] == checked
    full = Optimisation(square_problem(), flat_config(60, 0)).run()
    assert len(full.history) == 60 and full.outcome.settled is None and not full.outcome.checks


def test_a_settled_sketch_comes_to_rest_as_the_step_size_falls(monkeypatch) -> None:
    """With ``rate_decay`` the loop goes on after it settles while the step size falls, with
    no check and no stroke started again, and says so; the steps' scales are the fall's."""
    scales: list[float] = []
    step = Adam.step

    def recorded(self: Adam, scale: float = 1.0) -> None:
        scales.append(scale)
        step(self, scale)

    monkeypatch.setattr(Adam, "step", recorded)
    result = Optimisation(square_problem(), flat_config(900, 0.01, rate_decay=0.1)).run()
    assert len(result.history) == STOP + FALL_STEPS and result.outcome.settled_at == STOP
    assert result.outcome.settled is not None
    assert result.outcome.settled.startswith(f"stopped at step {STOP + FALL_STEPS}: the loss")
    said = result.outcome.settled
    assert f"to step {STOP}" in said and f"fell over {FALL_STEPS} steps" in said
    assert scales[:STOP] == [1.0] * STOP
    assert np.all(np.diff(scales[STOP:]) < 0) and abs(scales[-1] - 0.1) < 1e-12
    assert max(step for step, _ in result.outcome.checks) == STOP


@pytest.mark.parametrize(("stop_after", "rate_decay"), [(100, 1.0), (STOP + 20, 0.1)])
def test_a_resumed_run_settles_where_an_uninterrupted_one_does(
    tmp_path: Path, monkeypatch, stop_after: int, rate_decay: float
) -> None:
    """The kept check losses and the step it settled at are in the checkpoint: a run
    interrupted before it settled, or while its step size falls, and resumed stops at the same
    step (not a window after its resumption) with the same coefficients."""
    whole = Optimisation(square_problem(), flat_config(900, 0.01, rate_decay)).run()
    checkpoint = tmp_path / "checkpoint.npz"
    identity = {"run": "same"}
    accept = Optimisation.accept

    def interrupting(self: Optimisation, record: dict) -> None:
        accept(self, record)
        if self.iteration == stop_after:
            raise KeyboardInterrupt

    monkeypatch.setattr(Optimisation, "accept", interrupting)
    with pytest.raises(Interrupted):
        settling_loop = flat_config(900, 0.01, rate_decay)
        Optimisation(square_problem(), settling_loop, checkpoint, 1000, identity).run()
    monkeypatch.setattr(Optimisation, "accept", accept)
    second = Optimisation(
        square_problem(), flat_config(900, 0.01, rate_decay), checkpoint, 1000, identity
    )
    second.resume()
    resumed = second.run()
    assert len(resumed.history) == len(whole.history) == last_step(STOP, 900, rate_decay)
    assert resumed.outcome.checks == whole.outcome.checks
    assert resumed.outcome.settled == whole.outcome.settled
    np.testing.assert_array_equal(resumed.coefficients, whole.coefficients)


def test_a_settled_run_resumed_at_a_lower_threshold_goes_on(tmp_path: Path) -> None:
    checkpoint = tmp_path / "checkpoint.npz"
    identity = {"run": "same"}  # --settle is resumable: the identities need not differ

    settled = Optimisation(square_problem(), flat_config(400, 0.01), checkpoint, 1000, identity)
    first = settled.run()
    save_checkpoint(checkpoint, settled.state(), identity)
    assert len(first.history) == STOP
    again = Optimisation(square_problem(), flat_config(400, 0.01), checkpoint, 1000, identity)
    again.resume()
    assert len(again.run().history) == STOP  # the same threshold: it stays settled
    lower = Optimisation(square_problem(), flat_config(400, 0), checkpoint, 1000, identity)
    lower.resume()
    resumed = lower.run()
    assert len(resumed.history) == 400 and resumed.outcome.settled is None


def test_dmt_run_says_where_it_stopped_and_records_why(tmp_path: Path) -> None:
    import json

    from click.testing import CliRunner

    from dmt_cli.main import cli
    from dmt_core.testing import samples

    frames, masks = samples.write_demo_clip(tmp_path / "clip", frames=6, size=64)
    out = tmp_path / "out"
    args = ["run", frames, "--masks", masks, "-o", out, "--strokes", "3", "--size", "48"]
    args += ["--lr", "1e-7", "--iterations", "900", "--exporter", "dmt", "-q"]
    result = CliRunner().invoke(cli, [str(a) for a in args])
    assert result.exit_code == 0, result.output
    record = json.loads((out / "run.json").read_text())
    # The defaults: settled at STOP, then the step size falls over FALL_STEPS.
    end = STOP + FALL_STEPS
    assert record["settled"].startswith(f"stopped at step {end}: the loss on 6 check frames")
    assert f"stopped at step {end}" in result.output
    assert len(record["losses"]) == end and record["checks"][0][0] == SETTLE_EVERY
