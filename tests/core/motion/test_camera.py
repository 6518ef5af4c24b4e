"""The camera's motion from tracks off the objects (dmt_core.motion.camera)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from dmt_core import Video, get_plugin
from dmt_core.errors import DmtError
from dmt_core.motion.camera import CAMERA_MODELS, apply, fit_camera, off_objects, transform
from dmt_core.testing.samples import write_scene_clip


def test_a_transform_is_recovered_through_outliers() -> None:
    """RANSAC: a third of the points moving on their own do not pull the fit."""
    rng = np.random.default_rng(0)
    source = rng.uniform(0, 200, (90, 2))
    truth = np.array([[1.05, 0.02, 3.0], [-0.01, 0.98, -2.0], [1e-5, -2e-5, 1.0]])
    target = apply(truth, source)
    target[:30] += rng.uniform(-20, 20, (30, 2))
    found = transform(source, target, "homography")
    grid = np.stack(np.meshgrid(np.arange(0, 200, 20.0), np.arange(0, 200, 20.0)), -1)
    assert np.abs(apply(found, grid) - apply(truth, grid)).max() < 1e-3
    shift = transform(source, source + np.array([4.0, -1.0]), "translation")
    np.testing.assert_allclose(shift[:2, 2], [4.0, -1.0])


def test_the_generated_scene_s_camera_is_followed(tmp_path: Path) -> None:
    """On the generated shot (a pan with a zoom, two objects moving on their own), tracks off
    the objects give the true camera within a pixel; a shift alone cannot follow the zoom."""
    frames, masks, camera = write_scene_clip(tmp_path, frames=12, size=96)
    video = Video.open(frames, fps=12)
    tracks = get_plugin("tracker", "lk", points=300).track(video)
    positions = tracks.video_positions(np.arange(len(video)), video.size)[0]
    labels = np.stack([cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in sorted(masks.iterdir())])
    assert set(np.unique(labels)) == {0, 1, 2}  # two objects, labelled
    background = off_objects(positions, labels)
    true = np.load(camera)["motion"]
    grid = np.stack(np.meshgrid(np.arange(0, 96, 8.0), np.arange(0, 96, 8.0)), -1)

    def drift(model: str) -> float:
        fit = fit_camera(positions, tracks.visible, background, model)
        np.testing.assert_allclose(fit[0], np.eye(3))
        return float(
            np.median(
                [
                    np.linalg.norm(apply(f, grid) - apply(t, grid), axis=-1).mean()
                    for f, t in zip(fit, true, strict=True)
                ]
            )
        )

    # The true camera is a similarity (0.14 px seen); the homography's extra freedom costs a
    # little on 12 frames of 96 px (0.34 seen); a shift alone misses the zoom (4.1 seen).
    assert drift("similarity") < 0.5 and drift("homography") < 0.75
    assert drift("translation") > 2.0


def test_points_on_or_near_an_object_are_not_the_background() -> None:
    masks = np.zeros((1, 20, 20), np.uint8)
    masks[0, 5:10, 5:10] = 2  # any label is an object
    points = np.array([[[7.0, 7.0], [11.0, 7.0], [15.0, 15.0], [np.nan, np.nan], [30.0, 1.0]]])
    assert off_objects(points, masks).tolist() == [[False, False, True, False, False]]


def test_too_few_shared_points_is_a_clear_error() -> None:
    positions = np.zeros((2, 5, 2))
    visible = np.ones((2, 5), bool)
    with pytest.raises(DmtError, match="frame 1 shares 5 background points"):
        fit_camera(positions, visible, visible, "similarity")
    with pytest.raises(ValueError, match="unknown camera model"):
        fit_camera(positions, visible, visible, "perspective")  # type: ignore[arg-type]
    assert CAMERA_MODELS[0] == "translation"
