"""A promptable segmenter (SAM 2, exported to ONNX): an image encoder and a prompt/mask decoder.

The two files' contract (docs/pipeline.md, "The `sam` masker"; any names, told apart by order
and rank):

=========  ==========================================  ==========================================
file       inputs                                      outputs
=========  ==========================================  ==========================================
encoder    image (1, 3, S, S) float32 RGB 0..255       F feature maps, each (1, C_i, h_i, w_i)
           (S fixed in the file; any normalisation
           is inside the model)
decoder    the F feature maps, in the encoder's        mask logits (1, M, h, w), M >= 1;
           order; point_coords (1, N, 2) float32 in    quality scores (1, M) (SAM's predicted
           the S x S image's pixels; point_labels      IoU)
           (1, N) int64 / int32 / float32: 1 on the
           object, 0 off it, 2 and 3 a box's top-left
           and bottom-right corners
=========  ==========================================  ==========================================

Of the decoder's M masks the highest-scoring one is taken; its logits are resized to the frame
(bilinear, as SAM 2's own post-processing) and the object is where they are above 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from dmt_core.errors import InputError, PluginError
from dmt_plugins.onnx_session import cpu_session

#: SAM's point labels.
ON, OFF, BOX_TOP_LEFT, BOX_BOTTOM_RIGHT = 1, 0, 2, 3
#: onnxruntime's element types the decoder's labels may declare, as numpy's.
LABEL_TYPES = {"tensor(int64)": np.int64, "tensor(int32)": np.int32, "tensor(float)": np.float32}


@dataclass(frozen=True)
class Prompt:
    """What says which object, in a frame's pixels.

    Attributes:
        box: (x0, y0, x1, y1), or None.
        points: (N, 2) float32 (x, y) clicks or tracked points.
        labels: (N,) ON or OFF, one per point.
    """

    box: tuple[float, float, float, float] | None
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.float32))
    labels: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))

    def __post_init__(self) -> None:
        if self.points.shape != (len(self.labels), 2):
            raise ValueError(f"points must be ({len(self.labels)}, 2), got {self.points.shape}")
        if self.box is None and not len(self.points):
            raise ValueError("a prompt needs a box or at least one point")

    def coded(self) -> tuple[np.ndarray, np.ndarray]:
        """(N', 2) coordinates and (N',) labels as SAM takes them: the box's corners first."""
        coords, labels = [self.points.astype(np.float32)], [self.labels.astype(np.int64)]
        if self.box is not None:
            coords.insert(0, np.asarray(self.box, np.float32).reshape(2, 2))
            labels.insert(0, np.array([BOX_TOP_LEFT, BOX_BOTTOM_RIGHT], np.int64))
        return np.concatenate(coords), np.concatenate(labels)


class Segmenter(Protocol):
    """What the prompting code needs of a promptable segmenter (the ONNX files, or the torch
    model they were exported from, for a parity check)."""

    def encode(self, frame: np.ndarray) -> Any:
        """The features of one (H, W, 3) uint8 RGB frame."""

    def decode(
        self, features: Any, prompt: Prompt, size: tuple[int, int]
    ) -> tuple[np.ndarray, float]:
        """(H, W) float32 mask logits at the frame's ``size`` (W, H), and the mask's score."""


class OnnxSegmenter:
    """The encoder and decoder ONNX files (see the module), opened and checked."""

    def __init__(self, encoder: Path, decoder: Path, threads: int = 0) -> None:
        for role, path in (("encoder", encoder), ("decoder", decoder)):
            if not Path(path).is_file():
                raise InputError(f"segmenter {role} {str(path)!r} does not exist")
        self.encoder = cpu_session(encoder, f"segmenter encoder {str(encoder)!r}", threads)
        self.decoder = cpu_session(decoder, f"segmenter decoder {str(decoder)!r}", threads)
        self.side, self.label_type = check_contract(self.encoder, self.decoder, encoder, decoder)
        self.image_name = self.encoder.get_inputs()[0].name
        self.decoder_names = [item.name for item in self.decoder.get_inputs()]

    def encode(self, frame: np.ndarray) -> list[np.ndarray]:
        return self.encoder.run(None, {self.image_name: model_image(frame, self.side)})

    def decode(
        self, features: list[np.ndarray], prompt: Prompt, size: tuple[int, int]
    ) -> tuple[np.ndarray, float]:
        coords, labels = model_points(prompt, self.side, size)
        values = [*features, coords, labels.astype(self.label_type)]
        masks, scores = self.decoder.run(None, dict(zip(self.decoder_names, values, strict=True)))[
            :2
        ]
        return best_mask(masks, scores, size)


def model_image(frame: np.ndarray, side: int) -> np.ndarray:
    """(1, 3, S, S) float32 RGB 0..255: the (H, W, 3) uint8 ``frame`` resized (bilinear) to the
    encoder's square of side S = ``side``."""
    import cv2

    image = cv2.resize(frame, (side, side), interpolation=cv2.INTER_LINEAR)
    return np.ascontiguousarray(image.astype(np.float32).transpose(2, 0, 1)[None])


def model_points(prompt: Prompt, side: int, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """``prompt`` (frame pixels of a frame of ``size`` (W, H)) as the decoder takes it: (1, N, 2)
    float32 coordinates in the S x S image's pixels and (1, N) int64 labels."""
    coords, labels = prompt.coded()
    width, height = size
    scaled = coords * np.array([side / width, side / height], np.float32)
    return scaled[None], labels[None]


def best_mask(
    masks: np.ndarray, scores: np.ndarray, size: tuple[int, int]
) -> tuple[np.ndarray, float]:
    """The highest-scoring of (1, M, h, w) logits, resized to ``size`` (W, H), and its score."""
    import cv2

    best = int(np.argmax(scores[0]))
    logits = np.ascontiguousarray(masks[0, best], np.float32)
    return cv2.resize(logits, size, interpolation=cv2.INTER_LINEAR), float(scores[0, best])


def check_contract(
    encoder: Any, decoder: Any, encoder_path: Path, decoder_path: Path
) -> tuple[int, Any]:
    """The encoder's input side S and the labels' numpy type, after checking both sessions'
    declared inputs and outputs against the contract.

    Raises:
        PluginError: what the files declare and what the contract asks, in one line.
    """

    def listed(items: list[Any]) -> str:
        return ", ".join(f"{i.name} {i.shape}" for i in items)

    where = f"segmenter encoder {str(encoder_path)!r}"
    inputs, features = encoder.get_inputs(), encoder.get_outputs()
    shape = inputs[0].shape if len(inputs) == 1 else []
    if len(shape) != 4 or shape[1] != 3 or not isinstance(shape[2], int) or shape[2] != shape[3]:
        raise PluginError(
            f"{where} must take one image (1, 3, S, S) with S fixed; it takes {listed(inputs)}"
        )
    if not features or any(len(f.shape) != 4 for f in features):
        raise PluginError(
            f"{where} must return feature maps (1, C, h, w); it returns {listed(features)}"
        )
    where = f"segmenter decoder {str(decoder_path)!r}"
    taken, returned = decoder.get_inputs(), decoder.get_outputs()
    expected = [4] * len(features) + [3, 2]
    if [len(i.shape) for i in taken] != expected or taken[-1].type not in LABEL_TYPES:
        raise PluginError(
            f"{where} must take the encoder's {len(features)} feature maps, point_coords "
            f"(1, N, 2) and point_labels (1, N); it takes {listed(taken)}"
        )
    for feature, declared in zip(features, taken, strict=False):
        if feature.shape != declared.shape:
            raise PluginError(
                f"{where} takes {declared.name} {declared.shape}, but the encoder "
                f"returns {feature.name} {feature.shape}"
            )
    if len(returned) < 2 or len(returned[0].shape) != 4 or len(returned[1].shape) != 2:
        raise PluginError(
            f"{where} must return mask logits (1, M, h, w) and scores (1, M); "
            f"it returns {listed(returned)}"
        )
    return shape[2], LABEL_TYPES[taken[-1].type]
