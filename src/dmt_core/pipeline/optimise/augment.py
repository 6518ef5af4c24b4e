"""CLIPasso's augmentations: the sketch and its frame seen through the same random views.

A CLIP embedding of one rendering is easy to fool with strokes that only a single, exact view
explains; comparing sketch and frame through several random perspective distortions and crops
(the same ones for both) asks the strokes to match in every view. CLIPasso uses a random
perspective (distortion 0.5) and a random crop of 0.8 of the area at aspect 1, with the original
view kept beside them.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from dmt_core.shape_checks import check_shape


@dataclass(frozen=True)
class ViewSettings:
    """How the random views are drawn.

    Attributes:
        views: random views per image, besides the original (0: no augmentation).
        distortion: corner displacement of the random perspective, as a share of half the side.
        crop_area: share of the image area each random crop keeps (aspect ratio 1).
    """

    views: int = 0
    distortion: float = 0.5
    crop_area: float = 0.8

    def __post_init__(self) -> None:
        if self.views < 0:
            raise ValueError(f"views must be >= 0, got {self.views}")
        if not 0 <= self.distortion < 1:
            raise ValueError(f"distortion must be in [0, 1), got {self.distortion}")
        if not 0 < self.crop_area <= 1:
            raise ValueError(f"crop area must be in (0, 1], got {self.crop_area}")


def random_homographies(
    count: int, size: tuple[int, int], settings: ViewSettings, generator: torch.Generator
) -> torch.Tensor:
    """(count, 3, 3) maps from the image to its views: its four corners each moved inwards by up
    to ``distortion`` x half the side (a random perspective), then a random square crop of
    ``crop_area`` resized back to the full side."""
    from kornia.geometry.transform import get_perspective_transform

    height, width = size
    corners = torch.tensor([[0, 0], [width - 1, 0], [width - 1, height - 1], [0, height - 1]])
    corners = corners.float().expand(count, 4, 2)
    half = torch.tensor([width / 2, height / 2])
    inward = torch.tensor([[1, 1], [-1, 1], [-1, -1], [1, -1]]).float()
    moved = torch.rand(count, 4, 2, generator=generator) * settings.distortion * half * inward
    perspective = get_perspective_transform(corners, corners + moved)
    side = settings.crop_area**0.5
    offset = torch.rand(count, 2, generator=generator) * (1 - side) * torch.tensor([width, height])
    crop = torch.zeros(count, 3, 3)
    crop[:, 0, 0] = crop[:, 1, 1] = 1 / side
    crop[:, :2, 2] = -offset / side
    crop[:, 2, 2] = 1
    return crop @ perspective


def with_views(images: torch.Tensor, homographies: torch.Tensor) -> torch.Tensor:
    """The images followed by their views: (B, C, H, W) and (V, 3, 3) -> (B * (1 + V), C, H, W),
    ordered original batch first, then view 1 of every image, and so on; outside the image is
    white. Differentiable with respect to ``images``."""
    from kornia.geometry.transform import warp_perspective

    check_shape(images, ("B", "C", "H", "W"), "images")
    check_shape(homographies, ("V", 3, 3), "homographies")
    if homographies.shape[0] == 0:
        return images
    batch = images.shape[0]
    matrices = homographies.to(images).repeat_interleave(batch, dim=0)
    repeated = images.repeat(homographies.shape[0], 1, 1, 1)
    fill = torch.ones(images.shape[1], dtype=images.dtype, device=images.device)
    views = warp_perspective(
        repeated,
        matrices,
        (images.shape[-2], images.shape[-1]),
        padding_mode="fill",
        fill_value=fill,
    )
    return torch.cat([images, views])
