"""The paper's trajectory-fitting table (Appendix B), on real long trajectories.

Rows: the first 50, 100, 200 and 400 frames of a clip's exact vertex tracks (the 309-frame
Fox_Survey_long render played forwards then backwards for 400), fitted with n + 1 = frames / 2
coefficients per coordinate (the paper's max degree 24, 49, 99, 199). Columns: the paper's three
methods in the power basis (as the paper) and the Bernstein basis, and our default smoothing fit
in the Bernstein and cubic B-spline bases. Per cell: mean absolute error at the samples (px),
mean and max |coefficient|, and the largest deviation between samples: the curve evaluated at
4x-upsampled times against the straight line between neighbouring samples (px), which exposes
oscillation that the samples alone hide.

    python benchmarks/fit_table.py [--tracks ../shared/data/render3d/Fox_Survey_long/tracks.npz]
        [--points 1728] [--output benchmarks/results/fit_table.json] [--run-degree]

``--run-degree``: at ``dmt run``'s default degree (frames / 4) instead, our default fit in the
Bernstein and B-spline bases only (the basis choice by clip length, docs/trajectories.md).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from dmt_core.motion.trajectory import default_degree, evaluate, fit

DEFAULT_TRACKS = (
    Path(__file__).resolve().parents[2] / "shared/data/render3d/Fox_Survey_long/tracks.npz"
)
ROWS = (50, 100, 200, 400)
CELLS = (
    ("interp", "power"),
    ("lstsq", "power"),
    ("ridge", "power"),
    ("interp", "bernstein"),
    ("lstsq", "bernstein"),
    ("ridge", "bernstein"),
    ("default", "bernstein"),
    ("default", "bspline"),
)


def load_trajectories(path: Path, points: int) -> tuple[np.ndarray, tuple[int, int]]:
    """(N, 400, 2) trajectories: the clip forwards, then backwards, cut to 400 frames."""
    with np.load(path, allow_pickle=False) as data:
        positions = data["positions"].astype(np.float64)  # (T, N, 2)
        size = tuple(int(s) for s in data["size"])
    loop = np.concatenate([positions, positions[-2::-1]], axis=0)
    while loop.shape[0] < max(ROWS):
        loop = np.concatenate([loop, loop[1:]], axis=0)
    rng = np.random.default_rng(0)
    chosen = np.sort(
        rng.choice(positions.shape[1], size=min(points, positions.shape[1]), replace=False)
    )
    return loop[: max(ROWS), chosen].transpose(1, 0, 2), size


def measure(samples: torch.Tensor, method: str, basis: str, degree: int) -> dict[str, float]:
    frames = samples.shape[1]
    t = torch.linspace(0, 1, frames, dtype=torch.float64)
    start = time.perf_counter()
    coefficients = fit(t, samples, degree, method=method, basis=basis)
    seconds = time.perf_counter() - start
    fitted = evaluate(coefficients, t, basis)
    fine = torch.linspace(0, 1, 4 * (frames - 1) + 1, dtype=torch.float64)
    dense = evaluate(coefficients, fine, basis)  # (N, 4T - 3, 2)
    lerp = torch.nn.functional.interpolate(
        samples.permute(0, 2, 1), size=fine.shape[0], mode="linear", align_corners=True
    ).permute(0, 2, 1)
    finite = bool(torch.isfinite(coefficients).all() and torch.isfinite(dense).all())
    magnitude = coefficients.abs()
    return {
        "mae_px": float((fitted - samples).abs().mean()),
        "max_error_px": float((fitted - samples).norm(dim=-1).max()),
        "coef_mean_abs": float(magnitude.mean()),
        "coef_max_abs": float(magnitude.max()),
        "max_between_samples_px": float((dense - lerp).norm(dim=-1).max()),
        "finite": finite,
        "fit_seconds": round(seconds, 4),
    }


def catmull_rom_between(samples: torch.Tensor) -> float:
    """The between-sample measure for a C1 cubic interpolant through the samples: how far a
    smooth curve that passes through every sample naturally departs from the straight lines
    between them (the yardstick for oscillation)."""
    previous = torch.cat([samples[:, :1], samples[:, :-2]], dim=1)
    start, end = samples[:, :-1], samples[:, 1:]
    following = torch.cat([samples[:, 2:], samples[:, -1:]], dim=1)
    worst = 0.0
    for u in (0.25, 0.5, 0.75):
        curve = 0.5 * (
            2 * start
            + (end - previous) * u
            + (2 * previous - 5 * start + 4 * end - following) * u**2
            + (3 * start - previous - 3 * end + following) * u**3
        )
        line = start + u * (end - start)
        worst = max(worst, float((curve - line).norm(dim=-1).max()))
    return worst


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tracks", type=Path, default=DEFAULT_TRACKS)
    parser.add_argument("--points", type=int, default=1728)
    parser.add_argument("--output", type=Path, default=Path("benchmarks/results/fit_table.json"))
    parser.add_argument(
        "--run-degree",
        action="store_true",
        help="dmt run's default degree (frames / 4), our fit in both bases only",
    )
    args = parser.parse_args()
    cells = [c for c in CELLS if c[0] == "default"] if args.run_degree else CELLS
    trajectories, size = load_trajectories(args.tracks, args.points)
    rows = []
    for frames in ROWS:
        samples = torch.from_numpy(trajectories[:, :frames].copy())
        degree = default_degree(frames) if args.run_degree else frames // 2 - 1
        scored = {f"{m}/{b}": measure(samples, m, b, degree) for m, b in cells}
        rows.append(
            {
                "frames": frames,
                "degree": degree,
                "catmull_rom_between_samples_px": catmull_rom_between(samples),
                "cells": scored,
            }
        )
        print(json.dumps(rows[-1]))
    result = {
        "benchmark": "fit_table",
        "tracks": str(args.tracks),
        "trajectories": int(trajectories.shape[0]),
        "image_size": size,
        "rows": rows,
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
