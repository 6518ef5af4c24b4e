"""Where the canvas lies in the video over time: a path of squares, and strokes carried along it.

A run optimises its strokes on a square canvas of ``S`` x ``S`` pixels that shows the square
``box(t) = (x0, y0, side)`` of the video at normalised time ``t`` (t = 0 the first canvas frame,
t = 1 the last, as for :class:`dmt_core.data.animation.SketchAnimation`; pixel conventions
as in :mod:`dmt_core.data.placement`). A fixed canvas has one box for the whole clip; a
following canvas (``--crop follow``) has a box per instant that moves and zooms with the object.

The path is a Bernstein polynomial of low degree m in t, one per box coordinate, so it is a
smooth function of time, defined at every output frame whatever its rate. A point ``p`` of the
canvas at time t is at ``p * u(t) + v(t)`` in the video, with ``u = side / S`` and
``v = x0 + u / 2 - 1 / 2``: polynomials in t. Carrying strokes of degree n along the path
multiplies polynomials, exactly, giving trajectories of degree n + m (:func:`carry`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from dmt_core.errors import FormatError
from dmt_core.motion.bases import _log_binomials
from dmt_core.motion.canvas_box import Box
from dmt_core.shape_checks import check_shape


@dataclass(frozen=True, eq=False)
class CanvasPath:
    """The square of the video the canvas shows, over normalised time.

    Attributes:
        coefficients: float64 (m + 1, 3): Bernstein coefficients of (x0, y0, side), video
            pixels; m = 0 for a fixed canvas.
    """

    coefficients: np.ndarray

    def __post_init__(self) -> None:
        values = np.array(self.coefficients, np.float64, ndmin=2)
        check_shape(values, ("m+1", 3), "CanvasPath.coefficients")
        if len(values) < 1 or not np.isfinite(values).all() or (values[:, 2] <= 0).any():
            raise FormatError(
                "CanvasPath.coefficients must be finite (x0, y0, side) rows with side > 0, got "
                f"{values.tolist()!r}"
            )
        values.setflags(write=False)
        object.__setattr__(self, "coefficients", values)

    @classmethod
    def fixed(cls, box: Box) -> CanvasPath:
        """The path of a canvas that shows ``box`` throughout."""
        return cls(np.asarray(box, np.float64).reshape(1, 3))

    @property
    def degree(self) -> int:
        """m."""
        return len(self.coefficients) - 1

    @property
    def is_fixed(self) -> bool:
        """True when every instant shows the same box."""
        return bool(np.all(self.coefficients == self.coefficients[0]))

    def boxes(self, t: np.ndarray | float) -> np.ndarray:
        """(T, 3) float64 boxes (x0, y0, side) at normalised times ``t`` (T,) or a scalar.

        Sides stay positive: Bernstein polynomials with positive coefficients are positive.
        """
        times = np.clip(np.atleast_1d(np.asarray(t, np.float64)), 0.0, 1.0)
        return bernstein_values(times, self.degree) @ self.coefficients

    def frame_boxes(self, frames: int) -> np.ndarray:
        """(frames, 3) boxes at the frames of a clip of ``frames`` frames, evenly spaced from
        t = 0 (the first) to t = 1 (the last), as a run's canvas frames are."""
        return self.boxes(np.linspace(0.0, 1.0, frames))

    def box(self) -> Box:
        """The one box of a fixed path (refused for a moving one)."""
        if not self.is_fixed:
            raise FormatError("this canvas follows the object: it has a box per instant")
        x0, y0, side = (float(v) for v in self.coefficients[0])
        return x0, y0, side

    def record(self) -> list[list[float]]:
        """The coefficients as JSON lists (an animation's ``metadata["canvas"]["path"]``)."""
        return self.coefficients.tolist()

    def record_fields(self) -> dict[str, Any]:
        """What a canvas record (an animation's ``metadata["canvas"]``, run.json's ``frames``)
        holds of the path: ``path`` and, for a fixed one, its ``box`` as records written before
        canvases could follow the object have it (read back by
        :func:`dmt_core.data.placement.canvas_path_of`)."""
        return {"path": self.record(), **({"box": list(self.box())} if self.is_fixed else {})}

    @classmethod
    def from_record(cls, record: Any) -> CanvasPath:
        """The inverse of :meth:`record`."""
        try:
            return cls(np.asarray(record, np.float64))
        except (TypeError, ValueError) as error:
            raise FormatError(f"canvas path: {error}") from None

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, CanvasPath):
            return NotImplemented
        return bool(np.array_equal(self.coefficients, other.coefficients))

    # Arrays inside: equal values, no hash (mypy expects a method here).
    __hash__ = None  # type: ignore[assignment]


def bernstein_values(t: np.ndarray, degree: int) -> np.ndarray:
    """(T, m + 1) float64 Bernstein basis values of degree m at times ``t`` (T,) in [0, 1]: the
    trajectories' own basis (:func:`dmt_core.motion.bases.basis_matrix`), as numpy."""
    import torch

    from dmt_core.motion.bases import basis_matrix

    times = torch.from_numpy(np.asarray(t, np.float64))
    return basis_matrix(times, degree + 1, "bernstein").numpy()


def scale_and_offset(path: CanvasPath, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Bernstein coefficients (m + 1,) of u = side / S and (m + 1, 2) of v = (x0, y0) + u / 2
    - 1 / 2: a canvas point p at time t is at p * u(t) + v(t) in the video (the inverse of
    :meth:`dmt_core.motion.canvas_box.CanvasBox.to_canvas` at every instant)."""
    scale = path.coefficients[:, 2] / size
    offset = path.coefficients[:, :2] + (scale[:, None] - 1) / 2  # Bernstein sums to one
    return scale, offset


def carry(coefficients: np.ndarray, basis: str, path: CanvasPath, size: int) -> np.ndarray:
    """Trajectory coefficients (S, P, n + 1, 2) of canvas points, in ``basis``, carried into
    the video along ``path``: (S, P, n + m + 1, 2) of the same basis whose curves are exactly
    p(t) * u(t) + v(t) (see the module); for a fixed path n + 1 coefficients as given.

    Exact for the polynomial bases (``bernstein``, ``power``: products of polynomials). A
    B-spline times a polynomial is not a B-spline of the same knots, so ``bspline`` takes fixed
    sides only (u constant, v of degree at most 3, which the cubic spline space holds exactly).
    """
    from dmt_core.motion.bases import LOOPING_BASES, SPLINE_DEGREE, constant_coefficients

    scale, offset = scale_and_offset(path, size)
    if path.is_fixed:  # affine in the coefficients: any basis
        ones = np.asarray(constant_coefficients(basis, coefficients.shape[2]))
        return coefficients * scale[0] + ones[:, None] * offset[0]
    if basis in LOOPING_BASES:
        raise FormatError(
            f"a looped ({basis}) animation lies on one square canvas; this one follows a path "
            f"of degree {path.degree}"
        )
    if basis == "bspline":
        if not np.all(scale == scale[0]) or path.degree > SPLINE_DEGREE:
            raise FormatError(
                "a B-spline animation follows a canvas path of fixed side and degree <= "
                f"{SPLINE_DEGREE} only; this path has degree {path.degree}"
            )
        count = coefficients.shape[2]
        return coefficients * scale[0] + spline_coefficients(offset, count)
    degree = coefficients.shape[2] - 1
    scale_in, offset_in = (in_polynomial_basis(c, basis) for c in (scale, offset))
    offset_full = lift(offset_in, degree + path.degree, basis)
    return multiply(coefficients, scale_in, basis) + offset_full


def in_polynomial_basis(bernstein: np.ndarray, basis: str) -> np.ndarray:
    """Bernstein coefficients (m + 1, ...) of a polynomial -> the same polynomial's in
    ``basis`` (``bernstein``: as given; ``power``: its coefficients of t^k)."""
    if basis == "bernstein":
        return bernstein
    m = len(bernstein) - 1
    # B_{i,m}(t) = sum_k C(m, i) C(m - i, k - i) (-1)^(k - i) t^k
    change = np.zeros((m + 1, m + 1))
    for i in range(m + 1):
        for k in range(i, m + 1):
            change[k, i] = math.comb(m, i) * math.comb(m - i, k - i) * (-1) ** (k - i)
    return np.tensordot(change, bernstein, axes=(1, 0))


def multiply(coefficients: np.ndarray, factor: np.ndarray, basis: str) -> np.ndarray:
    """(S, P, n + 1, 2) trajectories times a scalar polynomial (m + 1,), both in ``basis``
    (``bernstein`` or ``power``): (S, P, n + m + 1, 2), exact."""
    n, m = coefficients.shape[2] - 1, len(factor) - 1
    shape = (*coefficients.shape[:2], n + m + 1, 2)
    product = np.zeros(shape, np.float64)
    i = np.arange(n + 1)
    log_n, log_m, log_nm = (_log_binomials(k).numpy() for k in (n, m, n + m))
    for j in range(m + 1):
        if basis == "bernstein":  # B_i,n B_j,m = C(n,i) C(m,j) / C(n+m,i+j) B_i+j,n+m
            weight = np.exp(log_n[i] + log_m[j] - log_nm[i + j])
        else:
            weight = np.ones(n + 1)
        product[:, :, j : j + n + 1] += coefficients * (factor[j] * weight)[:, None]
    return product


def lift(values: np.ndarray, degree: int, basis: str) -> np.ndarray:
    """(m + 1, 2) coefficients of a polynomial in ``basis`` -> (degree + 1, 2) of the same one
    (Bernstein degree elevation, or zeros appended to a power series)."""
    import torch

    from dmt_core.motion.trajectory import elevate_degree

    m = len(values) - 1
    if basis == "power":
        return np.concatenate([values, np.zeros((degree - m, values.shape[1]))])
    return elevate_degree(torch.from_numpy(np.asarray(values, np.float64)), degree - m).numpy()


def spline_coefficients(bernstein: np.ndarray, count: int) -> np.ndarray:
    """(count, 2) cubic B-spline coefficients of a polynomial of degree <= 3 given by its
    Bernstein coefficients (m + 1, 2): exact, the spline space holding such polynomials."""
    import torch

    from dmt_core.motion.bases import basis_matrix

    times = np.linspace(0.0, 1.0, 4 * count + 8)
    values = bernstein_values(times, len(bernstein) - 1) @ bernstein
    splines = basis_matrix(torch.from_numpy(times), count, "bspline").numpy()
    solution, *_ = np.linalg.lstsq(splines, values, rcond=None)
    return solution
