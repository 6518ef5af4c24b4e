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
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, runtime_checkable

from dmt_core.frames import WHOLE, FrameRange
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

#: What every plugin class provides, whatever its type (the base classes supply ``validate``).
COMMON_MEMBERS: tuple[str, ...] = ("validate",)
#: The members of each type's protocol the core calls (what the registry checks on load, with
#: :data:`COMMON_MEMBERS`); the base classes give the optional ones a documented default.
REQUIRED_MEMBERS: dict[str, tuple[str, ...]] = {
    "tracker": ("track",),
    "encoder": ("encode", "encode_targets", "saliency", "input_size"),
    "rasterizer": ("render",),
    "exporter": ("export", "suffix"),
    "loss": ("__call__",),
    "masker": ("masks",),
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
    """Everything a loss may look at for one batch of B frames of a clip of F frames.

    Attributes:
        sketch: (B, 3, H, W) rendered sketch frames in [0, 1], differentiable.
        target: (B, 3, H, W) the matching video frames in [0, 1] (background removed).
        sketch_encoding: the encoder's view of ``sketch``, if an encoder ran.
        target_encoding: the encoder's view of ``target`` (computed without gradients).
        control_points: (B, S, P, 2) the strokes' control points at these frames, in pixels.
        times: (B,) the frames' normalised times in [0, 1].
        frame_indices: (B,) which of the clip's F frames each row is.
        frame_times: (F,) the normalised times of all F frames.
        points_at: times (K,) -> (K, S, P, 2) control points at any times, differentiable (the
            trajectories themselves; None where the strokes have none, e.g. per-frame).
        track_positions: (F, N, 2) the clip's tracked points on the canvas, pixels (0 where
            not visible).
        track_visible: (F, N) bool, where ``track_positions`` hold.
        extras: anything else a pipeline passes on to third-party losses.
    """

    sketch: torch.Tensor
    target: torch.Tensor
    sketch_encoding: Encoding | None = None
    target_encoding: Encoding | None = None
    control_points: torch.Tensor | None = None
    times: torch.Tensor | None = None
    frame_indices: tuple[int, ...] | None = None
    frame_times: torch.Tensor | None = None
    points_at: Callable[[torch.Tensor], torch.Tensor] | None = None
    track_positions: torch.Tensor | None = None
    track_visible: torch.Tensor | None = None
    extras: dict[str, Any] = field(default_factory=dict)


class PluginProtocol(Protocol):
    """What every plugin has: ``name``, ``summary``, ``Options`` and :meth:`validate`."""

    name: ClassVar[str]
    summary: ClassVar[str]
    Options: ClassVar[type]

    def validate(self) -> None:
        """Check the plugin's own files and settings (a model file, a folder), cheaply, before
        a command creates any output; raise a :class:`~dmt_core.errors.DmtError` with a
        one-line reason. Called once per command, after construction. Default: nothing."""
        ...


@runtime_checkable
class Tracker(PluginProtocol, Protocol):
    """Estimates sparse point tracks over a clip."""

    def track(
        self,
        video: Video,
        frames: FrameRange = WHOLE,
        queries: np.ndarray | None = None,
        masks: np.ndarray | None = None,
        progress: ProgressCallback | None = None,
    ) -> Tracks:
        """Track points through the frames ``frames`` of ``video``, decoding only those.

        Args:
            video: the clip; frames are streamed from it.
            frames: the frame range to track (:class:`dmt_core.frames.FrameRange`; resolve it
                with ``frames.bounds(len(video))``, which refuses an empty range).
            queries: (N, 3) float rows (t, x, y), t a video frame number inside ``frames``,
                (x, y) video pixels: track exactly these points, in this order, starting from
                frame t. ``None`` lets the tracker choose its own points.
            masks: (T, H, W) bool object masks of the range's T frames, if known (trackers may
                restrict queries to them).
            progress: called as work advances; the last update has ``done`` = ``total``.

        Returns:
            Tracks of the range in video pixels: T frames, ``first_frame`` = the range's start,
            ``frame_step`` 1, ``size`` = ``video.size``, ``box`` None.
        """
        ...


@runtime_checkable
class Encoder(PluginProtocol, Protocol):
    """Maps images to embeddings and feature maps, differentiably.

    Besides :meth:`encode`, the core calls :meth:`encode_targets` (video frames, no gradient
    needed), :meth:`saliency` (the initial density map) and reads :attr:`input_size`;
    :class:`BaseEncoder` supplies defaults for all three.
    """

    def encode(self, images: torch.Tensor) -> Encoding:
        """Encode (B, 3, H, W) images in [0, 1]; gradients flow back to ``images``."""
        ...

    def encode_targets(self, images: torch.Tensor) -> Encoding:
        """Encode (B, 3, H, W) video frames, called under ``torch.no_grad()``: may take a
        faster path (e.g. onnxruntime) but must equal :meth:`encode` within the tolerance the
        contract kit states (``EncoderContract.target_tolerance``). Default: :meth:`encode`."""
        ...

    def saliency(self, image: np.ndarray) -> np.ndarray:
        """(H, W) float saliency in [0, 1] of an (H, W, 3) uint8 RGB frame, for the initial
        stroke density. Default: OpenCV's spectral residual
        (:func:`dmt_core.saliency.spectral_residual`)."""
        ...

    @property
    def input_size(self) -> tuple[int, int] | None:
        """(H, W) the encoder resizes its input to, or None where it takes any size (the
        contract kit feeds it images of this size). Default: None."""
        ...


@runtime_checkable
class Rasterizer(PluginProtocol, Protocol):
    """Draws cubic Bezier strokes, differentiably."""

    def render(
        self,
        control_points: torch.Tensor,
        widths: torch.Tensor,
        size: tuple[int, int],
        opacity: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Render strokes onto white paper.

        Args:
            control_points: (B, S, P, 2) control points in pixels (P = 3k + 1), dmt's
                coordinates (pixel centres at integers).
            widths: (B, S) full stroke widths in pixels (diffvg's stroke_width is half of it).
            size: (H, W) of the output.
            opacity: (B, S) stroke opacities in [0, 1], or None for opaque strokes.

        Returns:
            (B, C, H, W) images in [0, 1], 1 = paper, 0 = ink, with C = 1 (grey) or 3 (RGB);
            callers that need RGB expand a grey result.
        """
        ...


@runtime_checkable
class Exporter(PluginProtocol, Protocol):
    """Writes a sketch animation to a file format."""

    #: The file name suffix the exporter writes by default, e.g. ``".json"``; ``""`` for a folder.
    suffix: ClassVar[str]

    def export(self, animation: SketchAnimation, path: os.PathLike[str], fps: float) -> None:
        """Write ``animation`` played at ``fps`` to ``path``.

        Write atomically (:func:`dmt_core.atomic.atomic_path`): on any failure nothing is left
        at ``path``. The caller has already decided that ``path`` may be (over)written.
        """
        ...


@runtime_checkable
class Loss(PluginProtocol, Protocol):
    """One term of the optimisation objective."""

    def __call__(self, context: LossContext) -> torch.Tensor:
        """Return a scalar tensor (lower is better), differentiable with respect to the sketch."""
        ...


@runtime_checkable
class Masker(PluginProtocol, Protocol):
    """Finds the object in each frame."""

    def masks(
        self,
        video: Video,
        frames: FrameRange = WHOLE,
        progress: ProgressCallback | None = None,
    ) -> np.ndarray:
        """Return (T, H, W) bool masks, True on the object, for the T frames of ``frames``
        (decoding only those; ``frames.bounds(len(video))`` resolves the range)."""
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

    def validate(self) -> None:  # noqa: B027 - an optional hook with a do-nothing default
        """See :meth:`PluginProtocol.validate`; the default checks nothing."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.options!r})"


class BaseTracker(BasePlugin):
    """Base class for trackers; see :class:`Tracker`."""

    @abstractmethod
    def track(
        self,
        video: Video,
        frames: FrameRange = WHOLE,
        queries: np.ndarray | None = None,
        masks: np.ndarray | None = None,
        progress: ProgressCallback | None = None,
    ) -> Tracks: ...


class BaseEncoder(BasePlugin):
    """Base class for encoders; see :class:`Encoder` (defaults for its optional members)."""

    @abstractmethod
    def encode(self, images: torch.Tensor) -> Encoding: ...

    def encode_targets(self, images: torch.Tensor) -> Encoding:
        return self.encode(images)

    def saliency(self, image: np.ndarray) -> np.ndarray:
        from dmt_core.saliency import spectral_residual

        return spectral_residual(image)

    @property
    def input_size(self) -> tuple[int, int] | None:
        return None


class BaseRasterizer(BasePlugin):
    """Base class for rasterizers; see :class:`Rasterizer`."""

    @abstractmethod
    def render(
        self,
        control_points: torch.Tensor,
        widths: torch.Tensor,
        size: tuple[int, int],
        opacity: torch.Tensor | None = None,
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
    def masks(
        self,
        video: Video,
        frames: FrameRange = WHOLE,
        progress: ProgressCallback | None = None,
    ) -> np.ndarray: ...
