"""Where exports put a sketch: on the canvas it was optimised on, or in the video's own pixel
frame (``--placement``), and the canvas record an animation carries for that (the canvas's
geometry itself: :mod:`dmt_core.motion.canvas_box`)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Literal, get_args

import numpy as np

if TYPE_CHECKING:
    from dmt_core.data.animation import SketchAnimation
    from dmt_core.motion.canvas_path import CanvasPath

#: Where exports put the sketch: ``crop``, the square canvas it was optimised on; ``video``, the
#: video's own pixel frame (its width and height, the strokes where the object is).
Placement = Literal["crop", "video"]
PLACEMENTS: tuple[str, ...] = get_args(Placement)
DEFAULT_PLACEMENT = "crop"


def check_placement(placement: str) -> str:
    """Return ``placement`` if it is one of :data:`PLACEMENTS`, else raise an InputError."""
    from dmt_core.errors import InputError

    if placement not in PLACEMENTS:
        raise InputError(f"unknown placement {placement!r}; choose {' or '.join(PLACEMENTS)}")
    return placement


def canvas_record(animation: SketchAnimation) -> dict[str, Any]:
    """The animation's record of where its canvas lies in its video (``metadata["canvas"]``:
    ``video_indices``, ``video_size`` and ``path`` or, written before canvases could follow
    the object, ``box``), refused in one line where it lacks one."""
    from dmt_core.errors import InputError

    record = dict(animation.metadata).get("canvas") or {}
    missing = [key for key in ("video_indices", "video_size") if key not in record]
    if "path" not in record and "box" not in record:
        missing.append("path")
    if missing:
        raise InputError(
            f"the animation does not record {', '.join(missing)} of its video (made by an older "
            "dmt or not by `dmt run`); run `dmt run` again to place it in the video"
        )
    return record


def canvas_path_of(record: dict[str, Any]) -> CanvasPath:
    """The canvas path of a canvas record (:func:`canvas_record`): its ``path``, or the fixed
    path of an older record's ``box``."""
    from dmt_core.motion.canvas_path import CanvasPath

    if "path" in record:
        return CanvasPath.from_record(record["path"])
    return CanvasPath.fixed(tuple(record["box"]))


def in_video_frame(animation: SketchAnimation) -> SketchAnimation:
    """The same animation in its video's pixel frame: canvas = the video's (W, H), control
    points carried along the canvas path (:func:`dmt_core.motion.canvas_path.carry`: exact at every
    instant, of degree n + m for a path of degree m), widths scaled with them at their
    samples. Already placed: itself.
    """
    from dmt_core.data.animation import SketchAnimation
    from dmt_core.motion.canvas_path import carry

    record = canvas_record(animation)
    if record.get("placement") == "video":
        return animation
    path = canvas_path_of(record)
    size = int(animation.canvas_size[0])
    coefficients = carry(animation.coefficients, animation.basis, path, size)
    samples = len(animation.widths)
    times = np.linspace(0.0, 1.0, samples) if samples > 1 else np.full(1, 0.5)
    scale = path.boxes(times)[:, 2] / size  # video pixels per canvas pixel
    metadata = dict(animation.metadata)
    metadata["canvas"] = {**record, "placement": "video"}
    return SketchAnimation(
        coefficients.astype(animation.coefficients.dtype),
        (animation.widths * scale[:, None]).astype(animation.widths.dtype),
        tuple(record["video_size"]),
        animation.duration,
        animation.fps,
        animation.basis,
        metadata,
    )


def place(animation: SketchAnimation, placement: str) -> SketchAnimation:
    """``animation`` as exports with ``placement`` (one of :data:`PLACEMENTS`) draw it."""
    return in_video_frame(animation) if check_placement(placement) == "video" else animation
