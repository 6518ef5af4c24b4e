"""Fitting trajectories to samples: the paper's three methods and a smoothing default.

``fit(t, samples, degree)`` returns the coefficients of the trajectory of the given basis and
degree closest to weighted samples (weight 0 for samples where a track is not visible):

- ``"interp"``: polynomial interpolation through n + 1 visible samples spread evenly over the
  clip (the paper's "frame sampling"); minimum-norm least squares where fewer are visible.
- ``"lstsq"``: plain weighted least squares (minimum norm, SVD). Accurate at the samples, but at
  high degree its coefficients explode and the curve oscillates between them.
- ``"ridge"``: weighted least squares plus ``alpha * ||q||^2`` around the samples' weighted mean
  (the mean is not shrunk, as with scikit-learn's intercept); ``alpha`` defaults to 1.
- ``"default"``: a smoothing fit of our own, least squares plus ``lambda * ||D2 q||^2``, the
  squared second differences of the coefficients. Bernstein and B-spline coefficients are
  time-ordered control points of the curve, so penalising their roughness keeps them close to
  it (the P-spline idea of Eilers and Marx) without pulling the curve anywhere; lambda is chosen
  per trajectory by generalised cross-validation (GCV) over a log grid. For the power basis,
  whose coefficients are not ordered in time, the penalty is the curve's integrated squared
  second derivative instead (a smoothing-spline prior); for the periodic basis, whose
  coefficients lie around a circle, the differences wrap.

All solves run in float64 on the samples' device; the result has the samples' dtype. Trajectories
that share a weight pattern (all visible, say) share one factorisation, so thousands fit in one
call; each distinct pattern costs one small factorisation per grid value.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from dmt_core.errors import DmtError, ShapeError
from dmt_core.motion.bases import basis_matrix, check_basis

if TYPE_CHECKING:
    import torch

METHODS = ("default", "interp", "lstsq", "ridge")
#: Relative smoothing strengths tried by GCV (scaled by tr(A'WA) / tr(D'D)). The weakest is
#: 1e-8: on exact 400-frame vertex tracks at degree 199, going lower improved the Bernstein fit by
#: 0.004 px MAE while its mean |coefficient| grew from 3.3e3 to 8.3e3 (benchmarks/fit_table.py).
GCV_GRID = tuple(10.0**e for e in range(-8, 5))
RIDGE_ALPHA = 1.0


def _weighted_samples(
    samples: torch.Tensor, weights: torch.Tensor | None, count: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """(B, T, 2) float64 samples, those of weight 0 zeroed, and (B, T) their weights, each
    trajectory with at least one sample of weight > 0 (``count``: T).

    Raises:
        ShapeError: weights of another shape. DmtError: bad weights or samples, or a
            trajectory with no sample of weight > 0.
    """
    import torch

    batch = samples.shape[:-2]
    values = samples.detach().to(torch.float64).reshape(-1, count, 2)
    if weights is None:
        w = torch.ones(values.shape[:2], dtype=torch.float64, device=samples.device)
    else:
        weights = torch.as_tensor(weights, device=samples.device)
        if weights.shape not in ((count,), (*batch, count)):
            raise ShapeError("weights", ("*", count), tuple(weights.shape))
        w = weights.detach().to(torch.float64).expand(*batch, count).reshape(-1, count)
        if (w < 0).any() or not torch.isfinite(w).all():
            raise DmtError("fit: weights must be finite and >= 0")
    # Samples with weight 0 may hold anything (NaN where a track is lost): never let them in.
    values = torch.where((w > 0).unsqueeze(-1), values, torch.zeros_like(values))
    if not torch.isfinite(values).all():
        raise DmtError("fit: samples with weight > 0 must be finite")
    empty = (w > 0).sum(-1) == 0
    if empty.any():
        raise DmtError(
            f"fit: {int(empty.sum())} of {w.shape[0]} trajectories have no sample with weight > 0"
        )
    return values, w


def fit(
    t: torch.Tensor,
    samples: torch.Tensor,
    degree: int,
    weights: torch.Tensor | None = None,
    method: str = "default",
    basis: str = "bernstein",
    alpha: float | None = None,
) -> torch.Tensor:
    """Fit trajectories of ``degree`` (n + 1 coefficients) to samples.

    Args:
        t: (T,) normalised sample times in [0, 1].
        samples: (..., T, 2) sample positions, pixels.
        degree: n; the fit has n + 1 coefficients per coordinate (for ``"bspline"``, n + 1
            spline coefficients).
        weights: (..., T) or (T,) non-negative sample weights; 0 ignores a sample. ``None``: all 1.
        method: ``"default"``, ``"interp"``, ``"lstsq"`` or ``"ridge"`` (see the module).
        basis: one of :data:`dmt_core.motion.bases.BASES`.
        alpha: smoothing strength: ridge's alpha, or a fixed relative lambda for ``"default"``
            (skipping GCV).

    Returns:
        (..., n + 1, 2) coefficients, in the samples' dtype and device.

    Raises:
        ShapeError: mismatched shapes. DmtError: a trajectory has no sample with weight > 0.
    """
    import torch

    if method not in METHODS:
        raise DmtError(f"unknown fitting method {method!r}; known: {', '.join(METHODS)}")
    check_basis(basis)
    if degree < 0:
        raise ValueError(f"degree must be >= 0, got {degree}")
    samples = torch.as_tensor(samples)
    t = torch.as_tensor(t, device=samples.device)
    if t.ndim != 1:
        raise ShapeError("t", ("T",), tuple(t.shape))
    if samples.ndim < 2 or samples.shape[-2:] != (t.shape[0], 2):
        raise ShapeError("samples", ("*", t.shape[0], 2), tuple(samples.shape))
    batch = samples.shape[:-2]
    values, w = _weighted_samples(samples, weights, t.shape[0])
    design = basis_matrix(t.to(torch.float64), degree + 1, basis)  # (T, m)
    result = torch.empty(
        (values.shape[0], degree + 1, 2), dtype=torch.float64, device=samples.device
    )
    patterns, groups = torch.unique(w, dim=0, return_inverse=True)
    for index, pattern in enumerate(patterns):
        rows = (groups == index).nonzero().squeeze(-1)
        y = values[rows].permute(1, 0, 2).reshape(t.shape[0], -1)  # (T, rows * 2)
        coefficients = _SOLVERS[method](design, pattern, y, basis, alpha)
        result[rows] = coefficients.reshape(degree + 1, rows.shape[0], 2).permute(1, 0, 2)
    return result.reshape(*batch, degree + 1, 2).to(samples.dtype)


def _interp(
    a: torch.Tensor, w: torch.Tensor, y: torch.Tensor, basis: str, alpha: object
) -> torch.Tensor:
    import torch

    count = a.shape[1]
    seen = (w > 0).nonzero().squeeze(-1)
    if seen.shape[0] < count:
        return _lstsq(a, w, y, basis, alpha)
    if basis == "periodic":  # t = 0 and t = 1 are one instant: spread the picks over a cycle
        spread = torch.linspace(0, seen.shape[0] - 1, count + 1, device=a.device)[:-1]
        picks = spread.round().long()
    else:
        picks = torch.linspace(0, seen.shape[0] - 1, count, device=a.device).round().long()
    rows = seen[picks]
    return torch.linalg.solve(a[rows], y[rows])


def _lstsq(
    a: torch.Tensor, w: torch.Tensor, y: torch.Tensor, basis: str, alpha: object
) -> torch.Tensor:
    import torch

    root = w.sqrt().unsqueeze(-1)
    u, s, vh = torch.linalg.svd(root * a, full_matrices=False)
    # numpy's lstsq cutoff: singular values below eps * max(T, m) * s_max count as zero.
    cutoff = torch.finfo(s.dtype).eps * max(a.shape) * s.max()
    inverse = torch.where(s > cutoff, 1 / s, torch.zeros_like(s))
    return vh.mT @ (inverse.unsqueeze(-1) * (u.mT @ (root * y)))


def _ridge(
    a: torch.Tensor, w: torch.Tensor, y: torch.Tensor, basis: str, alpha: float | None
) -> torch.Tensor:
    import torch

    mean = (w.unsqueeze(-1) * y).sum(0) / w.sum()
    centred = y - mean
    normal = a.mT @ (w.unsqueeze(-1) * a)
    strength = RIDGE_ALPHA if alpha is None else float(alpha)
    eye = torch.eye(a.shape[1], dtype=a.dtype, device=a.device)
    coefficients = torch.linalg.solve(normal + strength * eye, a.mT @ (w.unsqueeze(-1) * centred))
    return _add_constant(coefficients, mean, basis)


def _add_constant(coefficients: torch.Tensor, constant: torch.Tensor, basis: str) -> torch.Tensor:
    if basis == "power":
        coefficients[0] += constant  # only t^0 carries a constant
    else:
        coefficients += (
            constant  # the basis sums to one: shifting every coefficient shifts the curve
        )
    return coefficients


def penalty_matrices(
    count: int, basis: str, device: torch.device | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """The roughness penalty of the default fit, and a tiny first-order one that keeps it definite.

    Returns (P, P_small), both (m, m). For time-ordered coefficients (Bernstein, B-spline):
    ``D2'D2`` and ``D1'D1``, the squared second and first differences of the coefficients. For the
    power basis, whose coefficients are not ordered in time: the curve's own integrated squared
    second and first derivatives, int_0^1 P''(t)^2 dt and int_0^1 P'(t)^2 dt.
    """
    import torch

    if basis == "power":
        i = torch.arange(count, dtype=torch.float64, device=device)
        a, b = i.unsqueeze(1), i.unsqueeze(0)
        second = a * (a - 1) * b * (b - 1) / (a + b - 3).clamp(min=1)
        first = a * b / (a + b - 1).clamp(min=1)
        return second * ((a >= 2) & (b >= 2)), first * ((a >= 1) & (b >= 1))
    eye = torch.eye(count, dtype=torch.float64, device=device)
    if basis == "periodic":  # the coefficients lie around a circle: differences wrap
        first_differences = torch.roll(eye, -1, dims=0) - eye
        second_differences = torch.roll(eye, -1, dims=0) - 2 * eye + torch.roll(eye, 1, dims=0)
        return (
            second_differences.mT @ second_differences,
            first_differences.mT @ first_differences,
        )
    first_differences = torch.diff(eye, n=1, dim=0)
    second_differences = torch.diff(eye, n=2, dim=0)
    return (
        second_differences.mT @ second_differences,
        first_differences.mT @ first_differences,
    )


def _smoothing(
    a: torch.Tensor, w: torch.Tensor, y: torch.Tensor, basis: str, alpha: float | None
) -> torch.Tensor:
    import torch

    count = a.shape[1]
    normal = a.mT @ (w.unsqueeze(-1) * a)  # (m, m)
    right = a.mT @ (w.unsqueeze(-1) * y)  # (m, R)
    penalty, small = penalty_matrices(count, basis, a.device)
    size = torch.trace(normal)
    scale = _relative_scale(size, penalty)
    eye = torch.eye(count, dtype=a.dtype, device=a.device)
    # A vanishing first-order term and ridge keep K definite where samples do not pin it down.
    base = normal + 1e-9 * _relative_scale(size, small) * small + 1e-13 * size / count * eye
    grid = GCV_GRID if alpha is None else (float(alpha),)
    lambdas = torch.tensor(grid, dtype=a.dtype, device=a.device) * scale
    systems = base + lambdas.view(-1, 1, 1) * penalty  # (L, m, m)
    factor, info = torch.linalg.cholesky_ex(systems)
    usable = info == 0
    if not usable.any():
        raise DmtError("fit: the smoothing system is singular for every strength tried")
    factor = factor[usable]
    solutions = torch.cholesky_solve(right.expand(factor.shape[0], -1, -1), factor)  # (L, m, R)
    if len(grid) == 1:
        return solutions[0]
    weighted_y = (w.unsqueeze(-1) * y * y).sum(0)  # (R,)
    fitted_term = (solutions * right).sum(1)  # c'b
    quadratic = (solutions * (normal @ solutions)).sum(1)  # c'Mc
    rss = (weighted_y - 2 * fitted_term + quadratic).clamp(min=0)  # (L, R)
    hat_trace = torch.diagonal(
        torch.cholesky_solve(normal.expand_as(factor), factor), dim1=-2, dim2=-1
    ).sum(-1)
    # Both coordinates of a trajectory share lambda: pool their residuals.
    rss = rss.reshape(rss.shape[0], -1, 2).sum(-1)  # (L, trajectories)
    samples = 2 * w.sum() if bool(((w == 0) | (w == 1)).all()) else 2 * (w > 0).sum()
    dof = (samples - 2 * hat_trace).unsqueeze(-1)
    gcv = torch.where(
        dof > 0, samples * rss / dof.clamp(min=1e-12) ** 2, torch.full_like(rss, float("inf"))
    )
    best = gcv.argmin(0)  # (trajectories,)
    chosen = best.repeat_interleave(2)  # per column
    return solutions[chosen, :, torch.arange(solutions.shape[-1], device=a.device)].mT


def _relative_scale(size: torch.Tensor, penalty: torch.Tensor) -> torch.Tensor:
    """tr(A'WA) / tr(P): makes a penalty strength relative to the data term (0 for P = 0)."""
    import torch

    trace = torch.trace(penalty)
    return size / trace if bool(trace > 0) else torch.zeros_like(size)


_SOLVERS = {"interp": _interp, "lstsq": _lstsq, "ridge": _ridge, "default": _smoothing}
