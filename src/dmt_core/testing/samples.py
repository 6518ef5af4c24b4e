"""Small, deterministic sample inputs (contract tests, demos): a clip, its masks, an animation.

The clip shows a textured square sliding right on a grey ground, so trackers have corners to
follow and maskers have an object to find.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from dmt_core.data.animation import SketchAnimation

SAMPLE_SIZE = (64, 48)  # (W, H)
SAMPLE_FRAMES = 8
SAMPLE_FPS = 8.0
SQUARE = 16  # side of the moving square in pixels
STEP = 2  # pixels the square moves per frame


def square_origin(frame: int) -> tuple[int, int]:
    """Top-left (x, y) of the square in ``frame``."""
    return 12 + STEP * frame, 16


def square_corners(num_frames: int = SAMPLE_FRAMES) -> np.ndarray:
    """(T, 4, 2) float32 exact (x, y) of the square's corner pixels in each frame (top-left,
    top-right, bottom-left, bottom-right): the truth a tracker is checked against."""
    rows = []
    for t in range(num_frames):
        x, y = square_origin(t)
        s = SQUARE - 1
        rows.append([[x, y], [x + s, y], [x, y + s], [x + s, y + s]])
    return np.array(rows, np.float32)


def sample_frames(
    num_frames: int = SAMPLE_FRAMES, size: tuple[int, int] = SAMPLE_SIZE
) -> np.ndarray:
    """(T, H, W, 3) uint8 RGB frames of the sliding square."""
    width, height = size
    rng = np.random.default_rng(0)
    texture = rng.integers(0, 256, size=(SQUARE, SQUARE, 3), dtype=np.uint8)
    frames = np.full((num_frames, height, width, 3), 128, dtype=np.uint8)
    for t in range(num_frames):
        x, y = square_origin(t)
        frames[t, y : y + SQUARE, x : x + SQUARE] = texture
    return frames


def sample_masks(
    num_frames: int = SAMPLE_FRAMES, size: tuple[int, int] = SAMPLE_SIZE
) -> np.ndarray:
    """(T, H, W) bool masks of the square in each sample frame."""
    width, height = size
    masks = np.zeros((num_frames, height, width), dtype=bool)
    for t in range(num_frames):
        x, y = square_origin(t)
        masks[t, y : y + SQUARE, x : x + SQUARE] = True
    return masks


def write_sample_video(folder: Path, num_frames: int = SAMPLE_FRAMES) -> Path:
    """Write the sample frames as ``folder/00000.png ...`` and return ``folder``."""
    import cv2

    folder.mkdir(parents=True, exist_ok=True)
    for t, frame in enumerate(sample_frames(num_frames)):
        cv2.imwrite(str(folder / f"{t:05d}.png"), cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    return folder


def write_sample_masks(folder: Path, num_frames: int = SAMPLE_FRAMES) -> Path:
    """Write the sample masks as 0/255 PNGs ``folder/00000.png ...`` and return ``folder``."""
    import cv2

    folder.mkdir(parents=True, exist_ok=True)
    for t, mask in enumerate(sample_masks(num_frames)):
        cv2.imwrite(str(folder / f"{t:05d}.png"), mask.astype(np.uint8) * 255)
    return folder


def sample_animation(
    strokes: int = 3,
    degree: int = 3,
    canvas_size: tuple[int, int] = SAMPLE_SIZE,
    duration: float = 1.0,
    fps: float = SAMPLE_FPS,
) -> SketchAnimation:
    """A small animation: ``strokes`` single-segment cubics drifting across the canvas."""
    width, height = canvas_size
    rng = np.random.default_rng(1)
    start = rng.uniform((0.2 * width, 0.2 * height), (0.8 * width, 0.8 * height), (strokes, 4, 2))
    drift = rng.uniform(-0.1, 0.1, (strokes, 1, 2)) * np.array([width, height])
    ramp = np.linspace(0.0, 1.0, degree + 1)[None, None, :, None]
    coefficients = (start[:, :, None, :] + ramp * drift[:, :, None, :]).astype(np.float32)
    frames = max(1, round(duration * fps))
    widths = np.linspace(1.5, 2.5, frames, dtype=np.float32)[:, None].repeat(strokes, axis=1)
    return SketchAnimation(coefficients, widths, canvas_size, duration, fps)


def loop_animation(
    strokes: int = 8,
    count: int = 7,
    canvas_size: tuple[int, int] = (200, 160),
    fps: float = 10,
    reach: float = 25,
) -> SketchAnimation:
    """A one-second seamless loop: ``strokes`` single-segment cubics 3-5 px wide whose control
    points wander in the periodic basis (``count`` coefficients, up to ``reach`` px from their
    place)."""
    plain = sample_animation(strokes=strokes, degree=0, canvas_size=canvas_size, fps=fps)
    wobble = np.random.default_rng(4).uniform(-reach, reach, (strokes, 4, count, 2))
    coefficients = (plain.coefficients + wobble).astype(np.float32)
    widths = np.full((1, strokes), 4.0, np.float32)  # a loop's widths end as they start
    return SketchAnimation(coefficients, widths, canvas_size, 1.0, fps, "periodic")


def stroke_scene(kind: str, strokes: int, size: int) -> Any:
    """Single-cubic strokes (S, 4, 2) in pixels on a ``size`` x ``size`` canvas, by the recipe
    of the diffvg reference scenes (``torch.Generator().manual_seed(0)``):

    - ``"uniform"``: all control points uniform over the canvas (long strokes across it);
    - ``"clipasso"``: a random start, then three steps of +-2.5% of the canvas (CLIPasso's
      initial layout: strokes a few pixels long).

    The coordinates follow diffvg's convention (pixel (i, j) spans [i, i + 1)); subtract 0.5
    for dmt's (pixel centres at integers).
    """
    import torch

    generator = torch.Generator().manual_seed(0)
    if kind == "uniform":
        return torch.rand(strokes, 4, 2, generator=generator) * size
    if kind != "clipasso":
        raise ValueError(f"unknown scene kind {kind!r}; known: uniform, clipasso")
    result = []
    for _ in range(strokes):
        point = torch.rand(2, generator=generator)
        stroke = [point]
        for _ in range(3):
            point = point + 0.05 * (torch.rand(2, generator=generator) - 0.5)
            stroke.append(point)
        result.append(torch.stack(stroke))
    return torch.stack(result) * size


def contour_sketch(image: np.ndarray, contours: int = 12) -> np.ndarray:
    """A sparse line drawing of an RGB uint8 image: its ``contours`` longest Canny edge contours
    drawn 1 px wide in black on white (uint8 RGB, same size)."""
    import cv2

    grey = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    edges = cv2.Canny(cv2.GaussianBlur(grey, (5, 5), 1.2), 50, 150)
    found, _ = cv2.findContours(edges, cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    longest = sorted(found, key=lambda c: cv2.arcLength(c, False), reverse=True)[:contours]
    canvas = np.full_like(image, 255)
    cv2.polylines(canvas, longest, False, (0, 0, 0), 1, cv2.LINE_AA)
    return canvas


def hand_misalign(
    image: np.ndarray,
    rng: np.random.Generator,
    shift: float = 8.0,
    turn_degrees: float = 4.0,
    scale: tuple[float, float] = (0.93, 1.0),
) -> np.ndarray:
    """``image`` moved as a hand would misplace a drawing: shifted up to ``shift`` px, turned up
    to ``turn_degrees`` and scaled within ``scale``, on a white ground."""
    import cv2

    height, width = image.shape[:2]
    matrix = cv2.getRotationMatrix2D(
        (width / 2, height / 2), rng.uniform(-turn_degrees, turn_degrees), rng.uniform(*scale)
    )
    matrix[:, 2] += rng.uniform(-shift, shift, 2)
    return cv2.warpAffine(image, matrix, (width, height), borderValue=(255, 255, 255))


def object_crop(
    frame: np.ndarray, mask: np.ndarray, size: int = 224, margin: float = 0.1
) -> np.ndarray:
    """The object of ``frame`` on white: mask applied, a square around it (``margin`` of its
    side added), resized to ``size``."""
    import cv2

    ys, xs = np.nonzero(mask)
    if len(xs) == 0:
        raise ValueError("empty mask")
    on_white = np.where(mask[..., None], frame, 255).astype(np.uint8)
    side = int(max(np.ptp(xs), np.ptp(ys)) * (1 + 2 * margin)) + 1
    cx, cy = (xs.min() + xs.max()) // 2, (ys.min() + ys.max()) // 2
    padded = cv2.copyMakeBorder(
        on_white, side, side, side, side, cv2.BORDER_CONSTANT, value=(255, 255, 255)
    )
    x0, y0 = cx - side // 2 + side, cy - side // 2 + side
    return cv2.resize(
        padded[y0 : y0 + side, x0 : x0 + side], (size, size), interpolation=cv2.INTER_AREA
    )


def write_demo_clip(folder: Path, frames: int = 24, size: int = 256) -> tuple[Path, Path]:
    """Write a generated clip (a textured fish swimming across, its tail beating) as
    ``folder/frames/*.png`` and its exact masks as ``folder/masks/*.png``; returns both folders.

    Made in code, so the demo needs no data file and no licence."""
    import cv2

    frame_dir, mask_dir = folder / "frames", folder / "masks"
    frame_dir.mkdir(parents=True, exist_ok=True)
    mask_dir.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(7)
    texture = cv2.GaussianBlur(rng.uniform(0, 255, (size, size)).astype(np.float32), (0, 0), 2.5)
    texture = (texture - texture.min()) / (np.ptp(texture) + 1e-6)
    for t in range(frames):
        phase = 2 * np.pi * t / frames
        cx = size * (0.3 + 0.4 * t / max(1, frames - 1))
        cy = size * (0.5 + 0.06 * np.sin(phase))
        mask = np.zeros((size, size), np.uint8)
        body = cv2.ellipse2Poly(
            (int(cx), int(cy)), (int(size * 0.2), int(size * 0.1)), 0, 0, 360, 5
        )
        wag = size * 0.08 * np.sin(2 * phase)
        tail = np.array(
            [
                [cx - size * 0.17, cy],
                [cx - size * 0.33, cy - size * 0.1 + wag],
                [cx - size * 0.33, cy + size * 0.1 + wag],
            ]
        ).astype(np.int32)
        cv2.fillPoly(mask, [body, tail], 1)
        eye = (int(cx + size * 0.12), int(cy - size * 0.02))
        shade = (60 + 140 * np.roll(texture, t * 2, axis=1))[..., None] * np.array([0.9, 0.6, 0.3])
        image = np.where(mask[..., None] > 0, shade, 255).astype(np.uint8)
        cv2.polylines(image, [body, tail], True, (40, 30, 20), 2, cv2.LINE_AA)
        cv2.circle(image, eye, max(2, size // 60), (10, 10, 10), -1, cv2.LINE_AA)
        cv2.imwrite(str(frame_dir / f"{t:05d}.png"), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(mask_dir / f"{t:05d}.png"), mask * 255)
    return frame_dir, mask_dir


def write_loop_clip(
    folder: Path, frames: int = 20, period: int = 14, size: int = 96
) -> tuple[Path, Path]:
    """Write a clip that loops: a textured disc circling in place, back where it started after
    ``period`` frames (frame ``period`` equals frame 0), as ``folder/frames/*.png`` and its
    exact masks as ``folder/masks/*.png``; returns both folders."""
    import cv2

    frame_dir, mask_dir = folder / "frames", folder / "masks"
    frame_dir.mkdir(parents=True, exist_ok=True)
    mask_dir.mkdir(parents=True, exist_ok=True)
    radius = size // 5
    rng = np.random.default_rng(3)
    texture = rng.integers(0, 256, (2 * radius, 2 * radius, 3), dtype=np.uint8)
    texture = cv2.GaussianBlur(texture, (0, 0), 1.5)
    disc = np.zeros((2 * radius, 2 * radius), np.uint8)
    cv2.circle(disc, (radius, radius), radius - 1, 1, -1)
    for t in range(frames):
        phase = 2 * np.pi * t / period
        x = round(size / 2 + 0.15 * size * np.cos(phase)) - radius
        y = round(size / 2 + 0.15 * size * np.sin(phase)) - radius
        image = np.full((size, size, 3), 255, np.uint8)
        mask = np.zeros((size, size), np.uint8)
        window = image[y : y + 2 * radius, x : x + 2 * radius]
        window[disc > 0] = texture[disc > 0]
        mask[y : y + 2 * radius, x : x + 2 * radius] = disc
        cv2.imwrite(str(frame_dir / f"{t:05d}.png"), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(mask_dir / f"{t:05d}.png"), mask * 255)
    return frame_dir, mask_dir


def write_rolling_ball_clip(folder: Path, frames: int = 24, size: int = 160) -> tuple[Path, Path]:
    """Write a clip of a small, fast, spinning object that is briefly hidden (what loses masks
    and fools point tracks on a user's clip): a textured ball rolling across textured grass, its
    surface sliding round under its outline, passing behind a tree trunk, as
    ``folder/frames/*.png``, and the exact masks of what is seen of it as
    ``folder/masks/*.png``; returns both folders."""
    import cv2

    frame_dir, mask_dir = folder / "frames", folder / "masks"
    frame_dir.mkdir(parents=True, exist_ok=True)
    mask_dir.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(11)
    grass = cv2.GaussianBlur(rng.uniform(0, 1, (size, size)).astype(np.float32), (0, 0), 1.2)
    background = (grass[..., None] * np.array([60, 140, 50]) + np.array([20, 50, 20])).astype(
        np.uint8
    )
    radius = size // 10
    surface = cv2.GaussianBlur(rng.uniform(0, 1, (2 * radius, 8 * radius)), (0, 0), 1.0)
    yy, xx = np.mgrid[:size, :size]
    trunk = (xx >= int(0.55 * size)) & (xx < int(0.55 * size) + radius)
    bark = (90 + 40 * np.sin(yy / 3.0))[..., None] * np.array([0.8, 0.55, 0.35])
    speed = 0.6 * size / max(1, frames - 1)  # across most of the frame
    for t in range(frames):
        cx, cy = 0.2 * size + speed * t, 0.6 * size
        ball = (xx - cx) ** 2 + (yy - cy) ** 2 <= radius**2
        spin = round(2 * speed * t) % surface.shape[1]  # the surface slides round it
        rows = np.clip((yy - cy + radius).astype(int), 0, 2 * radius - 1)
        columns = ((xx - cx + radius).astype(int) - spin) % surface.shape[1]
        shade = 255 * (0.25 + 0.75 * surface[rows, columns])
        image = np.where(ball[..., None], shade[..., None], background)
        image = np.where(trunk[..., None], bark, image).astype(np.uint8)
        seen = ball & ~trunk
        cv2.imwrite(str(frame_dir / f"{t:05d}.png"), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(mask_dir / f"{t:05d}.png"), seen.astype(np.uint8) * 255)
    return frame_dir, mask_dir


#: The generated scene's world (what the camera pans over) is this many times the frame's side.
SCENE_WORLD = 2


def scene_camera(frames: int, size: int) -> np.ndarray:
    """(T, 2, 3) the generated scene's camera per frame: the affine map from world pixels to
    frame pixels, a pan to the right and down with a slow zoom in (what a real shot does)."""
    cameras = []
    for t in range(frames):
        share = t / max(1, frames - 1)
        scale = 1.0 + 0.15 * share
        cx, cy = size * (0.7 + 0.6 * share), size * (0.9 + 0.2 * share)  # the world point centred
        cameras.append([[scale, 0.0, size / 2 - scale * cx], [0.0, scale, size / 2 - scale * cy]])
    return np.array(cameras, np.float64)


def scene_motion(cameras: np.ndarray) -> np.ndarray:
    """(T, 3, 3) the background's motion from frame 0 to each frame (frame 0's pixel -> frame
    t's) of ``cameras`` (T, 2, 3), as :func:`dmt_core.motion.camera.fit_camera` returns it."""
    full = np.concatenate([cameras, np.tile([[[0.0, 0.0, 1.0]]], (len(cameras), 1, 1))], axis=1)
    return full @ np.linalg.inv(full[0])


def _scene_world(size: int, rng: np.random.Generator) -> np.ndarray:
    """(S x SCENE_WORLD)^2 RGB world: sky, a horizon, houses with windows, a road with its
    markings; structure lines to draw and texture to track."""
    import cv2

    side = size * SCENE_WORLD
    grain = cv2.GaussianBlur(rng.uniform(0, 1, (side, side)).astype(np.float32), (0, 0), 1.5)
    world = (150 + 60 * grain)[..., None] * np.array([0.75, 0.85, 1.0])  # sky
    horizon = int(0.5 * side)
    world[horizon:] = (90 + 70 * grain[horizon:])[..., None] * np.array([0.55, 0.65, 0.4])
    for left in range(int(0.05 * side), side - size // 4, size // 3):
        width, height = size // 4, int(size * (0.25 + 0.2 * rng.uniform()))
        top = horizon - height
        colour = rng.uniform(120, 230, 3)
        world[top:horizon, left : left + width] = colour * (
            0.85 + 0.3 * grain[top:horizon, left : left + width, None]
        )
        for wy in range(top + 6, horizon - 8, 14):
            for wx in range(left + 5, left + width - 8, 12):
                world[wy : wy + 6, wx : wx + 5] = (40, 50, 70)
    road = int(0.62 * side)
    world[road : road + size // 5] = 70 + 20 * grain[road : road + size // 5, :, None]
    for x in range(0, side, size // 6):
        world[road + size // 10 - 1 : road + size // 10 + 2, x : x + size // 12] = 235
    return np.clip(world, 0, 255).astype(np.uint8)


def write_scene_clip(folder: Path, frames: int = 24, size: int = 160) -> tuple[Path, Path, Path]:
    """Write a generated shot: a camera panning and zooming over a street (houses, a horizon,
    a road), with two objects moving on their own (a textured fish, a ball), as
    ``folder/frames/*.png``; their masks as ``folder/masks/*.png`` labelling each object's
    pixels by its number (1: the fish, 2: the ball; 0: the background, as DAVIS 2017 and most
    annotation tools write them); and the true camera as ``folder/camera.npz`` (``cameras``
    (T, 2, 3) world -> frame, ``motion`` (T, 3, 3) frame 0 -> frame t). Returns the frames
    and masks folders and the camera file."""
    import cv2

    frame_dir, mask_dir = folder / "frames", folder / "masks"
    frame_dir.mkdir(parents=True, exist_ok=True)
    mask_dir.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(5)
    world = _scene_world(size, rng)
    cameras = scene_camera(frames, size)
    skin = cv2.GaussianBlur(rng.uniform(0, 1, (size, size)).astype(np.float32), (0, 0), 2.0)
    for t, camera in enumerate(cameras):
        image = cv2.warpAffine(world, camera, (size, size), flags=cv2.INTER_LINEAR)
        labels = np.zeros((size, size), np.uint8)
        share = t / max(1, frames - 1)
        fish = cv2.ellipse2Poly(
            (int(size * (0.2 + 0.5 * share)), int(size * 0.35)),
            (size // 7, size // 14),
            0,
            0,
            360,
            5,
        )
        cv2.fillPoly(labels, [fish], 1)
        ball = (int(size * (0.8 - 0.45 * share)), int(size * (0.7 - 0.1 * np.sin(np.pi * share))))
        cv2.circle(labels, ball, size // 12, 2, -1)
        shade = (70 + 160 * np.roll(skin, 3 * t, axis=1))[..., None]
        image = np.where((labels == 1)[..., None], shade * np.array([1.0, 0.55, 0.2]), image)
        image = np.where((labels == 2)[..., None], shade * np.array([0.3, 0.4, 1.0]), image)
        image = image.astype(np.uint8)
        cv2.polylines(image, [fish], True, (40, 25, 10), 2, cv2.LINE_AA)
        cv2.imwrite(str(frame_dir / f"{t:05d}.png"), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(mask_dir / f"{t:05d}.png"), labels)
    camera_file = folder / "camera.npz"
    np.savez(camera_file, cameras=cameras, motion=scene_motion(cameras))
    return frame_dir, mask_dir, camera_file
