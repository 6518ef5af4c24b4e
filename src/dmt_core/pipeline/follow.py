"""A canvas that follows the object (``--crop follow``): per frame a square around that frame's
object, as one smooth path over the clip.

Each frame's object box gives a centre; the centres are fitted by a Bernstein trajectory with
the project's smoothing fit (:func:`dmt_core.motion.fitting.fit`), and the
side is fitted to what each
frame needs around the fitted centre, then raised by the largest shortfall so the object stays
inside in every frame. A path that would move more than :data:`MAX_STEP` of its side or zoom by
more than :data:`MAX_ZOOM_STEP` from one frame to the next is fitted again at a lower degree
(smoother, slower), down to degree 1; where even that is too fast there is no following path
(an object that jumps that far between frames is not one a canvas can sensibly follow), and
the run keeps one square for the clip. Of the paths within the limits the smoothest that makes
the object about as large as the best (:data:`CLOSE`) is taken.
"""

from __future__ import annotations

import numpy as np

from dmt_core.motion.bases import SPLINE_DEGREE
from dmt_core.motion.canvas_path import CanvasPath, bernstein_values

#: Margin around the object, a share of its box's side on each side (as the fixed crop's).
CROP_MARGIN = 0.1
#: Highest degree of the path. Of the paths within the limits the smoothest within ``CLOSE``
#: of the largest object is taken, so a higher cap only changes a clip where a closer path
#: makes the object clearly larger: at 8 (was 3; issue 53, docs/pipeline.md "Fast motion")
#: the flying duck of DAVIS mallard-fly fills 0.49 of the canvas instead of 0.26 (degree 8)
#: and reads as a duck while it swims; four more dev clips take degree 3-5.
MAX_DEGREE = 8
#: ``--crop auto`` follows the object when its box side averages under this share of the
#: side of the box around all its masks (:func:`object_share`), and keeps one square otherwise
#: (measured: docs/pipeline.md, "A canvas that follows the object").
FOLLOW_BELOW = 0.6
#: ... and where the following square's side averages under this share of the fixed one's: a
#: smaller gain is within a run's seed-to-seed spread (about 10% in edge chamfer on the dev
#: clips) and not worth a moving canvas.
FOLLOW_GAIN = 0.85
#: Paths whose mean side is within this share of the smallest one's are about as good: the
#: lowest degree among them is taken (on horsejump-high, parkour and paragliding, not in the
#: benchmark's table: degree 2 instead of 3, within 3% of the side, a quarter of the path's
#: acceleration on horsejump-high).
CLOSE = 0.05
#: Fastest the canvas may move: this share of its side from one frame to the next.
MAX_STEP = 0.25
#: Fastest the canvas may zoom: its side may change by this share of itself from one frame to
#: the next.
MAX_ZOOM_STEP = 0.1


def object_boxes(masks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(T, 4) (x_min, y_min, x_max, y_max) pixel-centre extents of each frame's mask and (T,)
    whether it has one (an empty mask has no box: its row is 0)."""
    extents = np.zeros((len(masks), 4))
    present = np.asarray(masks.reshape(len(masks), -1).any(axis=1))
    for t in np.flatnonzero(present):
        ys, xs = np.nonzero(masks[t])
        extents[t] = xs.min(), ys.min(), xs.max(), ys.max()
    return extents, present


def box_sides(extents: np.ndarray) -> np.ndarray:
    """(T,) the side of each box of :func:`object_boxes`: the larger of width and height,
    pixels (both ends counted)."""
    return (extents[:, 2:] - extents[:, :2]).max(axis=1) + 1


def object_share(masks: np.ndarray) -> float | None:
    """How large the object is in the fixed canvas: the mean over the frames with a mask of its
    box side (the larger of width and height) over the side of the box around the union of all
    the masks; None without a mask. Small for an object that travels or changes size."""
    extents, present = object_boxes(masks)
    if not present.any():
        return None
    shown = extents[present]
    union = np.concatenate([shown[:, :2].min(axis=0), shown[:, 2:].max(axis=0)])
    return float(np.mean(box_sides(shown) / box_sides(union[None])[0]))


def chosen_crop(crop: str, masks: np.ndarray) -> tuple[str, str]:
    """The crop a run uses for ``crop`` (``auto``: ``follow`` or ``object`` by
    :func:`object_share` against :data:`FOLLOW_BELOW`; any other: itself) and why, for the
    run's note."""
    if crop != "auto":
        return crop, f"--crop {crop}"
    share = object_share(masks)
    if share is None:
        return "object", "--crop auto: no frame has a mask"
    said = f"--crop auto: the object's side averages {share:.2f} of the square around all its masks"
    if share < FOLLOW_BELOW:
        return "follow", f"{said}, under {FOLLOW_BELOW:g}"
    return "object", f"{said}, not under {FOLLOW_BELOW:g}"


def follow_path(masks: np.ndarray, fixed_side: bool = False) -> CanvasPath | None:
    """The following canvas of the (T, H, W) masks of a run's frames (evenly spaced in time),
    or None where fewer than two frames have a mask or no path is within the limits. With
    ``fixed_side`` the square moves but keeps one side (for B-spline animations, which a
    zooming canvas cannot carry exactly: :func:`dmt_core.motion.canvas_path.carry`)."""
    extents, present = object_boxes(masks)
    if present.sum() < 2:
        return None
    times = np.linspace(0.0, 1.0, len(masks))
    # B-splines carry a path of at most their own degree exactly (canvas_path.carry).
    cap = min(MAX_DEGREE, SPLINE_DEGREE) if fixed_side else MAX_DEGREE
    highest = min(cap, max(1, (int(present.sum()) - 1) // 2))
    paths = [
        _fitted(extents, present, times, degree, fixed_side) for degree in range(1, highest + 1)
    ]
    usable = [p for p in paths if p is not None and within_limits(p, len(masks))]
    if not usable:
        return None
    sides = [float(p.frame_boxes(len(masks))[:, 2].mean()) for p in usable]
    # The smoothest path that makes the object about as large as the best one does: a higher
    # degree that gains little only adds the canvas's own acceleration to the strokes'.
    return next(
        p for p, side in zip(usable, sides, strict=True) if side <= (1 + CLOSE) * min(sides)
    )


def _fitted(
    extents: np.ndarray, present: np.ndarray, times: np.ndarray, degree: int, fixed_side: bool
) -> CanvasPath | None:
    """The path of ``degree`` around the boxes, or None where its side is not positive."""
    import torch

    from dmt_core.motion.fitting import fit

    centres = (extents[:, :2] + extents[:, 2:]) / 2
    weights = torch.from_numpy(present.astype(np.float64))
    t = torch.from_numpy(times)
    centre_coefficients = fit(t, torch.from_numpy(centres), degree, weights).numpy()
    centre = bernstein_values(times, degree) @ centre_coefficients
    reach = np.maximum(centre - extents[:, :2], extents[:, 2:] - centre).max(axis=1) + 0.5
    need = 2 * reach * (1 + 2 * CROP_MARGIN)
    if fixed_side:
        side_coefficients = np.full(degree + 1, need[present].max())
    else:
        samples = torch.from_numpy(np.stack([need, need], axis=1))
        side_coefficients = fit(t, samples, degree, weights).numpy()[:, 0]
        side = bernstein_values(times, degree) @ side_coefficients
        side_coefficients = side_coefficients + max(0.0, float((need - side)[present].max()))
    if (side_coefficients <= 0).any():
        return None
    corner = centre_coefficients - side_coefficients[:, None] / 2 + 0.5  # as square_box's
    return CanvasPath(np.column_stack([corner, side_coefficients]))


def within_limits(path: CanvasPath, frames: int, substeps: int = 8) -> bool:
    """Whether ``path`` over a clip of ``frames`` frames moves at most :data:`MAX_STEP` of its
    side and zooms at most :data:`MAX_ZOOM_STEP` from one frame to the next (looked at
    ``substeps`` times per frame)."""
    samples = (frames - 1) * substeps + 1
    boxes = path.boxes(np.linspace(0.0, 1.0, samples))
    side = boxes[:, 2]
    centre = boxes[:, :2] + side[:, None] / 2
    step = np.linalg.norm(np.diff(centre, axis=0), axis=1) * substeps / side[:-1]
    zoom = np.abs(np.diff(side)) * substeps / side[:-1]
    return bool(step.max(initial=0) <= MAX_STEP and zoom.max(initial=0) <= MAX_ZOOM_STEP)
