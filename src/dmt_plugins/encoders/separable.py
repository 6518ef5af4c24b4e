"""Separable image filters as two matrix products: the ``kornia`` encoder's blurs and gradients.

A 1-D kernel with a border rule is a linear map of an image axis of a given length: an
(n, n) matrix. A separable 2-D filter is then ``along_y @ image @ along_x.T``, the same numbers
as kornia's padded convolution (to float rounding: the matrices are made by kornia's own
``filter2d`` acting on the identity, so borders and kernels are kornia's), and its backward
pass is two more matrix products. That is the point: on CPU, oneDNN's backward of these
one-channel convolutions costs 7-15x their forward, and the optimisation backpropagates
through every blur of every rendered sketch; a 224 x 224 matrix product costs less than the
convolution's forward (measured in docs/pipeline.md, "Where an iteration's time goes").
"""

from __future__ import annotations

from functools import lru_cache

import torch

# Sobel's first derivative, normalised as kornia's ``spatial_gradient(normalized=True)``:
# a centred difference along the derivative's axis times a [1, 2, 1] smoothing across it.
SOBEL_DIFFERENCE = (-0.5, 0.0, 0.5)
SOBEL_SMOOTHING = (0.25, 0.5, 0.25)


@lru_cache(maxsize=64)
def gaussian_kernel(size: int, sigma: float) -> tuple[float, ...]:
    """kornia's normalised 1-D Gaussian of ``size`` taps (cached: asked for on every encode)."""
    import kornia

    return tuple(kornia.filters.get_gaussian_kernel1d(size, sigma).flatten().tolist())


def box_kernel(size: int) -> tuple[float, ...]:
    """A 1-D mean of ``size`` taps."""
    return (1.0 / size,) * size


@lru_cache(maxsize=64)
def axis_operator(
    kernel: tuple[float, ...], border: str, length: int, device: torch.device, dtype: torch.dtype
) -> torch.Tensor:
    """(length, length) matrix of correlating an axis with ``kernel`` after ``border`` padding
    (kornia's names: reflect, replicate, constant, circular). Cached: a run builds each once."""
    import kornia

    identity = torch.eye(length, device=device, dtype=dtype)[None, None]
    taps = torch.tensor(kernel, device=device, dtype=dtype).view(1, 1, -1)
    # Row i of the filtered identity is the filter's response to the i-th unit vector, i.e.
    # column i of the operator.
    return kornia.filters.filter2d(identity, taps, border_type=border)[0, 0].T.contiguous()


def filter_separable(
    images: torch.Tensor, along_y: tuple[float, ...], along_x: tuple[float, ...], border: str
) -> torch.Tensor:
    """(..., H, W) -> (..., H, W): correlate the columns with ``along_y`` and the rows with
    ``along_x``, each axis padded by ``border``."""
    height, width = images.shape[-2:]
    rows = axis_operator(along_y, border, height, images.device, images.dtype)
    columns = axis_operator(along_x, border, width, images.device, images.dtype)
    return rows @ images @ columns.T
