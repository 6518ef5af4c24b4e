"""The six plugin types: what each one must provide.

Each type has a :class:`typing.Protocol` (``Tracker``, ``Encoder``, ...) that says what dmt calls,
and an optional base class (``BaseTracker``, ...) that supplies the constructor and the ``options``
attribute. Every plugin class declares:

- ``name``: unique within its type, matching ``^[a-z][a-z0-9-]*$`` (what users type:
  ``--tracker lk``);
- ``summary``: one line for ``dmt plugins``;
- ``Options``: a frozen dataclass of its settings (see :mod:`dmt_core.options`), whose instance
  the constructor receives: ``Plugin(options)``.

Tensor arguments are ``torch.Tensor`` on the caller's device; torch is imported only by the
plugins that need it, so listing plugins stays fast.
"""

from __future__ import annotations

import os
import re
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, runtime_checkable

from dmt_core.options import NoOptions
from dmt_core.progress import ProgressCallback

if TYPE_CHECKING:
    import numpy as np
    import torch

    from dmt_core.animation import SketchAnimation
    from dmt_core.tracks import Tracks
    from dmt_core.video import Video

PLUGIN_TYPES: tuple[str, ...] = ("tracker", "encoder", "rasterizer", "exporter", "loss", "masker")
NAME_PATTERN = re.compile(r"^[a-z][a-z0-9-]*$")

#: The method each plugin type must implement (what the registry checks on load).
REQUIRED_METHOD: dict[str, str] = {
    "tracker": "track",
    "encoder": "encode",
    "rasterizer": "render",
    "exporter": "export",
    "loss": "__call__",
    "masker": "masks",
}


@dataclass(frozen=True)
class Encoding:
    """What an encoder makes of a batch of images.

    Attributes:
        embedding: (B, D) the final embedding (compared by the semantic loss).
        layers: a tuple of (B, C_l, h_l, w_l) intermediate feature maps (the geometric loss).
    """

    embedding: torch.Tensor
    layers: tuple[torch.Tensor, ...] = ()


@dataclass(frozen=True)
class LossContext:
    """Everything a loss may look at for one batch of B frames.

    Attributes:
        sketch: (B, 3, H, W) rendered sketch frames in [0, 1], differentiable.
        target: (B, 3, H, W) the matching video frames in [0, 1] (background removed).
        sketch_encoding: the encoder's view of ``sketch``, if an encoder ran.
        target_encoding: the encoder's view of ``target`` (computed without gradients).
        control_points: (B, S, P, 2) the strokes' control points at these frames, in pixels.
        times: (B,) the frames' normalised times in [0, 1].
        tracks: the sparse point tracks of the clip, if any.
        extras: anything else a pipeline passes on to third-party losses.
    """

    sketch: torch.Tensor
    target: torch.Tensor
    sketch_encoding: Encoding | None = None
    target_encoding: Encoding | None = None
    control_points: torch.Tensor | None = None
    times: torch.Tensor | None = None
    tracks: Tracks | None = None
    extras: dict[str, Any] = field(default_factory=dict)


@runtime_checkable
class Tracker(Protocol):
    """Estimates sparse point tracks over a clip."""

    name: ClassVar[str]
    summary: ClassVar[str]
    Options: ClassVar[type]

    def track(
        self,
        video: Video,
        queries: np.ndarray | None = None,
        masks: np.ndarray | None = None,
        progress: ProgressCallback | None = None,
    ) -> Tracks:
        """Track points through ``video``.

        Args:
            video: the clip; frames are streamed from it.
            queries: (N, 3) float rows (t, x, y): track exactly these points, in this order,
                starting from frame t. ``None`` lets the tracker choose its own points.
            masks: (T, H, W) bool object masks, if known (trackers may restrict queries to them).
            progress: called as work advances.

        Returns:
            Tracks with T = ``len(video)`` frames and ``size`` = ``video.size``.
        """
        ...


@runtime_checkable
class Encoder(Protocol):
    """Maps images to embeddings and feature maps, differentiably."""

    name: ClassVar[str]
    summary: ClassVar[str]
    Options: ClassVar[type]

    def encode(self, images: torch.Tensor) -> Encoding:
        """Encode (B, 3, H, W) images in [0, 1]; gradients flow back to ``images``."""
        ...


@runtime_checkable
class Rasterizer(Protocol):
    """Draws cubic Bezier strokes, differentiably."""

    name: ClassVar[str]
    summary: ClassVar[str]
    Options: ClassVar[type]

    def render(
        self, control_points: torch.Tensor, widths: torch.Tensor, size: tuple[int, int]
    ) -> torch.Tensor:
        """Render strokes onto white paper.

        Args:
            control_points: (B, S, P, 2) control points in pixels (P = 3k + 1), dmt's
                coordinates (pixel centres at integers).
            widths: (B, S) full stroke widths in pixels (diffvg's stroke_width is half of it).
            size: (H, W) of the output.

        Returns:
            (B, C, H, W) images in [0, 1] (C = 1, or 3 on request), 1 = paper, 0 = ink.
            Rasterizers may also accept ``opacity`` (B, S) as a keyword.
        """
        ...


@runtime_checkable
class Exporter(Protocol):
    """Writes a sketch animation to a file format."""

    name: ClassVar[str]
    summary: ClassVar[str]
    Options: ClassVar[type]
    #: The file name suffix the exporter writes by default, e.g. ``".json"``; ``""`` for a folder.
    suffix: ClassVar[str]

    def export(self, animation: SketchAnimation, path: os.PathLike[str], fps: float) -> None:
        """Write ``animation`` played at ``fps`` to ``path``.

        Write atomically (:func:`dmt_core.atomic.atomic_path`): on any failure nothing is left
        at ``path``. The caller has already decided that ``path`` may be (over)written.
        """
        ...


@runtime_checkable
class Loss(Protocol):
    """One term of the optimisation objective."""

    name: ClassVar[str]
    summary: ClassVar[str]
    Options: ClassVar[type]

    def __call__(self, context: LossContext) -> torch.Tensor:
        """Return a scalar tensor (lower is better), differentiable with respect to the sketch."""
        ...


@runtime_checkable
class Masker(Protocol):
    """Finds the object in each frame."""

    name: ClassVar[str]
    summary: ClassVar[str]
    Options: ClassVar[type]

    def masks(self, video: Video, progress: ProgressCallback | None = None) -> np.ndarray:
        """Return (T, H, W) bool masks, True on the object, for every frame of ``video``."""
        ...


PROTOCOLS: dict[str, type] = {
    "tracker": Tracker,
    "encoder": Encoder,
    "rasterizer": Rasterizer,
    "exporter": Exporter,
    "loss": Loss,
    "masker": Masker,
}


class BasePlugin(ABC):
    """Optional base: stores the options (defaults when none are given)."""

    name: ClassVar[str]
    summary: ClassVar[str]
    Options: ClassVar[type] = NoOptions

    def __init__(self, options: Any = None) -> None:
        self.options = self.Options() if options is None else options
        if not isinstance(self.options, self.Options):
            raise TypeError(
                f"{type(self).__name__} expects {self.Options.__qualname__}, "
                f"got {type(self.options).__name__}"
            )

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.options!r})"


class BaseTracker(BasePlugin):
    """Base class for trackers; see :class:`Tracker`."""

    @abstractmethod
    def track(
        self,
        video: Video,
        queries: np.ndarray | None = None,
        masks: np.ndarray | None = None,
        progress: ProgressCallback | None = None,
    ) -> Tracks: ...


class BaseEncoder(BasePlugin):
    """Base class for encoders; see :class:`Encoder`."""

    @abstractmethod
    def encode(self, images: torch.Tensor) -> Encoding: ...


class BaseRasterizer(BasePlugin):
    """Base class for rasterizers; see :class:`Rasterizer`."""

    @abstractmethod
    def render(
        self, control_points: torch.Tensor, widths: torch.Tensor, size: tuple[int, int]
    ) -> torch.Tensor: ...


class BaseExporter(BasePlugin):
    """Base class for exporters; see :class:`Exporter`."""

    suffix: ClassVar[str] = ""

    @abstractmethod
    def export(self, animation: SketchAnimation, path: os.PathLike[str], fps: float) -> None: ...


class BaseLoss(BasePlugin):
    """Base class for losses; see :class:`Loss`."""

    @abstractmethod
    def __call__(self, context: LossContext) -> torch.Tensor: ...


class BaseMasker(BasePlugin):
    """Base class for maskers; see :class:`Masker`."""

    @abstractmethod
    def masks(self, video: Video, progress: ProgressCallback | None = None) -> np.ndarray: ...
