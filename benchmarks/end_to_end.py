"""A user's run from a selection to a sketch, scored against the true masks (issue 52).

Per DAVIS dev clip, as a new user works: frame 0's box around the object and three clicks,
each where the mask is most wrong (``masks.click_protocol``), then ``dmt run FRAMES --box ...
--point ... --point ... --point ...`` with every other setting at its default. A run either
stops with its one-line error (the masks look wrong) or writes a sketch, which ``dmt eval``
scores against the clip's true masks in video pixels (the shape measures of docs/metrics.md).

    python benchmarks/end_to_end.py run --variant now [--clips bear,...] [--jobs 2]
    python benchmarks/end_to_end.py score --variant now  # -> results/end_to_end/now.json
    python benchmarks/end_to_end.py truth  # the checks on the true masks -> results/.../truth.json
    python benchmarks/end_to_end.py mask_time --clips elephant --before-src ../before/src

Per clip: ``meets`` (spread >= 0.75, outline >= 0.35, outside <= 0.15, crossings per stroke
<= 1.0), ``stopped`` (the run refused, with its line), ``other_object`` (over half the ink off
the object: the run drew something else). Targets: meets or stopped on 12 of 15, meets on 10,
other_object on none.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
from claims import DATA
from masks import CLIPS, click_protocol

RESULTS = Path("benchmarks/results/end_to_end")
#: Over this share of the ink off the object, the sketch is of something else.
OTHER_OBJECT = 0.5


def dmt(*args: object) -> subprocess.CompletedProcess:
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    return subprocess.run(
        [sys.executable, "-m", "dmt_cli", *map(str, args)], capture_output=True, text=True, env=env
    )


def run_clip(clip: str, variant: str, extra: list[str]) -> dict:
    """``dmt run`` from the clip's box and three clicks; its exit and last line kept."""
    protocol = click_protocol(clip, counts=(3,))
    points = [arg for click in protocol["clicks"][:3] for arg in ("--point", click)]
    out = RESULTS / variant / clip
    done = dmt(
        "run", DATA / "davis" / clip / "frames", "--fps", 24, "--box", protocol["box"], *points,
        *extra, "--exporter", "dmt", "-o", out, "--force", "-q",
    )  # fmt: skip
    lines = done.stderr.strip().splitlines()
    record = {"clip": clip, "returncode": done.returncode, "said": lines[-1] if lines else ""}
    out.mkdir(parents=True, exist_ok=True)
    (out / "outcome.json").write_text(json.dumps(record, indent=2) + "\n")
    print(json.dumps(record), flush=True)
    return record


def score_clip(clip: str, variant: str) -> dict:
    out = RESULTS / variant / clip
    outcome = json.loads((out / "outcome.json").read_text())
    row = {"clip": clip, "stopped": bool(outcome["returncode"]), "said": outcome["said"]}
    if row["stopped"]:
        return {**row, "meets": False, "other_object": False}
    folder = DATA / "davis" / clip
    done = dmt(
        "eval", out / "animation.dmt", "--video", folder / "frames", "--masks", folder / "masks",
        "--fps", 24, "--json", "-q",
    )  # fmt: skip
    if done.returncode:
        raise RuntimeError(f"dmt eval of {clip} failed: {done.stderr[-2000:]}")
    found = json.loads(done.stdout)
    keys = ("spread", "outline_coverage", "ink_outside", "crossings", "dots")
    row.update({k: found.get(k) for k in keys})
    row["meets"] = bool(
        row["spread"] >= 0.75
        and row["outline_coverage"] >= 0.35
        and row["ink_outside"] <= 0.15
        and row["crossings"] <= 1.0
    )
    row["other_object"] = bool(row["ink_outside"] > OTHER_OBJECT)
    return row


def truth_warnings(clip: str) -> dict:
    """What ``dmt mask`` says of the clip's true masks (``--masks``, every frame): any warning
    there is a false alarm."""
    folder = DATA / "davis" / clip
    out = RESULTS / "truth" / clip
    out.parent.mkdir(parents=True, exist_ok=True)
    done = dmt("mask", folder / "frames", "--masks", folder / "masks", "-o", out, "--force")
    warnings = [line for line in done.stderr.splitlines() if line.startswith("warning")]
    row = {"clip": clip, "returncode": done.returncode, "warnings": warnings}
    print(json.dumps(row), flush=True)
    return row


def mask_time(clip: str, before_src: str, repeats: int = 2) -> dict:
    """Wall time of ``dmt mask`` from the clip's box and three clicks, this build against the
    build whose ``src`` folder is ``before_src`` (a worktree of an earlier commit), run in
    turn ``repeats`` times each; the ratio of the medians."""
    import time

    protocol = click_protocol(clip, counts=(3,))
    points = [arg for click in protocol["clicks"][:3] for arg in ("--point", click)]
    out = RESULTS / "mask_time"
    out.mkdir(parents=True, exist_ok=True)
    frames = DATA / "davis" / clip / "frames"
    seconds: dict[str, list[float]] = {"before": [], "now": []}
    for _ in range(repeats):
        for build, path in (("before", before_src), ("now", "")):
            env = dict(os.environ, OMP_NUM_THREADS="1")
            if path:
                env["PYTHONPATH"] = path
            start = time.perf_counter()
            done = subprocess.run(
                [sys.executable, "-m", "dmt_cli", "mask", frames, "--box", protocol["box"],
                 *points, "-o", out / build, "--force", "-q"],
                capture_output=True, text=True, env=env,
            )  # fmt: skip
            if done.returncode:
                raise RuntimeError(f"dmt mask ({build}) failed: {done.stderr[-2000:]}")
            seconds[build].append(round(time.perf_counter() - start, 2))
    medians = {k: float(np.median(v)) for k, v in seconds.items()}
    return {"clip": clip, "seconds": seconds, "ratio": round(medians["now"] / medians["before"], 3)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("action", choices=("run", "score", "truth", "mask_time"))
    parser.add_argument("--before-src", default="", help="mask_time: an earlier build's src")
    parser.add_argument("--variant", default="now")
    parser.add_argument("--clips", default="")
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--run-args", default="", help="more dmt run arguments")
    args = parser.parse_args()
    clips = tuple(args.clips.split(",")) if args.clips else CLIPS
    with ThreadPoolExecutor(args.jobs) as pool:
        if args.action == "mask_time":
            row = mask_time(clips[0], args.before_src)
            (RESULTS / "mask_time.json").write_text(json.dumps(row, indent=2) + "\n")
            print(json.dumps(row))
            return
        if args.action == "truth":
            rows = list(pool.map(truth_warnings, clips))
            warned = [r["clip"] for r in rows if r["warnings"] or r["returncode"]]
            summary = {"clips": rows, "warned_or_failed": warned}
            (RESULTS / "truth.json").write_text(json.dumps(summary, indent=2) + "\n")
            print(json.dumps({"warned_or_failed": warned}))
            return
        if args.action == "run":
            list(pool.map(lambda c: run_clip(c, args.variant, args.run_args.split()), clips))
            return
        rows = list(pool.map(lambda c: score_clip(c, args.variant), clips))
    for row in rows:
        print(json.dumps(row))
    summary = {
        "variant": args.variant,
        "clips": rows,
        "meets": sum(r["meets"] for r in rows),
        "meets_or_stopped": sum(r["meets"] or r["stopped"] for r in rows),
        "other_object": [r["clip"] for r in rows if r["other_object"]],
    }
    (RESULTS / f"{args.variant}.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps({k: v for k, v in summary.items() if k != "clips"}))


if __name__ == "__main__":
    main()
