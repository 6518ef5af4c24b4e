"""Fidelity at DMT smoothness: DMT against the per-frame ablation at the same budget (issue 19).

Both representations at the run defaults (16 strokes, 224 px, 900 iterations of one frame;
per-frame gets the same number of frame renders, ``--representation per-frame``), scored by
``dmt eval``: edge chamfer, encoder similarity and jitter. Clips: the claims table's dev clips
(the five DAVIS sequences and two Fox renders, frames 0:24, as ``benchmarks/claims.py``) and
long ones: the 104- and 309-frame Fox_Survey renders with their masks, and the 289-frame
``sam2_dog_long`` video, whose object masks come from the ``tracks`` masker, the same for both
representations and for scoring. Targets: chamfer DMT / per-frame <= 1.05, similarity DMT /
per-frame >= 0.99, jitter DMT / per-frame <= 0.25.

Extra ``dmt run`` arguments (``--run-args "--lr 2"``) go to both representations' runs, to
measure a change of the defaults against the same ablation.

    python benchmarks/fidelity.py [--clips blackswan,...,sam2_dog_long] [--run-args "..."]
        [--output benchmarks/results/fidelity.json]
"""

from __future__ import annotations

import argparse
import json
import shlex
import tempfile
from pathlib import Path

# The benchmarks' one way to run dmt and to name a clip's inputs (benchmarks/ is on the path).
from claims import CLIP_FRAMES, DATA, DAVIS, RENDERS, clip_args, dmt

DEV_CLIPS = (*DAVIS, *RENDERS)
LONG_CLIPS = ("Fox_Survey", "Fox_Survey_long", "sam2_dog_long")
SCORES = ("edge_chamfer", "encoder_similarity", "jitter")


def clip_inputs(name: str) -> tuple[list[object], list[object]]:
    """(``dmt run`` inputs, ``dmt eval`` inputs) of a clip: video, masks, frame rate, frames."""
    if name == "sam2_dog_long":
        video = DATA / "videos/sam2_dog_long.mp4"
        return [video, "--masker", "tracks"], ["--video", video, "--masker", "tracks"]
    source = clip_args(name)
    frames = [] if name in LONG_CLIPS else ["--frames", CLIP_FRAMES]
    return [*source, *frames], ["--video", *source]


def measure(name: str, run_args: list[str], scratch: Path) -> dict:
    run_inputs, eval_inputs = clip_inputs(name)
    row: dict = {"clip": name}
    for kind in ("dmt", "per-frame"):
        out = scratch / f"{name}-{kind}"
        dmt(
            "run",
            *run_inputs,
            "--representation",
            kind,
            "--settle",  # the same budget for both: every step
            0,
            *run_args,
            "-o",
            out,
            "-q",
            "--exporter",
            "dmt",
        )
        found = json.loads(dmt("eval", out / "animation.dmt", *eval_inputs, "--json", "-q"))
        timings = json.loads((out / "run.json").read_text())["timings"]
        row[kind] = {key: round(float(found[key]), 4) for key in SCORES}
        row[kind]["optimise_s"] = timings["optimise_s"]
    dmt_scores, per_frame = row["dmt"], row["per-frame"]
    row["chamfer_ratio"] = round(dmt_scores["edge_chamfer"] / per_frame["edge_chamfer"], 4)
    row["similarity_ratio"] = round(
        dmt_scores["encoder_similarity"] / per_frame["encoder_similarity"], 4
    )
    row["jitter_ratio"] = round(dmt_scores["jitter"] / per_frame["jitter"], 4)
    row["holds"] = (
        row["chamfer_ratio"] <= 1.05
        and row["similarity_ratio"] >= 0.99
        and row["jitter_ratio"] <= 0.25
    )
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", default=",".join((*DEV_CLIPS, *LONG_CLIPS)))
    parser.add_argument("--run-args", default="", help="extra dmt run arguments, for both")
    parser.add_argument("--output", type=Path, default=Path("benchmarks/results/fidelity.json"))
    args = parser.parse_args()
    run_args = shlex.split(args.run_args)
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        for name in args.clips.split(","):
            rows.append(measure(name, run_args, Path(scratch)))
            print(json.dumps(rows[-1]), flush=True)
    record = {
        "benchmark": "fidelity",
        "run_args": run_args,
        "rows": rows,
        "holds_everywhere": all(row["holds"] for row in rows),
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(record, indent=2) + "\n")


if __name__ == "__main__":
    main()
