"""The ``flow`` tracker: dense optical flow between consecutive frames, chained into tracks.

For each step the flow is computed both ways (previous -> current and back); a point moves by
the forward flow sampled bilinearly at its position, and stays visible while the backward flow
brings it home: |F + B(p + F)|^2 < 0.01 (|F|^2 + |B(p + F)|^2) + ``fb_threshold``^2 (the
occlusion test of Sundaram, Brox and Keutzer 2010). Queries are tracked both ways from their
own frame, as with ``lk``; frames are streamed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np

from dmt_core.data.frames import WHOLE, FrameRange
from dmt_core.data.tracks import Tracks
from dmt_core.data.video import Video
from dmt_core.errors import PluginError
from dmt_core.plugin.interfaces import BaseTracker
from dmt_core.plugin.options import option
from dmt_core.progress import ProgressCallback
from dmt_plugins.trackers.common import SamplingOptions
from dmt_plugins.trackers.lk import track_by_steps

Method = Literal["dis-fast", "dis-medium", "dis-ultrafast", "farneback", "deepflow", "tvl1"]


@dataclass(frozen=True)
class FlowOptions(SamplingOptions):
    method: Method = option("dis-medium", "dense flow algorithm (DIS presets or cv2.optflow's)")
    fb_threshold: float = option(
        1.0, "forward-backward error allowed at rest, pixels", minimum=0.01
    )
    normalise: bool = option(True, "local contrast normalisation of frames (robust to shading)")


def make_flow(method: str):
    """A function (previous, current) -> (H, W, 2) float32 flow, for ``method``."""
    import cv2

    if method.startswith("dis-"):
        preset = {
            "dis-ultrafast": cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST,
            "dis-fast": cv2.DISOPTICAL_FLOW_PRESET_FAST,
            "dis-medium": cv2.DISOPTICAL_FLOW_PRESET_MEDIUM,
        }[method]
        engine = cv2.DISOpticalFlow_create(preset)  # type: ignore[attr-defined]  # not in the stubs
        return lambda a, b: engine.calc(a, b, None)
    if method == "farneback":
        return lambda a, b: cv2.calcOpticalFlowFarneback(a, b, None, 0.5, 5, 15, 3, 5, 1.2, 0)
    optflow = getattr(cv2, "optflow", None)
    if optflow is None:
        raise PluginError(f"flow method {method!r} needs opencv-contrib (cv2.optflow)")
    engine = (
        optflow.createOptFlow_DeepFlow()
        if method == "deepflow"
        else optflow.DualTVL1OpticalFlow_create()
    )
    return lambda a, b: engine.calc(a, b, None)


def sample(field: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Bilinear samples of an (H, W, 2) field at (N, 2) points (x, y), clamped to the frame."""
    import cv2

    maps = points.reshape(-1, 1, 2).astype(np.float32)
    values = cv2.remap(
        field, maps[..., 0], maps[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
    )
    return values.reshape(-1, 2)


class FlowTracker(BaseTracker):
    """Chained dense optical flow with a forward-backward occlusion test (see the module)."""

    name: ClassVar[str] = "flow"
    summary: ClassVar[str] = (
        "dense optical flow (OpenCV DIS, Farneback, DeepFlow, TV-L1) chained into tracks"
    )
    Options: ClassVar[type] = FlowOptions

    def track(
        self,
        video: Video,
        frames: FrameRange = WHOLE,
        queries: np.ndarray | None = None,
        masks: np.ndarray | None = None,
        progress: ProgressCallback | None = None,
    ) -> Tracks:
        o = self.options
        flow = make_flow(o.method)

        def step(previous, current, points, guess):
            forward = flow(previous, current)
            backward = flow(current, previous)
            motion = sample(forward, points)
            moved = points + motion
            home = sample(backward, moved)
            mismatch = ((motion + home) ** 2).sum(-1)
            allowed = 0.01 * ((motion**2).sum(-1) + (home**2).sum(-1)) + o.fb_threshold**2
            return moved.astype(np.float32), mismatch < allowed

        return track_by_steps(o, video, frames, queries, masks, progress, step)
