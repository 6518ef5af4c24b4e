"""Which camera model follows a clip's background (issue 55): each model of
:data:`dmt_core.motion.camera.CAMERA_MODELS` fitted to ``lk`` tracks off the true object masks.

- generated: the scene clip of :func:`dmt_core.testing.samples.write_scene_clip`, whose camera
  is known: the median over frames of the median drift (px) of a grid of frame pixels moved by
  the fitted motion against the true one.
- DAVIS: no true camera, so the measure the issue states: each frame's background edges (Canny
  off the dilated masks) moved by the fitted frame-to-frame motion, their chamfer (px) to the
  next frame's background edges (mean, each capped), median over frame pairs; ``still`` (no
  motion) beside it.

    python benchmarks/camera.py [--clips bear,car-roundabout] [--output FILE.json]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from scipy.ndimage import map_coordinates

from dmt_core import Video, get_plugin
from dmt_core.motion.camera import CAMERA_MODELS, apply, fit_camera, off_objects
from dmt_core.testing.samples import write_scene_clip

DATA = Path(__file__).resolve().parents[2] / "shared/data/davis"
#: A background edge farther than this (px) from the next frame's is one that came into view or
#: left it, not the camera's error.
CAP = 5.0
CLIPS = ("bear", "car-roundabout", "car-shadow", "paragliding", "parkour", "dog", "blackswan")


def tracked(frames: Path, masks: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Video-pixel positions, visibility and the off-object flags of ``lk`` tracks over the
    whole frame."""
    video = Video.open(frames, fps=12)
    tracks = get_plugin("tracker", "lk").track(video)
    positions = tracks.video_positions(np.arange(len(video)), video.size)[0]
    return positions, tracks.visible, off_objects(positions, masks)


def read_masks(folder: Path) -> np.ndarray:
    return np.stack(
        [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in sorted(folder.glob("*.png"))]
    )


def generated() -> dict[str, float]:
    with tempfile.TemporaryDirectory() as scratch:
        frames, masks, camera = write_scene_clip(Path(scratch))
        true = np.load(camera)["motion"]
        positions, visible, background = tracked(frames, read_masks(masks))
    ys, xs = np.mgrid[0:160:8, 0:160:8]
    grid = np.stack([xs.ravel(), ys.ravel()], -1).astype(np.float64)
    drift = {}
    for model in CAMERA_MODELS:
        fit = fit_camera(positions, visible, background, model)
        per_frame = [
            np.median(np.linalg.norm(apply(f, grid) - apply(t, grid), axis=-1))
            for f, t in zip(fit, true, strict=True)
        ]
        drift[model] = round(float(np.median(per_frame)), 3)
    return drift


def background_edges(frame: np.ndarray, mask: np.ndarray) -> np.ndarray:
    grey = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    edges = cv2.Canny(cv2.GaussianBlur(grey, (5, 5), 1.2), 50, 150) > 0
    near = cv2.dilate((mask > 0).astype(np.uint8), np.ones((15, 15), np.uint8)) > 0
    return edges & ~near


def chamfer_after(edges: np.ndarray, following: np.ndarray, step: np.ndarray) -> float:
    """Mean distance (px, each capped at :data:`CAP`: edges that come into view or leave) of
    ``edges`` moved by ``step`` to the ``following`` edges, read bilinearly at the moved
    points."""
    distance = cv2.distanceTransform(
        (~following).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE
    )
    ys, xs = np.nonzero(edges)
    moved = apply(step, np.stack([xs, ys], -1).astype(np.float64)).astype(np.float32)
    height, width = following.shape
    inside = (
        (moved[:, 0] >= 0)
        & (moved[:, 0] <= width - 1)
        & (moved[:, 1] >= 0)
        & (moved[:, 1] <= height - 1)
    )
    moved = moved[inside]
    found = map_coordinates(distance, [moved[:, 1], moved[:, 0]], order=1)
    return float(np.minimum(found, CAP).mean())


def davis(name: str) -> dict[str, float]:
    folder = DATA / name
    masks = read_masks(folder / "masks")
    frames = [cv2.imread(str(p)) for p in sorted((folder / "frames").glob("*.jpg"))]
    positions, visible, background = tracked(folder / "frames", masks)
    edges = [background_edges(f, m) for f, m in zip(frames, masks, strict=True)]
    scores = {}
    fits = {m: fit_camera(positions, visible, background, m) for m in CAMERA_MODELS}
    fits["still"] = np.tile(np.eye(3), (len(frames), 1, 1))
    for model, motion in fits.items():
        pairs = [
            chamfer_after(edges[t], edges[t + 1], motion[t + 1] @ np.linalg.inv(motion[t]))
            for t in range(len(frames) - 1)
        ]
        scores[model] = round(float(np.median(pairs)), 3)
    return scores


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", default=",".join(CLIPS))
    parser.add_argument("--output", type=Path, default=Path("benchmarks/results/camera.json"))
    args = parser.parse_args()
    started = time.perf_counter()
    result = {"benchmark": "camera", "generated_drift_px": generated(), "davis_chamfer_px": {}}
    print("generated", result["generated_drift_px"], flush=True)
    for name in args.clips.split(","):
        result["davis_chamfer_px"][name] = davis(name)
        print(name, result["davis_chamfer_px"][name], flush=True)
    result["seconds"] = round(time.perf_counter() - started, 1)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
