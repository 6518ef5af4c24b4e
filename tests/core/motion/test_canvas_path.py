"""A canvas that follows the object: its path, strokes carried along it, and the run's use."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from click.testing import CliRunner

from dmt_cli.main import cli
from dmt_core import SketchAnimation, Tracks
from dmt_core.data.placement import in_video_frame
from dmt_core.errors import FormatError
from dmt_core.motion.canvas_box import CanvasBox
from dmt_core.motion.canvas_path import CanvasPath, carry
from dmt_core.motion.trajectory import evaluate
from dmt_core.pipeline.canvas.follow import (
    MAX_STEP,
    box_sides,
    covering_path,
    follow_path,
    object_boxes,
    within_limits,
)
from dmt_core.testing import samples

SIZE = 64


def moving_path(degree: int = 3, zoom: bool = True) -> CanvasPath:
    rng = np.random.default_rng(3)
    sides = rng.uniform(60, 140, degree + 1) if zoom else np.full(degree + 1, 100.0)
    return CanvasPath(np.column_stack([rng.uniform(-20, 90, (degree + 1, 2)), sides]))


def mapped(coefficients: np.ndarray, basis: str, path: CanvasPath, t: np.ndarray) -> np.ndarray:
    """(S, P, T, 2): the canvas points at ``t``, each moved by that instant's box."""
    points = evaluate(torch.from_numpy(coefficients), torch.from_numpy(t), basis).numpy()
    boxes = path.boxes(t)
    return np.stack([CanvasBox(boxes[k], SIZE).to_video(points[:, :, k]) for k in range(len(t))], 2)


@pytest.mark.parametrize(
    ("basis", "zoom"), [("bernstein", True), ("power", True), ("bspline", False)]
)
def test_carried_strokes_are_the_canvas_points_moved_by_each_instants_box(
    basis: str, zoom: bool
) -> None:
    coefficients = np.random.default_rng(0).uniform(0, SIZE, (3, 4, 9, 2))
    path = moving_path(zoom=zoom)
    carried = carry(coefficients, basis, path, SIZE)
    t = np.linspace(0, 1, 61)  # not the source frames: any instant
    got = evaluate(torch.from_numpy(carried), torch.from_numpy(t), basis).numpy()
    np.testing.assert_allclose(got, mapped(coefficients, basis, path, t), atol=1e-9)


def test_a_zooming_path_is_refused_for_b_splines_in_one_line() -> None:
    with pytest.raises(FormatError, match="fixed side and degree <= 3 only"):
        carry(np.zeros((1, 4, 6, 2)), "bspline", moving_path(zoom=True), SIZE)


def test_a_fixed_path_is_one_box() -> None:
    path = CanvasPath.fixed((1.5, -2.0, 80.0))
    assert path.is_fixed and path.degree == 0 and path.box() == (1.5, -2.0, 80.0)
    np.testing.assert_array_equal(
        path.boxes(np.linspace(0, 1, 5)), np.tile([1.5, -2.0, 80.0], (5, 1))
    )
    assert CanvasPath.from_record(path.record()) == path
    with pytest.raises(FormatError, match="a box per instant"):
        moving_path().box()
    with pytest.raises(FormatError, match="side > 0"):
        CanvasPath(np.array([[0.0, 0.0, -1.0]]))


def travelling_masks(frames: int = 24, grow: bool = False) -> np.ndarray:
    """(T, 120, 200) a square crossing the frame (and growing, with ``grow``)."""
    masks = np.zeros((frames, 120, 200), bool)
    for t in range(frames):
        side = 30 + (round(20 * t / (frames - 1)) if grow else 0)
        x = 10 + round(150 * t / (frames - 1))
        masks[t, 50 : 50 + side, x : x + side] = True
    return masks


@pytest.mark.parametrize("grow", [False, True])
def test_the_following_canvas_holds_the_object_in_every_frame(grow: bool) -> None:
    masks = travelling_masks(grow=grow)
    path = follow_path(masks)
    assert path is not None and not path.is_fixed
    boxes = path.boxes(np.linspace(0, 1, len(masks)))
    for mask, (x0, y0, side) in zip(masks, boxes, strict=True):
        ys, xs = np.nonzero(mask)
        assert x0 <= xs.min() and xs.max() + 1 <= x0 + side  # pixel edges inside the square
        assert y0 <= ys.min() and ys.max() + 1 <= y0 + side
    assert boxes[:, 2].max() < 0.5 * 200  # a square around the object, not the union's
    assert within_limits(path, len(masks))


def test_an_object_weaving_fast_gets_a_path_that_keeps_it_large() -> None:
    """A 24 px square weaving up and down one and a half times while it crosses the frame: a
    path of degree 3 or less must hold it in a square about 3x its side along the whole
    weave; the cap (``MAX_DEGREE``) lets a higher degree follow it at about its own size,
    within the step and zoom limits (issue 53's flying duck)."""
    frames, side = 60, 24
    masks = np.zeros((frames, 200, 300), bool)
    for t in range(frames):
        x = 20 + round(200 * t / (frames - 1))
        y = 100 + round(20 * np.sin(3 * np.pi * t / (frames - 1)))
        masks[t, y - side // 2 : y + side // 2, x : x + side] = True
    path = follow_path(masks)
    assert path is not None and path.degree > 3 and within_limits(path, frames)
    assert path.frame_boxes(frames)[:, 2].mean() < 1.5 * side


def test_an_object_too_fast_for_a_tight_square_gets_one_just_large_enough() -> None:
    """A 30 px square moving 10 px a frame: a square of its own side with the margin (36 px)
    would move 0.28 of itself a frame, over MAX_STEP; the path takes the smallest square
    whose step is within the limit (40 px) instead of giving up or holding the whole trip."""
    masks = travelling_masks(frames=16)  # 150 px in 15 steps
    path = follow_path(masks)
    assert path is not None and within_limits(path, len(masks))
    sides = path.frame_boxes(len(masks))[:, 2]
    assert sides.max() <= 1.05 * 10 / MAX_STEP  # about the smallest the speed allows
    assert sides.min() >= 36  # and still around the object with its margin
    assert follow_path(np.zeros((3, 20, 20), bool)) is None  # nothing to follow


def test_the_covering_path_is_the_smallest_that_holds_every_frame() -> None:
    """An object that grows, then keeps its size, and stretches out in one frame: the degree-2
    path holds every frame and is smaller on average than a least-squares fit of the sides
    raised until it holds the worst frame (how the path was found before issue 53), which
    pays for the one stretched frame in all of them."""
    frames = 33
    masks = np.zeros((frames, 120, 200), bool)
    for t in range(frames):
        half = 16 + min(t, 16) // 2 + (5 if t == 4 else 0)
        masks[t, 60 - half : 60 + half, 100 - half : 100 + half] = True
    extents, present = object_boxes(masks)
    path = covering_path(extents, present, degree=2)
    assert path is not None
    needed = 1.2 * box_sides(extents)
    sides = path.frame_boxes(frames)[:, 2]
    assert np.all(sides >= needed - 1e-6)  # holds every frame
    times = np.linspace(0, 1, frames)
    fitted = np.polynomial.Polynomial.fit(times, needed, 2)(times)
    raised = fitted + (needed - fitted).max()
    assert sides.mean() < 0.92 * raised.mean()  # 57 px against 64


def test_a_square_larger_than_the_object_holds_it_in_the_middle() -> None:
    """An object growing from 20 to 60 px while it moves right, on a canvas of one side
    (B-splines): the square must be 72 px throughout, so while the object is small it could
    sit anywhere inside; the path keeps it in the middle (without the centring tie-break it
    sat 21 px off centre in the first frame)."""
    masks = np.zeros((24, 160, 260), bool)
    for t in range(24):
        half, x = 10 + round(20 * t / 23), 60 + 4 * t
        masks[t, 80 - half : 80 + half, x - half : x + half] = True
    path = follow_path(masks, fixed_side=True)
    assert path is not None
    boxes = path.frame_boxes(len(masks))
    extents, _ = object_boxes(masks)
    off_centre = boxes[:, :2] + boxes[:, 2:] / 2 - (extents[:, :2] + extents[:, 2:] + 1) / 2
    assert np.abs(off_centre).max() < 1.0


def test_with_b_splines_the_canvas_moves_but_keeps_its_side() -> None:
    path = follow_path(travelling_masks(grow=True), fixed_side=True)
    assert path is not None and not path.is_fixed and path.degree <= 3
    assert np.ptp(path.coefficients[:, 2]) == 0


def test_canvas_tracks_with_a_box_per_frame_round_trip(tmp_path: Path) -> None:
    boxes = np.column_stack([np.arange(4.0), np.zeros(4), np.full(4, 32.0)])
    positions = np.tile(np.array([[[15.5, 15.5]]], np.float32), (4, 1, 1))
    tracks = Tracks(positions, np.ones((4, 1), bool), 8.0, (32, 32), box=boxes)
    loaded = Tracks.load(tracks.save(tmp_path / "t.npz"))
    assert loaded == tracks and loaded.box == tracks.box
    video, _ = loaded.video_positions(np.arange(4), (100, 100))
    np.testing.assert_allclose(video[:, 0, 0], 15.5 + np.arange(4))  # each row its own box
    with pytest.raises(FormatError, match=r"one per frame \(4, 3\)"):
        Tracks(positions, np.ones((4, 1), bool), 8.0, (32, 32), box=boxes[:3])


@pytest.fixture(scope="module")
def followed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real run on the demo fish with --crop follow."""
    folder = tmp_path_factory.mktemp("follow")
    frames, masks = samples.write_demo_clip(folder / "clip", frames=12, size=96)
    result = CliRunner().invoke(
        cli,
        [
            "run",
            str(frames),
            "--masks",
            str(masks),
            "--crop",
            "follow",
            "--iterations",
            "4",
            "--size",
            "48",
            "--strokes",
            "4",
            "-o",
            str(folder / "run"),
            "-q",
        ],
    )
    assert result.exit_code == 0, result.output
    assert "canvas: follows the object" in result.output
    return folder


def test_a_followed_run_placed_in_the_video_is_exact_at_every_frame(followed: Path) -> None:
    animation = SketchAnimation.load(followed / "run" / "animation.dmt")
    path = CanvasPath.from_record(animation.metadata["canvas"]["path"])
    assert not path.is_fixed
    placed = in_video_frame(animation)
    for fps in (animation.fps, 30.0):  # the source frames, and another output rate
        t = animation.frame_times(fps)
        canvas_points = animation.control_points(t).astype(np.float64)
        boxes = path.boxes(t)[:, None, None, :]
        want = CanvasBox(boxes, animation.canvas_size[0]).to_video(canvas_points)
        assert np.abs(placed.control_points(t) - want).max() < 0.05


def test_a_followed_run_round_trips_and_evaluates(followed: Path) -> None:
    run = followed / "run"
    animation = SketchAnimation.load(run / "animation.dmt")
    again = SketchAnimation.load(animation.save(followed / "again.dmt"))
    assert again == animation
    tracks = Tracks.load(run / "tracks.npz")
    assert np.asarray(tracks.box).shape == (12, 3)
    evaluated = CliRunner().invoke(
        cli,
        [
            "eval",
            str(run / "animation.dmt"),
            "--video",
            str(followed / "clip" / "frames"),
            "--masks",
            str(followed / "clip" / "masks"),
            "--json",
        ],
    )
    assert evaluated.exit_code == 0, evaluated.output


@pytest.mark.parametrize("suffix", [".json", ".svg"])
def test_keyframes_fit_the_combined_motion_within_their_tolerance(
    followed: Path, suffix: str
) -> None:
    """Exported in the video frame, the Lottie and SVG files play the strokes carried along the
    canvas path (the canvas's motion and the strokes' together) within the tolerance."""
    from dmt_plugins.exporters.playback import play_lottie, play_svg

    out = followed / f"placed{suffix}"
    exporter = "lottie" if suffix == ".json" else "svg"
    result = CliRunner().invoke(
        cli,
        [
            "export",
            str(followed / "run" / "animation.dmt"),
            "--exporter",
            exporter,
            "--placement",
            "video",
            "-O",
            "exporter.tolerance=0.25",
            "-o",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    animation = SketchAnimation.load(followed / "run" / "animation.dmt")
    path = CanvasPath.from_record(animation.metadata["canvas"]["path"])
    t = animation.frame_times()
    boxes = path.boxes(t)[:, None, None, :]
    exact = CanvasBox(boxes, animation.canvas_size[0]).to_video(animation.control_points(t))
    played = (play_lottie if suffix == ".json" else play_svg)(out)
    assert played.points.shape == exact.shape
    assert np.abs(played.points - exact).max() <= 0.25 + 1e-3  # the file's rounding


def test_auto_follows_a_travelling_object_and_keeps_one_square_for_a_steady_one(caplog) -> None:
    import logging

    from dmt_core.pipeline.canvas.prepare import canvas_path
    from dmt_core.pipeline.settings.run_config import RunConfig

    travelling, steady = travelling_masks(), travelling_masks()[:1].repeat(24, axis=0)
    with caplog.at_level(logging.INFO, logger="dmt.pipeline"):
        assert not canvas_path(travelling, (200, 120), RunConfig()).is_fixed
        assert canvas_path(steady, (200, 120), RunConfig()).is_fixed
        assert canvas_path(travelling, (200, 120), RunConfig(crop="object")).is_fixed
    said = [r.getMessage() for r in caplog.records]
    assert said[0].startswith("canvas: follows the object, a path of degree")
    assert "averages 0.17 of the square around all its masks, under 0.6" in said[0]
    assert "not under 0.6" in said[1] and "(--crop object)" in said[2]


def test_auto_keeps_one_square_where_following_would_not_enlarge_the_object(caplog) -> None:
    """A small object that jumps from one side to the other every frame: a smooth path cannot
    follow it, and the square that holds it is about as large as the fixed one."""
    import logging

    from dmt_core.pipeline.canvas.prepare import canvas_path
    from dmt_core.pipeline.settings.run_config import RunConfig

    masks = np.zeros((24, 120, 200), bool)
    for t in range(24):
        x = 15 if t % 2 else 155  # from one side to the other every frame
        masks[t, 50:80, x : x + 30] = True
    assert follow_path(masks) is not None  # a path exists, within the limits
    with caplog.at_level(logging.INFO, logger="dmt.pipeline"):
        assert canvas_path(masks, (200, 120), RunConfig()).is_fixed
    assert "following would not make it larger" in caplog.records[0].getMessage()
