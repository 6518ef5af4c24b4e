"""The shape drawing the offline encoder is shown (dmt_core.pipeline.initialisation.drawing),
strokes laid along it (dmt_core.pipeline.initialisation.initialise.shape_strokes), and which targets
a run uses."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from dmt_cli.main import cli
from dmt_core import Tracks
from dmt_core.pipeline.initialisation.drawing import (
    outline_polylines,
    shape_drawing,
    structure_lines,
)
from dmt_core.pipeline.initialisation.initialise import initial_coefficients, shape_strokes
from dmt_core.testing import samples

SIZE = 128


def disc(radius: float = 40.0) -> np.ndarray:
    y, x = np.mgrid[:SIZE, :SIZE]
    return (x - 64) ** 2 + (y - 64) ** 2 <= radius**2


def textured_disc() -> np.ndarray:
    """(S, S, 3) a grey disc covered in fine noise (texture), split by a dark band (structure)."""
    rng = np.random.default_rng(0)
    frame = np.full((SIZE, SIZE, 3), 255, np.uint8)
    noise = rng.integers(120, 200, size=(SIZE, SIZE, 1)).repeat(3, axis=2).astype(np.uint8)
    frame[disc()] = noise[disc()]
    frame[62:67, 20:108][disc()[62:67, 20:108]] = 20
    return frame


def test_a_disc_has_one_closed_outline_and_a_whole_frame_none() -> None:
    (line,) = outline_polylines(disc())
    np.testing.assert_array_equal(line[0], line[-1])
    length = np.linalg.norm(np.diff(line, axis=0), axis=1).sum()
    assert length == pytest.approx(2 * np.pi * 40, rel=0.1)
    assert outline_polylines(np.ones((SIZE, SIZE), bool)) == []  # the frame's edge is not drawn
    cut = disc()
    cut[:, :64] = False
    cut[:, :1] = True  # a sliver on the left edge: still never drawn along the edge
    assert all((line[:, 0] > 0).all() for line in outline_polylines(cut))


def test_the_drawing_keeps_outline_and_structure_and_drops_texture() -> None:
    frame, mask = textured_disc(), disc()
    lines = structure_lines(frame, mask)
    assert lines[55:75, 40:90].any()  # the band's edges are structure
    texture = lines & ~np.isin(np.arange(SIZE), range(55, 75))[:, None]
    assert texture.sum() < 0.01 * mask.sum()  # the noise is not
    drawing = shape_drawing(frame, mask)
    assert drawing.shape == (SIZE, SIZE, 3) and drawing.dtype == np.uint8
    ink = drawing[..., 0] < 128
    assert ink[64, 23:25].any() and ink[24:26, 64].any()  # the outline, left and top
    assert not ink[:10].any()  # white outside the object
    assert not (shape_drawing(frame, np.zeros_like(mask)) < 255).any()


def grid_tracks(frames: int = 3) -> Tracks:
    grid = np.stack(np.meshgrid(np.arange(4, SIZE, 8), np.arange(4, SIZE, 8)), -1).reshape(-1, 2)
    positions = np.stack([grid + np.array([t, 0]) for t in range(frames)]).astype(np.float32)
    return Tracks(positions, np.ones(positions.shape[:2], bool), 10, (SIZE, SIZE))


def test_strokes_spread_along_the_outline_and_follow_their_tracks() -> None:
    tracks = grid_tracks()
    motion = np.zeros((SIZE, SIZE), np.float32)
    rng = np.random.default_rng(0)
    chosen, offsets = shape_strokes(tracks, textured_disc(), disc(), motion, 8, rng, 0.5)[0]
    assert chosen.shape == (8, 4) and offsets.shape == (8, 4, 2)
    controls = tracks.positions[0][chosen] + offsets  # where the control points start
    ends = controls[:, [0, 3]].reshape(-1, 2) - 64
    radius = np.linalg.norm(ends, axis=1)
    # On the outline (r = 40) or the band through the middle; most on the outline.
    on_outline = np.abs(radius - 40) < 3
    assert on_outline.mean() > 0.5
    angles = np.arctan2(ends[on_outline, 1], ends[on_outline, 0])
    assert len(np.unique(np.floor((angles + np.pi) / (np.pi / 2)))) == 4  # all four quadrants
    coefficients = initial_coefficients(tracks, chosen, offsets, 2, "bernstein")
    # Each control point moves with its own track: 1 px right a frame, exactly.
    np.testing.assert_allclose(
        coefficients[..., -1, :] - coefficients[..., 0, :],
        np.broadcast_to([2.0, 0.0], (8, 4, 2)),
        atol=1e-6,
    )


def comb() -> np.ndarray:
    """(S, S) bool: a bar with three thin teeth hanging from it (an animal's legs)."""
    mask = np.zeros((SIZE, SIZE), bool)
    mask[20:40, 8:120] = True
    for x in (10, 59, 108):
        mask[40:120, x : x + 10] = True
    return mask


def test_shape_strokes_hug_the_outline_around_thin_parts() -> None:
    """Few strokes on an outline with legs: each cubic is shortened until it keeps within
    FIT_TOLERANCE of its piece of outline, instead of cutting across between the legs."""
    from dmt_core.pipeline.initialisation.drawing import object_size
    from dmt_core.pipeline.initialisation.initialise import FIT_TOLERANCE

    tracks, mask = grid_tracks(), comb()
    motion = np.zeros((SIZE, SIZE), np.float32)
    plain = np.full((SIZE, SIZE, 3), 128, np.uint8)
    chosen, offsets = shape_strokes(tracks, plain, mask, motion, 3, np.random.default_rng(0), 0)[0]
    controls = tracks.positions[0][chosen] + offsets
    u = np.linspace(0, 1, 32)[:, None]
    basis = np.hstack([(1 - u) ** 3, 3 * u * (1 - u) ** 2, 3 * u**2 * (1 - u), u**3])
    curve = np.einsum("uk,skc->suc", basis, controls).reshape(-1, 2)
    (outline,) = outline_polylines(mask)
    gaps = np.linalg.norm(curve[:, None] - outline[None], axis=2).min(axis=1)
    assert gaps.max() <= FIT_TOLERANCE * object_size(mask) + 0.5  # one fit: 11 px off


def test_no_mask_no_shape_strokes() -> None:
    motion = np.zeros((SIZE, SIZE), np.float32)
    empty = np.zeros((SIZE, SIZE), bool)
    rng = np.random.default_rng(0)
    assert shape_strokes(grid_tracks(), textured_disc(), empty, motion, 4, rng, 0.5) is None


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    return samples.write_demo_clip(tmp_path_factory.mktemp("clip"), frames=6, size=96)


@pytest.mark.parametrize(
    ("args", "targets"),
    [
        ((), "drawings"),
        (("--targets", "frames"), "frames"),
        (("--init", "density", "--targets", "drawings"), "drawings"),
    ],
)
def test_run_records_its_targets(clip, tmp_path: Path, args: tuple, targets: str) -> None:
    frames, masks = clip
    out = tmp_path / "out"
    fast = ["--iterations", "2", "--strokes", "4", "--size", "64", "-q", "--exporter", "dmt"]
    result = CliRunner().invoke(
        cli, ["run", str(frames), "--fps", "8", "--masks", str(masks), "-o", str(out), *fast, *args]
    )
    assert result.exit_code == 0, result.output
    record = json.loads((out / "run.json").read_text())
    assert record["targets"] == targets
