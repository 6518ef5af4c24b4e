"""The encoder contract: encodings of the declared shapes, with gradients, that rank pictures."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from dmt_core.plugin.interfaces import Encoding
from dmt_core.testing import samples
from dmt_core.testing.base import PluginContract
from dmt_core.testing.tensors import assert_same_twice


class EncoderContract(PluginContract):
    """Checks for ``encoder`` plugins: Encoding shapes, gradients, batch invariance."""

    plugin_type = "encoder"
    batch_tolerance: float = 1e-4
    #: How far ``encode_targets`` may be from ``encode`` (largest absolute difference of the
    #: embedding and of each layer); an ONNX-runtime path differs by float rounding.
    target_tolerance: float = 1e-4
    #: The least difference of cosine similarities the similarity check needs between two
    #: pictures ranked apart: a hundred times float32 rounding of a cosine (1e-7), far below
    #: what an encoder shows (kornia's: 2e-3; a 1-layer random test CLIP: 1.3e-4).
    similarity_margin: float = 1e-5

    def make_images(self, instance: Any) -> Any:
        import torch

        height, width = instance.input_size or (224, 224)
        generator = torch.Generator().manual_seed(0)
        return torch.rand(2, 3, height, width, generator=generator)

    def test_declares_its_input_size(self, instance: Any) -> None:
        """``input_size`` is None (any size) or (H, W) positive ints."""
        size = instance.input_size
        assert size is None or (
            len(size) == 2 and all(isinstance(v, int) and v > 0 for v in size)
        ), f"input_size must be None or (H, W) positive ints, got {size!r}"

    def test_at_size_is_none_or_the_encoder_smaller(self, instance: Any) -> None:
        """``at_size`` gives None (one size only) or an encoder at that size whose embedding
        is as wide as this one's (the run's early steps use it in the same losses)."""
        import torch

        height = (instance.input_size or (224, 224))[0]
        size = max(32, height // 2 // 32 * 32)
        smaller = instance.at_size(size)
        if smaller is None:
            return
        assert smaller.input_size in ((size, size), None), (
            f"at_size({size}) works at {smaller.input_size}; expected ({size}, {size})"
        )
        images = torch.rand(2, 3, size, size, generator=torch.Generator().manual_seed(0))
        with torch.no_grad():
            small = smaller.encode(images).embedding
            full = instance.encode(self.make_images(instance)).embedding
        assert small.shape == full.shape, (
            f"at_size({size})'s embedding is {tuple(small.shape)}; expected {tuple(full.shape)}"
        )
        assert torch.isfinite(small).all()

    def test_says_whether_it_prefers_drawings(self, instance: Any) -> None:
        """``prefers_drawings`` is a bool (what ``--targets auto`` shows the encoder)."""
        assert isinstance(instance.prefers_drawings, bool), (
            f"prefers_drawings must be a bool, got {instance.prefers_drawings!r}"
        )

    def test_encode_targets_equals_encode(self, instance: Any) -> None:
        """``encode_targets`` (the frames' path, without gradients) gives ``encode``'s result
        within ``target_tolerance``."""
        import torch

        images = self.make_images(instance)
        with torch.no_grad():
            direct, targets = instance.encode(images), instance.encode_targets(images)
        assert len(targets.layers) == len(direct.layers), "a different number of layers"
        pairs = [("embedding", direct.embedding, targets.embedding)]
        pairs += [
            (f"layer {i}", a, b)
            for i, (a, b) in enumerate(zip(direct.layers, targets.layers, strict=True))
        ]
        for what, a, b in pairs:
            assert a.shape == b.shape, f"{what}: encode {tuple(a.shape)}, targets {tuple(b.shape)}"
            gap = float((a - b).abs().max())
            assert gap <= self.target_tolerance, (
                f"{what}: encode_targets differs from encode by {gap:.3g} "
                f"(tolerance {self.target_tolerance})"
            )

    def test_saliency_map(self, instance: Any) -> None:
        """``saliency`` gives an (H, W) map in [0, 1] that is higher on the sample square than
        on the empty paper around it."""
        frame = samples.sample_frames(1)[0]
        saliency = np.asarray(instance.saliency(frame))
        assert saliency.shape == frame.shape[:2], f"got {saliency.shape}"
        assert np.isfinite(saliency).all() and saliency.min() >= 0 and saliency.max() <= 1
        square = samples.sample_masks(1)[0]
        assert saliency[square].mean() > saliency[~square].mean()

    def test_encoding_shapes(self, instance: Any) -> None:
        """An ``Encoding``: a finite (B, D) embedding and (B, C, h, w) layers, B the images'."""
        import torch

        images = self.make_images(instance)
        encoding = instance.encode(images)
        assert isinstance(encoding, Encoding)
        assert encoding.embedding.ndim == 2 and encoding.embedding.shape[0] == images.shape[0]
        assert torch.isfinite(encoding.embedding).all()
        for index, layer in enumerate(encoding.layers):
            assert layer.ndim == 4 and layer.shape[0] == images.shape[0], (
                f"layer {index} has shape {tuple(layer.shape)}; expected (B, C, h, w)"
            )

    def test_gradients_reach_the_images(self, instance: Any) -> None:
        """The embedding and every layer, each on its own, carry gradients back to the images
        (the semantic loss reads the embedding, the geometric loss the layers: a detached one
        would silently switch its loss off)."""
        import torch

        images = self.make_images(instance)
        outputs = len(instance.encode(images).layers) + 1
        for index in range(outputs):
            leaf = images.clone().requires_grad_(True)
            encoding = instance.encode(leaf)
            part = encoding.embedding if index == 0 else encoding.layers[index - 1]
            what = "the embedding" if index == 0 else f"layer {index - 1}"
            assert part.requires_grad, f"{what} does not depend on the images (detached?)"
            direction = torch.randn(part.shape, generator=torch.Generator().manual_seed(index))
            (part * direction.to(part)).sum().backward()
            assert leaf.grad is not None and torch.isfinite(leaf.grad).all(), what
            assert leaf.grad.abs().sum() > 0, f"{what} does not depend on the images"

    def test_similarity_follows_the_picture(self, instance: Any) -> None:
        """The embedding of the sample frame is closer (cosine) to the next frame (the square
        moved one step) than to the frame turned upside down (the square elsewhere) or to an
        empty grey frame, by ``similarity_margin``: an embedding that ignores the image, or
        sees only its colours, cannot tell them apart."""
        import torch

        height, width = instance.input_size or (224, 224)
        frames = samples.sample_frames(samples.SAMPLE_FRAMES)
        moved_away = frames[0][::-1, ::-1].copy()
        grey = np.full_like(frames[0], 128)
        pictures = np.stack([frames[0], frames[1], moved_away, grey])
        images = torch.from_numpy(pictures).permute(0, 3, 1, 2).float().div(255)
        images = torch.nn.functional.interpolate(images, size=(height, width), mode="bilinear")
        with torch.no_grad():
            embedding = instance.encode(images).embedding.flatten(1).double()
        cosine = torch.nn.functional.cosine_similarity(embedding[:1], embedding[1:], dim=-1)
        near, far, empty = (float(c) for c in cosine)
        assert near > max(far, empty) + self.similarity_margin, (
            f"cosine similarity of the sample frame to the next frame {near:.4f}, to it upside "
            f"down {far:.4f}, to a grey frame {empty:.4f}: the next frame must be the most "
            f"similar, by {self.similarity_margin}"
        )

    def test_batch_invariance(self, instance: Any) -> None:
        """An image's result does not depend on the others in its batch (within ``batch_tolerance``
        for encoders, 1e-5 for rasterizers)."""
        import torch

        images = self.make_images(instance)
        with torch.no_grad():
            batch = instance.encode(images).embedding
            single = instance.encode(images[1:2]).embedding
        torch.testing.assert_close(batch[1:2], single, atol=self.batch_tolerance, rtol=0)

    def test_needs_no_network(self, instance: Any, monkeypatch: pytest.MonkeyPatch) -> None:
        """Encoding works with every socket refused (weights come from files, never a hub)."""
        import socket

        def refuse(*args: Any, **kwargs: Any) -> Any:
            raise AssertionError("the encoder tried to open a network connection")

        monkeypatch.setattr(socket, "socket", refuse)
        monkeypatch.setattr(socket, "create_connection", refuse)
        encoding = instance.encode(self.make_images(instance))
        assert encoding.embedding.shape[0] == 2

    def test_is_deterministic(self, instance: Any) -> None:
        """The same input gives the same (finite) output."""
        import torch

        images = self.make_images(instance)
        with torch.no_grad():
            first, second = instance.encode(images).embedding, instance.encode(images).embedding
        assert_same_twice(first, second, "the embedding", exact=False)
