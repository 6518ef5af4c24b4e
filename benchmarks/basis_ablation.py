"""Power vs Bernstein basis under gradient descent (the paper's figure-8 claim, section 3.2).

The same trajectories (exact vertex tracks of a real render) are fitted by Adam with the same
learning rate, iterations and starting curve (the constant curve at each trajectory's mean) in
both bases, at the paper's default degree n = N_f / 4. Reported per basis: the first iteration
at which the mean absolute error reaches 1 px (and 0.5 px), and the final error in the early,
middle and late thirds of the clip. The paper says the power basis converges slower and
distorts late frames, because its sensitivity grows from 1 at t = 0 to n + 1 at t = 1.

    python benchmarks/basis_ablation.py [--frames 100] [--iterations 2000] [--lr 0.5]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from dmt_core.motion.trajectory import default_degree, evaluate

DEFAULT_TRACKS = (
    Path(__file__).resolve().parents[2] / "shared/data/render3d/Fox_Survey_long/tracks.npz"
)


def run(samples: torch.Tensor, basis: str, degree: int, iterations: int, lr: float) -> dict:
    frames = samples.shape[1]
    t = torch.linspace(0, 1, frames)
    mean = samples.mean(dim=1, keepdim=True)  # (N, 1, 2)
    start = torch.zeros(samples.shape[0], degree + 1, 2)
    if basis == "power":
        start[:, :1] = mean
    else:
        start[:] = mean
    coefficients = start.clone().requires_grad_(True)
    optimiser = torch.optim.Adam([coefficients], lr=lr)
    reached: dict[str, int | None] = {"1.0": None, "0.5": None}
    curve = []
    began = time.perf_counter()
    for step in range(1, iterations + 1):
        optimiser.zero_grad()
        error = evaluate(coefficients, t, basis) - samples
        loss = error.square().mean()
        loss.backward()
        optimiser.step()
        mae = float(error.detach().abs().mean())
        for key in reached:
            if reached[key] is None and mae <= float(key):
                reached[key] = step
        if step % 100 == 0 or step == 1:
            curve.append({"iteration": step, "mae_px": round(mae, 4)})
    with torch.no_grad():
        final = (evaluate(coefficients, t, basis) - samples).abs().mean(dim=(0, 2))  # (T,)
    thirds = np.array_split(final.numpy(), 3)
    return {
        "iterations_to_1px": reached["1.0"],
        "iterations_to_0.5px": reached["0.5"],
        "final_mae_px": float(final.mean()),
        "final_mae_by_third_px": {
            name: float(part.mean())
            for name, part in zip(("early", "middle", "late"), thirds, strict=True)
        },
        "final_max_frame_mae_px": float(final.max()),
        "seconds": round(time.perf_counter() - began, 2),
        "curve": curve,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tracks", type=Path, default=DEFAULT_TRACKS)
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--points", type=int, default=256)
    parser.add_argument("--iterations", type=int, default=2000)
    parser.add_argument("--lr", type=float, default=0.5)
    parser.add_argument(
        "--output", type=Path, default=Path("benchmarks/results/basis_ablation.json")
    )
    args = parser.parse_args()
    with np.load(args.tracks, allow_pickle=False) as data:
        positions = data["positions"][: args.frames].astype(np.float32)  # (T, N, 2)
    rng = np.random.default_rng(0)
    chosen = rng.choice(
        positions.shape[1], size=min(args.points, positions.shape[1]), replace=False
    )
    samples = torch.from_numpy(positions[:, np.sort(chosen)].transpose(1, 0, 2).copy())
    degree = default_degree(args.frames)
    result = {
        "benchmark": "basis_ablation",
        "tracks": str(args.tracks),
        "frames": args.frames,
        "trajectories": int(samples.shape[0]),
        "degree": degree,
        "learning_rate": args.lr,
        "iterations": args.iterations,
        "bases": {
            basis: run(samples, basis, degree, args.iterations, args.lr)
            for basis in ("power", "bernstein")
        },
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(result, indent=2) + "\n")
    summary = {b: {k: v for k, v in r.items() if k != "curve"} for b, r in result["bases"].items()}
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
