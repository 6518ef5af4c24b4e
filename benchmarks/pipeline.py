"""Pipeline memory against clip length, and where an iteration's time goes.

Memory: the same optimisation (16 strokes, 224 px, kornia encoder, soft rasterizer, exact vertex
tracks) on the first 50 and on 400 frames of the Fox_Survey_long render (looped forwards and
backwards to 400), each in a fresh process: torch allocator peak (from the profiler's allocation
events) and process peak RSS. The claim: memory is O(1) in the number of frames (paper 4.5.2:
2.47 -> 3.37 GB, 1.36x, from 50 to 400 frames on a GPU).

Cost split: per iteration, rendering, encoding, losses and backward, from run.json; the rest is
the pipeline's own bookkeeping (target: under 20%).

    python benchmarks/pipeline.py [--iterations 10] [--output benchmarks/results/pipeline.json]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

RENDER = Path(__file__).resolve().parents[2] / "shared/data/render3d/Fox_Survey_long"

CHILD = r"""
import json, sys
from pathlib import Path
sys.path.insert(0, {bench!r})
from measure import peak_allocated_bytes
from dmt_core import Video, get_plugin
from dmt_core.pipeline.output.memory import peak_rss_mib
from dmt_core.pipeline import OutputSettings, Plugins, RunConfig, run
folder, out, iterations = Path({folder!r}), Path({out!r}), {iterations}
plugins = Plugins(
    tracker=get_plugin("tracker", "vertices", file=str(folder / "tracks.npz")),
    masker=get_plugin("masker", "files", folder=str(folder / "mask")),
    encoder=get_plugin("encoder", "kornia"),
    rasterizer=get_plugin("rasterizer", "soft"),
    exporters=(get_plugin("exporter", "dmt"),),
    losses={{n: get_plugin("loss", n) for n in ("semantic", "geometric", "consistency")}},
)
config = RunConfig(iterations=iterations, strokes=16)
video = Video.open(folder / "frames", fps=30)
result = {{}}
def job():
    result["run"] = run(video, out, plugins, config, OutputSettings(force=True))
peak = peak_allocated_bytes(job)
record = result["run"].record
rss = peak_rss_mib()
print(json.dumps({{"allocator_peak_mib": round(peak / 2**20, 1), "peak_rss_mib": round(rss, 1),
                  "losses": record["losses"], "frames": len(record["frames"]["video_indices"])}}))
"""


def looped_render(frames: int, into: Path) -> Path:
    """A folder with the render's frames, masks and vertex tracks played back and forth."""
    count = len(list((RENDER / "frames").glob("*.png")))
    cycle = list(range(count)) + list(range(count - 2, 0, -1))
    order = [cycle[i % len(cycle)] for i in range(frames)]
    for name in ("frames", "mask"):
        (into / name).mkdir(parents=True)
        for k, source in enumerate(order):
            (into / name / f"{k:05d}.png").symlink_to(RENDER / name / f"{source:05d}.png")
    with np.load(RENDER / "tracks.npz", allow_pickle=False) as data:
        np.savez(
            into / "tracks.npz",
            positions=data["positions"][order],
            visible=data["visible"][order],
            pixel_origin="corner",
            size=data["size"],
        )
    return into


def measure(frames: int, iterations: int) -> dict:
    with tempfile.TemporaryDirectory() as scratch:
        folder = looped_render(frames, Path(scratch) / "clip")
        code = CHILD.format(
            bench=str(Path(__file__).parent),
            folder=str(folder),
            out=str(Path(scratch) / "out"),
            iterations=iterations,
        )
        done = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=True
        )
    data = json.loads(done.stdout.strip().splitlines()[-1])
    steps = data.pop("losses")[1:]  # the first iteration warms caches up
    parts = ("render_s", "encode_s", "loss_s", "backward_s")
    mean = {p: float(np.mean([s[p] for s in steps])) for p in (*parts, "seconds")}
    mean["bookkeeping_s"] = mean["seconds"] - sum(mean[p] for p in parts)
    data["iteration_split_s"] = {k: round(v, 4) for k, v in mean.items()}
    data["bookkeeping_share"] = round(mean["bookkeeping_s"] / mean["seconds"], 3)
    return data


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=10)
    parser.add_argument("--output", type=Path, default=Path("benchmarks/results/pipeline.json"))
    args = parser.parse_args()
    runs = {n: measure(n, args.iterations) for n in (50, 400)}
    result = {
        "benchmark": "pipeline",
        "iterations": args.iterations,
        "runs": runs,
        "allocator_ratio_400_to_50": round(
            runs[400]["allocator_peak_mib"] / runs[50]["allocator_peak_mib"], 3
        ),
        "rss_ratio_400_to_50": round(runs[400]["peak_rss_mib"] / runs[50]["peak_rss_mib"], 3),
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
