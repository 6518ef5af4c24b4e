"""Time to quality: how long a default ``dmt run`` takes to reach the quality an earlier build
reaches in its whole default run (issue 19's target: at most 1/3 of its wall time).

For each clip (the demo's and real ones, with their masks and ``lk`` tracks) and each seed of
``--seeds``:

1. *before*: the earlier build's default run (300 iterations), timed, scored by this build's
   ``dmt eval`` (edge chamfer, encoder similarity: the same metric code for both);
2. this build's run stopped at each of ``--stages`` iterations (one run, resumed from its
   checkpoint from stage to stage, so each stage is what a run of that many iterations gives),
   scored the same way.

Two runs of one method differ by more than the targets can resolve (seeds 0 and 1 of the same
build: chamfer 2.32 / 2.45 px on the demo), so quality is the mean over the seeds: *reached* is
the first stage whose mean chamfer is no larger and whose mean similarity is no smaller than
before's. 3. A fresh default run of this build (seed 0) with ``--iterations`` = reached, timed;
the ratio is its wall time over before's mean, all whole processes (start-up, tracking, exports),
run one after the other on the same machine. Build the earlier commit into its own venv from a
git worktree (``pip install --no-deps WORKTREE`` into a venv whose .pth adds this project's
site-packages) and pass its interpreter; run this build from its own install too (an editable
checkout changes under a running benchmark).

    python benchmarks/time_to_quality.py --before-python OLD/bin/python [--seeds 0,1]
        [--clips demo,blackswan,Fox_Walk,dog] [--stages 150,200,250,300]
        [--output benchmarks/results/time_to_quality.json]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

# The benchmarks' one way to run dmt and to name a clip's inputs (benchmarks/ is on the path).
from claims import clip_args, dmt

SCORES = ("edge_chamfer", "encoder_similarity")


def timed(python: str, *args: object) -> float:
    """Run ``dmt ARGS`` with ``python``; returns the wall time in seconds."""
    began = time.perf_counter()
    dmt(*args, python=python)
    return time.perf_counter() - began


def clip_inputs(name: str, scratch: Path) -> list[object]:
    """``dmt run``'s video, masks and frame rate for a clip (the demo's is made once)."""
    if name != "demo":
        return clip_args(name)
    folder = scratch / "demo"
    if not folder.is_dir():
        dmt("demo", "-o", folder, "-q", "--iterations", 1, "--exporter", "dmt")
    return [folder / "clip/frames", "--masks", folder / "clip/masks", "--fps", 12]


def scores(out: Path, inputs: list[object]) -> dict[str, float]:
    """This build's ``dmt eval`` of a run's animation against its clip."""
    found = json.loads(dmt("eval", out / "animation.dmt", "--video", *inputs, "--json", "-q"))
    return {key: round(float(found[key]), 4) for key in SCORES}


def mean_scores(rows: list[dict[str, float]]) -> dict[str, float]:
    return {key: round(sum(row[key] for row in rows) / len(rows), 4) for key in SCORES}


def as_good(candidate: dict[str, float], target: dict[str, float]) -> bool:
    return (
        candidate["edge_chamfer"] <= target["edge_chamfer"]
        and candidate["encoder_similarity"] >= target["encoder_similarity"]
    )


def measure(
    name: str, before_python: str, stages: list[int], seeds: list[int], scratch: Path
) -> dict:
    inputs = clip_inputs(name, scratch)
    before = []
    for seed in seeds:
        out = scratch / f"{name}-before-{seed}"
        wall = timed(before_python, "run", *inputs, "-o", out, "-q", "--seed", seed)
        before.append(scores(out, inputs) | {"seed": seed, "wall_s": round(wall, 2)})
        print(name, "before", before[-1], flush=True)
    target = mean_scores(before)
    row: dict = {"before": before, "before_mean": target, "stages": {}}
    reached = None
    for count, iterations in enumerate(stages):
        found = []
        for seed in seeds:
            out = scratch / f"{name}-after-{seed}"
            dmt(
                "run",
                *inputs,
                "-o",
                out,
                "-q",
                "--force",
                "--seed",
                seed,
                "--iterations",
                iterations,
                "--checkpoint-every",
                math.gcd(*stages),
                *(["--resume"] if count else []),
                "--exporter",
                "dmt",
            )
            found.append(scores(out, inputs))
        row["stages"][iterations] = {"seeds": found, "mean": mean_scores(found)}
        print(name, iterations, row["stages"][iterations], flush=True)
        if as_good(mean_scores(found), target):
            reached = iterations
            break
    row["reached_at"] = reached
    if reached is not None:
        fresh_out = scratch / f"{name}-fresh"
        fresh_s = timed(
            sys.executable, "run", *inputs, "-o", fresh_out, "-q", "--iterations", reached
        )
        row["fresh"] = scores(fresh_out, inputs) | {"wall_s": round(fresh_s, 2)}
        before_s = sum(b["wall_s"] for b in before) / len(before)
        row["wall_ratio"] = round(fresh_s / before_s, 4)
        print(name, "fresh", row["fresh"], "ratio", row["wall_ratio"], flush=True)
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before-python", required=True, help="interpreter of the earlier build")
    parser.add_argument("--clips", default="demo,blackswan,Fox_Walk,dog")
    parser.add_argument("--stages", default="150,200,250,300")
    parser.add_argument("--seeds", default="0,1")
    parser.add_argument(
        "--output", type=Path, default=Path("benchmarks/results/time_to_quality.json")
    )
    args = parser.parse_args()
    stages = sorted(int(s) for s in args.stages.split(","))
    seeds = [int(s) for s in args.seeds.split(",")]
    with tempfile.TemporaryDirectory() as scratch:
        clips = {
            name: measure(name, args.before_python, stages, seeds, Path(scratch))
            for name in args.clips.split(",")
        }
    record = {
        "benchmark": "time_to_quality",
        "target_wall_ratio": 1 / 3,
        "seeds": seeds,
        "stages": stages,
        "clips": clips,
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(record, indent=2) + "\n")


if __name__ == "__main__":
    main()
