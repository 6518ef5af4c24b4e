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
from dmt_core.motion.bezier import stroke_samples


def moving_points(frames: int, wobble: float = 0.0) -> np.ndarray:
    """(T, 1, 4, 2) a line moving right 1 px a frame, its x alternately +-wobble."""
    t = np.arange(frames)[:, None, None]
    base = np.array([[10.0, 20.0], [14.0, 20.0], [18.0, 20.0], [22.0, 20.0]])[None, None]
    points = np.repeat(base, frames, axis=0).astype(np.float64)
    points[..., 0] += t + wobble * (-1.0) ** t
    return points


def test_stroke_samples_lie_on_the_bezier() -> None:
    points = moving_points(2)
    samples = stroke_samples(points, per_segment=4)
    assert samples.shape == (2, 1, 5, 2)
    np.testing.assert_allclose(samples[0, 0, :, 0], [10, 13, 16, 19, 22])  # straight, uniform
    np.testing.assert_allclose(samples[:, 0, -1], points[:, 0, -1])


def test_smooth_motion_has_no_jitter_and_wobble_does() -> None:
    steady = stroke_samples(moving_points(10))
    assert metrics.jitter(steady) == pytest.approx((0.0, 0.0), abs=1e-9)
    assert metrics.popping(steady) == pytest.approx(1.0)
    wobbly = stroke_samples(moving_points(10, wobble=0.5))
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
    points = stroke_samples(moving_points(6))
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


def _two_parts(frames: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """Tracks of two parts, 16 each on a 4 x 4 grid of 2 px: one moving right 4 px a frame
    (around (20, 20)), one still (around (60, 60)). (T, 32, 2), all visible."""
    grid = np.stack(np.meshgrid(np.arange(4.0), np.arange(4.0)), -1).reshape(-1, 2) * 2
    steps = np.arange(frames, dtype=float)[:, None, None]
    fast = 17.0 + grid[None] + steps * np.array([4.0, 0.0])
    still = np.broadcast_to(57.0 + grid, (frames, 16, 2))
    return np.concatenate([fast, still], axis=1), np.ones((frames, 32), bool)


def test_compensated_popping_separates_pops_from_motion() -> None:
    """Strokes riding their part's tracks pop 0 px beyond them, whatever its speed; a stroke
    leaving its part by (3, 4) at one frame pops 5 px; a still stroke's point lying by the moving
    part (a leg crossing the body), or one wrong track, changes nothing; no usable track: NaN.
    (The single-nearest-track maximum gave 4 px and 36 px for those two.)"""
    positions, visible = _two_parts()
    frames = len(positions)
    motion = np.arange(frames, dtype=float)[:, None] * np.array([4.0, 0.0])  # (T, 2)
    on_fast = 18.0 + np.array([[0.0, 0.0], [1.0, 2.0], [3.0, 1.0], [2.0, 3.0]])  # K = 4
    on_still = 58.0 + np.array([[0.0, 0.0], [1.0, 2.0], [3.0, 1.0], [2.0, 3.0]])
    fast = on_fast[None] + motion[:, None]  # (T, K, 2)
    still = np.broadcast_to(on_still, (frames, 4, 2))
    points = np.stack([fast, still], axis=1)  # (T, S=2, K=4, 2)
    assert metrics.popping(points) == pytest.approx(4.0)
    assert metrics.popping_compensated(points, positions, visible) == pytest.approx(0.0)
    popped = points.copy()
    popped[3:, 0] += [3.0, 4.0]  # the moving stroke leaves its part by (3, 4) at frame 3
    assert metrics.popping_compensated(popped, positions, visible) == pytest.approx(5.0)
    hidden = visible.copy()
    hidden[3] = False  # the pop's frame pair has no track at both ends: not counted
    assert metrics.popping_compensated(popped, positions, hidden) == pytest.approx(0.0)
    crossing = points.copy()
    crossing[:, 1, 0] = [24.0, 20.0]  # a still point beside the moving part's tracks at first
    assert metrics.popping_compensated(crossing, positions, visible) == pytest.approx(0.0)
    wrong = positions.copy()
    wrong[4, 5] += [30.0, -20.0]  # one lk track jumps off the object at frame 4
    assert metrics.popping_compensated(points, wrong, visible) == pytest.approx(0.0)
    assert np.isnan(metrics.popping_compensated(points, positions, np.zeros((6, 32), bool)))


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

    from dmt_core.motion.fitting import fit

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
    return json.loads(result.stdout)  # notes (on stderr) are left out


def test_eval_tells_smooth_from_shaky(clip_and_animation: Path) -> None:
    extra = ("--tracks", str(clip_and_animation / "tracks.npz"))
    smooth = evaluate_cli(clip_and_animation, "smooth", *extra)
    shaky = evaluate_cli(clip_and_animation, "shaky", *extra)
    assert set(smooth) >= {
        "jitter",
        "jitter_p95",
        "popping",
        "popping_compensated",
        "flicker",
        "flicker_compensated",
        "track_error",
        "edge_chamfer",
        "edge_precision",
        "encoder_similarity",
    }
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


def test_eval_shape_measures_need_masks(clip_and_animation: Path, tmp_path: Path) -> None:
    """With the bar's masks, the stroke along its top edge draws that edge (a share of the
    outline), nothing outside and no dot; a line has no spread. Without masks: none."""
    import cv2

    masks = tmp_path / "masks"
    masks.mkdir()
    for t in range(8):
        mask = np.zeros((64, 64), np.uint8)
        mask[28:36, 10 + 2 * t : 40 + 2 * t] = 255
        cv2.imwrite(str(masks / f"{t:03d}.png"), mask)
    found = evaluate_cli(clip_and_animation, "smooth", "--masks", str(masks), "--no-encoder")
    assert found["ink_outside"] == 0.0 and found["dots"] == 0 and found["crossings"] == 0.0
    assert 0.3 < found["outline_coverage"] < 0.5  # the top edge: 30 of the outline's 72 px
    assert found["spread"] < 0.05
    unmasked = evaluate_cli(clip_and_animation, "smooth", "--no-encoder")
    assert unmasked["spread"] is None and unmasked["dots"] is None
