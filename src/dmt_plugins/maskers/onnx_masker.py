"""The ``onnx`` masker: object masks from a user's salient-object model (a U2Net export, say).

Model contract: input images (B, 3, H, W) float32 RGB, in [0, 1] or ImageNet-normalised
(``normalise``), at ``size`` x ``size``; output (B, 1, h, w) or (B, h, w): per-pixel object
probability (``activation = "none"``) or logits (``"sigmoid"``). The output is resized to the
frame and thresholded. The file's declared input and output ranks are checked on load.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np

from dmt_core.data.frames import WHOLE, FrameRange
from dmt_core.data.video import Video
from dmt_core.errors import InputError, PluginError
from dmt_core.plugin.interfaces import BaseMasker
from dmt_core.plugin.options import option
from dmt_core.progress import ProgressCallback
from dmt_plugins.maskers.common import masks_per_frame
from dmt_plugins.onnx_session import cpu_session

IMAGENET_MEAN = np.array([0.485, 0.456, 0.406], np.float32)
IMAGENET_STD = np.array([0.229, 0.224, 0.225], np.float32)


@dataclass(frozen=True)
class OnnxMaskerOptions:
    model: Path | None = option(None, "the salient-object ONNX file (see docs/pipeline.md)")
    size: int = option(320, "side the model's input is resized to", minimum=8)
    normalise: Literal["none", "imagenet"] = option(
        "imagenet", "input normalisation the model expects"
    )
    activation: Literal["none", "sigmoid"] = option(
        "none", "what turns the output into probability"
    )
    threshold: float = option(
        0.5, "probability above which a pixel is the object", minimum=0, maximum=1
    )


class OnnxMasker(BaseMasker):
    """Masks from a user's ONNX salient-object model; see the module."""

    name: ClassVar[str] = "onnx"
    summary: ClassVar[str] = "object masks from a user's salient-object ONNX model (U2Net-style)"
    Options: ClassVar[type] = OnnxMaskerOptions

    def _session(self) -> tuple[Any, str, str]:
        """The opened, checked model (opened once per instance)."""
        if "_opened" not in self.__dict__:
            self.__dict__["_opened"] = self._open()
        return self.__dict__["_opened"]

    def _open(self) -> tuple[Any, str, str]:
        path = self.options.model
        if path is None:
            raise InputError(
                "masker 'onnx' needs its model: -O masker.model=PATH.onnx (a salient-object "
                "model such as U2Net; its contract is in docs/pipeline.md)"
            )
        if not Path(path).is_file():
            raise InputError(f"mask model {str(path)!r} does not exist")
        session = cpu_session(path, f"mask model {str(path)!r}")
        inputs, outputs = session.get_inputs(), session.get_outputs()
        if len(inputs) != 1 or len(inputs[0].shape) != 4:
            raise PluginError(
                f"mask model {str(path)!r} must take one image batch (B, 3, H, W); it takes "
                + ", ".join(f"{i.name} {i.shape}" for i in inputs)
            )
        if len(outputs[0].shape) not in (3, 4):
            raise PluginError(
                f"mask model {str(path)!r} must return (B, 1, h, w) or (B, h, w) first; it returns "
                + ", ".join(f"{o.name} {o.shape}" for o in outputs)
            )
        return session, inputs[0].name, outputs[0].name

    def validate(self) -> None:
        """Open and check the model (before a command creates its outputs)."""
        self._session()

    def masks(
        self,
        video: Video,
        frames: FrameRange = WHOLE,
        progress: ProgressCallback | None = None,
    ) -> np.ndarray:
        self._session()  # a bad model is refused before any frame is decoded
        return masks_per_frame(video, frames, progress, self.mask_of)

    def mask_of(self, frame: np.ndarray) -> np.ndarray:
        """(H, W) bool: the model's thresholded probability for one (H, W, 3) RGB frame."""
        import cv2

        session, input_name, output_name = self._session()
        o = self.options
        height, width = frame.shape[:2]
        image = (
            cv2.resize(frame, (o.size, o.size), interpolation=cv2.INTER_AREA).astype(np.float32)
            / 255
        )
        if o.normalise == "imagenet":
            image = (image - IMAGENET_MEAN) / IMAGENET_STD
        output = session.run([output_name], {input_name: image.transpose(2, 0, 1)[None]})[0]
        probability = np.asarray(output, np.float32).reshape(output.shape[-2:])
        if o.activation == "sigmoid":
            probability = 1 / (1 + np.exp(-probability))
        full = cv2.resize(probability, (width, height), interpolation=cv2.INTER_LINEAR)
        return full > o.threshold
