"""The loss contract: a finite, differentiable scalar, zero on a match, growing with mismatch."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pytest

from dmt_core.pipeline.initialisation.drawing import distance_outside
from dmt_core.plugin.interfaces import Encoding, LossContext
from dmt_core.testing import samples
from dmt_core.testing.base import PluginContract
from dmt_core.testing.tensors import assert_follows_the_device, assert_same_twice


def _kit_encoding(images: Any) -> Encoding:
    """The loss checks' encoder: 4 x 4 average pooling (embedding: the pooled image; layers:
    the pooled and the full images). Linear, so a blend of two images encodes as the blend of
    their encodings and every distance grows with the blend."""
    import torch

    pooled = torch.nn.functional.avg_pool2d(images, 4)
    return Encoding(pooled.flatten(1), (pooled, images))


class LossContract(PluginContract):
    """Checks for ``loss`` plugins: a finite scalar, differentiable, deterministic, zero on a
    perfect match and growing with the mismatch.

    The checks build their contexts with :meth:`make_graded_context`: a mismatch of 0 is a
    sketch equal to its frames (same encodings) whose strokes move exactly with the tracks;
    a mismatch of 1 turns the sketch into another picture and moves the strokes three times
    as fast as the tracks. A loss may read any part of it.
    """

    plugin_type = "loss"
    #: False for a loss that is not zero when the sketch matches (a regulariser, say): the zero
    #: check is then skipped; growth with the mismatch is still checked.
    zero_at_match: bool = True
    #: How close to 0 the loss must be on a perfect match: float32 rounding of a mean.
    zero_tolerance: float = 1e-6

    def make_graded_context(
        self, mismatch: float, dtype: Any = None, device: Any = None
    ) -> LossContext:
        """A context of 2 of 5 frames (64 x 64 px) whose every part is off by ``mismatch`` in
        [0, 1]: the sketch is ``(1 - m) frame + m other`` (the other picture: the frame upside
        down), the encodings are the kit's (:func:`_kit_encoding`), and the strokes move by
        ``1 + 2 m`` px a frame while the tracks (a 16 px grid) and the object's mask (a box
        around the strokes at frame 0, 2 px clear of them) move by 1. Its float tensors
        are ``dtype`` (default float32), every tensor on ``device`` (default the CPU)."""
        context = self._graded_context(mismatch)
        return context if dtype is None and device is None else _on(context, dtype, device)

    def _graded_context(self, mismatch: float) -> LossContext:
        import torch

        from dmt_core.motion.trajectory import control_points

        frames, rows = 5, [0, 3]
        pictures = torch.from_numpy(samples.sample_frames(frames, (64, 64))).float() / 255
        target = pictures[rows].permute(0, 3, 1, 2).contiguous()
        other = target.flip(-2)
        sketch = ((1 - mismatch) * target + mismatch * other).requires_grad_(True)
        ys, xs = torch.meshgrid(torch.arange(0, 64, 16.0), torch.arange(0, 64, 16.0), indexing="ij")
        grid = torch.stack([xs.reshape(-1), ys.reshape(-1)], -1)
        tracks = torch.stack([grid + torch.tensor([float(t), 0.0]) for t in range(frames)])
        start = torch.tensor(
            [[[10.0, 10], [20, 14], [30, 18], [40, 22]], [[12.0, 40], [20, 44], [28, 48], [36, 52]]]
        )
        travel = torch.tensor([(1 + 2 * mismatch) * (frames - 1), 0.0])
        coefficients = torch.stack([start, start + travel], dim=2)  # (S, 4, 2 coefficients, 2)
        times = torch.linspace(0, 1, frames)
        points = control_points(coefficients, times[rows]).requires_grad_(True)
        masks = np.zeros((len(rows), 64, 64), bool)
        for row, frame in enumerate(rows):
            masks[row, 8:55, 8 + frame : 43 + frame] = True
        distance = np.stack([distance_outside(mask) for mask in masks])
        return LossContext(
            sketch=sketch,
            target=target,
            sketch_encoding=_kit_encoding(sketch),
            target_encoding=_kit_encoding(target),
            control_points=points,
            times=times[rows],
            frame_indices=tuple(rows),
            frame_times=times,
            points_at=lambda t: control_points(coefficients, t),
            track_positions=tracks,
            track_visible=torch.ones(tracks.shape[:2], dtype=torch.bool),
            outside_distance=torch.from_numpy(distance),
        )

    def make_context(self) -> LossContext:
        """The context the general checks use (default: mismatch 1)."""
        return self.make_graded_context(1.0)

    def make_matching_context(self) -> LossContext:
        """A context where the loss must be zero (default: mismatch 0)."""
        return self.make_graded_context(0.0)

    def test_returns_a_finite_scalar(self, instance: Any) -> None:
        """A finite 0-d tensor."""
        import torch

        value = instance(self.make_context())
        assert isinstance(value, torch.Tensor) and value.ndim == 0, "loss must be a 0-d tensor"
        assert torch.isfinite(value)

    def test_is_differentiable(self, instance: Any) -> None:
        """Gradients reach the sketch or the control points, finite and not all zero."""
        import torch

        context = self.make_context()
        instance(context).backward()
        leaves = [t for t in (context.sketch, context.control_points) if t is not None]
        grads = [t.grad for t in leaves if t.grad is not None]
        assert grads, "the loss does not depend on the sketch or the control points"
        assert all(torch.isfinite(g).all() for g in grads)
        assert any(g.abs().sum() > 0 for g in grads), "all gradients are zero"

    def test_is_deterministic(self, instance: Any) -> None:
        """The same input gives the same (finite) output."""
        first = instance(self.make_context()).detach()
        assert_same_twice(first, instance(self.make_context()).detach(), "the loss")

    def test_follows_the_input_dtype_and_device(self, instance: Any) -> None:
        """A float64 context gives a float64 loss; a context on another device (``meta``) gives
        the loss there."""
        import torch

        loss = instance(self.make_graded_context(1.0, dtype=torch.float64))
        assert loss.dtype == torch.float64, f"a float64 context gave a {loss.dtype} loss"
        assert_follows_the_device(
            lambda device: instance(self.make_graded_context(1.0, device=device)), "the loss"
        )

    def test_zero_where_it_should_be(self, instance: Any) -> None:
        """On a perfect match the loss is 0 within ``zero_tolerance`` (a loss offset by a
        constant would still optimise the same, but its values would mislead every log and
        weight)."""
        if not self.zero_at_match:
            pytest.skip("declared not to be zero on a match (zero_at_match = False)")
        value = instance(self.make_matching_context()).item()
        assert abs(value) <= self.zero_tolerance, (
            f"{value:.3g} on a perfect match (sketch = frames, strokes moving with the tracks)"
        )

    def test_grows_with_the_mismatch(self, instance: Any) -> None:
        """Over mismatches 0, 0.25, 0.5, 1 the loss never falls and ends higher than it began
        (a negated loss would drive the sketch away from the frames)."""
        mismatches = (0.0, 0.25, 0.5, 1.0)
        values = [instance(self.make_graded_context(m)).item() for m in mismatches]
        rises = all(b >= a - self.zero_tolerance for a, b in itertools.pairwise(values))
        assert rises and values[-1] > values[0] + self.zero_tolerance, (
            f"loss at mismatches {mismatches}: {[f'{v:.4g}' for v in values]}; it must grow "
            "as the sketch departs from the frames"
        )


def _on(context: LossContext, dtype: Any, device: Any) -> LossContext:
    """``context`` with its float tensors in ``dtype`` (None: as they are), every tensor on
    ``device`` (None: the CPU); tensors that required gradients still do; ``points_at``
    follows (on ``meta``, which holds no values, it gives points of the right shape)."""
    import dataclasses

    import torch

    def moved(value: Any) -> Any:
        if not isinstance(value, torch.Tensor):
            return value
        wanted = dtype if dtype is not None and value.is_floating_point() else value.dtype
        moved_value = value.detach().to(device or "cpu", wanted)
        return moved_value.requires_grad_(True) if value.requires_grad else moved_value

    original = context.points_at

    def points_at(t: Any) -> Any:
        assert original is not None  # only set where the context has trajectories
        source = torch.zeros(t.shape) if t.device.type == "meta" else t.detach().cpu().float()
        return moved(original(source))

    tensors = {
        f.name: moved(getattr(context, f.name))
        for f in dataclasses.fields(context)
        if isinstance(getattr(context, f.name), torch.Tensor)
    }
    return dataclasses.replace(
        context,
        **tensors,
        sketch_encoding=_kit_encoding(tensors["sketch"]),
        target_encoding=_kit_encoding(tensors["target"]),
        points_at=points_at,
    )
