"""The builtin ``kornia`` structure encoder: contract, sketch-to-photo retrieval, and strokes
that an optimisation against it pulls onto an object's edges."""

from __future__ import annotations

import cv2
import numpy as np
import torch

from dmt_core.testing import EncoderContract, samples
from dmt_plugins.encoders.structure import StructureEncoder
from dmt_plugins.rasterizers.soft import SoftRasterizer
from tests.support import DATA


class TestStructureEncoder(EncoderContract):
    plugin = StructureEncoder
    distribution = "dmt-sketch"

    def make_options(self, tmp_path):
        return StructureEncoder.Options(size=96)


def shaded_shapes(size: int = 160) -> list[np.ndarray]:
    """Eight 'photos': filled shapes with a shading ramp and texture, on white."""
    rng = np.random.default_rng(0)
    c = size // 2
    outlines = [
        cv2.ellipse2Poly((c, c), (50, 50), 0, 0, 360, 10),
        np.array([[35, 35], [125, 35], [125, 125], [35, 125]]),
        np.array([[c, 25], [135, 130], [25, 130]]),
        cv2.ellipse2Poly((c, c), (65, 30), 30, 0, 360, 10),
        np.array(
            [
                [60, 20],
                [100, 20],
                [100, 60],
                [140, 60],
                [140, 100],
                [100, 100],
                [100, 140],
                [60, 140],
                [60, 100],
                [20, 100],
                [20, 60],
                [60, 60],
            ]
        ),
        np.array([[30, 20], [70, 20], [70, 100], [130, 100], [130, 140], [30, 140]]),
        np.array(
            [
                [
                    c + int(60 * np.cos(a)) * (1 + (i % 2)) // 2,
                    c + int(60 * np.sin(a)) * (1 + (i % 2)) // 2,
                ]
                for i, a in enumerate(np.linspace(0, 2 * np.pi, 10, endpoint=False))
            ]
        ),
        np.array([[20, 80], [80, 20], [140, 80], [110, 80], [110, 140], [50, 140], [50, 80]]),
    ]
    images = []
    ramp = np.linspace(60, 180, size)[None, :, None]
    for outline in outlines:
        mask = np.zeros((size, size), np.uint8)
        cv2.fillPoly(mask, [outline.astype(np.int32)], 1)
        texture = rng.normal(0, 12, (size, size, 1))
        body = np.clip(ramp + texture, 0, 255) * np.array([1.0, 0.9, 0.8])
        images.append(np.where(mask[..., None] > 0, body, 255).astype(np.uint8))
    return images


def to_tensor(images: list[np.ndarray]) -> torch.Tensor:
    return torch.from_numpy(np.stack(images)).permute(0, 3, 1, 2).float() / 255


def test_finds_the_photo_a_misaligned_sketch_was_drawn_from() -> None:
    photos = shaded_shapes()
    rng = np.random.default_rng(1)
    sketches = [samples.hand_misalign(samples.contour_sketch(p), rng) for p in photos]
    encoder = StructureEncoder()
    with torch.no_grad():
        similarity = (
            encoder.encode(to_tensor(sketches)).embedding
            @ encoder.encode(to_tensor(photos)).embedding.T
        )
    assert (similarity.argmax(1) == torch.arange(len(photos))).all(), similarity.argmax(1)


def test_optimising_strokes_against_it_pulls_them_onto_edges() -> None:
    photo = cv2.resize(shaded_shapes()[1], (96, 96), interpolation=cv2.INTER_AREA)  # a square
    encoder = StructureEncoder(StructureEncoder.Options(size=96))
    renderer = SoftRasterizer(SoftRasterizer.Options(channels=3))
    with torch.no_grad():
        goal = encoder.encode(to_tensor([photo]))
    generator = torch.Generator().manual_seed(0)
    points = (
        20
        + 56 * torch.rand(1, 6, 1, 2, generator=generator)
        + 6 * torch.randn(1, 6, 4, 2, generator=generator)
    ).requires_grad_(True)
    widths = torch.full((1, 6), 1.5)
    edges = cv2.Canny(cv2.cvtColor(photo, cv2.COLOR_RGB2GRAY), 50, 150) > 0
    distance = cv2.distanceTransform((~edges).astype(np.uint8), cv2.DIST_L2, 3)

    def chamfer() -> float:
        with torch.no_grad():
            ink = renderer.render(points, widths, (96, 96))[0, 0].numpy() < 0.5
        return float(distance[ink].mean())

    before = chamfer()
    optimiser = torch.optim.Adam([points], lr=0.7)
    for _ in range(60):
        optimiser.zero_grad()
        encoding = encoder.encode(renderer.render(points, widths, (96, 96)))
        loss = 1 - (encoding.embedding * goal.embedding).sum()
        loss = loss + sum(
            (a - b).square().mean() for a, b in zip(encoding.layers, goal.layers, strict=True)
        )
        loss.backward()
        optimiser.step()
    assert chamfer() < 0.6 * before


def test_saliency_is_a_map_in_unit_range() -> None:
    photo = shaded_shapes()[0]
    saliency = StructureEncoder().saliency(photo)
    assert saliency.shape == photo.shape[:2] and saliency.dtype == np.float32
    assert saliency.min() >= 0 and saliency.max() <= 1
    inside = saliency[60:100, 60:100].mean()
    assert inside > saliency[:10, :10].mean()


def test_gradients_stay_finite_on_dense_ink() -> None:
    """A 24 x 24 patch of a real 32-stroke sketch (tests/data) whose saturated line drawing left
    gradients of ~1e-20: atan2's backward overflowed there and stopped a real run with NaN."""

    with np.load(DATA / "encoder_nan_patch.npz") as data:
        patch, box = data["patch"], data["box"]
    image = torch.ones(1, 3, 128, 128)
    image[..., box[0] : box[1], box[2] : box[3]] = torch.from_numpy(patch)
    image.requires_grad_(True)
    encoding = StructureEncoder().encode(image)
    (encoding.embedding.sum() + sum(layer.sum() for layer in encoding.layers)).backward()
    assert torch.isfinite(image.grad).all()


def test_separable_filters_match_kornia_and_backpropagate():
    """The encoder's matrix-product filters are kornia's blurs and Sobel gradient, borders
    included, on a non-square image (H != W catches swapped axis operators)."""
    import kornia

    from dmt_plugins.encoders.separable import (
        SOBEL_DIFFERENCE,
        SOBEL_SMOOTHING,
        box_kernel,
        filter_separable,
        gaussian_kernel,
    )

    images = torch.rand(2, 3, 40, 56, generator=torch.Generator().manual_seed(0))
    blurred = filter_separable(
        images, gaussian_kernel(13, 2.0), gaussian_kernel(13, 2.0), "reflect"
    )
    torch.testing.assert_close(
        blurred, kornia.filters.gaussian_blur2d(images, (13, 13), (2.0, 2.0)), atol=1e-6, rtol=0
    )
    boxed = filter_separable(images, box_kernel(15), box_kernel(15), "reflect")
    torch.testing.assert_close(boxed, kornia.filters.box_blur(images, (15, 15)), atol=1e-6, rtol=0)
    sobel = kornia.filters.spatial_gradient(images, mode="sobel", normalized=True)
    gx = filter_separable(images, SOBEL_SMOOTHING, SOBEL_DIFFERENCE, "replicate")
    gy = filter_separable(images, SOBEL_DIFFERENCE, SOBEL_SMOOTHING, "replicate")
    torch.testing.assert_close(gx, sobel[:, :, 0], atol=1e-6, rtol=0)
    torch.testing.assert_close(gy, sobel[:, :, 1], atol=1e-6, rtol=0)
    # The backward is the filter's adjoint: <A x, y> = <x, A^T y> for the gradient autograd gives.
    source = images.clone().requires_grad_(True)
    weights = torch.rand(2, 3, 40, 56, generator=torch.Generator().manual_seed(1))
    (
        filter_separable(source, gaussian_kernel(7, 1.0), box_kernel(3), "reflect") * weights
    ).sum().backward()
    reference = images.clone().requires_grad_(True)
    padded = kornia.filters.filter2d_separable(
        reference,
        torch.tensor([box_kernel(3)]),
        torch.tensor([gaussian_kernel(7, 1.0)]),
        border_type="reflect",
    )
    (padded * weights).sum().backward()
    torch.testing.assert_close(source.grad, reference.grad, atol=1e-6, rtol=0)


def test_oriented_energy_backward_is_the_chain_rule():
    """The hand-written backward of the orientation votes against numerical differences, for
    the default 8 bins (whole powers by products) and an odd count (fractional power)."""
    from dmt_plugins.encoders.orientation import oriented_energy

    generator = torch.Generator().manual_seed(0)
    for orientations in (8, 3):
        gx, gy = (
            torch.randn(2, 1, 5, 6, dtype=torch.float64, generator=generator).requires_grad_(True)
            for _ in range(2)
        )
        assert torch.autograd.gradcheck(oriented_energy, (gx, gy, orientations))
        # The energy is the magnitude times cos^K of the angle to each bin (unsigned).
        angles = torch.atan2(gy, gx)
        bins = torch.arange(orientations, dtype=torch.float64).view(1, -1, 1, 1) * torch.pi
        expected = (
            torch.hypot(gx, gy) * torch.cos(angles - bins / orientations).abs() ** orientations
        )
        torch.testing.assert_close(oriented_energy(gx, gy, orientations), expected)
