"""The six plugin types: what each one must provide, and the one table of them (:data:`KINDS`).

Each type has a :class:`typing.Protocol` (``Tracker``, ``Encoder``, ...) that says what dmt calls,
written once: its optional members have their defaults there, and its base class
(``BaseTracker``, ...) is the protocol plus the constructor and the ``options`` attribute of
:class:`BasePlugin`. A plugin may subclass the base or only match the protocol. Every plugin
class declares:

- ``name``: unique within its type, matching ``^[a-z][a-z0-9-]*$`` (what users type:
  ``--tracker lk``);
- ``summary``: one line for ``dmt plugins``;
- ``Options``: a frozen dataclass of its settings (see :mod:`dmt_core.plugin.options`), whose
  instance the constructor receives: ``Plugin(options)``.

Tensor arguments are ``torch.Tensor`` on the caller's device; torch is imported only by the
plugins that need it, so listing plugins stays fast.
"""

from __future__ import annotations

import importlib
import os
import re
from abc import abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, runtime_checkable

from dmt_core.data.frames import WHOLE, FrameRange
from dmt_core.plugin.options import NoOptions
from dmt_core.progress import ProgressCallback

if TYPE_CHECKING:
    import numpy as np
    import torch

    from dmt_core.data.animation import SketchAnimation
    from dmt_core.data.tracks import Tracks
    from dmt_core.data.video import Video

NAME_PATTERN = re.compile(r"^[a-z][a-z0-9-]*$")
#: The longest ``summary`` (``dmt plugins`` shows it on one line).
SUMMARY_MAX = 120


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
        outside_distance: (B, H, W) each sketch pixel's distance to the object's mask in that
            frame, pixels (0 on the mask;
            :func:`dmt_core.pipeline.initialisation.drawing.distance_outside`); None where the run
            has no masks.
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
    outside_distance: torch.Tensor | None = None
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
        return None


@runtime_checkable
class Tracker(PluginProtocol, Protocol):
    """Estimates sparse point tracks over a clip."""

    @abstractmethod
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
            frames: the frame range to track (:class:`dmt_core.data.frames.FrameRange`; resolve it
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


@runtime_checkable
class Encoder(PluginProtocol, Protocol):
    """Maps images to embeddings and feature maps, differentiably.

    Besides :meth:`encode`, the core calls :meth:`encode_targets` (video frames, no gradient
    needed), :meth:`saliency` (the initial density map) and :meth:`at_size` (the early steps'
    cheaper copy) and reads :attr:`input_size` and :attr:`prefers_drawings`; each has a
    default here, which :class:`BaseEncoder` inherits.
    """

    @abstractmethod
    def encode(self, images: torch.Tensor) -> Encoding:
        """Encode (B, 3, H, W) images in [0, 1]; gradients flow back to ``images``."""

    def encode_targets(self, images: torch.Tensor) -> Encoding:
        """Encode (B, 3, H, W) video frames, called under ``torch.no_grad()``: may take a
        faster path (e.g. onnxruntime) but must equal :meth:`encode` within the tolerance the
        contract kit states (``EncoderContract.target_tolerance``). Default: :meth:`encode`."""
        return self.encode(images)

    def saliency(self, image: np.ndarray) -> np.ndarray:
        """(H, W) float saliency in [0, 1] of an (H, W, 3) uint8 RGB frame, for the initial
        stroke density. Default: OpenCV's spectral residual
        (:func:`dmt_core.motion.saliency.spectral_residual`)."""
        from dmt_core.motion.saliency import spectral_residual

        return spectral_residual(image)

    @property
    def input_size(self) -> tuple[int, int] | None:
        """(H, W) the encoder resizes its input to, or None where it takes any size (the
        contract kit feeds it images of this size). Default: None."""
        return None

    def at_size(self, size: int) -> Encoder | None:
        """This encoder working at ``size`` x ``size`` input, for the early steps of a run
        (``RunConfig.coarse_size``): called once per run before the optimisation, where
        ``size`` is below :attr:`input_size`. Its embedding must have the same width (the
        losses weigh both alike). None (the default): the encoder works at one size only,
        and every step is at full size."""
        return None

    @property
    def prefers_drawings(self) -> bool:
        """Whether a run (``--targets auto``) shows this encoder each frame's shape drawing
        (:func:`dmt_core.pipeline.initialisation.drawing.shape_drawing`: the silhouette's outline
        and the structure lines inside it) instead of the photo, as what the sketch should match.
        True for encoders of line structure, which a photo's texture pulls into knots;
        False (the default) for learned encoders such as CLIP, which see shape in a photo."""
        return False


@runtime_checkable
class Rasterizer(PluginProtocol, Protocol):
    """Draws cubic Bezier strokes, differentiably."""

    @abstractmethod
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
            (B, C, H, W) images in [0, 1], 1 = paper, 0 = ink, with C = 1 (grey) or 3 (RGB),
            on the points' device and in their dtype; callers that need RGB expand a grey
            result.
        """


@runtime_checkable
class Exporter(PluginProtocol, Protocol):
    """Writes a sketch animation to a file format."""

    #: The file name suffix the exporter writes by default, e.g. ``".json"``; ``""`` for a folder.
    suffix: ClassVar[str]
    #: The output's name without the suffix inside a run's folder (``dmt run`` writes
    #: ``OUTDIR/<stem><suffix>``): it depends on the exporter alone, never on which others run.
    stem: ClassVar[str]

    @abstractmethod
    def export(self, animation: SketchAnimation, path: os.PathLike[str], fps: float) -> None:
        """Write ``animation`` played at ``fps`` to ``path``.

        Write atomically (:func:`dmt_core.data.atomic.atomic_path`): on any failure nothing is left
        at ``path``. The caller has already decided that ``path`` may be (over)written.
        """

    def check(self, animation: SketchAnimation, fps: float) -> None:
        """Raise :class:`~dmt_core.errors.InputError` where this exporter could not write
        ``animation`` at ``fps`` (too long for the format, say), before anything is written.
        Called by :func:`dmt_core.pipeline.output.export.export_animation` on the animation to
        export, and by ``dmt run`` on its initial trajectories before optimising, which have the
        final one's strokes, duration and frame rate. Default: every animation is accepted."""


@runtime_checkable
class Loss(PluginProtocol, Protocol):
    """One term of the optimisation objective."""

    @abstractmethod
    def __call__(self, context: LossContext) -> torch.Tensor:
        """Return a scalar tensor (lower is better), differentiable with respect to the sketch,
        on the sketch's device and in its dtype."""


@runtime_checkable
class Masker(PluginProtocol, Protocol):
    """Finds the object in each frame."""

    @abstractmethod
    def masks(
        self,
        video: Video,
        frames: FrameRange = WHOLE,
        progress: ProgressCallback | None = None,
    ) -> np.ndarray:
        """Return (T, H, W) bool masks, True on the object, for the T frames of ``frames``
        (decoding only those; ``frames.bounds(len(video))`` resolves the range)."""

    def trusted_frames(self, video: Video, frames: FrameRange = WHOLE) -> tuple[int, ...]:
        """The video frames of ``frames`` whose masks the user gave or confirmed (keyframes,
        the frame a box and clicks were given on), sorted. The mask checks
        (:mod:`dmt_core.pipeline.canvas.mask_checks`) never flag them and judge the frames near them
        against them. Called after :meth:`masks`, once per command. Default: none (every frame is
        judged against the frames around it)."""
        return ()


class BasePlugin(PluginProtocol):
    """Optional base: stores the options (defaults when none are given)."""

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


class BaseTracker(BasePlugin, Tracker):
    """Base class for trackers: :class:`Tracker` with :class:`BasePlugin`'s constructor."""


class BaseEncoder(BasePlugin, Encoder):
    """Base class for encoders: :class:`Encoder` (and its defaults) with :class:`BasePlugin`'s
    constructor."""


class BaseRasterizer(BasePlugin, Rasterizer):
    """Base class for rasterizers: :class:`Rasterizer` with :class:`BasePlugin`'s
    constructor."""


class BaseExporter(BasePlugin, Exporter):
    """Base class for exporters: :class:`Exporter` with :class:`BasePlugin`'s constructor."""

    suffix: ClassVar[str] = ""
    stem: ClassVar[str] = "sketch"


class BaseLoss(BasePlugin, Loss):
    """Base class for losses: :class:`Loss` with :class:`BasePlugin`'s constructor."""


class BaseMasker(BasePlugin, Masker):
    """Base class for maskers: :class:`Masker` with :class:`BasePlugin`'s constructor."""


# -- the one table of plugin kinds ----------------------------------------------------------


@dataclass(frozen=True)
class PluginKind:
    """One plugin type: everything else about it (the registry's checks, the hooks' types,
    the contract kit's registration, ``dmt plugins new``) is derived from this.

    Attributes:
        name: what users and ``register`` call it (``"tracker"``).
        protocol: what dmt calls (:class:`Tracker`).
        base: the optional base class (:class:`BaseTracker`).
        hook: the :mod:`dmt_core.plugin.hookspecs` hook that registers it.
        contract: ``"module:Class"`` of its contract-test suite (imported on demand: the kit
            needs pytest).
    """

    name: str
    protocol: type
    base: type
    hook: str
    contract: str

    @property
    def members(self) -> tuple[str, ...]:
        """The members a plugin of this kind must have: its protocol's, ``validate`` included
        (the base class supplies the optional ones)."""
        return protocol_members(self.protocol)

    def contract_class(self) -> type[Any]:
        """The contract-test suite (imports pytest)."""
        module, _, attribute = self.contract.partition(":")
        return getattr(importlib.import_module(module), attribute)


def protocol_members(protocol: type) -> tuple[str, ...]:
    """The members ``protocol`` and the protocols it extends declare, in declaration order
    (annotations and methods; private names left out, ``__call__`` kept)."""
    found: dict[str, None] = {}
    for cls in reversed(protocol.__mro__):
        if not getattr(cls, "_is_protocol", False) or cls is Protocol:
            continue
        names = [*getattr(cls, "__annotations__", {}), *vars(cls)]
        for name in names:
            if name == "__call__" or not name.startswith("_"):
                found.setdefault(name, None)
    return tuple(found)


def _kind(name: str, plural: str, protocol: type, base: type) -> PluginKind:
    """The kind ``name``: hook ``dmt_register_<plural>``, contract in ``dmt_core.testing.
    <plural>`` (a module per kind)."""
    contract = f"dmt_core.testing.{plural}:{name.capitalize()}Contract"
    return PluginKind(name, protocol, base, f"dmt_register_{plural}", contract)


#: Every plugin kind, in the order dmt lists them.
KINDS: Mapping[str, PluginKind] = MappingProxyType(
    {
        kind.name: kind
        for kind in (
            _kind("tracker", "trackers", Tracker, BaseTracker),
            _kind("encoder", "encoders", Encoder, BaseEncoder),
            _kind("rasterizer", "rasterizers", Rasterizer, BaseRasterizer),
            _kind("exporter", "exporters", Exporter, BaseExporter),
            _kind("loss", "losses", Loss, BaseLoss),
            _kind("masker", "maskers", Masker, BaseMasker),
        )
    }
)
PLUGIN_TYPES: tuple[str, ...] = tuple(KINDS)
#: Besides the plugin kinds, packages register ``dmt`` subcommands (click commands).
COMMAND = "command"
COMMAND_HOOK = "dmt_register_commands"
REGISTERED_KINDS: tuple[str, ...] = (*PLUGIN_TYPES, COMMAND)
