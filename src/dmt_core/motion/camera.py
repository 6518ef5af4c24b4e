"""The camera's motion from point tracks off the objects: how the background moves, frame by
frame, as one transform a frame (what background strokes follow in a scene run).

Each frame's step from the frame before is fitted robustly (RANSAC: points on something that
moves on its own are outliers) to the background points the two share, and the steps are
chained from frame 0. Fitted to frame 0 directly instead, a frame's step is the difference of
two fits against an ever smaller shared view, and follows the next frame's edges worse on
every DAVIS clip measured (benchmarks/camera.py, docs/pipeline.md "Scene"). The model is one
of :data:`CAMERA_MODELS`, from a shift alone to a full homography.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from dmt_core.errors import DmtError
from dmt_core.shape_checks import check_shape

CameraModel = Literal["translation", "similarity", "affine", "homography"]
#: The camera models, fewest degrees of freedom first.
CAMERA_MODELS: tuple[CameraModel, ...] = ("translation", "similarity", "affine", "homography")
#: The fewest background points a transform is fitted to (RANSAC wants several times the
#: model's minimum of 1 to 4 points).
MIN_POINTS = 12
#: How far (pixels) a point may be from where the transform puts it and still count as the
#: background's (RANSAC's reprojection threshold).
INLIER_PX = 1.5


def fit_camera(
    positions: np.ndarray,
    visible: np.ndarray,
    background: np.ndarray,
    model: CameraModel = "homography",
) -> np.ndarray:
    """(T, 3, 3) the background's motion: each frame's transform taking frame 0's pixels to
    its own (the identity at frame 0).

    Args:
        positions: (T, N, 2) tracked points, pixels.
        visible: (T, N) where each point is seen.
        background: (T, N) where each point lies on the background (off every object's mask).
        model: one of :data:`CAMERA_MODELS`.

    Raises:
        DmtError: a frame shares fewer than :data:`MIN_POINTS` background points with the
            frame before it.
    """
    bound = check_shape(positions, ("T", "N", 2), "positions")
    check_shape(visible, ("T", "N"), "visible", bound)
    check_shape(background, ("T", "N"), "background", bound)
    if model not in CAMERA_MODELS:
        raise ValueError(f"unknown camera model {model!r}; models: {', '.join(CAMERA_MODELS)}")
    usable = np.asarray(visible, bool) & np.asarray(background, bool)
    usable &= np.isfinite(positions).all(axis=-1)
    motion = np.tile(np.eye(3), (bound["T"], 1, 1))
    for t in range(1, bound["T"]):
        shared = usable[t - 1] & usable[t]
        if shared.sum() < MIN_POINTS:
            raise DmtError(
                f"frame {t} shares {int(shared.sum())} background points with frame {t - 1} "
                f"(at least {MIN_POINTS} are needed to follow the camera): track more points"
            )
        step = transform(positions[t - 1, shared], positions[t, shared], model)
        motion[t] = step @ motion[t - 1]
    return motion


def transform(source: np.ndarray, target: np.ndarray, model: CameraModel) -> np.ndarray:
    """(3, 3) the ``model`` transform taking (K, 2) ``source`` points to ``target``, fitted
    robustly (outliers: points on something else)."""
    import cv2

    source, target = source.astype(np.float64), target.astype(np.float64)
    if model == "translation":
        shift = np.median(target - source, axis=0)  # robust to up to half outliers
        return np.array([[1, 0, shift[0]], [0, 1, shift[1]], [0, 0, 1]], np.float64)
    if model == "homography":
        found, _ = cv2.findHomography(source, target, cv2.RANSAC, INLIER_PX)
    else:
        estimate = cv2.estimateAffinePartial2D if model == "similarity" else cv2.estimateAffine2D
        affine, _ = estimate(source, target, method=cv2.RANSAC, ransacReprojThreshold=INLIER_PX)
        found = None if affine is None else np.vstack([affine, [0, 0, 1]])
    if found is None:
        raise DmtError(f"no {model} fits the {len(source)} background points")
    return np.asarray(found, np.float64)


def apply(motion: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(..., 2) ``points`` moved by the (3, 3) transform ``motion``."""
    flat = np.asarray(points, np.float64).reshape(-1, 2)
    moved = np.concatenate([flat, np.ones((len(flat), 1))], axis=1) @ motion.T
    return (moved[:, :2] / moved[:, 2:]).reshape(np.shape(points))


#: How far (pixels) a point must be from every object's mask to count as the background's: an
#: object's outline moves with the object, not the camera.
MASK_MARGIN = 3


def off_objects(positions: np.ndarray, masks: np.ndarray) -> np.ndarray:
    """(T, N) where each of ``positions`` (T, N, 2) lies in its frame, at least
    :data:`MASK_MARGIN` pixels off the (T, H, W) object ``masks`` (any non-zero label)."""
    import cv2

    bound = check_shape(positions, ("T", "N", 2), "positions")
    check_shape(masks, (bound["T"], "H", "W"), "masks")
    kernel = np.ones((2 * MASK_MARGIN + 1,) * 2, np.uint8)
    height, width = masks.shape[1:]
    found = np.zeros(positions.shape[:2], bool)
    for t, mask in enumerate(masks):
        near = cv2.dilate((mask > 0).astype(np.uint8), kernel) > 0
        xy = np.nan_to_num(positions[t], nan=-1.0).round().astype(int)
        inside = (xy[:, 0] >= 0) & (xy[:, 0] < width) & (xy[:, 1] >= 0) & (xy[:, 1] < height)
        found[t, inside] = ~near[xy[inside, 1], xy[inside, 0]]
    return found
