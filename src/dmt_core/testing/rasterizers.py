"""The rasterizer contract: strokes drawn where they are, as wide as declared, differentiably."""

from __future__ import annotations

from typing import Any

from dmt_core.testing.base import PluginContract
from dmt_core.testing.tensors import assert_follows_the_device, assert_same_twice


class RasterizerContract(PluginContract):
    """Checks for ``rasterizer`` plugins: output range and shape, ink, gradients (float64
    gradcheck), batch invariance, determinism."""

    plugin_type = "rasterizer"
    canvas: tuple[int, int] = (32, 40)  # (H, W)
    gradcheck_canvas: tuple[int, int] = (12, 14)
    #: How far (px) a straight stroke's ink centre may be from the stroke (see the check).
    position_tolerance: float = 0.25
    #: How far a straight stroke's ink across may be from its width, relative: dmt's soft
    #: rasteriser is exact, a sigmoid edge of 0.5 px within 2%.
    width_tolerance: float = 0.1

    def make_scene(
        self, dtype: Any = None, canvas: tuple[int, int] | None = None
    ) -> tuple[Any, Any]:
        """Control points (B=2, S=3, 4, 2) and widths (B, S) on ``canvas`` (or ``self.canvas``)."""
        import torch

        generator = torch.Generator().manual_seed(0)
        height, width = canvas or self.canvas
        scale = torch.tensor([width, height], dtype=torch.float64)
        unit = torch.rand(2, 3, 4, 2, generator=generator, dtype=torch.float64)
        points = (0.2 + 0.6 * unit) * scale
        widths = torch.full((2, 3), 2.0, dtype=torch.float64)
        dtype = dtype or torch.float32
        return points.to(dtype), widths.to(dtype)

    def test_output_shape_and_range(self, instance: Any) -> None:
        """(B, 1 or 3, H, W) in [0, 1], finite, in the points' dtype."""
        import torch

        points, widths = self.make_scene()
        images = instance.render(points, widths, self.canvas)
        assert images.ndim == 4 and images.shape[0] == points.shape[0]
        assert tuple(images.shape[2:]) == self.canvas and images.shape[1] in (1, 3)
        assert images.dtype == points.dtype
        assert torch.isfinite(images).all()
        assert images.min() >= 0 and images.max() <= 1

    def test_opacity(self, instance: Any) -> None:
        """``opacity`` 1 draws as no opacity; 0 draws nothing; 0.5 draws lighter ink."""
        import torch

        points, widths = self.make_scene()
        plain = instance.render(points, widths, self.canvas)
        ones = torch.ones(widths.shape, dtype=widths.dtype)
        torch.testing.assert_close(
            instance.render(points, widths, self.canvas, opacity=ones), plain
        )
        empty = instance.render(points, widths, self.canvas, opacity=0 * ones)
        torch.testing.assert_close(empty, torch.ones_like(empty), atol=1e-4, rtol=0)
        half = instance.render(points, widths, self.canvas, opacity=0.5 * ones)
        assert half.min() > plain.min() + 0.1, "half opacity should draw lighter ink"

    def test_draws_ink_only_near_strokes(self, instance: Any) -> None:
        """Strokes leave ink; strokes far outside the canvas leave white paper (within 1e-4)."""
        import torch

        points, widths = self.make_scene()
        images = instance.render(points, widths, self.canvas)
        assert images.min() < 0.5, "strokes left no ink"
        outside = points + 10 * max(self.canvas)
        blank = instance.render(outside, widths, self.canvas)
        torch.testing.assert_close(blank, torch.ones_like(blank), atol=1e-4, rtol=0)

    def _line(self, instance: Any, vertical: bool, width: float) -> Any:
        """(H, W) ink (1 - paper) of one straight stroke: horizontal along y = 10 from x = 8
        to 32, or vertical along x = 30 from y = 6 to 26, of full width ``width``."""
        import torch

        if vertical:
            points = [[30.0, 6.0], [30.0, 12.0 + 2 / 3], [30.0, 19.0 + 1 / 3], [30.0, 26.0]]
        else:
            points = [[8.0, 10.0], [16.0, 10.0], [24.0, 10.0], [32.0, 10.0]]
        image = instance.render(torch.tensor([[points]]), torch.tensor([[width]]), self.canvas)
        return 1 - image[0].mean(0)

    def test_draws_where_the_points_are(self, instance: Any) -> None:
        """A straight stroke's ink is centred on it: x is the column, y the row (y grows
        downwards), pixel centres at integers; within ``position_tolerance`` px (a symmetric
        stroke's ink centre is exact up to rounding; the diffvg convention, pixel (i, j)
        spanning [i, i + 1), shows as 0.5 px)."""
        import torch

        height, width = self.canvas
        rows = torch.arange(height, dtype=torch.float32)[:, None].expand(height, width)
        columns = torch.arange(width, dtype=torch.float32)[None, :].expand(height, width)
        for vertical, expected in ((False, (20.0, 10.0)), (True, (30.0, 16.0))):
            ink = self._line(instance, vertical, 3.0)
            total = float(ink.sum())
            assert total > 0, "a 3 px stroke left no ink"
            centre = (float((ink * columns).sum()) / total, float((ink * rows).sum()) / total)
            off = max(abs(a - b) for a, b in zip(centre, expected, strict=True))
            assert off <= self.position_tolerance, (
                f"the {'vertical' if vertical else 'horizontal'} stroke through {expected} "
                f"(x, y) drew ink centred at ({centre[0]:.2f}, {centre[1]:.2f})"
            )

    def test_draws_the_declared_width(self, instance: Any) -> None:
        """``widths`` are full widths: across a straight stroke of width w the ink adds up to
        w pixels, within ``width_tolerance`` (relative; antialiasing spreads ink, it does not
        add any), for w = 2 and 5."""
        for width in (2.0, 5.0):
            across = float(self._line(instance, False, width)[:, 20].sum())
            assert abs(across - width) <= self.width_tolerance * width, (
                f"a stroke of width {width} px drew {across:.2f} px of ink across (half-widths"
                " read as widths would draw twice as much)"
            )

    def test_batch_invariance(self, instance: Any) -> None:
        """An image's result does not depend on the others in its batch (within ``batch_tolerance``
        for encoders, 1e-5 for rasterizers)."""
        import torch

        points, widths = self.make_scene()
        batch = instance.render(points, widths, self.canvas)
        single = instance.render(points[1:2], widths[1:2], self.canvas)
        torch.testing.assert_close(batch[1:2], single, atol=1e-5, rtol=0)

    def test_is_deterministic(self, instance: Any) -> None:
        """The same input gives the same (finite) output."""
        points, widths = self.make_scene()
        first = instance.render(points, widths, self.canvas)
        assert_same_twice(first, instance.render(points, widths, self.canvas), "the render")

    def test_follows_the_input_dtype(self, instance: Any) -> None:
        """Points and widths in float32 give a float32 image, in float64 a float64 one."""
        import torch

        for dtype in (torch.float32, torch.float64):
            points, widths = self.make_scene(dtype)
            image = instance.render(points, widths, self.canvas)
            assert image.dtype == dtype, f"{dtype} inputs gave a {image.dtype} image"

    def test_follows_the_input_device(self, instance: Any) -> None:
        """Inputs on another device (``meta``, which every machine has) give the image there;
        a tensor built on the CPU regardless is caught as it would be on CUDA."""
        points, widths = self.make_scene()

        def render(device: str) -> Any:
            return instance.render(points.to(device), widths.to(device), self.canvas)

        assert_follows_the_device(render, "render()")

    def test_gradients_reach_points_and_widths(self, instance: Any) -> None:
        """Finite, non-zero gradients reach the control points and the widths."""
        import torch

        points, widths = self.make_scene()
        points.requires_grad_(True)
        widths.requires_grad_(True)
        instance.render(points, widths, self.canvas).sum().backward()
        for name, tensor in (("control points", points), ("widths", widths)):
            assert tensor.grad is not None, f"no gradient for {name}"
            assert torch.isfinite(tensor.grad).all(), f"non-finite gradient for {name}"
            assert tensor.grad.abs().sum() > 0, f"zero gradient for {name}"

    def test_float64_gradcheck(self, instance: Any) -> None:
        """Analytic gradients match finite differences on a small float64 scene."""
        import torch

        points, widths = self.make_scene(torch.float64, self.gradcheck_canvas)
        points, widths = points[:1, :2].clone(), widths[:1, :2].clone() + 0.5
        points.requires_grad_(True)
        widths.requires_grad_(True)

        def render(p: Any, w: Any) -> Any:
            return instance.render(p, w, self.gradcheck_canvas)

        assert torch.autograd.gradcheck(render, (points, widths), eps=1e-6, atol=1e-5, rtol=1e-3)
