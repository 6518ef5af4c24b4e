"""The ``files`` masker: black and white masks, and masks whose values label objects."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image

from dmt_core import Video, get_plugin
from dmt_core.testing.samples import write_scene_clip


@pytest.fixture(scope="module")
def scene(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, np.ndarray]:
    frames, masks, _ = write_scene_clip(tmp_path_factory.mktemp("scene"), frames=4, size=64)
    labels = np.stack([cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in sorted(masks.iterdir())])
    return frames, masks, labels


def test_label_masks_give_every_object_or_the_one_asked_for(scene) -> None:
    """Values 1, 2 (as DAVIS 2017 and annotation tools write them) are objects, not levels
    below the black and white threshold; ``label`` picks one."""
    frames, masks, labels = scene
    video = Video.open(frames, fps=8)
    every = get_plugin("masker", "files", folder=str(masks)).masks(video)
    np.testing.assert_array_equal(every, labels > 0)
    ball = get_plugin("masker", "files", folder=str(masks), label=2).masks(video)
    np.testing.assert_array_equal(ball, labels == 2)
    assert ball.any() and not (ball & (labels == 1)).any()


def test_palette_masks_are_read_by_their_indices(scene, tmp_path: Path) -> None:
    """A palette PNG's colours are not its labels: DAVIS 2017's object 1 is dark red."""
    frames, _, labels = scene
    palette = [0, 0, 0, 128, 0, 0, 0, 128, 0] + [0] * (3 * 253)
    for index, values in enumerate(labels):
        image = Image.fromarray(values, mode="P")
        image.putpalette(palette)
        image.save(tmp_path / f"{index:05d}.png")
    video = Video.open(frames, fps=8)
    fish = get_plugin("masker", "files", folder=str(tmp_path), label=1).masks(video)
    np.testing.assert_array_equal(fish, labels == 1)


def test_black_and_white_masks_keep_their_threshold(tmp_path: Path, scene) -> None:
    frames, _, labels = scene
    for index, values in enumerate(labels):
        soft = np.where(values == 1, 200, np.where(values == 2, 100, 0)).astype(np.uint8)
        cv2.imwrite(str(tmp_path / f"{index:05d}.png"), soft)
    video = Video.open(frames, fps=8)
    found = get_plugin("masker", "files", folder=str(tmp_path)).masks(video)
    np.testing.assert_array_equal(found, labels == 1)  # 100 is under the threshold (127)


def test_a_labelled_keyframe_is_every_object(scene) -> None:
    """A keyframe to propagate (``--mask``, ``--masks`` with some frames) may be a label
    image too: its objects together, not an empty mask under the threshold."""
    from dmt_plugins.maskers.keyframes import read_mask

    _, masks, labels = scene
    first = sorted(masks.iterdir())[0]
    np.testing.assert_array_equal(read_mask(first, (64, 64)), labels[0] > 0)
