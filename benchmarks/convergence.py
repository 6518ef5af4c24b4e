"""When is a sketch done? Fidelity and the strokes' motion along a default run (issue 44).

``run``: each clip (the fifteen DAVIS dev clips and the Fox renders, true masks, ``lk``
tracks) is optimised at the defaults for ``--iterations`` steps with the stop criterion off;
every ``TRACE_EVERY`` steps the strokes' control points at ``TRACE_TIMES`` times are kept, and
at each of ``SCORED`` steps the sketch is scored by ``dmt eval``'s measures (edge chamfer,
encoder similarity, jitter and the shape measures, against the clip's masks).

``choose``: for each window and threshold of the criterion (the strokes' mean motion over the
window, canvas px), the step it stops at on each clip and what stopping there costs against the
full run (chamfer and similarity); the threshold is chosen leave-one-out: for each clip, the
largest threshold whose stop loses at most the tolerance on every *other* clip, then scored on
the held-out clip. Writes ``results/convergence/choice.json`` and the curves' figure.

    python benchmarks/convergence.py run [--clips bear,...] [--jobs 2] [--iterations 900]
    python benchmarks/convergence.py choose [--window 100]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

# The benchmarks' one way to name the data (benchmarks/ is on the path).
from claims import DATA

RESULTS = Path("benchmarks/results/convergence")
DAVIS15 = tuple(sorted(p.name for p in (DATA / "davis").iterdir() if p.is_dir()))
CLIPS = DAVIS15
TRACE_EVERY = 10
TRACE_TIMES = 32
SCORED = (0, 50, 100, 150, 200, 250, 300, 350, 400, 450, 500, 600, 700, 800, 900)
KEYS = (
    "edge_chamfer",
    "encoder_similarity",
    "jitter",
    "spread",
    "outline_coverage",
    "ink_outside",
    "dots",
)


def clip_source(name: str) -> tuple[Path, Path, float]:
    folder = DATA / "davis" / name
    return folder / "frames", folder / "masks", 24.0


def run_one(name: str, iterations: int, extra: dict) -> None:
    """The child: one clip's run, its trace and its scores (``results/convergence/NAME``)."""
    from dmt_core import Video, get_plugin
    from dmt_core.evaluation import evaluate
    from dmt_core.pipeline import Plugins, RunConfig, run
    from dmt_core.pipeline.settling import Settling
    from dmt_core.progress import ProgressUpdate

    # Check losses computed all along (a threshold above 0) but never acted on: the curve is
    # what the threshold is chosen from.
    Settling.settled = lambda self, fell: False  # type: ignore[method-assign]

    frames, masks, fps = clip_source(name)
    out = RESULTS / name
    out.mkdir(parents=True, exist_ok=True)
    video = Video.open(frames, fps=fps)
    plugins = Plugins(
        tracker=get_plugin("tracker", "lk"),
        masker=get_plugin("masker", "files", folder=str(masks)),
        encoder=get_plugin("encoder", "kornia"),
        rasterizer=get_plugin("rasterizer", "soft"),
        exporters=(get_plugin("exporter", "dmt"),),
        losses={n: get_plugin("loss", n) for n in ("semantic", "geometric", "consistency")},
    )
    config = RunConfig(iterations=iterations, **{"settle": 0.01, **extra})
    times = np.linspace(0, 1, TRACE_TIMES)
    trace, snapshots = {}, {}

    def watch(update: ProgressUpdate) -> None:
        step = int(update.completed)
        if update.stage != "optimising" or update.snapshot is None or step in trace:
            return
        if step % TRACE_EVERY == 0 or step in SCORED:
            animation = update.snapshot()
            trace[step] = animation.control_points(times)
            if step in SCORED:
                snapshots[step] = animation

    result = run(video, out / "run", plugins, config, progress=watch, force=True)
    steps = sorted(trace)
    np.savez_compressed(
        out / "trace.npz", steps=np.array(steps), points=np.stack([trace[s] for s in steps])
    )
    record = result.record
    scores = {}
    for step, animation in sorted(snapshots.items()):
        values = evaluate(
            animation,
            video,
            plugins.rasterizer,
            plugins.encoder,
            plugins.masker,
            None,
            record,
        ).as_dict()
        scores[step] = {key: values[key] for key in KEYS}
    (out / "scores.json").write_text(
        json.dumps(
            {
                "clip": name,
                "config": record["config"],
                "frames": len(record["frames"]["video_indices"]),
                "timings": record["timings"],
                "events": record["events"],
                "losses": [row["total"] for row in record["losses"]],
                "checks": record["checks"],
                "scores": scores,
            },
            indent=1,
        )
    )


def run_all(clips: list[str], jobs: int, iterations: int, extra: dict) -> None:
    def child(name: str) -> None:
        command = [sys.executable, __file__, "one", name, "--iterations", str(iterations)]
        command += ["--extra", json.dumps(extra)]
        done = subprocess.run(command, capture_output=True, text=True)
        print(name, "ok" if done.returncode == 0 else done.stderr[-1500:], flush=True)

    with ThreadPoolExecutor(jobs) as pool:
        list(pool.map(child, clips))


def motion(points: np.ndarray, lag: int) -> np.ndarray:
    """(K, T, S, P, 2) traced control points -> (K,) their mean displacement against the trace
    ``lag`` entries earlier (NaN for the first ``lag``), canvas px."""
    moved = np.full(len(points), np.nan)
    moved[lag:] = np.linalg.norm(points[lag:] - points[:-lag], axis=-1).mean(axis=(1, 2, 3))
    return moved


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("action", choices=("run", "one", "choose"))
    parser.add_argument("name", nargs="?")
    parser.add_argument("--clips", default=",".join(CLIPS))
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--iterations", type=int, default=900)
    parser.add_argument("--extra", default="{}", help="RunConfig fields as JSON")
    args = parser.parse_args()
    if args.action == "one":
        run_one(args.name, args.iterations, json.loads(args.extra))
    elif args.action == "run":
        run_all(args.clips.split(","), args.jobs, args.iterations, json.loads(args.extra))


if __name__ == "__main__":
    main()
