"""The fixed canvas against the following one (issue 30), on the DAVIS dev clips.

For each clip, the object's size against the fixed canvas: the mean over frames of its box side
(the larger of width and height) divided by the side of the box around the union of all its
masks. The clips where that share is smallest (the object travels or changes size the most) and
the three where it is largest are sketched twice from their true masks, ``--crop object`` and
``--crop follow``, same seed and settings, and scored by ``dmt eval`` against the true masks:
edge chamfer in video pixels, encoder similarity on the object, jitter in video pixels, and the
strokes per unit of object area (strokes per 10^4 canvas pixels of object, mean over frames:
how crowded the strokes are on the figure).

    python benchmarks/canvas.py [--clips A,B] [--travelling 4] [--steady 3] [--output F]
        [--size 128] [--iterations 150] [--stride 2] [--seed 0] [--sheets DIR]

``--sheets DIR`` also writes a contact sheet per clip (``DIR/canvas_<clip>.png``): six frames
of each sketch placed in the video (ink on white, no video frame: the DAVIS frames may not be
published), the fixed canvas's row above the following one's.

Targets: chamfer <= 0.85x the fixed canvas's where the share is under 0.6, <= 1.05x on the
others; jitter not worse.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
from claims import dmt  # the benchmarks' one way to run a dmt command (benchmarks/ is on the path)

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "davis"
CLIPS = (
    tuple(sorted(p.name for p in DATA.iterdir() if (p / "frames").is_dir()))
    if DATA.is_dir()
    else ()
)
CANVASES = ("object", "follow")


def clip_share(clip: str) -> float:
    """The clip's object share (:func:`dmt_core.pipeline.canvas.follow.object_share`), true
    masks."""
    from dmt_core import Video, get_plugin
    from dmt_core.pipeline.canvas.follow import object_share

    video = Video.open(DATA / clip / "frames", fps=24)
    masks = get_plugin("masker", "files", folder=str(DATA / clip / "masks")).masks(video)
    return float(object_share(masks))


def crowding(run: Path, strokes: int) -> float:
    """Strokes per 10^4 canvas pixels of object, mean over the run's frames."""
    from dmt_core.pipeline.output.run_folder import MASKS_NAME, load_canvas_masks

    masks, _ = load_canvas_masks(run / MASKS_NAME)
    area = masks.reshape(len(masks), -1).sum(axis=1)
    return float(np.mean(strokes * 1e4 / np.maximum(area, 1)))


def sketched(clip: str, crop: str, settings: list, scratch: Path) -> dict:
    out = scratch / f"{clip}-{crop}"
    frames, truth = DATA / clip / "frames", DATA / clip / "masks"
    started = time.perf_counter()
    dmt("run", frames, "--fps", 24, "--masks", truth, "--crop", crop, "-o", out, *settings)
    seconds = time.perf_counter() - started
    scored = json.loads(
        dmt(
            "eval",
            out / "animation.dmt",
            "--video",
            frames,
            "--fps",
            24,
            "--masks",
            truth,
            "--json",
        )
    )
    strokes = int(settings[settings.index("--strokes") + 1])
    return {
        "edge_chamfer_video": scored["edge_chamfer_video"],
        "encoder_similarity": scored["encoder_similarity"],
        "jitter_video": scored["jitter_video"],
        "strokes_per_1e4_px": round(crowding(out, strokes), 3),
        "run_s": round(seconds, 1),
    }


def contact_sheet(clip: str, scratch: Path, into: Path, frames: int = 6) -> Path:
    """Six frames of both sketches of ``clip`` placed in the video, one row per canvas."""
    import cv2

    from dmt_core import SketchAnimation, get_plugin
    from dmt_core.data.placement import in_video_frame
    from dmt_core.evaluation.evaluate import render_ink

    rows = []
    for crop in CANVASES:
        placed = in_video_frame(SketchAnimation.load(scratch / f"{clip}-{crop}" / "animation.dmt"))
        times = np.linspace(0.0, 1.0, frames)
        ink = render_ink(placed, times, get_plugin("rasterizer", "soft"))
        tiles = [
            cv2.resize(
                (255 * frame).astype(np.uint8), None, fx=0.4, fy=0.4, interpolation=cv2.INTER_AREA
            )
            for frame in ink
        ]
        for tile in tiles:
            cv2.rectangle(tile, (0, 0), (tile.shape[1] - 1, tile.shape[0] - 1), 160, 1)
        rows.append(np.concatenate(tiles, axis=1))
    into.mkdir(parents=True, exist_ok=True)
    path = into / f"canvas_{clip}.png"
    cv2.imwrite(str(path), np.concatenate(rows, axis=0))
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, default=Path("benchmarks/results/canvas.json"))
    parser.add_argument("--clips", default="", help="these clips (default: chosen by share)")
    parser.add_argument("--travelling", type=int, default=4, help="clips of smallest share")
    parser.add_argument("--steady", type=int, default=3, help="clips of largest share")
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument("--iterations", type=int, default=150)
    parser.add_argument("--stride", type=int, default=2)
    parser.add_argument("--strokes", type=int, default=16)
    parser.add_argument("--seed", type=int, default=0, help="seed of both runs of a clip")
    parser.add_argument("--sheets", type=Path, help="write contact sheets of the clips here")
    args = parser.parse_args()
    shares = {clip: round(clip_share(clip), 3) for clip in CLIPS}
    ordered = sorted(shares, key=shares.get)
    chosen = (
        args.clips.split(",")
        if args.clips
        else (ordered[: args.travelling] + ordered[len(ordered) - args.steady :])
    )
    settings = [
        "--size",
        args.size,
        "--iterations",
        args.iterations,
        "--stride",
        args.stride,
        "--strokes",
        args.strokes,
        "--seed",
        args.seed,
        "-q",
    ]
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        for clip in chosen:
            row = {"clip": clip, "object_share": shares[clip]}
            row.update({crop: sketched(clip, crop, settings, Path(scratch)) for crop in CANVASES})
            row["ratio"] = {
                key: round(row["follow"][key] / row["object"][key], 4)
                for key in ("edge_chamfer_video", "encoder_similarity", "jitter_video")
            }
            rows.append(row)
            print(json.dumps(row), flush=True)
            if args.sheets:
                print(contact_sheet(clip, Path(scratch), args.sheets), flush=True)
    result = {
        "benchmark": "canvas",
        "settings": list(map(str, settings)),
        "shares": shares,
        "clips": rows,
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(result, indent=2))
    print(json.dumps({"shares": shares}))


if __name__ == "__main__":
    main()
