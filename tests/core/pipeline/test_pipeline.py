"""The pipeline end to end on a small generated clip: outputs, records, determinism, errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from dmt_cli.main import cli
from dmt_core import SketchAnimation, Tracks
from dmt_core.pipeline.initialisation.initialise import motion_weights, stroke_widths, xdog
from dmt_core.testing import samples

FAST = ["--iterations", "4", "--strokes", "5", "--size", "64", "-q"]


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    return samples.write_demo_clip(tmp_path_factory.mktemp("clip"), frames=8, size=96)


def run(*args: object):
    return CliRunner().invoke(cli, [str(a) for a in args])


def test_run_writes_every_output(clip, tmp_path: Path) -> None:
    frames, masks = clip
    out = tmp_path / "out"
    result = run("run", frames, "--fps", 8, "--masks", masks, "-o", out, *FAST, "--fps-out", 16)
    assert result.exit_code == 0, result.output
    assert {p.name for p in out.iterdir()} >= {
        "animation.dmt",
        "sketch.svg",
        "sketch.json",
        "sketch.gif",
        "tracks.npz",
        "run.json",
    }
    animation = SketchAnimation.load(out / "animation.dmt")
    assert animation.num_strokes == 5 and animation.canvas_size == (64, 64)
    assert animation.degree == 2  # 8 frames / 4
    record = json.loads((out / "run.json").read_text())
    assert len(record["losses"]) == 4
    assert set(record["losses"][0]) >= {"semantic", "geometric", "consistency", "total"}
    assert record["config"]["seed"] == 0 and record["plugins"]["tracker"]["name"] == "lk"
    lottie = json.loads((out / "sketch.json").read_text())
    assert lottie["op"] == animation.num_frames_at(16)
    tracks = Tracks.load(out / "tracks.npz")
    assert tracks.size == (64, 64) and tracks.num_frames == 8


def test_zero_iterations_say_the_sketch_is_not_optimised(clip, tmp_path: Path) -> None:
    frames, masks = clip
    result = run(
        "run",
        frames,
        "--masks",
        masks,
        "-o",
        tmp_path / "out",
        *FAST,
        "--iterations",
        "0",
        "--exporter",
        "dmt",
    )
    assert result.exit_code == 0, result.output
    assert "not optimised (0 iterations)" in result.output and "nan" not in result.output


def test_same_seed_same_result(clip, tmp_path: Path) -> None:
    frames, masks = clip
    for name in ("a", "b"):
        assert run("run", frames, "--masks", masks, "-o", tmp_path / name, *FAST).exit_code == 0
    a = SketchAnimation.load(tmp_path / "a" / "animation.dmt")
    b = SketchAnimation.load(tmp_path / "b" / "animation.dmt")
    np.testing.assert_array_equal(a.coefficients, b.coefficients)
    # Every output but the timing record is byte-identical.
    for name in ("animation.dmt", "sketch.svg", "sketch.json", "sketch.gif", "tracks.npz"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name


def test_kept_frame_encodings_change_nothing_but_time(clip, tmp_path: Path) -> None:
    """Frames' encodings kept between iterations (the default) give the coefficients of
    encoding every chunk again: the cache only saves work."""
    frames, masks = clip
    hits = {}
    for name, switch in (("kept", "--cache-targets"), ("again", "--no-cache-targets")):
        # 12 one-frame iterations on 8 frames: some frame is drawn twice, a hit for the cache.
        result = run(
            "run",
            frames,
            "--masks",
            masks,
            "-o",
            tmp_path / name,
            *FAST,
            switch,
            "--coarse-size",  # one encoder, one cache: some frame is drawn twice at one size
            "0",
            "--iterations",
            "12",
            "--exporter",
            "dmt",
        )
        assert result.exit_code == 0, result.output
        losses = json.loads((tmp_path / name / "run.json").read_text())["losses"]
        hits[name] = sum(record["cached_frames"] for record in losses)
    assert hits["kept"] >= 4 and hits["again"] == 0, hits
    kept = SketchAnimation.load(tmp_path / "kept" / "animation.dmt")
    again = SketchAnimation.load(tmp_path / "again" / "animation.dmt")
    np.testing.assert_array_equal(kept.coefficients, again.coefficients)


def test_target_cache_keeps_frames_within_its_budget() -> None:
    import torch

    from dmt_core.pipeline.optimise.objective import TargetCache
    from dmt_core.plugin.interfaces import Encoding

    def encoding(values: list[float]) -> Encoding:  # 2 rows; 8 + 4 x 4 = 24 bytes a row
        rows = torch.tensor(values).view(2, 1)
        return Encoding(rows.repeat(1, 2), (rows.repeat(1, 4),))

    cache = TargetCache(budget_bytes=60)
    cache.offer(np.array([3, 5]), encoding([3.0, 5.0]))
    cache.offer(np.array([5, 7]), encoding([5.0, 7.0]))  # 5 is kept already; 7 does not fit
    assert sorted(cache.kept) == [3, 5] and cache.used_bytes == 48
    found = cache.lookup(np.array([5, 3]))
    assert found is not None and found.embedding[:, 0].tolist() == [5.0, 3.0]
    assert found.layers[0].shape == (2, 4)
    assert cache.lookup(np.array([3, 7])) is None


def test_optimisation_lowers_the_loss(clip, tmp_path: Path) -> None:
    frames, masks = clip
    out = tmp_path / "long"
    result = run(
        "run",
        frames,
        "--masks",
        masks,
        "-o",
        out,
        "--iterations",
        "30",
        "--strokes",
        "6",
        "--size",
        "64",
        "-q",
        "--weight",
        "consistency=0",
    )
    assert result.exit_code == 0, result.output
    losses = [r["total"] for r in json.loads((out / "run.json").read_text())["losses"]]
    assert np.mean(losses[-5:]) < np.mean(losses[:5])


@pytest.mark.parametrize(
    ("args", "code", "message"),
    [
        (["--frames", "3:4"], 1, "at least 2"),
        (["--weight", "style=1"], 2, "unknown loss 'style'"),
        (["--weight", "oops"], 2, "is not KEY=VALUE"),
        (["--strokes", "0"], 2, "--strokes"),
        (["--tracker", "cotracker"], 2, "unknown tracker 'cotracker'"),
    ],
)
def test_usage_and_input_errors(clip, tmp_path: Path, args, code, message) -> None:
    frames, masks = clip
    result = run("run", frames, "--masks", masks, "-o", tmp_path / "x", *FAST, *args)
    assert result.exit_code == code, result.output
    assert message in result.output and "Traceback" not in result.output


def test_refuses_to_overwrite_a_previous_run(clip, tmp_path: Path) -> None:
    frames, masks = clip
    out = tmp_path / "out"
    assert run("run", frames, "--masks", masks, "-o", out, *FAST).exit_code == 0
    again = run("run", frames, "--masks", masks, "-o", out, *FAST)
    assert again.exit_code == 1 and "already exists" in again.output
    assert run("run", frames, "--masks", masks, "-o", out, *FAST, "--force").exit_code == 0


def test_initialisation_pieces() -> None:
    frame = np.full((32, 32, 3), 255, np.uint8)
    frame[8:24, 8:24] = 0
    edges = xdog(frame)
    assert edges[16, 8] > 0.5 and edges[16, 16] < 0.1 and edges[2, 2] < 0.1
    positions = np.zeros((3, 2, 2), np.float32)
    positions[:, 1, 0] = [0, 3, 7]  # point 1 moves 3 then 4 px
    tracks = Tracks(positions, np.ones((3, 2), bool), 10, (32, 32))
    np.testing.assert_allclose(motion_weights(tracks), [0, np.sqrt(7)])
    masks = np.zeros((2, 224, 224), bool)
    masks[:, :112, :112] = True  # a quarter of the frame
    np.testing.assert_allclose(stroke_widths(masks, 3.0, 2), 3.0)  # CLIPasso's 1.5 half-width


def test_resume_continues_to_the_uninterrupted_result(clip, tmp_path: Path) -> None:
    frames, masks = clip
    # A run of 6 resumed to 7 is one of 7 at a constant step size and one encoder size (the
    # fall and the coarse steps are placed by --iterations).
    constant = ["--rate-decay", "1", "--coarse-size", "0"]
    common = ["--masks", masks, "--strokes", "4", "--size", "48", *constant]
    common += ["-q", "--checkpoint-every", "3"]
    assert run("run", frames, "-o", tmp_path / "whole", "--iterations", "7", *common).exit_code == 0
    # Stop after 6 iterations (the checkpoint at 6 is the last one), then ask for 7 with --resume.
    assert run("run", frames, "-o", tmp_path / "parts", "--iterations", "6", *common).exit_code == 0
    resumed = run("run", frames, "-o", tmp_path / "parts", "--iterations", "7", *common, "--resume")
    assert resumed.exit_code == 0, resumed.output
    whole = SketchAnimation.load(tmp_path / "whole" / "animation.dmt")
    parts = SketchAnimation.load(tmp_path / "parts" / "animation.dmt")
    np.testing.assert_array_equal(whole.coefficients, parts.coefficients)
    record = json.loads((tmp_path / "parts" / "run.json").read_text())
    assert len(record["losses"]) == 7
    changed = run(
        "run",
        frames,
        "-o",
        tmp_path / "parts",
        "--iterations",
        "9",
        *common[:-2],
        "--resume",
        "--seed",
        "5",
    )
    assert changed.exit_code == 1 and "made otherwise (config.seed: 0 -> 5)" in changed.output


def test_sigterm_checkpoints_and_says_how_to_resume(clip, tmp_path: Path) -> None:
    import os
    import signal

    from tests.support import reporting

    frames, masks = clip
    out = tmp_path / "stopped"
    small = ["--iterations", "100000", "--strokes", "4", "--size", "48"]
    process = reporting.start(["run", str(frames), "--masks", str(masks), "-o", str(out), *small])
    try:
        reporting.wait_until(process, "optimising", 2)  # mid-optimisation, no checkpoint yet
        process.send_signal(signal.SIGTERM)
        _, stderr = process.communicate(timeout=reporting.HANG_GUARD_S)
    finally:
        if process.poll() is None:  # never leave a 100000-iteration run behind
            process.kill()
    assert process.returncode == 1, stderr
    assert "--resume" in stderr and "Traceback" not in stderr
    assert (out / "checkpoint.npz").exists()
    assert os.path.getsize(out / "checkpoint.npz") > 0


def test_per_frame_ablation_runs_with_the_same_budget(clip, tmp_path: Path) -> None:
    frames, masks = clip
    out = tmp_path / "pf"
    result = run(
        "run",
        frames,
        "--masks",
        masks,
        "-o",
        out,
        "--representation",
        "per-frame",
        "--iterations",
        "4",
        "--batch-frames",
        "4",
        "--strokes",
        "3",
        "--size",
        "48",
        "-q",
    )
    assert result.exit_code == 0, result.output
    animation = SketchAnimation.load(out / "animation.dmt")
    assert animation.basis == "bspline" and animation.degree == 9  # knots on the 8 frames
    record = json.loads((out / "run.json").read_text())
    assert {r["frame"] for r in record["losses"]} == set(range(8))
    assert len(record["losses"]) == 8 * 2  # 4 iterations x 4 frames / 8 frames = 2 steps a frame


def test_per_frame_storage_interpolates_long_clips() -> None:
    """The per-frame ablation's spline passes through every frame's points, however long the
    clip, and stays between them (one coefficient per frame missed by 4891 px at 289 frames)."""
    import torch

    from dmt_core.motion.trajectory import evaluate
    from dmt_core.pipeline.optimise.per_frame import interpolating_spline

    for frames in (8, 104, 289):
        times = torch.linspace(0, 1, frames, dtype=torch.float64)
        steps = np.random.default_rng(frames).normal(scale=3.0, size=(2, 4, frames, 2))
        points = torch.from_numpy(np.cumsum(steps, axis=2))
        spline = interpolating_spline(points)
        torch.testing.assert_close(evaluate(spline, times, "bspline"), points, atol=1e-6, rtol=0)
        between = evaluate(spline, torch.linspace(0, 1, 3 * frames, dtype=torch.float64), "bspline")
        assert between.abs().max() <= 1.1 * points.abs().max()


def test_tracks_file_skips_tracking(clip, tmp_path: Path) -> None:
    frames, masks = clip
    tracks = tmp_path / "tracks.npz"
    made = run("track", frames, "-O", "tracker.points=300", "-o", tracks, "-q")
    assert made.exit_code == 0, made.output
    out = tmp_path / "out"
    result = run("run", frames, "--masks", masks, "--tracks", tracks, "-o", out, *FAST)
    assert result.exit_code == 0, result.output
    record = json.loads((out / "run.json").read_text())
    assert record["dmt_version"] and record["torch_version"]
    assert Tracks.load(out / "tracks.npz").num_points == 300


def _interrupt_at(point: str, iteration: int):
    """A patch of the loop that raises KeyboardInterrupt at ``point`` of ``iteration``."""
    from dmt_core.pipeline.optimise import loop as optimise

    original_step, original_accept = optimise.Optimisation.step, optimise.Optimisation.accept

    def step(self):
        if self.iteration == iteration and point == "before a step":
            raise KeyboardInterrupt
        record = original_step(self)
        if self.iteration == iteration and point == "after the Adam step":
            raise KeyboardInterrupt
        return record

    def accept(self, record):
        if self.iteration == iteration and point == "inside accept":
            self.history.append(record)
            self.iteration += 1
            raise KeyboardInterrupt
        original_accept(self, record)
        if self.iteration == iteration + 1 and point == "after accept":
            raise KeyboardInterrupt

    return step, accept


@pytest.mark.parametrize(
    "point", ["before a step", "after the Adam step", "inside accept", "after accept"]
)
def test_every_interrupt_point_resumes_to_the_uninterrupted_result(
    clip, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, point: str
) -> None:
    """Wherever Ctrl-C lands, the checkpoint is the loop as last settled (an accepted step
    with the random state after it), so --resume ends byte-identical to one whole run."""
    from dmt_core.pipeline.optimise import loop as optimise

    frames, masks = clip
    common = ["--masks", masks, "--strokes", "4", "--size", "48", "-q", "--iterations", "6"]
    assert run("run", frames, "-o", tmp_path / "whole", *common).exit_code == 0
    step, accept = _interrupt_at(point, 3)
    with monkeypatch.context() as patched:
        patched.setattr(optimise.Optimisation, "step", step)
        patched.setattr(optimise.Optimisation, "accept", accept)
        stopped = run("run", frames, "-o", tmp_path / "parts", *common)
    assert stopped.exit_code == 1 and "--resume" in stopped.output, stopped.output
    resumed = run("run", frames, "-o", tmp_path / "parts", *common, "--resume")
    assert resumed.exit_code == 0, resumed.output
    whole = SketchAnimation.load(tmp_path / "whole" / "animation.dmt")
    parts = SketchAnimation.load(tmp_path / "parts" / "animation.dmt")
    np.testing.assert_array_equal(whole.coefficients, parts.coefficients)
    losses = [
        json.loads((tmp_path / n / "run.json").read_text())["losses"] for n in ("whole", "parts")
    ]
    assert [r["total"] for r in losses[0]] == [r["total"] for r in losses[1]]


def test_progress_snapshots_show_the_sketch_as_it_forms(clip, tmp_path: Path) -> None:
    """A library caller's progress callback can ask for the sketch mid-run: a whole
    SketchAnimation that changes as the optimisation goes and ends as the run's result."""
    from dmt_core.pipeline.runner import run_selection
    from dmt_core.pipeline.settings.selection import MaskInput, resolve, run_layers

    frames, masks = clip
    shots = []

    def watch(update) -> None:
        if update.stage == "optimising" and update.snapshot is not None:
            shots.append(update.snapshot())

    given = {"run": {"iterations": 6, "strokes": 5, "size": 64, "fps": 8}}
    selection = resolve(run_layers(given), MaskInput(folder=masks))
    run_selection(frames, tmp_path / "out", selection, progress=watch)
    final = SketchAnimation.load(tmp_path / "out" / "animation.dmt")
    assert len(shots) >= 6 and all(isinstance(s, SketchAnimation) for s in shots)
    assert shots[0].coefficients.shape == final.coefficients.shape
    assert not np.array_equal(shots[0].coefficients, shots[-1].coefficients)
    np.testing.assert_array_equal(shots[-1].coefficients, final.coefficients)


def test_tracks_off_the_mask_count_as_lost() -> None:
    """A track that drifts onto the background is not followed there (DAVIS parkour)."""
    from dmt_core.pipeline.canvas.prepare import ON_OBJECT_MARGIN, on_object

    masks = np.zeros((2, 100, 100), bool)
    masks[:, 40:60, 40:60] = True
    margin = ON_OBJECT_MARGIN * 100
    positions = np.array(
        [
            [[50, 50], [60 + margin / 2, 50], [np.nan, np.nan], [5, 5]],
            [[50, 50], [60 + 2 * margin, 50], [50, 50], [55, 45]],
        ],
        np.float32,
    )
    kept = on_object(positions, masks)
    assert kept.tolist() == [[True, True, False, False], [True, False, True, True]]


def test_strokes_that_shrank_into_dots_start_again_as_spares() -> None:
    """At a third of the steps a dot takes the next spare stroke's trajectory, once; the event
    says which, and the others are untouched by it."""
    from dmt_core.pipeline.optimise.loop import Optimisation
    from dmt_core.pipeline.optimise.schedule import RESPAWNED
    from dmt_core.pipeline.settings.run_config import RunConfig
    from tests.support.problems import geometric_problem

    frames = np.full((4, 32, 32, 3), 255, np.uint8)
    frames[:, 8:24, 8:24] = 0
    coefficients = np.zeros((2, 4, 2, 2))  # 2 strokes, 4 control points, degree 1
    coefficients[1] = [
        [[4, 4], [4, 4]],
        [[12, 4], [12, 4]],
        [[20, 4], [20, 4]],
        [[28, 4], [28, 4]],
    ]  # a line along the top
    coefficients[0] = 16.0  # stroke 0: every control point at (16, 16), a dot
    spare = np.zeros((1, 4, 2, 2))
    spare[0, :, :, 0] = np.array([6.0, 12, 18, 26])[:, None]
    spare[0, :, :, 1] = 26.0  # a line along the bottom
    problem = geometric_problem(frames, coefficients, 1.0, spares=spare)
    # A constant step size: three steps would fall from their second on, when nothing starts
    # again.
    config = RunConfig(
        iterations=3, size=32, learning_rate=1e-6, basis="bernstein", seed=0, rate_decay=1.0
    )
    loop = Optimisation(problem, config)
    result = loop.run()
    respawned = [e for e in result.outcome.events if e["event"] == RESPAWNED]
    assert respawned == [{"iteration": 1, "event": RESPAWNED, "strokes": [0]}]
    np.testing.assert_allclose(result.coefficients[0], spare[0], atol=1e-3)
    np.testing.assert_allclose(result.coefficients[1], coefficients[1], atol=1e-3)


def test_a_run_computes_on_its_threads_and_gives_the_callers_back(
    clip, tmp_path: Path, monkeypatch
) -> None:
    """``--threads N`` is torch's thread count while the losses are computed (the default,
    0, leaves the caller's); the caller's own count is back after the run."""
    import torch

    from dmt_plugins.losses import terms

    seen: set[int] = set()
    original = terms.GeometricLoss.__call__

    def spy(self, context):
        seen.add(torch.get_num_threads())
        return original(self, context)

    monkeypatch.setattr(terms.GeometricLoss, "__call__", spy)
    frames, masks = clip
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(3)
        for name, extra, expected in (("default", [], 3), ("two", ["--threads", "2"], 2)):
            seen.clear()
            args = ("run", frames, "--masks", masks, "-o", tmp_path / name, *FAST, *extra)
            result = run(*args, "--exporter", "dmt")
            assert result.exit_code == 0, result.output
            assert seen == {expected}, (name, seen)
            assert torch.get_num_threads() == 3
    finally:
        torch.set_num_threads(before)


def test_the_per_frame_ablation_respawns_dots_from_each_frame_s_spares() -> None:
    """A frame's dot takes the spare trajectory's points at that frame's time (the spares are
    DMT trajectories, of another size than a frame's constant ones); the frames after start
    from it, so it is a dot no more."""
    import torch

    from dmt_core.motion.trajectory import evaluate
    from dmt_core.pipeline.optimise.per_frame import optimise_per_frame
    from dmt_core.pipeline.optimise.schedule import RESPAWNED
    from dmt_core.pipeline.settings.run_config import RunConfig
    from tests.support.problems import geometric_problem

    frames = np.full((4, 32, 32, 3), 255, np.uint8)
    frames[:, 8:24, 8:24] = 0
    coefficients = np.zeros((2, 4, 3, 2))  # 2 strokes, 4 control points, degree 2
    coefficients[1, :, :, 0] = np.array([4.0, 12, 20, 28])[:, None]
    coefficients[1, :, :, 1] = 4.0  # a line along the top
    coefficients[0] = 16.0  # stroke 0: a dot
    spare = np.zeros((1, 4, 3, 2))
    spare[0, :, :, 0] = np.array([6.0, 12, 18, 26])[:, None]
    spare[0, :, :, 1] = np.array([26.0, 23, 20])  # a line along the bottom, rising
    problem = geometric_problem(frames, coefficients, 1.0, spares=spare)
    config = RunConfig(
        iterations=3, size=32, learning_rate=1e-6, basis="bernstein", seed=0, rate_decay=1.0
    )
    result = optimise_per_frame(problem, config)
    respawned = [e for e in result.outcome.events if e["event"] == RESPAWNED]
    assert [(e["frame"], e["strokes"]) for e in respawned] == [(0, [0])]
    times = torch.linspace(0, 1, 4, dtype=torch.float64)
    drawn = evaluate(torch.from_numpy(result.coefficients).double(), times, "bspline")
    wanted = evaluate(torch.from_numpy(spare).double(), times[:1], "bernstein")  # frame 0's
    np.testing.assert_allclose(drawn[0].numpy(), wanted[0].expand(-1, 4, -1).numpy(), atol=1e-2)
