"""The evaluation measures (docs/metrics.md) on cases with known answers, and `dmt eval`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from dmt_cli.main import cli
from dmt_core import SketchAnimation, Tracks
from dmt_core.evaluation import metrics


def moving_points(frames: int, wobble: float = 0.0) -> np.ndarray:
    """(T, 1, 4, 2) a line moving right 1 px a frame, its x alternately +-wobble."""
    t = np.arange(frames)[:, None, None]
    base = np.array([[10.0, 20.0], [14.0, 20.0], [18.0, 20.0], [22.0, 20.0]])[None, None]
    points = np.repeat(base, frames, axis=0).astype(np.float64)
    points[..., 0] += t + wobble * (-1.0) ** t
    return points


def test_stroke_samples_lie_on_the_bezier() -> None:
    points = moving_points(2)
    samples = metrics.stroke_samples(points, per_segment=4)
    assert samples.shape == (2, 1, 5, 2)
    np.testing.assert_allclose(samples[0, 0, :, 0], [10, 13, 16, 19, 22])  # straight, uniform
    np.testing.assert_allclose(samples[:, 0, -1], points[:, 0, -1])


def test_smooth_motion_has_no_jitter_and_wobble_does() -> None:
    steady = metrics.stroke_samples(moving_points(10))
    assert metrics.jitter(steady) == pytest.approx((0.0, 0.0), abs=1e-9)
    assert metrics.popping(steady) == pytest.approx(1.0)
    wobbly = metrics.stroke_samples(moving_points(10, wobble=0.5))
    mean, p95 = metrics.jitter(wobbly)
    assert mean == pytest.approx(2.0) and p95 == pytest.approx(2.0)  # |+-0.5 -+ 1 +-0.5| = 2
    assert metrics.popping(wobbly) == pytest.approx(2.0)


def test_flicker_and_its_motion_compensation() -> None:
    ink = np.ones((3, 32, 32))
    for t in range(3):
        ink[t, 10:20, 5 + 3 * t : 10 + 3 * t] = 0  # a block moving 3 px right per frame
    assert metrics.flicker(ink) == pytest.approx(2 * 10 * 3 / 1024)
    grid = np.stack(np.meshgrid(np.arange(0, 32, 4), np.arange(0, 32, 4)), -1).reshape(-1, 2)
    positions = np.stack([grid + np.array([3 * t, 0]) for t in range(3)]).astype(np.float64)
    visible = np.ones(positions.shape[:2], bool)
    assert metrics.compensated_flicker(ink, positions, visible) < 0.1 * metrics.flicker(ink)
    still = np.stack([grid] * 3).astype(np.float64)
    assert metrics.compensated_flicker(ink, still, visible) == pytest.approx(metrics.flicker(ink))


def test_track_error_is_zero_for_strokes_riding_the_tracks() -> None:
    points = metrics.stroke_samples(moving_points(6))
    track = np.stack([[[12.0 + t, 21.0], [40.0, 40.0]] for t in range(6)])
    visible = np.ones((6, 2), bool)
    assert metrics.track_error(points, track, visible) == pytest.approx(0.0, abs=1e-9)
    drifting = track.copy()
    drifting[:, 0, 1] += np.arange(6)  # the track goes down 1 px a frame, the strokes do not
    error = metrics.track_error(points, drifting, visible)
    assert error == pytest.approx(
        np.mean([abs(t - i) for i in range(6) for t in range(6) if t != i])
    )
    assert np.isnan(metrics.track_error(points, track, np.zeros((6, 2), bool)))


def test_compensated_popping_separates_pops_from_motion() -> None:
    """Points riding fast tracks pop 0 px beyond them, whatever their speed; a jump of 5 px off
    the nearest track's motion is 5 px; a still point beside a still track is not carried."""
    steps = np.arange(6)[:, None]
    fast = np.stack([12.0 + 4 * steps[:, 0], np.full(6, 20.0)], -1)  # (T, 2): 4 px a frame
    still = np.tile([50.0, 50.0], (6, 1))
    positions = np.stack([fast, still], axis=1)  # (T, N=2, 2)
    visible = np.ones((6, 2), bool)
    offsets = np.array([[0.0, 2.0], [1.0, -1.0], [1.0, 1.0]])
    points = np.stack([fast, fast, still], axis=1)[:, None] + offsets  # (T, S=1, K=3, 2)
    assert metrics.popping(points) == pytest.approx(4.0)
    assert metrics.popping_compensated(points, positions, visible) == pytest.approx(0.0)
    popped = points.copy()
    popped[3:, 0, 1] += [3.0, 4.0]  # one point leaves its track by (3, 4) at frame 3
    assert metrics.popping_compensated(popped, positions, visible) == pytest.approx(5.0)
    hidden = visible.copy()
    hidden[3] = False  # the pop's frame pair has no track at both ends: not counted
    assert metrics.popping_compensated(popped, positions, hidden) == pytest.approx(0.0)
    assert np.isnan(metrics.popping_compensated(points, positions, np.zeros((6, 2), bool)))


def test_edge_fidelity_on_and_off_the_edge() -> None:
    edges = np.zeros((40, 40), bool)
    edges[20, 5:35] = True
    on = edges.copy()
    off = np.roll(edges, 6, axis=0)
    chamfer, precision = metrics.edge_fidelity(on, edges)
    assert chamfer == 0 and precision == 1
    chamfer, precision = metrics.edge_fidelity(off, edges)
    assert chamfer == pytest.approx(6, abs=0.1) and precision == 0
    assert np.isnan(metrics.edge_fidelity(np.zeros_like(edges), edges)[0])


@pytest.fixture(scope="module")
def clip_and_animation(tmp_path_factory: pytest.TempPathFactory):
    """A drawn clip (a dark bar sliding right 2 px a frame) and two animations of it: strokes
    on the bar that slide with it, and the same strokes shaking."""
    import cv2

    folder = tmp_path_factory.mktemp("bar")
    frames = folder / "frames"
    frames.mkdir()
    for t in range(8):
        image = np.full((64, 64, 3), 255, np.uint8)
        image[28:36, 10 + 2 * t : 40 + 2 * t] = 40
        cv2.imwrite(str(frames / f"{t:03d}.png"), image)
    line = np.array([[10.0, 28.0], [20.0, 28.0], [30.0, 28.0], [39.0, 28.0]])
    coefficients = np.zeros((1, 4, 2, 2))
    coefficients[0, :, 0] = line
    coefficients[0, :, 1] = line + np.array(
        [14.0, 0]
    )  # linear Bernstein: 2 px a frame over 8 frames
    widths = np.full((2, 1), 1.5)
    smooth = SketchAnimation(coefficients, widths, (64, 64), duration=1.0, fps=8)
    shaky_coefficients = np.zeros((1, 4, 8, 2))
    t = np.linspace(0, 1, 8)
    import torch

    from dmt_core.fitting import fit

    shake = np.where(np.arange(8) % 2, 1.5, -1.5)[:, None, None]
    path = line[None] + 14 * t[:, None, None] + shake  # (T, P, 2)
    samples = torch.from_numpy(path.transpose(1, 0, 2).copy())
    shaky_coefficients[0] = fit(torch.from_numpy(t), samples, 7, method="interp").numpy()
    shaky = SketchAnimation(shaky_coefficients, widths, (64, 64), duration=1.0, fps=8)
    for name, animation in (("smooth", smooth), ("shaky", shaky)):
        animation.save(folder / f"{name}.dmt")
    grid = np.stack(np.meshgrid(np.arange(12, 40, 4), [30.0, 34.0]), -1).reshape(-1, 2)
    tracks = Tracks(
        np.stack([grid + np.array([2.0 * t, 0]) for t in range(8)]).astype(np.float32),
        np.ones((8, len(grid)), bool),
        8,
        (64, 64),
    )
    tracks.save(folder / "tracks.npz")
    return folder


def evaluate_cli(folder: Path, name: str, *extra: str) -> dict:
    args = ["eval", str(folder / f"{name}.dmt"), "--video", str(folder / "frames"), "--fps", "8"]
    result = CliRunner().invoke(cli, [*args, "--json", *extra])
    assert result.exit_code == 0, result.output
    return json.loads(result.output)


def test_eval_tells_smooth_from_shaky(clip_and_animation: Path) -> None:
    extra = ("--tracks", str(clip_and_animation / "tracks.npz"))
    smooth = evaluate_cli(clip_and_animation, "smooth", *extra)
    shaky = evaluate_cli(clip_and_animation, "shaky", *extra)
    assert set(smooth) >= {
        "jitter", "jitter_p95", "popping", "popping_compensated", "flicker",
        "flicker_compensated", "track_error",
        "edge_chamfer", "edge_precision", "encoder_similarity",
    }  # fmt: skip
    assert smooth["frames"] == 8
    assert smooth["jitter"] < 0.05 and shaky["jitter"] > 2
    assert shaky["popping"] > smooth["popping"]
    assert smooth["track_error"] < 0.5 < shaky["track_error"]
    assert smooth["popping_compensated"] < shaky["popping_compensated"]
    assert smooth["flicker_compensated"] < smooth["flicker"]
    # The stroke draws the bar's top edge only: precise, but its other edges stay far.
    assert smooth["edge_precision"] > 0.9 and smooth["edge_chamfer"] < shaky["edge_chamfer"]
    assert 0 < smooth["encoder_similarity"] <= 1


def test_eval_table_and_errors(clip_and_animation: Path, tmp_path: Path) -> None:
    folder = clip_and_animation
    base = ["eval", str(folder / "smooth.dmt"), "--fps", "8", "-q", "--no-encoder"]
    table = CliRunner().invoke(cli, [*base, "--video", str(folder / "frames")])
    assert table.exit_code == 0 and "temporal jitter" in table.output
    short = tmp_path / "short"
    short.mkdir()
    for path in sorted((folder / "frames").iterdir())[:3]:
        (short / path.name).write_bytes(path.read_bytes())
    result = CliRunner().invoke(cli, [*base, "--video", str(short)])
    assert result.exit_code == 1 and "has 3 frames" in result.output
    result = CliRunner().invoke(cli, [*base, "--video", str(tmp_path / "none")])
    assert result.exit_code != 0 and "Traceback" not in result.output
