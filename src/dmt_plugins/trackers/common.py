"""What the builtin trackers share: frame ranges, resizing, streaming, query sampling."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Literal

import numpy as np

from dmt_core.data.frames import WHOLE, FrameRange
from dmt_core.data.video import Video
from dmt_core.errors import InputError
from dmt_core.plugin.options import option

#: Frames decoded at once when a clip has to be walked backwards (bounds memory; each chunk
#: costs one seek).
REVERSE_CHUNK = 32
#: Grid queries need a structure-tensor eigenvalue of at least this share of the frame's largest.
TEXTURE_FRACTION = 0.01


@dataclass(frozen=True)
class SamplingOptions:
    """The options every image-based builtin tracker shares (their Options extend these)."""

    points: int = option(
        2000, "query points to sample when none are given", minimum=1, maximum=10000
    )
    sampling: Literal["grid", "corners"] = option("grid", "query layout: jittered grid or corners")
    seed_frames: int = option(4, "frames the sampled queries are spread over", minimum=1)
    scale: float = option(1.0, "resize factor applied before tracking", minimum=0.05, maximum=4)
    seed: int = option(0, "seed of the query sampling")


@dataclass(frozen=True)
class Clip:
    """The part of a video a tracker works on.

    Attributes:
        video: the source.
        first, stop: frame range [first, stop) of the video.
        scale: resize factor applied to frames before tracking (positions are reported in the
            video's own pixels).
        normalise: give grey frames local contrast normalisation (see :func:`normalise_contrast`).
    """

    video: Video
    first: int
    stop: int
    scale: float
    normalise: bool = False

    @classmethod
    def of(
        cls,
        video: Video,
        frames: FrameRange = WHOLE,
        scale: float = 1.0,
        normalise: bool = False,
    ) -> Clip:
        first, end = frames.bounds(len(video), repr(str(video.path)))
        if not scale > 0:
            raise InputError(f"resize factor must be positive, got {scale}")
        return cls(video, first, end, float(scale), normalise)

    def __len__(self) -> int:
        return self.stop - self.first

    @property
    def size(self) -> tuple[int, int]:
        """(W, H) of the frames as tracked (after resizing)."""
        width, height = self.video.size
        return max(1, round(width * self.scale)), max(1, round(height * self.scale))

    def to_video(self, points: np.ndarray) -> np.ndarray:
        """Tracked coordinates -> the video's pixels (pixel centres at integers on both sides)."""
        return (points + 0.5) / self.scale - 0.5

    def to_clip(self, points: np.ndarray) -> np.ndarray:
        """The video's pixels -> tracked coordinates."""
        return (points + 0.5) * self.scale - 0.5

    def frame(self, local: int, grey: bool = True) -> np.ndarray:
        """Frame ``local`` of the clip (0 = ``first``), resized, as uint8 grey (or RGB)."""
        import cv2

        image = self.video.frame(self.first + local)
        if self.scale != 1.0:
            image = cv2.resize(image, self.size, interpolation=cv2.INTER_AREA)
        if not grey:
            return image
        image = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
        return normalise_contrast(image) if self.normalise else image

    def forward(self, grey: bool = True) -> Iterator[tuple[int, np.ndarray]]:
        """(local index, frame) from the first frame to the last, streamed."""
        for local in range(len(self)):
            yield local, self.frame(local, grey)

    def backward(self, grey: bool = True) -> Iterator[tuple[int, np.ndarray]]:
        """(local index, frame) from the last frame to the first, in forward-read chunks so a
        video file is decoded sequentially and at most ``REVERSE_CHUNK`` frames are held."""
        for end in range(len(self), 0, -REVERSE_CHUNK):
            start = max(0, end - REVERSE_CHUNK)
            chunk = [self.frame(local, grey) for local in range(start, end)]
            for local in range(end - 1, start - 1, -1):
                yield local, chunk[local - start]


def normalise_contrast(grey: np.ndarray, sigma: float = 3.0) -> np.ndarray:
    """uint8 image of (I - local mean) / local standard deviation (Gaussian window ``sigma``).

    Shading that changes as a surface turns towards or away from the light (flat-shaded renders,
    real lighting) breaks the brightness constancy flow and LK assume; after this, what remains is
    local structure. On the Fox renders it raised LK's delta_avg from 0.49 to 0.56 (Walk) and
    0.42 to 0.46 (Run); see docs/trackers.md.
    """
    import cv2

    image = grey.astype(np.float32)
    mean = cv2.GaussianBlur(image, (0, 0), sigma)
    spread = np.sqrt(cv2.GaussianBlur((image - mean) ** 2, (0, 0), sigma)) + 4.0
    return np.clip((image - mean) / spread * 40 + 128, 0, 255).astype(np.uint8)


def inside(points: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(N,) True where (x, y) points lie on the frame [-0.5, W - 0.5] x [-0.5, H - 0.5]."""
    width, height = size
    x, y = points[..., 0], points[..., 1]
    return (
        np.isfinite(x)
        & np.isfinite(y)
        & (x >= -0.5)
        & (x <= width - 0.5)
        & (y >= -0.5)
        & (y <= height - 0.5)
    )


def sample_queries(
    clip: Clip,
    count: int,
    seed_frames: int,
    method: str,
    masks: np.ndarray | None,
    rng: np.random.Generator,
) -> np.ndarray:
    """(N, 3) queries (t, x, y) in clip coordinates, spread over ``seed_frames`` frames.

    ``method`` is ``"grid"`` (a regular grid, jittered) or ``"corners"`` (Shi-Tomasi corners,
    topped up from the grid where a frame has too few). Either way only textured pixels are
    used (a tracker cannot follow plain paper). With ``masks`` (T, H, W) of the clip's frames in
    video pixels, queries are kept on the object only.
    """
    frames = np.unique(np.linspace(0, len(clip) - 1, max(1, seed_frames)).round().astype(int))
    per_frame = np.diff(np.linspace(0, count, len(frames) + 1).round().astype(int))
    rows = []
    for local, wanted in zip(frames, per_frame, strict=True):
        if wanted <= 0:
            continue
        points = _frame_queries(clip, int(local), int(wanted), method, masks, rng)
        if points is not None:
            rows.append(np.column_stack([np.full(len(points), local, np.float64), points]))
    if not rows:
        raise InputError("no query points could be placed (empty masks?)")
    return np.concatenate(rows).astype(np.float32)


def _frame_queries(
    clip: Clip,
    local: int,
    wanted: int,
    method: str,
    masks: np.ndarray | None,
    rng: np.random.Generator,
) -> np.ndarray | None:
    """(wanted, 2) query points (x, y) on frame ``local`` (see :func:`sample_queries`), or
    None where the frame has no textured pixel the masks allow."""
    import cv2

    allowed = None
    if masks is not None:
        mask = masks[local].astype(np.uint8)
        allowed = cv2.resize(mask, clip.size, interpolation=cv2.INTER_NEAREST) > 0
        if not allowed.any():
            return None
    candidates = []
    if method == "corners":
        found = cv2.goodFeaturesToTrack(
            clip.frame(local),
            wanted,
            0.001,
            3,
            mask=None if allowed is None else allowed.astype(np.uint8) * 255,
        )
        if found is not None:
            candidates.append(found.reshape(-1, 2))
    # Only textured places can be tracked: keep grid points where the structure tensor's
    # smaller eigenvalue is not negligible (plain background, flat paint are skipped).
    texture = cv2.cornerMinEigenVal(clip.frame(local), 5)
    textured = texture > TEXTURE_FRACTION * max(float(texture.max()), 1e-12)
    allowed = textured if allowed is None else allowed & textured
    if not allowed.any():
        return None
    candidates.append(_grid_points(allowed, wanted, rng))
    points = np.concatenate(candidates)[:wanted]
    if len(points) < wanted:
        # A small or ragged region holds fewer grid points than asked: top up at random.
        ys, xs = np.nonzero(allowed)
        pick = rng.integers(0, len(xs), wanted - len(points))
        extra = np.column_stack([xs[pick], ys[pick]]) + rng.uniform(-0.4, 0.4, (len(pick), 2))
        points = np.concatenate([points, extra])
    return points


def _grid_points(allowed: np.ndarray, wanted: int, rng: np.random.Generator) -> np.ndarray:
    """A jittered grid of about ``wanted`` points over the pixels ``allowed`` (H, W) holds, in
    random order."""
    height, width = allowed.shape
    step = max(1.0, np.sqrt(float(allowed.sum()) / max(1, wanted)))
    xs, ys = np.meshgrid(np.arange(step / 2, width, step), np.arange(step / 2, height, step))
    grid = np.stack([xs.ravel(), ys.ravel()], -1)
    grid = grid + rng.uniform(-step / 4, step / 4, grid.shape)
    grid = grid[inside(grid, (width, height))]
    ij = np.clip(grid.round().astype(int), 0, [width - 1, height - 1])
    grid = grid[allowed[ij[:, 1], ij[:, 0]]]
    return grid[rng.permutation(len(grid))]
