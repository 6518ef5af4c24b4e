"""The object's colours on a keyframe (dmt_plugins.maskers.appearance) and how propagation
uses them to find an object whose corners it lost."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from click.testing import CliRunner

from dmt_cli.main import cli
from dmt_core import Video
from dmt_core.testing.maskers import region_j
from dmt_plugins.maskers.appearance import MARGIN, ColourModel, relocated
from dmt_plugins.maskers.propagate import PropagatingMasker

RED = (230, 40, 40)


def disc(centre: tuple[int, int], radius: int = 14, size: tuple[int, int] = (160, 120)):
    """(H, W) bool disc of ``radius`` at ``centre`` (x, y) on a ``size`` (W, H) frame."""
    yy, xx = np.mgrid[: size[1], : size[0]]
    return (xx - centre[0]) ** 2 + (yy - centre[1]) ** 2 <= radius**2


def panning_clip(frames: int = 12, pan: int = 4, speed: int = 6):
    """(frames, H, W, 3) uint8 RGB and (frames, H, W) bool: a plain red disc moving right by
    ``speed`` px a frame before a fine texture (low in red) panning left by ``pan``: every
    corner in the disc's mask is the background's, so motion alone follows the background."""
    rng = np.random.default_rng(0)
    width, height = 160, 120
    texture = (rng.random((height, width + pan * frames, 3)) * 255).astype(np.uint8)
    texture = cv2.GaussianBlur(texture, (3, 3), 0)
    texture[..., 0] //= 3
    images, masks = [], []
    for index in range(frames):
        image = texture[:, pan * index : pan * index + width].copy()
        mask = disc((30 + speed * index, height // 2))
        image[mask] = RED
        images.append(image)
        masks.append(mask)
    return np.stack(images), np.stack(masks)


def test_objectness_is_positive_on_the_object_and_negative_around_it() -> None:
    images, masks = panning_clip()
    colours = ColourModel.learn(images[0], masks[0])
    later = colours.objectness(images[5])
    assert later[masks[5]].min() > 0 and np.median(later[~masks[5]]) < 0


def test_a_mask_moves_onto_the_object_within_reach_and_stays_when_on_it() -> None:
    images, masks = panning_clip()
    colours = ColourModel.learn(images[0], masks[0])
    objectness = colours.objectness(images[2])  # the disc 12 px right of frame 0's
    assert region_j(relocated(masks[0], objectness, reach=14), masks[2]) == 1.0
    assert (relocated(masks[2], objectness, reach=14) == masks[2]).all()
    too_far = colours.objectness(images[8])  # 48 px away, out of reach and of the ring's
    assert (relocated(masks[0], too_far, reach=8) == masks[0]).all()


def test_a_change_of_light_over_everything_does_not_move_a_mask() -> None:
    """Every colour new (the frame darkened): the object stands out nowhere, more than
    ``MARGIN`` better nowhere, and the mask stays where motion put it."""
    images, masks = panning_clip()
    colours = ColourModel.learn(images[0], masks[0])
    dark = colours.objectness((images[2] // 4).astype(np.uint8))
    assert np.ptp(dark) < MARGIN
    assert (relocated(masks[1], dark, reach=14) == masks[1]).all()


def test_propagation_finds_an_object_whose_corners_are_the_background(tmp_path: Path) -> None:
    """Frame 0's mask propagated with ``dmt mask``: with the colours, J 1 on every frame;
    without them (``-O masker.reach=0``, an option of the masker ``--mask`` chooses), the
    mask follows the panning texture off the disc."""
    images, masks = panning_clip()
    frames = tmp_path / "frames"
    frames.mkdir()
    for index, image in enumerate(images):
        cv2.imwrite(str(frames / f"{index:05d}.png"), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    first = tmp_path / "first.png"
    cv2.imwrite(str(first), masks[0].astype(np.uint8) * 255)
    found = {}
    for reach in ("0.5", "0"):
        out = tmp_path / f"masks-{reach}"
        args = ["mask", str(frames), "--mask", str(first), "-O", f"masker.reach={reach}"]
        result = CliRunner().invoke(cli, [*args, "-o", str(out), "-q"])
        assert result.exit_code == 0, result.output
        found[reach] = np.stack([cv2.imread(str(p), 0) > 127 for p in sorted(out.iterdir())])
    assert min(region_j(f, t) for f, t in zip(found["0.5"], masks, strict=True)) > 0.95
    assert region_j(found["0"][-1], masks[-1]) < 0.2  # what the colours are for
    blind = PropagatingMasker(PropagatingMasker.Options(first=first, reach=0.0))
    np.testing.assert_array_equal(blind.masks(Video.open(frames)), found["0"])
    args = ["mask", str(frames), "--mask", str(first), "-O", "masker.reach=9"]
    refused = CliRunner().invoke(cli, [*args, "-o", str(tmp_path / "no"), "-q"])
    assert refused.exit_code == 2 and "'reach' must be <= 2.0" in refused.output
    assert not (tmp_path / "no").exists()


def test_a_mask_left_behind_is_put_back_where_the_object_s_points_went() -> None:
    """A chain's mask stuck where the disc was (frame 8's mask is frame 0's) while the points
    followed from the keyframe went on with it: the keyframe's mask moved by those points
    replaces it; where the points say so but the colours do not (the disc is still there),
    the mask stays."""
    from dmt_plugins.maskers.propagate import KeyPoints

    images, masks = panning_clip()
    ys, xs = np.nonzero(masks[0] & ~np.roll(masks[0], 3, axis=0))  # points of the disc
    start = np.column_stack([xs, ys])[::4].astype(np.float32)
    positions = np.stack([start + np.array([6.0 * t, 0]) for t in range(len(images))])
    visible = np.ones(positions.shape[:2], bool)
    points = KeyPoints(masks[0], positions, visible)
    masker = PropagatingMasker()
    colours = ColourModel.learn(images[0], masks[0])
    held = points.held(masks[0], 8, 0.5, images[8], masker, colours)
    assert region_j(masks[0], masks[8]) == 0.0 and region_j(held, masks[8]) > 0.9
    assert (points.held(masks[8], 8, 0.5, images[8], masker, colours) == masks[8]).all()
    still = KeyPoints(masks[0], positions, visible)  # the points moved, the disc did not
    assert (still.held(masks[0], 8, 0.5, images[0], masker, colours) == masks[0]).all()
