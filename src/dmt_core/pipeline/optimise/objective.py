"""What the optimisation minimises (paper 4.5): the :class:`Problem`, and the :class:`Objective`
that renders, encodes and weighs the losses of frame chunks, one chunk backpropagated at a time
so that memory does not grow with the number of frames."""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from dmt_core.motion.trajectory import control_points
from dmt_core.pipeline.initialisation.drawing import distance_outside
from dmt_core.pipeline.optimise.augment import ViewSettings, with_views
from dmt_core.pipeline.optimise.settling import check_frames
from dmt_core.pipeline.settings.run_config import TARGET_CACHE_MIB, RunConfig
from dmt_core.plugin.interfaces import Encoder, Encoding, Loss, LossContext, Rasterizer

#: A step's time split, seconds (its record's keys beside the losses).
SPLIT_KEYS = ("render_s", "encode_s", "loss_s", "backward_s")


@dataclass(frozen=True)
class Problem:
    """What the loop optimises, and against what.

    Attributes:
        coefficients: (S, P, n + 1, 2) initial trajectory coefficients, canvas pixels.
        widths: (T, S) full stroke widths per frame, pixels.
        frames: (T, C, C, 3) uint8 canvas frames (kept on the host).
        track_positions: (T, N, 2) canvas pixels of the tracked points (NaN where unseen).
        track_visible: (T, N) bool.
        rasterizer, encoder: the plugins.
        losses: name -> loss, each weighted by ``weights[name]``.
        targets: (T, C, C, 3) uint8 what the encoder compares each frame's sketch with, where
            it is not the frame itself (the frames' shape drawings); None: ``frames``.
        spares: (K, P, n + 1, 2) coefficients of strokes not drawn yet, taken in order by the
            strokes that collapse into dots
            (:data:`~dmt_core.pipeline.optimise.schedule.RESPAWN_AT`); None: none.
        coarse_encoder: ``encoder`` at the early steps' smaller input
            (``RunConfig.coarse_size``), used until the schedule refines
            (:data:`~dmt_core.pipeline.optimise.schedule.REFINED`); None: full size throughout.
        masks: (T, C, C) bool the object's canvas masks, which the losses see as each frame's
            ``outside_distance``; None: the losses see none.
        basis: the trajectory basis of the coefficients
            (:data:`~dmt_core.motion.bases.BASES`; a run's is ``RunConfig.basis_for``).
    """

    coefficients: np.ndarray
    widths: np.ndarray
    frames: np.ndarray
    track_positions: np.ndarray
    track_visible: np.ndarray
    rasterizer: Rasterizer
    encoder: Encoder
    losses: Mapping[str, Loss]
    weights: Mapping[str, float]
    targets: np.ndarray | None = None
    spares: np.ndarray | None = None
    coarse_encoder: Encoder | None = None
    masks: np.ndarray | None = None
    basis: str = "bernstein"


def to_images(frames: np.ndarray, device: str) -> torch.Tensor:
    """(T, S, S, 3) uint8 -> (T, 3, S, S) float in [0, 1]."""
    return torch.from_numpy(frames).permute(0, 3, 1, 2).float().div(255).to(device)


def encode_targets(encoder: Encoder, images: torch.Tensor) -> Encoding:
    """Frames' encoding without gradients (the encoder's ``encode_targets``)."""
    with torch.no_grad():
        return encoder.encode_targets(images)


class TargetCache:
    """Frames' encodings (without gradients) kept up to a budget of bytes: each frame's is
    kept the first time it is computed while the budget allows, and never evicted (frames are
    drawn uniformly, so which ones are kept does not change the hit rate)."""

    def __init__(self, budget_bytes: int) -> None:
        self.budget_bytes, self.used_bytes = budget_bytes, 0
        self.kept: dict[int, Encoding] = {}

    def lookup(self, frames: np.ndarray) -> Encoding | None:
        """The stacked encodings of ``frames`` if every one is kept, else None."""
        if all(frame in self.kept for frame in frames.tolist()):
            return stack([self.kept[frame] for frame in frames.tolist()])
        return None

    def offer(self, frames: np.ndarray, encoding: Encoding) -> None:
        """Keep the rows of ``encoding`` (one per frame) that fit in the budget."""
        for row, frame in enumerate(frames.tolist()):
            embedding = encoding.embedding[row : row + 1]
            layers = tuple(layer[row : row + 1] for layer in encoding.layers)
            size = embedding.nbytes + sum(layer.nbytes for layer in layers)
            if frame in self.kept or self.used_bytes + size > self.budget_bytes:
                continue
            # Copies: a view would keep the whole chunk's tensors alive.
            self.kept[frame] = Encoding(embedding.clone(), tuple(x.clone() for x in layers))
            self.used_bytes += size


def stack(encodings: list[Encoding]) -> Encoding:
    return Encoding(
        torch.cat([e.embedding for e in encodings]),
        tuple(torch.cat(parts) for parts in zip(*(e.layers for e in encodings), strict=True)),
    )


class Objective:
    """The weighted losses of the sketch that ``parameters`` (the trajectory coefficients,
    (S, P, n + 1, 2), optimised in place by the loop) draw, on chunks of ``problem``'s frames.

    Frames stay uint8 on the host and are converted chunk by chunk; their encodings are kept
    within a fixed budget (``config.cache_targets``), so nothing on the device grows with the
    clip. The check frames (:func:`~dmt_core.pipeline.optimise.settling.check_frames`) have a
    cache of their own.
    """

    def __init__(self, problem: Problem, config: RunConfig, parameters: torch.Tensor) -> None:
        self.problem, self.parameters = problem, parameters
        device = self.device = config.device
        self.chunk_frames = config.chunk_frames
        self.frame_count, self.size = problem.frames.shape[0], problem.frames.shape[1]
        self.times = torch.linspace(0, 1, self.frame_count, device=device)
        self.widths = torch.from_numpy(np.array(problem.widths)).to(device)
        self.views = ViewSettings(views=config.augmentations)
        cached = config.cache_targets and not self.views.views
        self.cache = TargetCache(TARGET_CACHE_MIB * 2**20) if cached else None
        coarse = cached and problem.coarse_encoder is not None
        self.coarse_cache = TargetCache(TARGET_CACHE_MIB * 2**20) if coarse else None
        self.positions = torch.from_numpy(np.nan_to_num(problem.track_positions)).to(device)
        self.visible = torch.from_numpy(np.array(problem.track_visible)).to(device)
        self.check_frames = check_frames(self.frame_count)
        # The check frames' encodings are kept apart, whatever the cache's budget: a few
        # frames, encoded once.
        self.check_cache = TargetCache(2**62) if config.cache_targets else None

    def points_at(self, t: torch.Tensor) -> torch.Tensor:
        """(K,) times -> (K, S, P, 2) control points, differentiable."""
        return control_points(self.parameters, t, self.problem.basis)

    def new_record(self) -> dict[str, Any]:
        """A step's record before its chunks: each loss, ``total``, ``cached_frames`` (frames
        whose target encodings a cache gave) at 0."""
        record: dict[str, Any] = {name: 0.0 for name in self.problem.losses}
        record.update(total=0.0, cached_frames=0)
        return record

    def backward(
        self, batch: np.ndarray, homographies: torch.Tensor | None, coarse: bool
    ) -> tuple[dict[str, Any], dict[str, float]]:
        """The losses of the frames ``batch`` (with ``homographies``' views, encoded at the
        coarse size where ``coarse``), backpropagated chunk by chunk into the parameters'
        gradient. Returns the step's record (:meth:`new_record`) and its time split."""
        record = self.new_record()
        split = dict.fromkeys(SPLIT_KEYS, 0.0)
        for first in range(0, len(batch), self.chunk_frames):
            chunk = batch[first : first + self.chunk_frames]
            self._chunk(chunk, len(chunk) / len(batch), homographies, record, split, coarse)
        return record, split

    def check_loss(self) -> float:
        """The weighted loss of the sketch now on the check frames, without gradients (and
        without views: the same frames scored the same way each time)."""
        record = self.new_record()
        split = dict.fromkeys(SPLIT_KEYS, 0.0)
        frames, size = self.check_frames, self.chunk_frames
        with torch.no_grad():
            for first in range(0, len(frames), size):
                chunk = frames[first : first + size]
                share = len(chunk) / len(frames)
                self._chunk(chunk, share, None, record, split, coarse=False, learn=False)
        return float(record["total"])

    def drop_coarse_cache(self) -> None:
        """The coarse encodings are not read again (the encoder is at full size from now)."""
        self.coarse_cache = None

    def _chunk(
        self,
        chunk: np.ndarray,
        share: float,
        homographies: torch.Tensor | None,
        record: dict[str, Any],
        split: dict[str, float],
        coarse: bool,
        learn: bool = True,
    ) -> None:
        """Render, encode, weigh the losses of one chunk of frames and (``learn``)
        backpropagate it, which frees its graph before the next chunk's is built."""
        problem, device = self.problem, self.device
        # The check loss is always the full encoder's: one measure before and after refining.
        encoder = problem.coarse_encoder if coarse and problem.coarse_encoder else problem.encoder
        index = torch.from_numpy(chunk).to(device)
        images = to_images(problem.frames[chunk], device)
        targets = images if problem.targets is None else to_images(problem.targets[chunk], device)
        clock = time.perf_counter()
        points = self.points_at(self.times[index])
        sketch = problem.rasterizer.render(points, self.widths[index], (self.size, self.size))
        if sketch.shape[1] == 1:
            sketch = sketch.expand(-1, 3, -1, -1)
        split["render_s"] += time.perf_counter() - clock
        clock = time.perf_counter()
        if homographies is not None:
            sketch_encoding = encoder.encode(with_views(sketch, homographies))
            target_encoding = encode_targets(encoder, with_views(targets, homographies))
        else:
            sketch_encoding = encoder.encode(sketch)
            cache = (self.coarse_cache if coarse else self.cache) if learn else self.check_cache
            target_encoding = self._targets(chunk, targets, record, encoder, cache)
        split["encode_s"] += time.perf_counter() - clock
        clock = time.perf_counter()
        encodings = (sketch_encoding, target_encoding)
        total = self._weighted(chunk, index, points, (sketch, images), encodings, share, record)
        split["loss_s"] += time.perf_counter() - clock
        clock = time.perf_counter()
        if learn:
            total.backward()
        split["backward_s"] += time.perf_counter() - clock
        record["total"] += float(total.detach())

    def _weighted(
        self,
        chunk: np.ndarray,
        index: torch.Tensor,
        points: torch.Tensor,
        images: tuple[torch.Tensor, torch.Tensor],
        encodings: tuple[Encoding, Encoding],
        share: float,
        record: dict[str, Any],
    ) -> Any:
        """The chunk's weighted loss (its ``share`` of the step's), each loss added to
        ``record``; ``images`` and ``encodings``: the sketch's and the frames'."""
        context = LossContext(
            sketch=images[0],
            target=images[1],
            sketch_encoding=encodings[0],
            target_encoding=encodings[1],
            control_points=points,
            times=self.times[index],
            frame_indices=tuple(int(i) for i in chunk),
            frame_times=self.times,
            points_at=self.points_at,
            track_positions=self.positions,
            track_visible=self.visible,
            outside_distance=self._outside_distance(chunk),
        )
        total: Any = 0.0
        for name, loss in self.problem.losses.items():
            value = loss(context)
            record[name] += float(value.detach()) * share
            total = total + self.problem.weights[name] * value * share
        return total

    def _outside_distance(self, chunk: np.ndarray) -> torch.Tensor | None:
        """(B, C, C) the chunk's distances outside its masks, computed on the host (a few
        hundred microseconds a frame) rather than kept, so memory stays the clip's masks."""
        if self.problem.masks is None:
            return None
        found = np.stack([distance_outside(mask) for mask in self.problem.masks[chunk]])
        return torch.from_numpy(found).to(self.device)

    def _targets(
        self,
        chunk: np.ndarray,
        images: torch.Tensor,
        record: dict[str, Any],
        encoder: Encoder,
        cache: TargetCache | None,
    ) -> Encoding:
        kept = cache.lookup(chunk) if cache is not None else None
        if kept is not None:
            record["cached_frames"] += len(chunk)
            return kept
        encoding = encode_targets(encoder, images)
        if cache is not None:
            cache.offer(chunk, encoding)
        return encoding
