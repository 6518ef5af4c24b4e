"""Seamless loops (issue 31, part 1): each clip sketched with and without ``--loop``.

Same seed and settings for both runs of a clip; both scored by ``dmt eval`` against the true
masks: the seam a looping player shows (``seam_jump``, px, and ``seam_ratio``, against the
median frame step), edge chamfer in video pixels, jitter. The renders' tracks are their exact
vertex tracks (the ``vertices`` tracker), a DAVIS clip's are lk's.

    python benchmarks/loop.py [--clips Fox_Walk,Fox_Run,bear] [--seeds 0,1,2]
        [--size 224] [--iterations 300] [--strokes 16] [--output F]

Targets (renders): seam_ratio <= 1.5 with --loop; edge chamfer within 1.1x of the run without.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
from claims import DATA, dmt  # the benchmarks' one way to run a dmt command

MEASURES = ("seam_jump", "seam_ratio", "edge_chamfer_video", "jitter_video", "encoder_similarity")


def clip_inputs(clip: str) -> tuple[list, list]:
    """(run arguments, eval arguments) of a render or a DAVIS clip, true masks."""
    render = DATA / "render3d" / clip
    if render.is_dir():
        seen = [render / "frames", "--fps", 30, "--masks", render / "mask"]
        tracker = ["--tracker", "vertices", "-O", f"tracker.file={render / 'tracks.npz'}"]
        return seen + tracker, seen
    folder = DATA / "davis" / clip
    seen = [folder / "frames", "--fps", 24, "--masks", folder / "masks"]
    return seen, seen


def sketched(clip: str, loop: bool, settings: list, scratch: Path) -> dict:
    run_args, eval_args = clip_inputs(clip)
    out = scratch / f"{clip}-{'loop' if loop else 'plain'}"
    started = time.perf_counter()
    dmt("run", *run_args, "-o", out, "--force", *settings, *(["--loop"] if loop else []))
    seconds = time.perf_counter() - started
    scored = json.loads(dmt("eval", out / "animation.dmt", "--video", *eval_args, "--json"))
    record = json.loads((out / "run.json").read_text())
    row = {key: scored[key] for key in MEASURES}
    row.update(frames=scored["frames"], degree=record["degree"], run_s=round(seconds, 1))
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, default=Path("benchmarks/results/loop.json"))
    parser.add_argument("--clips", default="Fox_Walk,Fox_Run,bear")
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--size", type=int, default=224)
    parser.add_argument("--iterations", type=int, default=300)
    parser.add_argument("--strokes", type=int, default=16)
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        for clip in args.clips.split(","):
            for seed in map(int, args.seeds.split(",")):
                settings = [
                    "--size",
                    args.size,
                    "--iterations",
                    args.iterations,
                    "--strokes",
                    args.strokes,
                    "--seed",
                    seed,
                    "-q",
                ]
                row = {"clip": clip, "seed": seed}
                row.update(
                    {
                        name: sketched(clip, name == "loop", settings, Path(scratch))
                        for name in ("plain", "loop")
                    }
                )
                rows.append(row)
                print(json.dumps(row), flush=True)
    summary = {}
    for clip in args.clips.split(","):
        mine = [r for r in rows if r["clip"] == clip]
        summary[clip] = {
            f"{name}_{key}": round(float(np.mean([r[name][key] for r in mine])), 4)
            for name in ("plain", "loop")
            for key in ("seam_ratio", "edge_chamfer_video", "jitter_video")
        }
        summary[clip]["chamfer_ratio"] = round(
            summary[clip]["loop_edge_chamfer_video"] / summary[clip]["plain_edge_chamfer_video"], 4
        )
    result = {
        "benchmark": "loop",
        "settings": vars(args) | {"output": str(args.output)},
        "runs": rows,
        "summary": summary,
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(result, indent=2))
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
