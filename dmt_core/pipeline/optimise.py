"""The optimisation (paper 4.5): Adam on trajectory coefficients, frame chunks backpropagated
one at a time so that memory does not grow with the number of frames."""

from __future__ import annotations

import copy
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from dmt_core.augment import ViewSettings, random_homographies, with_views
from dmt_core.errors import DmtError
from dmt_core.interfaces import Encoding, LossContext
from dmt_core.pipeline.checkpoint import LoopState, load_checkpoint, restore, save_checkpoint
from dmt_core.progress import ProgressCallback, ProgressStage
from dmt_core.trajectory import control_points

#: Non-finite steps in a row after which the optimisation stops (each halves the step size).
MAX_FAILED_STEPS = 5


def to_images(frames: np.ndarray, device: str) -> torch.Tensor:
    """(T, S, S, 3) uint8 -> (T, 3, S, S) float in [0, 1]."""
    return torch.from_numpy(frames).permute(0, 3, 1, 2).float().div(255).to(device)


def encode_targets(encoder: Any, images: torch.Tensor) -> Encoding:
    """Frames' encoding without gradients (through onnxruntime where the encoder offers it)."""
    encode = getattr(encoder, "encode_targets", None) or encoder.encode
    with torch.no_grad():
        return encode(images)


def target_encodings(encoder: Any, images: torch.Tensor, chunk: int) -> list[Encoding]:
    """Each frame's encoding, one per frame, computed in chunks without gradients."""
    encodings = []
    for first in range(0, len(images), chunk):
        batch = encode_targets(encoder, images[first : first + chunk])
        for row in range(batch.embedding.shape[0]):
            layers = tuple(layer[row : row + 1] for layer in batch.layers)
            encodings.append(Encoding(batch.embedding[row : row + 1], layers))
    return encodings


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


def optimise(
    coefficients: np.ndarray,
    widths: np.ndarray,
    frames_rgb: np.ndarray,
    tracks_positions: np.ndarray,
    tracks_visible: np.ndarray,
    rasterizer: Any,
    encoder: Any,
    losses: Mapping[str, Any],
    weights: Mapping[str, float],
    config: Any,
    progress: ProgressCallback | None = None,
    checkpoint: Path | None = None,
    checkpoint_every: int = 50,
    resume: bool = False,
) -> tuple[np.ndarray, list[dict[str, float]], Outcome]:
    """Run ``config.iterations`` Adam steps; returns the coefficients, the per-iteration losses
    and the :class:`Outcome`.

    A step whose loss or gradient is not finite is undone: the last good coefficients and Adam
    state come back, the learning rate halves, and the step is tried again on new frames; after
    ``MAX_FAILED_STEPS`` such steps in a row the loop stops and keeps the last good state.

    With ``checkpoint``, the loop state is saved there every ``checkpoint_every`` iterations and
    when the run is interrupted (Ctrl-C, or SIGTERM turned into KeyboardInterrupt by the CLI),
    which then raises :class:`Interrupted`; ``resume`` continues from the saved state.
    """
    device = config.device
    generator = np.random.default_rng(config.seed)
    torch.manual_seed(config.seed)
    frames = frames_rgb.shape[0]
    size = frames_rgb.shape[1]
    times = torch.linspace(0, 1, frames, device=device)
    parameters = torch.tensor(coefficients, dtype=torch.float32, device=device, requires_grad=True)
    width_tensor = torch.from_numpy(np.array(widths)).to(device)
    optimiser = torch.optim.Adam([parameters], lr=config.learning_rate)
    # Frames stay uint8 on the host and are converted chunk by chunk; their encodings are
    # recomputed per chunk unless cached, so nothing on the device grows with the clip.
    views = ViewSettings(views=config.augmentations)
    cached = (
        target_encodings(encoder, to_images(frames_rgb, device), max(1, config.chunk_frames))
        if config.cache_targets and not views.views
        else None
    )

    def targets_of(chunk: np.ndarray, images: torch.Tensor) -> Encoding:
        if cached is not None:
            return stack([cached[i] for i in chunk])
        return encode_targets(encoder, images)

    positions = torch.from_numpy(np.nan_to_num(tracks_positions)).to(device)
    visible = torch.from_numpy(np.array(tracks_visible)).to(device)

    def points_at(t: torch.Tensor) -> torch.Tensor:
        return control_points(parameters, t, config.basis)

    def step() -> dict[str, float]:
        began = time.perf_counter()
        count = min(config.batch_frames, frames)
        batch = np.sort(generator.choice(frames, size=count, replace=False))
        optimiser.zero_grad(set_to_none=True)
        record = {name: 0.0 for name in losses}
        record["total"] = 0.0
        split = {"render_s": 0.0, "encode_s": 0.0, "loss_s": 0.0, "backward_s": 0.0}
        if views.views:
            # Drawn from the loop's generator so that a resumed run sees the same views.
            seed = int(generator.integers(2**62))
            homographies = random_homographies(
                views.views, (size, size), views, torch.Generator().manual_seed(seed)
            )
        for first in range(0, len(batch), config.chunk_frames):
            chunk = batch[first : first + config.chunk_frames]
            index = torch.from_numpy(chunk).to(device)
            images = to_images(frames_rgb[chunk], device)
            clock = time.perf_counter()
            points = points_at(times[index])
            sketch = rasterizer.render(points, width_tensor[index], (size, size))
            if sketch.shape[1] == 1:
                sketch = sketch.expand(-1, 3, -1, -1)
            split["render_s"] += time.perf_counter() - clock
            clock = time.perf_counter()
            if views.views:
                sketch_encoding = encoder.encode(with_views(sketch, homographies))
                target_encoding = encode_targets(encoder, with_views(images, homographies))
            else:
                sketch_encoding = encoder.encode(sketch)
                target_encoding = targets_of(chunk, images)
            split["encode_s"] += time.perf_counter() - clock
            clock = time.perf_counter()
            context = LossContext(
                sketch=sketch,
                target=images,
                sketch_encoding=sketch_encoding,
                target_encoding=target_encoding,
                control_points=points,
                times=times[index],
                extras={
                    "points_at": points_at,
                    "track_positions": positions,
                    "track_visible": visible,
                    "frame_times": times,
                    "frame_indices": [int(i) for i in chunk],
                },
            )
            share = len(chunk) / len(batch)
            total = 0.0
            for name, loss in losses.items():
                value = loss(context)
                record[name] += float(value.detach()) * share
                total = total + weights[name] * value * share
            split["loss_s"] += time.perf_counter() - clock
            clock = time.perf_counter()
            total.backward()  # frees this chunk's graph before the next one is built
            split["backward_s"] += time.perf_counter() - clock
            record["total"] += float(total.detach())
        record["finite"] = bool(
            np.isfinite(record["total"])
            and parameters.grad is not None
            and torch.isfinite(parameters.grad).all()
        )
        if record["finite"]:
            optimiser.step()
            record["finite"] = bool(torch.isfinite(parameters).all())
        record["seconds"] = time.perf_counter() - began
        record.update(split)
        return record

    history: list[dict[str, float]] = []
    outcome = Outcome()
    iteration = 0
    settings = config.as_dict()
    if resume and checkpoint is not None:
        saved = load_checkpoint(checkpoint, settings)
        iteration, history = restore(saved, parameters, optimiser, generator)
        outcome.events.extend(saved.get("events", []))

    def state() -> LoopState:
        return LoopState(iteration, parameters, optimiser, generator, history, outcome.events)

    good = _snapshot(parameters, optimiser)
    start = (generator.bit_generator.state, torch.get_rng_state())
    failures = 0
    with ProgressStage(progress, "optimising", total=config.iterations) as stage:
        if iteration:
            stage.advance(iteration)
        try:
            while iteration < config.iterations:
                # Where this iteration starts from, so that an interruption part-way through it
                # saves a state that resumes exactly as if it had never begun.
                start = (generator.bit_generator.state, torch.get_rng_state())
                record = step()
                if not record.pop("finite"):
                    # Back to the last good state, with half the step size; give up after a few.
                    failures += 1
                    _restore_snapshot(good, parameters, optimiser)
                    for group in optimiser.param_groups:
                        group["lr"] *= 0.5
                    rate = optimiser.param_groups[0]["lr"]
                    outcome.events.append(
                        {"iteration": iteration, "event": "non-finite loss or gradient",
                         "learning_rate": rate}
                    )  # fmt: skip
                    if failures >= MAX_FAILED_STEPS:
                        outcome.stopped = (
                            f"{failures} non-finite steps in a row at iteration {iteration} "
                            f"(learning rate down to {rate:.3g}); kept the last good state"
                        )
                        break
                    continue
                failures = 0
                history.append(record)
                iteration, good = iteration + 1, _snapshot(parameters, optimiser)
                stage.advance(loss=round(record["total"], 5))
                if checkpoint is not None and iteration % checkpoint_every == 0:
                    save_checkpoint(checkpoint, state(), settings)
        except KeyboardInterrupt:
            if checkpoint is None:
                raise
            _restore_snapshot(good, parameters, optimiser)
            generator.bit_generator.state, rng = start
            torch.set_rng_state(rng)
            del history[iteration:]
            save_checkpoint(checkpoint, state(), settings)
            raise Interrupted(iteration, checkpoint) from None
    return parameters.detach().cpu().numpy(), history, outcome


@dataclass
class Outcome:
    """How the loop ended: ``events`` (non-finite steps recovered from, with the iteration and
    the reduced learning rate) and ``stopped`` (why it gave up early, or None)."""

    events: list[dict[str, Any]] = field(default_factory=list)
    stopped: str | None = None


def _snapshot(parameters: torch.Tensor, optimiser: torch.optim.Adam) -> tuple[Any, Any]:
    return parameters.detach().clone(), copy.deepcopy(optimiser.state_dict())


def _restore_snapshot(
    snapshot: tuple[Any, Any], parameters: torch.Tensor, optimiser: torch.optim.Adam
) -> None:
    values, state = snapshot
    with torch.no_grad():
        parameters.copy_(values)
    optimiser.load_state_dict(copy.deepcopy(state))
