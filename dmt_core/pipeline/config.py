"""Settings of one pipeline run, with the paper's defaults."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Literal


@dataclass(frozen=True)
class RunConfig:
    """Everything that decides a run's result (recorded in run.json).

    Attributes:
        strokes: number of strokes N_s.
        iterations: Adam steps.
        learning_rate: Adam step size, pixels (coefficients are pixel positions).
        degree: trajectory degree n; None: the paper's N_f / 4.
        basis: ``"bernstein"`` (paper), ``"power"`` (ablation) or ``"bspline"``.
        size: square canvas side in pixels.
        crop: ``"object"`` (a square around the masks' union) or ``"none"`` (letterbox).
        frames: (start, stop) of the video to use (stop None: to the end); stride: every k-th.
        fps: frame rate override (image folders have none).
        batch_frames: frames per iteration (all when the clip is shorter).
        chunk_frames: frames rendered and backpropagated together (bounds memory).
        weights: loss name -> weight (the paper: semantic 0.1, geometric 1, consistency 2).
        motion_weight: b in M = XDoG x ((1 - b) saliency + b motion).
        width_max: the paper's W_max in its (half-width) convention at 224 px; full stroke widths
            here are 2 * W_max * sqrt(mask area share) * size / 224.
        representation: ``"dmt"`` (trajectories) or ``"per-frame"`` (the CLIPasso-style ablation:
            independent control points per frame, see :mod:`dmt_core.pipeline.per_frame`).
        augmentations: random views (CLIPasso's perspective + crop, the same for sketch and
            frame) the encoder compares besides the original; 0 (default) compares the original
            only. Views make every target encoding be recomputed per iteration.
        cache_targets: keep every frame's encoding (faster; memory grows with the clip) instead
            of recomputing each chunk's (memory independent of the clip's length).
        seed: seeds sampling and the optimisation (same seed, inputs, versions: same result on CPU).
        device: ``"cpu"`` or ``"cuda"``.
    """

    strokes: int = 16
    iterations: int = 300
    learning_rate: float = 1.0
    degree: int | None = None
    basis: Literal["bernstein", "power", "bspline"] = "bernstein"
    size: int = 224
    crop: Literal["object", "none"] = "object"
    frames: tuple[int, int | None] = (0, None)
    stride: int = 1
    fps: float | None = None
    batch_frames: int = 4
    chunk_frames: int = 2
    weights: dict[str, float] = field(
        default_factory=lambda: {"semantic": 0.1, "geometric": 1.0, "consistency": 2.0}
    )
    motion_weight: float = 0.5
    width_max: float = 3.0
    augmentations: int = 0
    cache_targets: bool = False
    representation: Literal["dmt", "per-frame"] = "dmt"
    seed: int = 0
    device: str = "cpu"

    def __post_init__(self) -> None:
        problems = []
        if self.strokes < 1:
            problems.append(f"strokes must be >= 1, got {self.strokes}")
        if self.iterations < 0:
            problems.append(f"iterations must be >= 0, got {self.iterations}")
        if self.size < 16:
            problems.append(f"size must be >= 16, got {self.size}")
        if self.augmentations < 0:
            problems.append(f"augmentations must be >= 0, got {self.augmentations}")
        if self.stride < 1:
            problems.append(f"stride must be >= 1, got {self.stride}")
        if not 0 <= self.motion_weight <= 1:
            problems.append(f"motion weight must be in [0, 1], got {self.motion_weight}")
        if self.fps is not None and not self.fps > 0:
            problems.append(f"fps must be positive, got {self.fps}")
        if problems:
            raise ValueError("; ".join(problems))

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)
