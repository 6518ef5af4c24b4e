"""Trajectory evaluation speed at optimisation size: 64 strokes x 4 points, degree 200, 400 frames.

For each basis, the median time of evaluating all control points at all frames (forward) and of
forward + backward to the coefficients, against the bare einsum with the basis matrix already
built (the cost floor), all in one run. A typical optimisation step renders a few frames, so it
evaluates far fewer times than this.

    python benchmarks/trajectory_speed.py [--repeat 30] [--device cpu|cuda]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

from measure import median_ms

from dmt_core.motion.bases import BASES, basis_matrix
from dmt_core.motion.trajectory import control_points

STROKES, POINTS, DEGREE, FRAMES = 64, 4, 200, 400


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=30)
    parser.add_argument("--device", default="cpu")
    parser.add_argument(
        "--output", type=Path, default=Path("benchmarks/results/trajectory_speed.json")
    )
    args = parser.parse_args()
    generator = torch.Generator().manual_seed(0)
    coefficients = (100 * torch.rand(STROKES, POINTS, DEGREE + 1, 2, generator=generator)).to(
        args.device
    )
    coefficients.requires_grad_(True)
    times = torch.linspace(0, 1, FRAMES, device=args.device)
    rows = {}
    for basis in BASES:
        matrix = basis_matrix(times, DEGREE + 1, basis)

        def forward(basis: str = basis) -> torch.Tensor:
            return control_points(coefficients, times, basis)

        def backward(basis: str = basis) -> None:
            coefficients.grad = None
            control_points(coefficients, times, basis).square().mean().backward()

        def floor(matrix: torch.Tensor = matrix) -> torch.Tensor:
            return torch.einsum("ti,spic->tspc", matrix, coefficients)

        rows[basis] = {
            "forward_ms": round(median_ms(forward, args.repeat, args.device), 3),
            "forward_backward_ms": round(median_ms(backward, args.repeat, args.device), 3),
            "einsum_only_ms": round(median_ms(floor, args.repeat, args.device), 3),
            "basis_matrix_ms": round(
                median_ms(
                    lambda b=basis: basis_matrix(times, DEGREE + 1, b), args.repeat, args.device
                ),
                3,
            ),
        }
        rows[basis]["forward_over_einsum"] = round(
            rows[basis]["forward_ms"] / rows[basis]["einsum_only_ms"], 2
        )
    result = {
        "benchmark": "trajectory_speed",
        "shape": {"strokes": STROKES, "points": POINTS, "degree": DEGREE, "frames": FRAMES},
        "device": args.device,
        "threads": torch.get_num_threads(),
        "bases": rows,
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
