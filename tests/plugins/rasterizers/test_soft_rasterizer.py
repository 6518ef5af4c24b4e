"""The builtin ``soft`` rasterizer: contract, agreement with skia and with a dense evaluation,
and gradients that recover a displacement."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dmt_core import DmtError, ShapeError
from dmt_core.testing import RasterizerContract
from dmt_core.testing.samples import stroke_scene
from dmt_plugins.rasterizers.geometry import flatten
from dmt_plugins.rasterizers.soft import SoftRasterizer, transmittance


class TestSoftRasterizer(RasterizerContract):
    plugin = SoftRasterizer
    distribution = "dmt-sketch"


def scene(kind: str, strokes: int, size: int) -> torch.Tensor:
    """A reference-recipe scene in dmt's coordinates (pixel centres at integers)."""
    return stroke_scene(kind, strokes, size) - 0.5


def skia_render(points: np.ndarray, width: float, size: int) -> np.ndarray:
    """Strokes drawn by skia (anti-aliased, round caps), grey in [0, 1], 1 = paper."""
    skia = pytest.importorskip("skia")
    surface = skia.Surface(size, size)
    canvas = surface.getCanvas()
    canvas.clear(skia.ColorWHITE)
    paint = skia.Paint(
        AntiAlias=True,
        Color=skia.ColorBLACK,
        Style=skia.Paint.kStroke_Style,
        StrokeWidth=width,
        StrokeCap=skia.Paint.kRound_Cap,
        StrokeJoin=skia.Paint.kRound_Join,
    )
    for stroke in points + 0.5:  # skia's pixel (i, j) spans [i, i + 1): its centre is i + 0.5
        path = skia.Path()
        path.moveTo(*stroke[0])
        path.cubicTo(*stroke[1], *stroke[2], *stroke[3])
        canvas.drawPath(path, paint)
    image = surface.makeImageSnapshot().toarray()  # (H, W, 4) BGRA uint8
    return image[..., :3].mean(-1) / 255.0


def ink_iou(a: np.ndarray, b: np.ndarray) -> float:
    ink_a, ink_b = a < 0.5, b < 0.5
    return float((ink_a & ink_b).sum() / (ink_a | ink_b).sum())


@pytest.mark.parametrize("size", [224, 512])
@pytest.mark.parametrize(("kind", "strokes"), [("uniform", 16), ("uniform", 64), ("clipasso", 64)])
def test_matches_skia(kind: str, strokes: int, size: int) -> None:
    points = scene(kind, strokes, size)
    width = 3.0 * size / 224
    ours = SoftRasterizer().render(points[None], torch.full((1, strokes), width), (size, size))
    theirs = skia_render(points.numpy(), width, size)
    assert ink_iou(ours[0, 0].numpy(), theirs) >= 0.95
    assert np.abs(ours[0, 0].numpy() - theirs).mean() < 0.02


def dense_reference(
    points: torch.Tensor, widths: torch.Tensor, size: tuple[int, int]
) -> torch.Tensor:
    """The same model evaluated at every pixel against every segment, no culling."""
    height, width = size
    segments = flatten(points, SoftRasterizer().options.segment_length)
    ys, xs = torch.meshgrid(
        torch.arange(height, dtype=points.dtype),
        torch.arange(width, dtype=points.dtype),
        indexing="ij",
    )
    pixels = torch.stack([xs.reshape(-1), ys.reshape(-1)], -1)  # (HW, 2)
    a, b = segments.starts[:, None], segments.ends[:, None]
    ab = b - a
    t = (((pixels - a) * ab).sum(-1) / (ab * ab).sum(-1).clamp(min=1e-30)).clamp(0, 1)
    distance = (a + t.unsqueeze(-1) * ab - pixels).norm(dim=-1)  # (N, HW)
    strokes = points.shape[0] * points.shape[1]
    nearest = torch.full((strokes, height * width), float("inf"), dtype=points.dtype)
    nearest = nearest.scatter_reduce(
        0, segments.stroke[:, None].expand_as(distance), distance, "amin"
    )
    clear = transmittance(nearest, widths.reshape(-1, 1) / 2, 1.0)
    paper = torch.prod(clear.reshape(points.shape[0], points.shape[1], -1), dim=1)
    return paper.reshape(points.shape[0], 1, height, width)


def test_culling_does_not_change_the_picture() -> None:
    points = torch.cat([scene("uniform", 6, 48), scene("clipasso", 6, 48)])[None].double()
    widths = torch.linspace(0.5, 6, 12, dtype=torch.float64)[None]
    ours = SoftRasterizer().render(points, widths, (48, 48))
    torch.testing.assert_close(ours, dense_reference(points, widths, (48, 48)), atol=2e-5, rtol=0)


def test_multi_segment_strokes_join_without_seams() -> None:
    line = torch.linspace(5, 45, 7)
    chain = torch.stack([line, torch.full_like(line, 20.0)], -1)  # 2 cubics, collinear
    single = chain[[0, 2, 4, 6]]
    renderer = SoftRasterizer()
    two = renderer.render(chain[None, None], torch.tensor([[3.0]]), (40, 50))
    one = renderer.render(single[None, None], torch.tensor([[3.0]]), (40, 50))
    torch.testing.assert_close(two, one, atol=1e-5, rtol=0)


def test_thin_lines_carry_their_area_and_opacity_scales_ink() -> None:
    line = torch.tensor([[[[4.0, 10.0], [20.0, 10.0], [36.0, 10.0], [52.0, 10.0]]]])
    renderer = SoftRasterizer()
    for width in (0.5, 1.0, 3.0):
        image = renderer.render(line, torch.tensor([[width]]), (20, 56))
        ink = 1 - image[0, 0, :, 20:40]
        # Ink summed across the line (per column) equals the line's width.
        assert ink.sum(0).mean() == pytest.approx(width, rel=0.02)
    half = renderer.render(line, torch.tensor([[3.0]]), (20, 56), opacity=torch.tensor([[0.5]]))
    assert float(1 - half[0, 0, 10, 28]) == pytest.approx(0.5, abs=0.01)
    none = renderer.render(line, torch.tensor([[3.0]]), (20, 56), opacity=torch.tensor([[0.0]]))
    assert torch.equal(none, torch.ones_like(none))


def test_rgb_empty_and_float64() -> None:
    rgb = SoftRasterizer(SoftRasterizer.Options(channels=3))
    points = scene("uniform", 3, 32)[None]
    assert rgb.render(points, torch.ones(1, 3), (32, 30)).shape == (1, 3, 32, 30)
    blank = SoftRasterizer().render(torch.zeros(2, 0, 4, 2), torch.zeros(2, 0), (8, 9))
    assert torch.equal(blank, torch.ones(2, 1, 8, 9))
    image = SoftRasterizer().render(
        points.double(), torch.ones(1, 3, dtype=torch.float64), (32, 32)
    )
    assert image.dtype == torch.float64


def test_bad_input_is_refused() -> None:
    renderer = SoftRasterizer()
    with pytest.raises(ShapeError, match="3k"):
        renderer.render(torch.zeros(1, 2, 5, 2), torch.ones(1, 2), (8, 8))
    with pytest.raises(ShapeError, match="S must be 2"):
        renderer.render(torch.zeros(1, 2, 4, 2), torch.ones(1, 3), (8, 8))
    with pytest.raises(DmtError, match="finite"):
        renderer.render(torch.full((1, 1, 4, 2), float("nan")), torch.ones(1, 1), (8, 8))
    with pytest.raises(DmtError, match="positive"):
        renderer.render(torch.zeros(1, 1, 4, 2), torch.ones(1, 1), (0, 8))


def test_adam_recovers_a_displacement() -> None:
    generator = torch.Generator().manual_seed(3)
    truth = 12 + 40 * torch.rand(1, 6, 4, 2, generator=generator)
    shift = torch.tensor([1.7, -2.3])
    widths = torch.full((1, 6), 2.5)
    renderer = SoftRasterizer()
    target = renderer.render(truth + shift, widths, (64, 64)).detach()
    points = truth.clone().requires_grad_(True)
    optimiser = torch.optim.Adam([points], lr=0.1)
    for _ in range(150):
        optimiser.zero_grad()
        loss = (renderer.render(points, widths, (64, 64)) - target).square().mean()
        loss.backward()
        optimiser.step()
    recovered = (points.detach() - truth).mean(dim=(0, 1, 2))
    assert (recovered - shift).abs().max() < 0.5, recovered
    assert (points.detach() - (truth + shift)).norm(dim=-1).mean() < 0.5
