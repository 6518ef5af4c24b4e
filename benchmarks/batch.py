"""Throughput of ``dmt batch`` against the same clips run one after another by ``dmt run``.

Both in one run, on the same clips (the five DAVIS dev clips and two Fox renders, first 16
frames, 96 px, 40 iterations, 8 strokes, ground-truth masks): ``dmt run`` per clip with torch's
default threads, one process after another; ``dmt batch`` (embedded Ray) with ``--cpus-per-clip``
1, i.e. as many one-thread workers as the machine has CPUs. Reports clips per hour, the ratio
(target >= 1.5 on the 2-core machine) and memory per worker: the workers' peak RSS, beside the
RSS of a process that has only imported what a worker imports, and the torch allocator's peak
for one clip run as a worker runs it (CPU RSS overstates what a clip needs).

    python benchmarks/batch.py [--output benchmarks/results/batch.json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
DAVIS = ("blackswan", "car-roundabout", "car-shadow", "dog", "horsejump-high")
RENDERS = ("Fox_Walk", "Fox_Run")
SETTINGS = [
    "--frames",
    "0:16",
    "--size",
    "96",
    "--iterations",
    "40",
    "--strokes",
    "8",
    "--exporter",
    "dmt",
]


def clips() -> list[tuple[str, Path, Path, int]]:
    rows = [(n, DATA / "davis" / n / "frames", DATA / "davis" / n / "masks", 24) for n in DAVIS]
    rows += [
        (n, DATA / "render3d" / n / "frames", DATA / "render3d" / n / "mask", 30) for n in RENDERS
    ]
    return rows


def dmt(*args: object) -> None:
    subprocess.run(
        [sys.executable, "-m", "dmt_cli", *map(str, args)], check=True, capture_output=True
    )


IMPORTS_ONLY = (
    "import cv2, kornia, torch, dmt_cli.main, dmt_plugins.commands.batch.worker; "
    "from dmt_core.pipeline.output.memory import peak_rss_mib; print(peak_rss_mib())"
)


def clip_torch_peak_mib(scratch: Path) -> float:
    """The torch allocator's peak for the first clip, run by the worker's own code here."""
    sys.path.insert(0, str(Path(__file__).parent))
    from measure import peak_allocated_bytes

    from dmt_plugins.commands.batch.manifest import read_jobs
    from dmt_plugins.commands.batch.worker import run_clip

    name, video, masks, fps = clips()[0]
    manifest = scratch / "one.toml"
    manifest.write_text(
        f'[[clip]]\nname = "{name}"\nvideo = "{video}"\nmasks = "{masks}"\nfps = {fps}\n'
    )
    (job,) = read_jobs(manifest, SETTINGS)

    peak = peak_allocated_bytes(lambda: run_clip(job, {}, threads=1, root=scratch / "one"))
    return round(peak / 2**20, 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, default=Path("benchmarks/results/batch.json"))
    args = parser.parse_args()
    # First: Linux carries a process's peak RSS over into the programs it starts, so measured
    # after the profiled clip this would report the profiler's gigabytes.
    imports_rss = float(
        subprocess.run(
            [sys.executable, "-c", IMPORTS_ONLY], check=True, capture_output=True, text=True
        ).stdout
    )
    with tempfile.TemporaryDirectory() as scratch:
        root = Path(scratch)
        manifest = root / "clips.toml"
        manifest.write_text(
            "".join(
                f'[[clip]]\nname = "{n}"\nvideo = "{v}"\nmasks = "{m}"\nfps = {fps}\n\n'
                for n, v, m, fps in clips()
            )
        )
        start = time.perf_counter()
        for name, video, masks, fps in clips():
            dmt(
                "run",
                video,
                "--masks",
                masks,
                "--fps",
                fps,
                "-o",
                root / "alone" / name,
                "-q",
                *SETTINGS,
            )
        alone = time.perf_counter() - start
        start = time.perf_counter()
        dmt(
            "batch",
            manifest,
            "-o",
            root / "batch",
            "-q",
            "--cpus-per-clip",
            1,
            "--no-report",
            "--",
            *SETTINGS,
        )
        batched = time.perf_counter() - start
        record = json.loads((root / "batch" / "batch.json").read_text())
        torch_peak = clip_torch_peak_mib(root)
    count = len(clips())
    result = {
        "benchmark": "batch",
        "clips": count,
        "cpus": os.cpu_count(),
        "settings": SETTINGS,
        "dmt_run_one_after_another_s": round(alone, 1),
        "dmt_batch_s": round(batched, 1),
        "clips_per_hour_run": round(3600 * count / alone, 1),
        "clips_per_hour_batch": round(3600 * count / batched, 1),
        "ratio": round(alone / batched, 3),
        "failed": record["failed"],
        "worker_peak_rss_mib": max(c["worker_peak_rss_mib"] or 0 for c in record["clips"]),
        "imports_only_rss_mib": imports_rss,
        "clip_torch_peak_mib": torch_peak,
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
