"""The optimisation (paper 4.5): Adam on trajectory coefficients, frame chunks backpropagated
one at a time so that memory does not grow with the number of frames.

:class:`Optimisation` is the loop as an object: ``step`` tries one iteration, ``accept`` or
``rollback`` settle it, ``state`` is everything a checkpoint needs, and ``run`` drives them with
progress, checkpoints and interruption.
"""

from __future__ import annotations

import copy
import logging
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from dmt_core.errors import DmtError
from dmt_core.motion.bezier import dot_strokes, stroke_samples
from dmt_core.motion.trajectory import control_points
from dmt_core.pipeline.initialisation.drawing import distance_outside
from dmt_core.pipeline.optimise.adam import Adam, AdamState
from dmt_core.pipeline.optimise.augment import ViewSettings, random_homographies, with_views
from dmt_core.pipeline.optimise.checkpoint import (
    LoopState,
    load_checkpoint,
    restore,
    save_checkpoint,
)
from dmt_core.pipeline.optimise.settling import Settling, check_frames, fall, last_step, rate_factor
from dmt_core.pipeline.settings.run_config import (
    CHECKPOINT_EVERY,
    COARSE_SHARE,
    TARGET_CACHE_MIB,
    RunConfig,
)
from dmt_core.plugin.interfaces import Encoder, Encoding, Loss, LossContext, Rasterizer
from dmt_core.progress import ProgressCallback, ProgressStage

#: Non-finite steps in a row after which the optimisation stops (each halves the step size).
MAX_FAILED_STEPS = 5
LOGGER = logging.getLogger("dmt.optimise")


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


class Interrupted(DmtError):
    """The run was stopped; its state is in the checkpoint."""

    def __init__(self, iteration: int, checkpoint: Path) -> None:
        self.iteration = iteration
        super().__init__(
            f"interrupted after iteration {iteration}; state saved in {str(checkpoint)!r}: "
            "run the same command with --resume to continue"
        )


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
            strokes that collapse into dots (:data:`RESPAWN_AT`); None: none.
        coarse_encoder: ``encoder`` at the early steps' smaller input
            (``RunConfig.coarse_size``), used until :data:`REFINED`; None: full size throughout.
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


#: Shares of the iterations after which strokes that shrank into dots
#: (:func:`~dmt_core.motion.bezier.dot_strokes`) start again as the next spare strokes: a
#: dot draws nothing, and the losses would not move it anywhere else.
RESPAWN_AT = (1 / 3, 2 / 3)
#: The event a respawn records in ``Outcome.events`` (how a resumed loop counts spares used).
RESPAWNED = "dots started again"
#: The event of the step after which the early steps' smaller encoder gave way to the full one.
REFINED = "encoder at full size"


@dataclass(frozen=True)
class Snapshot:
    """The coefficients, Adam's state and its learning rate at one moment (copies)."""

    coefficients: torch.Tensor
    adam: AdamState
    learning_rate: float


@dataclass(frozen=True)
class StepBoundary:
    """The loop between two iterations, as of the last :meth:`Optimisation.accept` or
    :meth:`~Optimisation.rollback`: what an interrupt anywhere else goes back to (not to be
    confused with the sketch having *settled*, :attr:`Outcome.settled`)."""

    snapshot: Snapshot
    rng: tuple[Any, torch.Tensor]  # the loop's generator, torch's generator
    iteration: int
    events: int
    failures: int
    checks: int  # how many of Outcome.checks
    settle_start: int  # Settling.start
    settled: str | None  # Outcome.settled
    settled_at: int | None  # Outcome.settled_at


@dataclass
class Outcome:
    """How the loop ended: ``events`` (non-finite steps recovered from, with the iteration and
    the reduced learning rate; strokes started again), ``stopped`` (why it gave up early, or
    None), ``checks`` (iteration, check loss) pairs (:mod:`~dmt_core.pipeline.optimise.settling`),
    ``settled`` (why it stopped before its last iteration with the sketch done, or None) and
    ``settled_at`` (the step it settled at, before any fall of the step size, or None)."""

    events: list[dict[str, Any]] = field(default_factory=list)
    stopped: str | None = None
    checks: list[tuple[int, float]] = field(default_factory=list)
    settled: str | None = None
    settled_at: int | None = None


@dataclass(frozen=True)
class OptimisationResult:
    """coefficients: (S, P, n + 1, 2) optimised; history: one record per accepted iteration
    (each loss, ``total``, ``cached_frames``, ``seconds`` and the time split, the settle
    check's ``check_s`` included); outcome: see :class:`Outcome`."""

    coefficients: np.ndarray
    history: list[dict[str, float]]
    outcome: Outcome


class Optimisation:
    """Adam on a :class:`Problem` for at most ``config.iterations`` steps, fewer once the
    sketch settles (:mod:`~dmt_core.pipeline.optimise.settling`): then any strokes that are dots
    start again as spares first, and once it settles with none the loop stops, after the step size
    has fallen where ``config.rate_decay`` says so.

    A step whose loss or gradient is not finite is undone (:meth:`rollback`): the last good
    coefficients and Adam state come back, the learning rate halves, and the step is tried again
    on new frames; after ``MAX_FAILED_STEPS`` such steps in a row the loop stops and keeps the
    last good state.

    With ``checkpoint``, the state is saved there every ``checkpoint_every`` iterations and when
    the run is interrupted (Ctrl-C, or SIGTERM turned into KeyboardInterrupt by the CLI), which
    then raises :class:`Interrupted`. ``identity`` is what a checkpoint must match to be resumed
    (default: the configuration); :meth:`resume` refuses one made otherwise.
    """

    def __init__(
        self,
        problem: Problem,
        config: RunConfig,
        checkpoint: Path | None = None,
        checkpoint_every: int = CHECKPOINT_EVERY,
        identity: Mapping[str, Any] | None = None,
    ) -> None:
        self.problem, self.config = problem, config
        self.checkpoint, self.checkpoint_every = checkpoint, checkpoint_every
        self.identity = dict(identity) if identity is not None else config.as_dict()
        device = self.device = config.device
        self.generator = np.random.default_rng(config.seed)
        torch.manual_seed(config.seed)
        self.frame_count, self.size = problem.frames.shape[0], problem.frames.shape[1]
        self.times = torch.linspace(0, 1, self.frame_count, device=device)
        self.parameters = torch.tensor(
            problem.coefficients, dtype=torch.float32, device=device, requires_grad=True
        )
        self.widths = torch.from_numpy(np.array(problem.widths)).to(device)
        self.optimiser = Adam(self.parameters, lr=config.learning_rate)
        # Frames stay uint8 on the host and are converted chunk by chunk; their encodings are
        # kept within a fixed budget, so nothing on the device grows with the clip.
        self.views = ViewSettings(views=config.augmentations)
        cached = config.cache_targets and not self.views.views
        self.cache = TargetCache(TARGET_CACHE_MIB * 2**20) if cached else None
        coarse = cached and problem.coarse_encoder is not None
        self.coarse_cache = TargetCache(TARGET_CACHE_MIB * 2**20) if coarse else None
        self.positions = torch.from_numpy(np.nan_to_num(problem.track_positions)).to(device)
        self.visible = torch.from_numpy(np.array(problem.track_visible)).to(device)
        self.iteration = 0
        self.history: list[dict[str, float]] = []
        self.outcome = Outcome()
        self.failures = 0
        self.settling = Settling(config.settle, self.outcome.checks)
        self.check_frames = check_frames(self.frame_count)
        # The check frames' encodings are kept apart, whatever the cache's budget: a few
        # frames, encoded once.
        self.check_cache = TargetCache(2**62) if config.cache_targets else None
        self._good = self._snapshot()
        self._boundary = self._mark_boundary()

    def coarse(self) -> bool:
        """Whether the steps encode at the early steps' smaller size (``coarse_size``)."""
        return self.problem.coarse_encoder is not None and not any(
            event["event"] == REFINED for event in self.outcome.events
        )

    def points_at(self, t: torch.Tensor) -> torch.Tensor:
        """(K,) times -> (K, S, P, 2) control points, differentiable."""
        return control_points(self.parameters, t, self.problem.basis)

    def step(self) -> dict[str, Any]:
        """One iteration on a random batch of frames: losses, backward, Adam (if finite).
        Returns its record; ``record["finite"]`` says whether to :meth:`accept` it."""
        began = time.perf_counter()
        count = min(self.config.batch_frames, self.frame_count)
        batch = np.sort(self.generator.choice(self.frame_count, size=count, replace=False))
        self.optimiser.zero_grad()
        record: dict[str, Any] = {name: 0.0 for name in self.problem.losses}
        record["total"] = 0.0
        record["cached_frames"] = 0  # frames whose target encodings the cache gave
        split = {"render_s": 0.0, "encode_s": 0.0, "loss_s": 0.0, "backward_s": 0.0}
        homographies = None
        if self.views.views:
            # Drawn from the loop's generator so that a resumed run sees the same views.
            seed = int(self.generator.integers(2**62))
            homographies = random_homographies(
                self.views.views,
                (self.size, self.size),
                self.views,
                torch.Generator().manual_seed(seed),
            )
        chunk_size = self.config.chunk_frames
        for first in range(0, len(batch), chunk_size):
            chunk = batch[first : first + chunk_size]
            self._chunk(chunk, len(chunk) / len(batch), homographies, record, split)
        grad = self.parameters.grad
        record["finite"] = bool(
            np.isfinite(record["total"]) and grad is not None and torch.isfinite(grad).all()
        )
        if record["finite"]:
            factor = rate_factor(self.iteration, self.fall(), self.config.rate_decay)
            self.optimiser.step(factor)
            record["finite"] = bool(torch.isfinite(self.parameters).all())
        record["seconds"] = time.perf_counter() - began
        record.update(split)
        return record

    def _chunk(
        self,
        chunk: np.ndarray,
        share: float,
        homographies: torch.Tensor | None,
        record: dict[str, Any],
        split: dict[str, float],
        learn: bool = True,
    ) -> None:
        """Render, encode, weigh the losses of one chunk of frames and (``learn``)
        backpropagate it, which frees its graph before the next chunk's is built."""
        problem, device = self.problem, self.device
        # The check loss is always the full encoder's: one measure before and after refining.
        coarse = learn and self.coarse()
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
        context = LossContext(
            sketch=sketch,
            target=images,
            sketch_encoding=sketch_encoding,
            target_encoding=target_encoding,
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
        for name, loss in problem.losses.items():
            value = loss(context)
            record[name] += float(value.detach()) * share
            total = total + problem.weights[name] * value * share
        split["loss_s"] += time.perf_counter() - clock
        clock = time.perf_counter()
        if learn:
            total.backward()
        split["backward_s"] += time.perf_counter() - clock
        record["total"] += float(total.detach())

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

    def fall(self) -> tuple[int, int] | None:
        """The steps over which the step size falls
        (:func:`~dmt_core.pipeline.optimise.settling.fall`)."""
        config = self.config
        return fall(self.outcome.settled_at, config.iterations, config.rate_decay)

    def last_step(self) -> int:
        """The step the loop ends after, as things stand."""
        config = self.config
        return last_step(self.outcome.settled_at, config.iterations, config.rate_decay)

    def accept(self, record: dict[str, Any]) -> None:
        """Keep a finite step: it joins the history and becomes the last good state."""
        record.pop("finite", None)
        self.failures = 0
        self.history.append(record)
        self.iteration += 1
        span = self.fall()
        # While the step size falls, no stroke starts again (it would have no time to find
        # its place) and the sketch has nothing left to settle.
        steady = span is None or self.iteration < span[0]
        if steady and self.iteration in {round(f * self.config.iterations) for f in RESPAWN_AT}:
            self._respawn()
        # Full size for the fall at the latest (from COARSE_SHARE without it).
        if self.coarse() and (
            not steady or self.iteration >= round(COARSE_SHARE * self.config.iterations)
        ):
            self._refine()
        clock = time.perf_counter()
        if steady:
            self._check_settled()
        record["check_s"] = time.perf_counter() - clock  # the settle check's share of the step
        record["seconds"] += record["check_s"]
        self._good = self._snapshot()
        self._boundary = self._mark_boundary()  # last: an interrupt before it undoes this step

    def _check_settled(self) -> None:
        """Where a check is due, compute the check loss; where the sketch has settled, start
        its dots again, or (none) go to full size where it is not and end the loop (after
        the fall of the step size, where there is one, at full size) with the reason; at a
        constant step size it must settle at full size first."""
        if not self.settling.due(self.iteration):
            return
        fell = self.settling.observe(self.iteration, self.check_loss())
        if fell is None or not self.settling.settled(fell):
            return
        if self._respawn():
            return
        if self.coarse():
            self._refine()
            if self.fall() is None:
                self.settling.restart()
                return
        self.outcome.settled_at = self.iteration
        self.outcome.settled = self.settling.message(
            self.iteration, fell, len(self.check_frames), self.fall()
        )

    def _refine(self) -> None:
        """From the next step on, encode at full size (the check loss already is: the sketch
        is measured the same way before and after)."""
        self.outcome.events.append({"iteration": self.iteration, "event": REFINED})
        self.coarse_cache = None  # not read again

    def check_loss(self) -> float:
        """The weighted loss of the sketch now on the check frames, without gradients (and
        without views: the same frames scored the same way each time)."""
        record: dict[str, Any] = {name: 0.0 for name in self.problem.losses}
        record.update(total=0.0, cached_frames=0)
        split = dict.fromkeys(("render_s", "encode_s", "loss_s", "backward_s"), 0.0)
        frames, size = self.check_frames, self.config.chunk_frames
        with torch.no_grad():
            for first in range(0, len(frames), size):
                chunk = frames[first : first + size]
                share = len(chunk) / len(frames)
                self._chunk(chunk, share, None, record, split, learn=False)
        return float(record["total"])

    def rollback(self) -> bool:
        """Undo a non-finite step: the last good state with half the learning rate. Returns
        False (and sets ``outcome.stopped``) after ``MAX_FAILED_STEPS`` in a row."""
        self.failures += 1
        self._restore_snapshot(self._good)
        self.optimiser.lr *= 0.5
        rate = self.optimiser.lr
        self._good = self._snapshot()  # with the halved rate, so failures in a row compound
        self.outcome.events.append(
            {
                "iteration": self.iteration,
                "event": "non-finite loss or gradient",
                "learning_rate": rate,
            }
        )
        self._boundary = self._mark_boundary()
        if self.failures < MAX_FAILED_STEPS:
            return True
        self.outcome.stopped = (
            f"{self.failures} non-finite steps in a row at iteration {self.iteration} "
            f"(learning rate down to {rate:.3g}); kept the last good state"
        )
        return False

    def _respawn(self) -> bool:
        """Give each stroke that is a dot now the next spare's coefficients, and forget its
        Adam momentum (its step sizes stay: they are of the right scale); the settling
        window starts again. Returns whether any stroke was started again."""
        spares = self.problem.spares
        used = sum(len(e["strokes"]) for e in self.outcome.events if e["event"] == RESPAWNED)
        if spares is None or used >= len(spares):
            return False
        with torch.no_grad():
            points = self.points_at(self.times).cpu().numpy()
        dots = np.flatnonzero(dot_strokes(stroke_samples(points), self.widths.cpu().numpy()))
        dots = dots[: len(spares) - used]
        if not len(dots):
            return False
        with torch.no_grad():
            self.parameters[dots] = torch.as_tensor(
                spares[used : used + len(dots)],
                dtype=self.parameters.dtype,
                device=self.parameters.device,
            )
            if self.optimiser.exp_avg is not None:
                self.optimiser.exp_avg[dots] = 0
        self.outcome.events.append(
            {"iteration": self.iteration, "event": RESPAWNED, "strokes": dots.tolist()}
        )
        self.settling.restart()
        return True

    def state(self) -> LoopState:
        """The loop's whole state between two iterations (what a checkpoint holds)."""
        return LoopState(
            iteration=self.iteration,
            coefficients=self.parameters,
            optimiser=self.optimiser,
            generator=self.generator,
            history=self.history,
            events=self.outcome.events,
            failures=self.failures,
            rate_setting=self.config.learning_rate,
            settle_start=self.settling.start,
            checks=self.outcome.checks,
            settled=self.outcome.settled,
            settled_at=self.outcome.settled_at,
            settle_threshold=self.settling.threshold,
        )

    def resume(self) -> None:
        """Continue from the checkpoint (refused if it was made with another identity)."""
        if self.checkpoint is None:
            raise DmtError("resume needs a checkpoint path")
        saved = load_checkpoint(self.checkpoint, self.identity)
        self.iteration, self.history = restore(
            saved, self.parameters, self.optimiser, self.generator
        )
        self.outcome.events.extend(saved.get("events", []))
        self.failures = int(saved.get("failures", 0))
        # In place: the settling shares the list.
        self.outcome.checks[:] = [(int(i), float(v)) for i, v in saved.get("checks", [])]
        self.settling.start = int(saved.get("settle_start", 0))
        self.outcome.settled = saved.get("settled")
        settled_at = saved.get("settled_at")
        if settled_at is None and self.outcome.settled:  # saved before the step size fell
            settled_at = self.iteration
        self.outcome.settled_at = None if settled_at is None else int(settled_at)
        made_with = saved.get("settle_threshold")
        if self.outcome.settled and made_with is not None and self.settling.threshold < made_with:
            # A lower threshold than it settled under: it has not settled by this one.
            self.outcome.settled, self.outcome.settled_at = None, None
            self.settling.restart()
        self._good = self._snapshot()
        self._boundary = self._mark_boundary()

    def current(self) -> np.ndarray:
        """A copy of the coefficients as they are now, (S, P, n + 1, 2)."""
        return self.parameters.detach().cpu().numpy().copy()

    def run(self, progress: ProgressCallback | None = None) -> OptimisationResult:
        """Step until ``config.iterations`` are accepted, the sketch settles or the loop gives
        up; each progress update's ``snapshot`` returns :meth:`current`."""
        with ProgressStage(
            progress, "optimising", total=self.config.iterations, snapshot=self.current
        ) as stage:
            if self.iteration:
                stage.advance(self.iteration)
            try:
                while self.iteration < self.last_step():
                    record = self.step()
                    if not record["finite"]:
                        if not self.rollback():
                            break
                        continue
                    self.accept(record)
                    stage.advance(loss=round(record["total"], 5))
                    if self.checkpoint is not None and self.iteration % self.checkpoint_every == 0:
                        save_checkpoint(self.checkpoint, self.state(), self.identity)
            except KeyboardInterrupt:
                self._save_interrupted()
        if self.outcome.settled:
            LOGGER.info(self.outcome.settled)
        return OptimisationResult(
            self.parameters.detach().cpu().numpy(), self.history, self.outcome
        )

    def _save_interrupted(self) -> None:
        """Save the loop as it was at the last step boundary (:class:`StepBoundary`), wherever
        the interrupt came, so that resuming gives exactly the uninterrupted result; then raise
        :class:`Interrupted`."""
        if self.checkpoint is None:
            raise KeyboardInterrupt
        self.go_back(self._boundary)
        save_checkpoint(self.checkpoint, self.state(), self.identity)
        raise Interrupted(self.iteration, self.checkpoint) from None

    def go_back(self, boundary: StepBoundary) -> None:
        """Put the loop back as it was at ``boundary`` (:meth:`_mark_boundary`)."""
        self._restore_snapshot(boundary.snapshot)
        self.generator.bit_generator.state, rng = boundary.rng
        torch.set_rng_state(rng)
        self.iteration, self.failures = boundary.iteration, boundary.failures
        self.settling.start, self.outcome.settled = boundary.settle_start, boundary.settled
        self.outcome.settled_at = boundary.settled_at
        del self.outcome.checks[boundary.checks :]
        del self.history[boundary.iteration :]  # a step accepted after the boundary
        del self.outcome.events[boundary.events :]
        self._good, self._boundary = boundary.snapshot, boundary

    def _mark_boundary(self) -> StepBoundary:
        rng = (copy.deepcopy(self.generator.bit_generator.state), torch.get_rng_state())
        return StepBoundary(
            snapshot=self._good,
            rng=rng,
            iteration=self.iteration,
            events=len(self.outcome.events),
            failures=self.failures,
            checks=len(self.outcome.checks),
            settle_start=self.settling.start,
            settled=self.outcome.settled,
            settled_at=self.outcome.settled_at,
        )

    def _snapshot(self) -> Snapshot:
        adam = self.optimiser
        return Snapshot(self.parameters.detach().clone(), adam.state(), adam.lr)

    def _restore_snapshot(self, snapshot: Snapshot) -> None:
        with torch.no_grad():
            self.parameters.copy_(snapshot.coefficients)
        self.optimiser.load(snapshot.adam)
        self.optimiser.lr = snapshot.learning_rate
