"""A canvas that follows the object (``--crop follow``): per frame a square around that frame's
object, as one smooth path over the clip.

The path is, at each degree up to :data:`MAX_DEGREE`, the one with the smallest mean side
whose square holds every frame's object box with its margin and moves at most
:data:`MAX_STEP` of its side and zooms at most :data:`MAX_ZOOM_STEP` from one frame to the
next (:func:`covering_path`, a linear programme). Of those the smoothest that makes the object
about as large as the best (:data:`CLOSE`) is taken. One square for the whole clip is always
such a path, so an object too fast to follow closely gets a larger square, up to that one;
``--crop auto`` then keeps the fixed square where following gains little
(:data:`FOLLOW_GAIN`, :func:`dmt_core.pipeline.canvas.prepare.canvas_path`).
"""

from __future__ import annotations

import numpy as np

from dmt_core.motion.bases import SPLINE_DEGREE
from dmt_core.motion.canvas_path import CanvasPath, bernstein_values

#: Margin around the object, a share of its box's side on each side (as the fixed crop's).
CROP_MARGIN = 0.1
#: Highest degree of the path. Of the paths within the limits the smoothest within ``CLOSE``
#: of the largest object is taken, so a higher cap only changes a clip where a closer path
#: makes the object clearly larger: a small object flying or leaping (docs/pipeline.md,
#: "Fast motion").
MAX_DEGREE = 8
#: ``--crop auto`` follows the object when its box side averages under this share of the
#: side of the box around all its masks (:func:`object_share`), and keeps one square otherwise
#: (measured: docs/pipeline.md, "A canvas that follows the object").
FOLLOW_BELOW = 0.6
#: ... and where the following square's side averages under this share of the fixed one's: a
#: smaller gain is within a run's seed-to-seed spread (docs/pipeline.md, "A canvas that
#: follows the object") and not worth a moving canvas.
FOLLOW_GAIN = 0.85
#: Paths whose mean side is within this share of the smallest one's are about as good: the
#: lowest degree among them is taken, since a higher one adds its own acceleration to the
#: strokes' for little gain (chosen on clips outside the benchmark's table: docs/pipeline.md,
#: "A canvas that follows the object").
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
    or None where fewer than two frames have a mask (or, not expected, where no degree's path
    passes :func:`within_limits`). With
    ``fixed_side`` the square moves but keeps one side (for B-spline animations, which a
    zooming canvas cannot carry exactly: :func:`dmt_core.motion.canvas_path.carry`)."""
    extents, present = object_boxes(masks)
    if present.sum() < 2:
        return None
    # B-splines carry a path of at most their own degree exactly (canvas_path.carry).
    cap = min(MAX_DEGREE, SPLINE_DEGREE) if fixed_side else MAX_DEGREE
    highest = min(cap, max(1, (int(present.sum()) - 1) // 2))
    paths = [
        covering_path(extents, present, degree, fixed_side) for degree in range(1, highest + 1)
    ]
    usable = [p for p in paths if p is not None]  # covering_path checked within_limits
    if not usable:
        return None
    sides = [float(p.frame_boxes(len(masks))[:, 2].mean()) for p in usable]
    # The smoothest path that makes the object about as large as the best one does: a higher
    # degree that gains little only adds the canvas's own acceleration to the strokes'.
    return next(
        p for p, side in zip(usable, sides, strict=True) if side <= (1 + CLOSE) * min(sides)
    )


def covering_path(
    extents: np.ndarray, present: np.ndarray, degree: int, fixed_side: bool = False
) -> CanvasPath | None:
    """The path of ``degree`` with the smallest mean side whose square holds every frame's
    object box of :func:`object_boxes` (``extents`` (T, 4), ``present`` (T,)) with its
    :data:`CROP_MARGIN`, moving and zooming within :data:`MAX_STEP` and :data:`MAX_ZOOM_STEP`
    (a fast object gets a square large enough for its speed); None without two frames with a
    box.

    Every condition is linear in the path's Bernstein coefficients (the box's corner and side
    at an instant are weighted sums of them), so the path is a linear programme's solution:
    the best of its degree, not a fit raised until it holds the worst frame. Ties (the corner
    is free wherever the square is larger than the object) go to the path that accelerates
    least (:data:`SMOOTHING`) and holds the object nearest its middle (:data:`CENTRING`).
    """
    from scipy.optimize import linprog

    if present.sum() < 2:
        return None
    # The limits at a few instants per degree of freedom hold almost always between them; where
    # not, the programme is solved again with them at every instant within_limits looks at.
    for every_instant in (False, True):
        problem = _CoveringProblem(extents, present, degree, fixed_side, every_instant)
        solution = linprog(
            problem.cost, A_ub=problem.rows, b_ub=problem.bounds, bounds=problem.variable_bounds
        )
        if solution.status != 0:  # not expected: a fixed square always holds every frame
            return None
        path = CanvasPath(problem.coefficients(solution.x))
        if within_limits(path, len(extents)):
            return path
    return None


#: Weight of the covering path's tie-break: its mean absolute acceleration (second difference
#: per frame of corner and side, pixels) against its mean side (pixels). Small enough that the
#: side is what is minimised, large enough that where the square may lie anywhere around the
#: object it does not swing between the limits.
SMOOTHING = 0.5
#: ... and of its mean distance (each coordinate, pixels) from each frame's object centre to
#: its square's, so that a square larger than the object holds it in the middle rather than
#: at an edge.
CENTRING = 0.05
#: Samples per frame at which :func:`within_limits` checks a path's step and zoom.
SUBSTEPS = 8
#: Instants per path coefficient at which the covering path's limits are first imposed (the
#: path is smooth: its speed is a polynomial of its degree less one); all of the frames'
#: SUBSTEPS where that is not enough.
LIMIT_INSTANTS = 16
#: Directions in which the covering path's step is bounded: the step's length is bounded by a
#: regular polygon with this many sides inside the circle of radius :data:`MAX_STEP`.
STEP_DIRECTIONS = 16
#: The covering path keeps this share of each limit in hand, so that the solver's tolerance
#: never takes it past :func:`within_limits`.
LIMIT_SHARE = 0.999


class _CoveringProblem:
    """:func:`covering_path`'s linear programme: minimise ``cost @ x`` subject to ``rows @ x
    <= bounds``. Variables x: the Bernstein coefficients of x0, y0 and the side (one side
    with ``fixed_side``), then one bounding the absolute value of each tie-break term."""

    def __init__(
        self,
        extents: np.ndarray,
        present: np.ndarray,
        degree: int,
        fixed_side: bool,
        every_instant: bool = False,
    ) -> None:
        from scipy import sparse

        frames = len(extents)
        self.degree, self.fixed_side = degree, fixed_side
        at_frames = bernstein_values(np.linspace(0.0, 1.0, frames), degree)
        hold, hold_bounds = self._holding(at_frames[present], extents[present])
        step = 1 / ((frames - 1) * SUBSTEPS)  # within_limits' instants are this far apart
        instants = (frames - 1) * SUBSTEPS
        if not every_instant:
            instants = min(instants, LIMIT_INSTANTS * (degree + 1))
        starts = np.linspace(0.0, 1.0 - step, instants)
        limits = self._limits(
            bernstein_values(starts, degree), bernstein_values(starts + step, degree)
        )
        coefficient_rows = np.vstack([hold, limits])
        terms, targets, weights = self._tie_break(at_frames, present, extents)
        count = len(terms)
        identity = sparse.identity(count)
        self.rows = sparse.bmat(
            [
                [sparse.csr_matrix(coefficient_rows), None],
                [sparse.csr_matrix(terms), -identity],  # terms - targets <= their bound
                [sparse.csr_matrix(-terms), -identity],  # targets - terms <= their bound
            ],
            format="csr",
        )
        self.bounds = np.concatenate([hold_bounds, np.zeros(len(limits)), targets, -targets])
        side = self._coordinates(at_frames)[2]
        self.cost = np.concatenate([side.mean(axis=0), weights])
        width = coefficient_rows.shape[1]
        self.variable_bounds = (
            [(None, None)] * 2 * (degree + 1)
            + [(1.0, None)] * (width - 2 * (degree + 1))  # sides positive: CanvasPath's rule
            + [(0.0, None)] * count
        )

    def _tie_break(
        self, at_frames: np.ndarray, present: np.ndarray, extents: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rows, targets and weights of the tie-break's terms, each an absolute value |row @ x
        - target| bounded by a variable of its own: every second difference of x0, y0 and the
        side over the frames (SMOOTHING), every frame's centre against its object box's
        (CENTRING), each weighted by its share of its kind."""
        accelerations = np.vstack([np.diff(c, n=2, axis=0) for c in self._coordinates(at_frames)])
        corner_x, corner_y, side = self._coordinates(at_frames[present])
        centres = np.vstack([corner_x + side / 2, corner_y + side / 2])
        boxes = extents[present]
        object_centres = ((boxes[:, :2] + boxes[:, 2:] + 1) / 2).T.reshape(-1)
        per_frame = 1 / max(1, len(at_frames) - 2), 1 / len(boxes)
        return (
            np.vstack([accelerations, centres]),
            np.concatenate([np.zeros(len(accelerations)), object_centres]),
            np.concatenate(
                [
                    np.full(len(accelerations), SMOOTHING * per_frame[0]),
                    np.full(len(centres), CENTRING * per_frame[1]),
                ]
            ),
        )

    def _coordinates(self, basis: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rows giving x0, y0 and the side at the instants of ``basis`` (N, m + 1)."""
        zero = np.zeros_like(basis)
        side = basis.sum(axis=1, keepdims=True) if self.fixed_side else basis
        no_side = np.zeros_like(side)
        return (
            np.hstack([basis, zero, no_side]),
            np.hstack([zero, basis, no_side]),
            np.hstack([zero, zero, side]),
        )

    def _holding(self, basis: np.ndarray, extents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rows and bounds keeping each box of ``extents`` (F, 4), with its margin, inside the
        square at the instants of ``basis`` (F, m + 1)."""
        corner_x, corner_y, side = self._coordinates(basis)
        margin = CROP_MARGIN * box_sides(extents)
        # Pixel i spans [i, i + 1] in the canvas box's coordinates (square_box's convention).
        low = extents[:, :2] - margin[:, None]
        high = extents[:, 2:] + 1 + margin[:, None]
        rows = [corner_x, corner_y, -(corner_x + side), -(corner_y + side)]
        return np.vstack(rows), np.concatenate([low[:, 0], low[:, 1], -high[:, 0], -high[:, 1]])

    def _limits(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """Rows (each <= 0) keeping the step from each instant of ``starts`` to the same of
        ``ends`` (basis values (N, m + 1), a SUBSTEPS-th of a frame apart) within the limits:
        the centre's step along each of STEP_DIRECTIONS directions at most the inscribed
        polygon's radius (so its length is at most MAX_STEP of the side), the side's change at
        most MAX_ZOOM_STEP of itself."""
        at_starts = self._coordinates(starts)
        corner_x, corner_y, side = (
            b - a for a, b in zip(at_starts, self._coordinates(ends), strict=True)
        )
        before = at_starts[2] * (LIMIT_SHARE / SUBSTEPS)
        radius = MAX_STEP * np.cos(np.pi / STEP_DIRECTIONS)
        rows = []
        for angle in np.arange(STEP_DIRECTIONS) * 2 * np.pi / STEP_DIRECTIONS:
            along = np.cos(angle) * (corner_x + side / 2) + np.sin(angle) * (corner_y + side / 2)
            rows.append(along - radius * before)
        rows += [side - MAX_ZOOM_STEP * before, -side - MAX_ZOOM_STEP * before]
        return np.vstack(rows)

    def coefficients(self, x: np.ndarray) -> np.ndarray:
        """(m + 1, 3) path coefficients (x0, y0, side) of a solution ``x``."""
        k = self.degree + 1
        side = np.full(k, x[2 * k]) if self.fixed_side else x[2 * k : 3 * k]
        return np.column_stack([x[:k], x[k : 2 * k], side])


def within_limits(path: CanvasPath, frames: int, substeps: int = SUBSTEPS) -> bool:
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
