"""Sketches that read as the object (issue 40): shape measures and contact sheets per clip.

Each clip runs ``dmt run`` with its true masks at the run defaults (plus ``--run-args``), into
``benchmarks/results/shape/VARIANT/CLIP`` (kept, so variants can be compared and looked at
later); ``dmt eval --masks`` then scores it against the same masks, in video pixels (the shape
measures of docs/metrics.md, with jitter and track error against the run's own tracks). Clips:
the fifteen DAVIS dev clips, the Fox_Walk and Fox_Run renders and the generated demo clip.

    python benchmarks/shape.py run --variant base [--run-args "..."] [--clips bear,...] [--jobs 2]
    python benchmarks/shape.py score --variant base [--jobs 2]  # -> results/shape/base.json
    python benchmarks/shape.py score --variant base --score-tracks on  # -> base@on.json
    python benchmarks/shape.py sheet --variants base,shape  # -> results/shape/sheets/CLIP.png
    python benchmarks/shape.py table --variants base,shape  # the markdown table of docs

Later variants reuse the first variant's tracks (``--tracks-from base``), so that they differ
only in what the optimisation does. ``--jobs 2`` runs two clips at once, each on one thread.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

# The benchmarks' one way to name the data (benchmarks/ is on the path).
from claims import DATA

RESULTS = Path("benchmarks/results/shape")
DAVIS15 = tuple(sorted(p.name for p in (DATA / "davis").iterdir() if p.is_dir()))
RENDERS = ("Fox_Walk", "Fox_Run")
GENERATED = ("demo",)
CLIPS = (*DAVIS15, *RENDERS, *GENERATED)
#: Measures the table reports per clip (dmt eval's keys).
SHAPE_KEYS = ("spread", "outline_coverage", "ink_outside", "knot", "crossings", "reaching", "dots")
OTHER_KEYS = ("jitter_video", "track_error_video", "edge_chamfer_video")


def clip_source(name: str) -> tuple[Path, Path, float]:
    """(frames folder, masks folder, frame rate) of a clip; the demo clip is generated once."""
    if name in DAVIS15:
        return DATA / "davis" / name / "frames", DATA / "davis" / name / "masks", 24.0
    if name in RENDERS:
        folder = DATA / "render3d" / name
        return folder / "frames", folder / "mask", 30.0
    from dmt_core.testing.samples import write_demo_clip

    folder = RESULTS / "clips" / name
    if not (folder / "frames").is_dir():
        write_demo_clip(folder)
    return folder / "frames", folder / "masks", 12.0


def dmt(*args: object, threads: int | None = None) -> str:
    env = dict(os.environ)
    if threads:
        env.update(OMP_NUM_THREADS=str(threads), MKL_NUM_THREADS=str(threads))
    done = subprocess.run(
        [sys.executable, "-m", "dmt_cli", *map(str, args)], capture_output=True, text=True, env=env
    )
    if done.returncode:
        raise RuntimeError(f"dmt {' '.join(map(str, args))} failed: {done.stderr[-2000:]}")
    return done.stdout


def run_clip(
    name: str, variant: str, run_args: list[str], tracks_from: str | None, threads: int | None
) -> None:
    frames, masks, fps = clip_source(name)
    out = RESULTS / variant / name
    tracks = []
    if tracks_from and (RESULTS / tracks_from / name / "tracks.npz").is_file():
        tracks = ["--tracks", RESULTS / tracks_from / name / "tracks.npz"]
    dmt(
        "run",
        frames,
        "--masks",
        masks,
        "--fps",
        fps,
        *tracks,
        *run_args,
        "-o",
        out,
        "--exporter",
        "dmt",
        "-q",
        "--force",
        threads=threads,
    )
    print(f"{variant}/{name} done", flush=True)


def score_clip(name: str, variant: str, tracks_of: str | None = None) -> dict:
    """dmt eval's measures of one clip's run; track error against the run's own tracks, or
    against variant ``tracks_of``'s (so that variants of other tracks compare)."""
    frames, masks, fps = clip_source(name)
    out = RESULTS / variant / name
    tracks = RESULTS / (tracks_of or variant) / name / "tracks.npz"
    found = json.loads(
        dmt(
            "eval",
            out / "animation.dmt",
            "--video",
            frames,
            "--masks",
            masks,
            "--fps",
            fps,
            "--tracks",
            tracks,
            "--json",
            "-q",
        )
    )
    record = json.loads((out / "run.json").read_text())
    row = {"clip": name, **{k: found.get(k) for k in (*SHAPE_KEYS, *OTHER_KEYS)}}
    row["optimise_s"] = record["timings"]["optimise_s"]
    row["total_s"] = record["timings"]["total_s"]
    row["meets"] = meets(row)
    return row


def meets(row: dict) -> bool:
    """The issue's per-clip target: spread >= 0.75, outline >= 0.35, outside <= 0.15, no dots."""
    return bool(
        row["spread"] >= 0.75
        and row["outline_coverage"] >= 0.35
        and row["ink_outside"] <= 0.15
        and row["dots"] == 0
    )


def sheet(name: str, variants: list[str], columns: int = 6, root: Path = RESULTS) -> Path:
    """Sketch-only frames of one clip, a row per variant (``root/VARIANT/NAME``): white
    paper, black ink; written to ``root/sheets/NAME.png``."""
    import cv2

    from dmt_core import SketchAnimation, get_plugin
    from dmt_core.evaluation.evaluate import render_ink

    rasterizer = get_plugin("rasterizer", "soft")
    rows = []
    for variant in variants:
        animation = SketchAnimation.load(root / variant / name / "animation.dmt")
        times = animation.frame_times()
        picked = times[np.linspace(0, len(times) - 1, columns).round().astype(int)]
        ink = render_ink(animation, picked, rasterizer)
        tiles = [(np.clip(frame, 0, 1) * 255).astype(np.uint8) for frame in ink]
        row = np.concatenate([np.pad(t, 2, constant_values=160) for t in tiles], axis=1)
        label = np.full((22, row.shape[1]), 255, np.uint8)
        cv2.putText(label, f"{name}: {variant}", (4, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, 0, 1)
        rows.append(np.concatenate([label, row]))
    path = root / "sheets" / f"{name}.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), np.concatenate(rows))
    return path


def table(variants: list[str]) -> str:
    """A markdown table: per clip, each variant's spread / outline / outside / dots / track
    error (video px), and whether it meets the per-clip target."""
    found = {
        v: {r["clip"]: r for r in json.loads((RESULTS / f"{v}.json").read_text())["rows"]}
        for v in variants
    }
    head = "| clip | " + " | ".join(variants) + " |"
    lines = [head, "|---" * (len(variants) + 1) + "|"]
    for clip in CLIPS:
        cells = []
        for v in variants:
            r = found[v].get(clip)
            cells.append(
                ""
                if r is None
                else (
                    f"{r['spread']:.2f} / {r['outline_coverage']:.2f} / {r['ink_outside']:.2f} / "
                    f"{r['dots']} / {r['track_error_video']:.1f}{' **ok**' if r['meets'] else ''}"
                )
            )
        lines.append(f"| {clip} | " + " | ".join(cells) + " |")
    counts = [sum(r["meets"] for c, r in found[v].items() if c in DAVIS15) for v in variants]
    lines.append("| **DAVIS meeting** | " + " | ".join(f"**{n} / 15**" for n in counts) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("action", choices=("run", "score", "sheet", "table"))
    parser.add_argument("--variant", default="base")
    parser.add_argument("--variants", default="base")
    parser.add_argument("--run-args", default="")
    parser.add_argument("--clips", default=",".join(CLIPS))
    parser.add_argument("--tracks-from", default="base")
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument(
        "--score-tracks", default=None, help="score track error against this variant's tracks"
    )
    args = parser.parse_args()
    clips = args.clips.split(",")
    if args.action == "run":
        threads = 1 if args.jobs > 1 else None
        with ThreadPoolExecutor(args.jobs) as pool:
            done = [
                pool.submit(
                    run_clip,
                    name,
                    args.variant,
                    shlex.split(args.run_args),
                    args.tracks_from,
                    threads,
                )
                for name in clips
            ]
            for future in done:
                future.result()
    elif args.action == "score":
        with ThreadPoolExecutor(args.jobs) as pool:
            rows = list(pool.map(lambda c: score_clip(c, args.variant, args.score_tracks), clips))
        for row in rows:
            print(json.dumps(row), flush=True)
        suffix = f"@{args.score_tracks}" if args.score_tracks else ""
        saved = RESULTS / f"{args.variant}{suffix}.json"
        if saved.is_file():  # a partial score adds to the clips scored before
            scored = {row["clip"] for row in rows}
            rows += [r for r in json.loads(saved.read_text())["rows"] if r["clip"] not in scored]
        davis = [row for row in rows if row["clip"] in DAVIS15]
        summary = {
            "variant": args.variant,
            "davis_meeting_target": sum(row["meets"] for row in davis),
            "davis_clips": len(davis),
            **{
                f"median_{k}": float(np.median([row[k] for row in davis]))
                for k in (*SHAPE_KEYS, *OTHER_KEYS, "optimise_s")
                if davis
            },
        }
        print(json.dumps(summary))
        saved.write_text(json.dumps({"summary": summary, "rows": rows}, indent=1) + "\n")
    elif args.action == "table":
        print(table(args.variants.split(",")))
    else:
        for name in clips:
            print(sheet(name, args.variants.split(",")))


if __name__ == "__main__":
    main()
