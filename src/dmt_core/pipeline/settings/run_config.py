"""A run's settings, declared once: :class:`RunConfig` (what decides the sketch, with the
paper's defaults) and :class:`OutputSettings` (how a run writes its folder).

Each field is declared once, with its type, default, bounds and help (:func:`option`); the
command line (``dmt run --strokes ...``), the ``[run]`` and ``[output]`` tables of a
``--config`` file and a batch manifest's columns are derived from these declarations
(:mod:`~dmt_core.pipeline.settings.vocabulary`), and :meth:`RunConfig.from_values` builds a
configuration from any of them, converting and checking every value the way plugin options are.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass
from typing import Any, Literal

from dmt_core.data.frames import FrameRange
from dmt_core.data.placement import DEFAULT_PLACEMENT, Placement
from dmt_core.plugin.options import (
    bounds_problem,
    construct_options,
    convert_options,
    option,
)

#: ``--basis``: a trajectory basis, or ``auto`` (chosen by the clip's length).
BasisChoice = Literal["auto", "bernstein", "power", "bspline", "periodic"]
#: How option errors name the run's settings, and where they send the user.
OWNER, HINT = "RunConfig", "see `dmt run --help`"
#: The paper's loss weights (semantic 0.1, geometric 1, consistency 2).
PAPER_WEIGHTS = {"semantic": 0.1, "geometric": 1.0, "consistency": 2.0}
#: A run's loss weights: the paper's, and ink outside the frame's mask (the ``outside`` loss),
#: so that where the tracks and the masks disagree the masks win; a stronger pull bends the
#: strokes into crossings (chosen leave-one-out: docs/pipeline.md, "Fast motion").
DEFAULT_WEIGHTS = {**PAPER_WEIGHTS, "outside": 0.05}


#: Memory for frames' encodings kept between iterations (``cache_targets``), MiB. The kornia
#: encoder's at 224 px take 0.38 MiB a frame, so clips of up to 42 frames are encoded once;
#: a longer clip keeps its first 42 drawn and encodes the rest again when they are drawn, so
#: memory stays bounded whatever its length (docs/pipeline.md).
TARGET_CACHE_MIB = 16
#: Clips of this many frames and more get the cubic B-spline basis under ``basis="auto"``: at
#: the default degree (frames / 4) on exact vertex tracks, from 100 frames the default fit in
#: the B-spline basis has half the Bernstein fit's error and a twentieth of its largest
#: coefficient, and at 50 frames the two are equal (docs/trajectories.md).
LONG_CLIP_FRAMES = 100
#: ``settle``: the steps over which the check loss must fall, how often it is computed (a
#: check of 8 frames costs about 3 steps) and on how many frames (fixed, so the check costs
#: the same at any length). ``rate_decay``: the steps over which the step size then falls
#: (constant-rate Adam on one random frame a step keeps every stroke moving by a few
#: pixels; falling, it comes to rest). ``coarse_size``: the share of ``iterations`` after
#: which the early steps' smaller encoder gives way to the full one where the sketch has not
#: settled before. The window, the fall, the share, the coarse size and the defaults below
#: were chosen leave-one-out on the fifteen DAVIS dev clips among candidates run as the
#: product runs them: the cheapest that costs no clip over 5% of its chamfer, 0.002 of its
#: encoder similarity or 10% of its jitter against 900 constant-rate full-size steps
#: (benchmarks/convergence.py run / choose / fall, docs/pipeline.md "Speed").
SETTLE_WINDOW, SETTLE_EVERY, SETTLE_FRAMES = 300, 50, 8
SETTLE_DEFAULT = 0.1
FALL_STEPS = 100
COARSE_SHARE = 0.5
RATE_DECAY_DEFAULT, COARSE_SIZE_DEFAULT = 0.1, 128
#: Iterations between two checkpoints of a run, unless its output settings say otherwise.
CHECKPOINT_EVERY = 50
#: The settings a resumed run may change: how long it goes on, its step size (scaled with any
#: lowering after non-finite steps), the weights of the losses it already has, and how and
#: where it computes. Any other setting makes the checkpoint another run's, which a resume
#: refuses (:func:`dmt_core.pipeline.optimise.checkpoint.load_checkpoint`).
RESUMABLE = frozenset(
    {
        "iterations",
        "settle",
        "learning_rate",
        "rate_decay",
        "weights",
        "chunk_frames",
        "cache_targets",
        "device",
        "threads",
        "accept_masks",
    }
)


#: A run stops before optimising where the mask checks flag over this share of its frames: the
#: sketch would draw something else for a quarter of the clip or more, while a few frames
#: flagged are a warning (which clips it stops and which it lets go: benchmarks/end_to_end.py,
#: docs/pipeline.md "A mask that lost the object").
BLIND_SHARE = 0.25


@dataclass(frozen=True)
class RunConfig:
    """Everything that decides a run's result (recorded in run.json and the checkpoint).

    Attributes:
        strokes: number of strokes N_s.
        iterations: the most Adam steps (all of them where ``settle`` is 0).
        settle: stop once the loss on fixed check frames fell by less than this share over
            the last :data:`SETTLE_WINDOW` steps (:mod:`dmt_core.pipeline.optimise.settling`; chosen
            on the dev clips: docs/pipeline.md); 0: run every step.
        learning_rate: Adam step size, pixels (coefficients are pixel positions).
        rate_decay: the step size falls linearly to this share of ``learning_rate`` over the
            :data:`FALL_STEPS` steps after the sketch settles (or the last ones of
            ``iterations``), and the run ends there
            (:func:`~dmt_core.pipeline.optimise.settling.fall`); 1: constant, and a settled run ends
            at once.
        coarse_size: the early steps encode at this input size (the encoder's
            :meth:`~dmt_core.plugin.interfaces.Encoder.at_size`; a step then costs about half),
            until the sketch first settles or :data:`COARSE_SHARE` of ``iterations`` have
            passed; the check loss is always at full size. 0, or an encoder of one size only:
            every step at full size.
        degree: trajectory degree n; None: the paper's N_f / 4.
        basis: ``"bernstein"`` (paper), ``"power"`` (ablation), ``"bspline"``, ``"periodic"``
            (a loop; set by ``loop``) or ``"auto"`` (the default: :meth:`basis_for` the clip's
            frames, resolved before the run starts, so run.json records the one used).
        loop: a seamless loop: the periodic basis (``"auto"`` becomes ``"periodic"``; another
            basis is refused), the frames cut to the clip's own cycle
            where it has one (:mod:`dmt_core.pipeline.canvas.cycle`), and one square canvas.
        size: square canvas side in pixels.
        crop: ``"object"`` (a square around the masks' union), ``"follow"`` (a square per frame
            around that frame's mask, a smooth path: :mod:`dmt_core.pipeline.canvas.follow`),
            ``"auto"`` (follow where the object is small against the union:
            :func:`dmt_core.pipeline.canvas.follow.chosen_crop`) or ``"none"`` (letterbox).
        frames: the frame range of the video to use (the masker and tracker see only it).
        stride: use every k-th frame of the range.
        fps: frame rate override (image folders have none).
        batch_frames: frames per iteration (all when the clip is shorter).
        chunk_frames: frames rendered and backpropagated together (bounds memory).
        weights: loss name -> weight (:data:`DEFAULT_WEIGHTS`: the paper's semantic 0.1,
            geometric 1, consistency 2, and outside 0.05).
        initialisation: ``"shape"``: strokes laid along the first frame's outline and structure
            lines, spread by arc length weighted by motion
            (:func:`dmt_core.pipeline.initialisation.initialise.shape_strokes`); ``"density"``: the
            paper's tracks sampled from the density map, a random walk around each.
        motion_weight: b in M = XDoG x ((1 - b) saliency + b motion).
        width_max: the paper's W_max in its (half-width) convention at 224 px; full stroke widths
            here are 2 * W_max * sqrt(mask area share) * size / 224.
        targets: what the encoder compares the sketch with: ``"frames"`` (the photo, background
            removed), ``"drawings"`` (each frame's shape drawing: silhouette outline and
            structure lines, :mod:`dmt_core.pipeline.initialisation.drawing`) or ``"auto"`` (the
            encoder's :attr:`~dmt_core.plugin.interfaces.Encoder.prefers_drawings`).
        augmentations: random views (CLIPasso's perspective + crop, the same for sketch and
            frame) the encoder compares besides the original; 0 (default) compares the original
            only. Views make every target encoding be recomputed per iteration.
        cache_targets: keep frames' encodings between iterations, up to
            :data:`TARGET_CACHE_MIB` (frames beyond it are encoded
            again each time they are drawn), so memory stays bounded whatever the clip's
            length; False recomputes every chunk's.
        representation: ``"dmt"`` (trajectories) or ``"per-frame"`` (the CLIPasso-style ablation:
            independent control points per frame, see :mod:`dmt_core.pipeline.optimise.per_frame`).
        seed: seeds sampling and the optimisation (same seed, inputs, versions: same result on CPU).
        device: ``"cpu"``, ``"cuda"`` or ``"cuda:N"``; ``"auto"`` (the default) is resolved
            on construction (:func:`resolve_device`), so the record holds the device used.
        quality: the preset the run's settings start from
            (:data:`dmt_core.pipeline.settings.presets.PRESETS`; set before the other layers are
            read, beneath the config file): ``full`` (none) or ``draft``.
        threads: torch's CPU threads while the run computes (intra-op; restored after it);
            0 (the default): as they are, torch's one per core. Alone on 2 cores two threads
            make a step 1.35x faster than one; beside another busy job their spinning made
            steps 1.7-7x slower than one thread (docs/pipeline.md): 1 on a shared machine.
        accept_masks: go on where the mask checks flag over :data:`BLIND_SHARE` of the frames
            (:func:`dmt_core.pipeline.canvas.prepare.refuse_blind`); by default the run stops there,
            before optimising a sketch of something else.
    """

    strokes: int = option(16, "number of strokes", minimum=1)
    iterations: int = option(
        900, "most optimisation steps (one frame each; fewer once the sketch settles)", minimum=0
    )
    settle: float = option(
        SETTLE_DEFAULT,
        f"stop once the loss on check frames fell by less than this share in {SETTLE_WINDOW} "
        "steps; 0: run every step",
        minimum=0,
    )
    learning_rate: float = option(1.0, "Adam learning rate (pixels)", above=0, flag="--lr")
    rate_decay: float = option(
        RATE_DECAY_DEFAULT,
        f"once the sketch settles the learning rate falls to this share over {FALL_STEPS} "
        "steps, then the run ends (1: constant, and it ends at once)",
        above=0,
        maximum=1,
    )
    coarse_size: int = option(
        COARSE_SIZE_DEFAULT,
        "encoder input size of the early steps, px, until the sketch first settles (0: full "
        "size throughout; encoders of one size ignore it)",
        minimum=0,
    )
    degree: int | None = option(None, "trajectory degree (none: frames / 4)", minimum=1)
    basis: BasisChoice = option(
        "auto",
        f"trajectory basis (auto: bernstein under {LONG_CLIP_FRAMES} frames, bspline from it)",
    )
    loop: bool = option(
        False, "a seamless loop: periodic trajectories over the clip's own cycle where it has one"
    )
    size: int = option(224, "square canvas side in pixels", minimum=16)
    crop: Literal["auto", "object", "follow", "none"] = option(
        "auto",
        "canvas: a square around the object, one following it, auto (follow a travelling or "
        "zooming object), or the whole frame",
    )
    frames: FrameRange = option(FrameRange(), "frame range of the video to use (START:END)")
    stride: int = option(1, "use every k-th frame", minimum=1)
    fps: float | None = option(None, "frame rate (image folders; overrides a file's)", above=0)
    batch_frames: int = option(1, "frames per iteration", minimum=1)
    chunk_frames: int = option(2, "frames rendered and backpropagated together", minimum=1)
    weights: dict[str, float] = option(
        DEFAULT_WEIGHTS,
        "loss weights NAME=W (repeatable; merged over the defaults)",
        flag="--weight",
    )
    initialisation: Literal["shape", "density"] = option(
        "shape",
        "where strokes start: along the object's outline and structure lines (shape), or on "
        "tracks sampled from the paper's density map (density)",
        flag="--init",
    )
    motion_weight: float = option(
        0.5, "share b of the motion heatmap in the density map", minimum=0, maximum=1
    )
    width_max: float = option(3.0, "W_max, the paper's largest half-width at 224 px", above=0)
    targets: Literal["auto", "drawings", "frames"] = option(
        "auto",
        "what the encoder compares the sketch with: the frames, their shape drawings (outline "
        "and structure lines), or auto (the encoder's preference: drawings for kornia)",
    )
    augmentations: int = option(
        0, "random views (CLIPasso perspective + crop) compared besides the original", minimum=0
    )
    cache_targets: bool = option(
        True,
        f"keep frames' encodings between iterations (up to {TARGET_CACHE_MIB} MiB; memory stays "
        "bounded)",
    )
    representation: Literal["dmt", "per-frame"] = option(
        "dmt", "per-frame: independent strokes per frame (CLIPasso-style ablation)"
    )
    seed: int = option(0, "seed of sampling and optimisation")
    device: str = option("auto", "torch device: auto (cuda when torch sees one), cpu, cuda:N")
    quality: Literal["full", "draft"] = option(
        "full",
        "a preset the other settings start from: draft (every second frame, at most 80 "
        "steps, fewer tracks, a smaller encoder input, the SVG: a sketch to judge in seconds)",
    )
    threads: int = option(
        0, "torch CPU threads of the run (0: one per core; 1 beside other busy jobs)", minimum=0
    )
    accept_masks: bool = option(
        False,
        "sketch even where the mask checks flag over a quarter of the frames (else the run "
        "stops first)",
    )

    def __post_init__(self) -> None:
        object.__setattr__(self, "device", resolve_device(self.device))
        if isinstance(self.frames, tuple):  # (start, stop), as older callers wrote it
            object.__setattr__(self, "frames", FrameRange(*self.frames))
        elif isinstance(self.frames, str):  # "START:END", as as_dict() writes it
            object.__setattr__(self, "frames", FrameRange.parse(self.frames))
        problems = [bounds_problem(getattr(self, f.name), f) for f in dataclasses.fields(self)]
        problems.append(self._resolve_loop())
        problems += [
            f"weight {name!r} must be a finite number, got {value!r}"
            for name, value in self.weights.items()
            if not isinstance(value, int | float) or value != value or abs(value) == float("inf")
        ]
        if 0 < self.coarse_size < 32:
            problems.append(f"coarse_size must be 0 (off) or at least 32, got {self.coarse_size}")
        if not self.device.startswith(("cpu", "cuda", "mps")):
            problems.append(f"device must be cpu, cuda or cuda:N, got {self.device!r}")
        if any(problems):
            raise ValueError("; ".join(p for p in problems if p))

    def _resolve_loop(self) -> str:
        """Make ``loop`` and ``basis`` agree (the periodic basis is the loop); the problem
        where they cannot, else ''."""
        if self.basis == "periodic":
            object.__setattr__(self, "loop", True)
        elif self.loop and self.basis == "auto":
            object.__setattr__(self, "basis", "periodic")
        if not self.loop:
            return ""
        if self.basis != "periodic":
            return f"loop needs the periodic basis; drop --basis {self.basis}"
        if self.representation != "dmt":
            return f"loop needs trajectories; drop --representation {self.representation}"
        if self.crop == "follow":
            return "a loop keeps one square canvas; use --crop object, auto or none"
        return ""

    def basis_for(self, frames: int) -> BasisChoice:
        """The basis a run of ``frames`` frames uses: ``basis``, or for ``"auto"`` the paper's
        Bernstein under :data:`LONG_CLIP_FRAMES` frames and the cubic B-spline from there."""
        if self.basis != "auto":
            return self.basis
        return "bspline" if frames >= LONG_CLIP_FRAMES else "bernstein"

    @classmethod
    def from_values(cls, *layers: Mapping[str, Any]) -> RunConfig:
        """A configuration from layers of values (later layers win; ``weights`` merge over the
        defaults and earlier layers). Strings are parsed by the field's type, as ``-O``
        values are.

        Raises:
            OptionError: an unknown field, a value of the wrong type or out of its bounds.
        """
        converted = [convert_options(cls, layer, OWNER, HINT) for layer in layers]
        return construct_options(cls, cls.merged(converted), OWNER)

    @staticmethod
    def merged(converted: Iterable[Mapping[str, Any]]) -> dict[str, Any]:
        """Layers of converted values (:func:`~dmt_core.plugin.options.convert_options`) as
        one: later layers win, ``weights`` merge over the defaults and earlier layers."""
        merged: dict[str, Any] = {}
        weights = dict(DEFAULT_WEIGHTS)
        for layer in converted:
            weights.update(layer.get("weights", {}))
            merged.update({key: value for key, value in layer.items() if key != "weights"})
        return {**merged, "weights": weights}

    def record(self, frames: int) -> dict[str, Any]:
        """The configuration as run.json and a checkpoint record it for a run of ``frames``
        frames: :meth:`as_dict`, its ``basis`` the one :meth:`basis_for` gives."""
        return {**self.as_dict(), "basis": self.basis_for(frames)}

    def as_dict(self) -> dict[str, Any]:
        values = asdict(self)
        values["frames"] = str(self.frames)
        return values


def resolve_device(device: str = "auto") -> str:
    """``"auto"``: ``"cuda"`` when torch sees a CUDA device, else ``"cpu"``; any other name as
    it is."""
    if device != "auto":
        return device
    import torch

    return "cuda" if torch.cuda.is_available() else "cpu"


#: The tables that are settings rather than plugins.
SETTINGS_TABLES = ("run", "output")
#: How option errors name the output settings.
OUTPUT_OWNER = "output settings"
#: The plugin types ``dmt run`` chooses (losses follow the weights).
RUN_TYPES = ("tracker", "masker", "encoder", "rasterizer", "exporter")


@dataclass(frozen=True)
class OutputSettings:
    """How a run writes its folder (nothing here changes the sketch itself).

    Attributes:
        force: replace existing outputs.
        resume: continue from ``OUTDIR/checkpoint.npz`` (refused unless made the same way).
        checkpoint_every: iterations between checkpoints.
        fps_out: the exports' frame rate; None: the clip's.
        placement: where the exports draw the sketch
            (:data:`dmt_core.data.placement.PLACEMENTS`).
    """

    force: bool = option(False, "overwrite existing outputs")
    resume: bool = option(
        False, "continue from OUTDIR/checkpoint.npz (same options but iterations, lr, weights)"
    )
    checkpoint_every: int = option(CHECKPOINT_EVERY, "iterations between checkpoints", minimum=1)
    fps_out: float | None = option(None, "frame rate of the exports (none: the clip's)", above=0)
    placement: Placement = option(
        DEFAULT_PLACEMENT,
        "where the exports draw: crop = the optimisation canvas; video = the video's frame",
    )
