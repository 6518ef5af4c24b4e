"""The sticker preset on three dev runs (issue 31, part 5): looped runs exported as Telegram
stickers, their size against the 64 KB budget, the keyframe tolerance and precision the
budget search chose, the rules check, and rlottie (Telegram's player) drawing them.

    python benchmarks/stickers.py [--clips Fox_Walk,Fox_Run,blackswan] [--strokes 16,32,64]
        [--size 224] [--iterations 300] [--output F]

Each clip is run once per stroke count with ``--loop``; the sticker is exported from the run's
animation with the default options (64 KB budget, tolerance 0.25 px, precision 2 to start).
"""

from __future__ import annotations

import argparse
import gzip
import json
import tempfile
from pathlib import Path

import numpy as np
from claims import dmt  # the benchmarks' one way to run a dmt command
from loop import clip_inputs


def sticker_row(run: Path) -> dict:
    import rlottie_python

    from dmt_core import SketchAnimation
    from dmt_plugins.exporters.budget import within_budget
    from dmt_plugins.exporters.sticker import (
        STICKER_SIZE,
        StickerOptions,
        scaled,
        sticker_document,
        sticker_problems,
        tgs_bytes,
    )

    animation = SketchAnimation.load(run / "animation.dmt")
    sized = scaled(animation, STICKER_SIZE)
    options = StickerOptions()

    def write(tolerance: float, precision: int) -> bytes:
        from dataclasses import replace

        chosen = replace(options, tolerance=tolerance, precision=precision)
        return tgs_bytes(sticker_document(sized, chosen))

    unbudgeted = len(write(options.tolerance, options.precision))
    fitted = within_budget(write, options.max_bytes, options.tolerance, options.precision, "s")
    data = (run / "sketch.tgs").read_bytes()
    lottie = run / "sticker.json"
    lottie.write_bytes(gzip.decompress(data))
    with rlottie_python.LottieAnimation.from_file(str(lottie)) as player:
        first = np.asarray(player.render_pillow_frame(frame_num=0).convert("RGBA"))
    drawn = int((first[..., 3] > 127).sum())
    return {
        "strokes": animation.num_strokes,
        "seconds": round(animation.duration, 3),
        "bytes_at_defaults": unbudgeted,
        "bytes": len(data),
        "same_as_search": data == fitted.data,
        "tolerance": fitted.tolerance,
        "precision": fitted.precision,
        "problems": sticker_problems(data),
        "rlottie_ink_px_frame_0": drawn,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, default=Path("benchmarks/results/stickers.json"))
    parser.add_argument("--clips", default="Fox_Walk,Fox_Run,blackswan")
    parser.add_argument("--strokes", default="16,32,64")
    parser.add_argument("--size", type=int, default=224)
    parser.add_argument("--iterations", type=int, default=300)
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        for clip in args.clips.split(","):
            run_args, _ = clip_inputs(clip)
            for strokes in map(int, args.strokes.split(",")):
                out = Path(scratch) / f"{clip}-{strokes}"
                settings = [
                    "--size",
                    args.size,
                    "--iterations",
                    args.iterations,
                    "--strokes",
                    strokes,
                ]
                dmt("run", *run_args, "-o", out, "--loop", *settings, "--exporter", "sticker", "-q")
                row = {"clip": clip, **sticker_row(out)}
                rows.append(row)
                print(json.dumps(row), flush=True)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps({"benchmark": "stickers", "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
