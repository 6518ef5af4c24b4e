"""The ``onnx`` tracker: a learned point tracker exported to ONNX, run in sliding windows.

Model contract (what a CoTracker-style export must look like; docs/trackers.md shows how to
export CoTracker3 to it):

- inputs, in any order, told apart by rank: a video window, float32 (1, T, 3, H, W), RGB in
  [0, 255]; and queries, float32 (1, N, 3), rows (t, x, y) with t the frame within the window and
  (x, y) in the window's pixels, pixel centres at integers;
- outputs, told apart by rank: tracks, float32 (1, T, N, 2), and visibility, (1, T, N), bool or a
  probability (visible above 0.5).

T, H and W may be fixed in the file (then they are used) or dynamic (then ``window`` and
``input_size`` options give them). The clip is cut into windows of T frames every ``step`` frames;
each window gets every point that has started, queried at the window's first frame from the
previous window's estimate (the tracks are carried forward), and the estimate for each frame is
taken from the latest window that saw it past its overlap. Frames and tracks stay in host
memory; the model only ever sees one window. Points are tracked backwards from their query
frame by the same procedure on the reversed clip.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from dmt_core.data.frames import WHOLE, FrameRange
from dmt_core.data.tracks import Tracks
from dmt_core.data.video import Video
from dmt_core.errors import InputError, PluginError
from dmt_core.plugin.interfaces import BaseTracker
from dmt_core.plugin.options import option
from dmt_core.progress import ProgressCallback, ProgressStage
from dmt_plugins.onnx_session import cpu_session
from dmt_plugins.trackers.common import Clip, SamplingOptions, inside
from dmt_plugins.trackers.lk import prepare_queries


@dataclass(frozen=True)
class OnnxTrackerOptions(SamplingOptions):
    model: Path | None = option(
        None, "the ONNX tracker file (see docs/trackers.md for its contract)"
    )
    window: int = option(16, "frames per window (when the file does not fix it)", minimum=2)
    step: int = option(8, "frames between window starts", minimum=1)
    input_size: tuple[int, int] | None = option(
        None, "model input W,H when the file leaves it open (none: the video's)"
    )
    threads: int = option(0, "onnxruntime intra-op threads (0: its default)", minimum=0)


@dataclass(frozen=True)
class ModelSignature:
    """Names and fixed sizes of a checked tracker model."""

    video: str
    queries: str
    tracks: str
    visibility: str
    window: int | None
    height: int | None
    width: int | None


def inspect_model(session: Any, path: Path) -> ModelSignature:
    """Check the model's declared inputs and outputs against the contract; say what is wrong."""
    where = f"ONNX tracker {str(path)!r}"
    inputs, outputs = session.get_inputs(), session.get_outputs()

    def describe(items: list[Any]) -> str:
        return ", ".join(f"{i.name} {i.shape}" for i in items)

    by_rank_in = {len(i.shape): i for i in inputs}
    by_rank_out = {len(o.shape): o for o in outputs}
    if len(inputs) != 2 or set(by_rank_in) != {5, 3}:
        raise PluginError(
            f"{where} must take a video (1, T, 3, H, W) and queries (1, N, 3); it takes: "
            f"{describe(inputs)}"
        )
    if len(outputs) != 2 or set(by_rank_out) != {4, 3}:
        raise PluginError(
            f"{where} must return tracks (1, T, N, 2) and visibility (1, T, N); it returns: "
            f"{describe(outputs)}"
        )
    video, queries = by_rank_in[5], by_rank_in[3]
    tracks, visibility = by_rank_out[4], by_rank_out[3]
    for item, expected in ((video, "tensor(float)"), (queries, "tensor(float)")):
        if item.type != expected:
            raise PluginError(f"{where}: input {item.name} must be float32, declared {item.type}")

    def fixed(value: Any) -> int | None:
        return value if isinstance(value, int) and value > 0 else None

    problems = []
    if fixed(video.shape[2]) not in (None, 3):
        problems.append(f"video channels must be 3, declared {video.shape[2]}")
    if fixed(queries.shape[2]) not in (None, 3):
        problems.append(f"queries must have 3 columns (t, x, y), declared {queries.shape[2]}")
    if fixed(tracks.shape[3]) not in (None, 2):
        problems.append(f"tracks must end in 2 (x, y), declared {tracks.shape[3]}")
    if problems:
        raise PluginError(f"{where}: " + "; ".join(problems))
    return ModelSignature(
        video.name,
        queries.name,
        tracks.name,
        visibility.name,
        fixed(video.shape[1]),
        fixed(video.shape[3]),
        fixed(video.shape[4]),
    )


class OnnxTracker(BaseTracker):
    """A user's ONNX point tracker in sliding windows (see the module for the contract)."""

    name: ClassVar[str] = "onnx"
    summary: ClassVar[str] = (
        "a learned point tracker (CoTracker-style ONNX export) in sliding windows"
    )
    Options: ClassVar[type] = OnnxTrackerOptions

    def validate(self) -> None:
        """Open and check the model (before a command creates its outputs)."""
        self._session()

    def _session(self) -> tuple[Any, ModelSignature]:
        """The opened, checked model (opened once per instance)."""
        if "_opened" not in self.__dict__:
            self.__dict__["_opened"] = self._open()
        return self.__dict__["_opened"]

    def _open(self) -> tuple[Any, ModelSignature]:
        path = self.options.model
        if path is None:
            raise InputError(
                "tracker 'onnx' needs its model: -O tracker.model=PATH.onnx; the file's contract "
                "and a CoTracker3 export recipe are in docs/trackers.md"
            )
        if not Path(path).is_file():
            raise InputError(f"ONNX tracker {str(path)!r} does not exist")
        session = cpu_session(path, f"ONNX tracker {str(path)!r}", self.options.threads)
        return session, inspect_model(session, Path(path))

    def track(
        self,
        video: Video,
        frames: FrameRange = WHOLE,
        queries: np.ndarray | None = None,
        masks: np.ndarray | None = None,
        progress: ProgressCallback | None = None,
    ) -> Tracks:
        o = self.options
        session, signature = self._session()
        clip = Clip.of(video, frames, o.scale)
        query = prepare_queries(clip, queries, masks, o.points, o.seed_frames, o.sampling, o.seed)
        window = signature.window or o.window
        step = min(o.step, window - 1) if window > 1 else 1
        width, height = clip.size
        model_size = (
            signature.width or (o.input_size or clip.size)[0],
            signature.height or (o.input_size or clip.size)[1],
        )
        runner = _WindowRunner(session, signature, window, clip.size, model_size)
        length, count = len(clip), len(query)
        starts = query[:, 0].astype(int)
        windows = _window_starts(length, window, step)
        positions = np.full((length, count, 2), np.nan, np.float32)
        visible = np.zeros((length, count), bool)
        moments = np.arange(length)[:, None]
        with ProgressStage(progress, "tracking", total=2 * len(windows)) as stage:
            ahead = _track_direction(
                clip.forward(grey=False),
                length,
                query[:, 1:],
                starts,
                runner,
                windows,
                window - step,
                stage,
            )
            behind = _track_direction(
                clip.backward(grey=False),
                length,
                query[:, 1:],
                length - 1 - starts,
                runner,
                windows,
                window - step,
                stage,
            )
            behind = (behind[0][::-1], behind[1][::-1])  # walking order -> clip order
            for (found, seen), mine in ((ahead, moments >= starts), (behind, moments <= starts)):
                positions = np.where(mine[..., None], found, positions)
                visible = np.where(mine, seen, visible)
        visible &= inside(positions, (width, height)) & np.isfinite(positions).all(-1)
        return Tracks(clip.to_video(positions), visible, video.fps, video.size, clip.first)


def _window_starts(frames: int, window: int, step: int) -> list[int]:
    starts = list(range(0, max(1, frames - window + 1), step))
    if starts[-1] + window < frames:
        starts.append(frames - window)
    return starts


class _WindowRunner:
    def __init__(
        self,
        session: Any,
        signature: ModelSignature,
        window: int,
        clip_size: tuple[int, int],
        model_size: tuple[int, int],
    ) -> None:
        self.session, self.signature, self.window = session, signature, window
        self.factor = np.array(model_size, np.float64) / np.array(clip_size, np.float64)
        self.model_size = model_size

    def __call__(
        self, frames: list[np.ndarray], queries: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """frames: T RGB uint8 images (clip size); queries (N, 3) in clip pixels."""
        import cv2

        batch = [
            cv2.resize(f, self.model_size, interpolation=cv2.INTER_AREA)
            if self.factor[0] != 1 or self.factor[1] != 1
            else f
            for f in frames
        ]
        while len(batch) < self.window:
            batch.append(batch[-1])  # a short clip: repeat its last frame
        video = np.stack(batch).astype(np.float32).transpose(0, 3, 1, 2)[None]
        q = queries.astype(np.float64).copy()
        q[:, 1:] = (q[:, 1:] + 0.5) * self.factor - 0.5
        feeds = {self.signature.video: video, self.signature.queries: q[None].astype(np.float32)}
        tracks, visibility = self.session.run(
            [self.signature.tracks, self.signature.visibility], feeds
        )
        tracks = np.asarray(tracks, np.float64)[0, : len(frames)]
        tracks = (tracks + 0.5) / self.factor - 0.5
        shown = np.asarray(visibility)[0, : len(frames)]
        shown = shown if shown.dtype == np.bool_ else shown > 0.5
        return tracks.astype(np.float32), shown


def _track_direction(
    walk: Iterator[tuple[int, np.ndarray]],
    frames: int,
    query_xy: np.ndarray,
    start_at: np.ndarray,
    runner: _WindowRunner,
    windows: list[int],
    overlap: int,
    stage: ProgressStage,
) -> tuple[np.ndarray, np.ndarray]:
    """Track along ``walk`` (frames in walking order); points start at walking positions
    ``start_at``. Returns (T, N, 2) positions and (T, N) visibility by walking position."""
    count = len(query_xy)
    positions = np.full((frames, count, 2), np.nan, np.float32)
    visible = np.zeros((frames, count), bool)
    positions[start_at, np.arange(count)] = query_xy
    visible[start_at, np.arange(count)] = True
    buffer: dict[int, np.ndarray] = {}
    read = 0
    for number, start in enumerate(windows):
        end = min(frames, start + runner.window)
        while read < end:
            buffer[read] = next(walk)[1]
            read += 1
        for stale in [k for k in buffer if k < start]:
            del buffer[stale]
        ids = np.flatnonzero(start_at < end)
        if len(ids):
            begun = start_at[ids] >= start
            rows = np.empty((len(ids), 3), np.float32)
            rows[:, 0] = np.where(begun, start_at[ids] - start, 0)
            rows[:, 1:] = np.where(
                begun[:, None], query_xy[ids], np.nan_to_num(positions[start, ids])
            )
            tracks, shown = runner([buffer[k] for k in range(start, end)], rows)
            keep_from = start + (overlap // 2 if number > 0 else 0)
            for offset, frame in enumerate(range(start, end)):
                late = start_at[ids] < frame
                if frame < keep_from or not late.any():
                    continue
                positions[frame, ids[late]] = tracks[offset, late]
                visible[frame, ids[late]] = shown[offset, late]
        stage.advance()
    return positions, visible
