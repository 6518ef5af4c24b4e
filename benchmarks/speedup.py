"""The default run against an earlier build's default, side by side (issue 44).

For each clip (DAVIS dev clips with their true masks): the earlier build's ``dmt run`` at its
defaults, this build's at its defaults and at ``--quality draft``, one after the other on the
same machine, each a whole process timed from start to exit (start-up, tracking, exports
included) and its stages from run.json; every result scored by *this* build's ``dmt eval
--masks`` (edge chamfer, encoder similarity, jitter, the shape measures), so both builds are
measured by the same code. Each build runs from its own source tree (``--before-src``,
``--after-src``: a git worktree each, put first on PYTHONPATH), so an editable checkout that
changes under the benchmark changes neither.

    python benchmarks/speedup.py --before-src /tmp/old/src --after-src /tmp/new/src
        [--clips bear,car-roundabout,dog,horsejump-high,lucia] [--variants before,after,draft]
        [--output benchmarks/results/speedup.json]
    python benchmarks/speedup.py ... --sheets  # contact sheets of the runs: results/speedup/sheets
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

# The benchmarks' one way to name the data, and the measures (benchmarks/ is on the path).
from claims import DATA
from convergence import KEYS as SCORE_KEYS

CLIPS = ("bear", "car-roundabout", "dog", "horsejump-high", "lucia")
VARIANTS = {"before": [], "after": [], "draft": ["--quality", "draft"]}
#: The measures kept of each run: the convergence study's and the knot.
KEYS = (*SCORE_KEYS, "knot")


def dmt(source: Path, *args: object) -> float:
    """``dmt ARGS`` with ``source`` first on the path; its wall time, seconds."""
    env = {**os.environ, "PYTHONPATH": str(source)}
    began = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "dmt_cli", *map(str, args)], capture_output=True, text=True, env=env
    )
    if done.returncode:
        raise RuntimeError(f"dmt {' '.join(map(str, args))} failed: {done.stderr[-2000:]}")
    return time.perf_counter() - began


def measure(clip: str, variant: str, source: Path, scorer: Path, into: Path) -> dict:
    folder = DATA / "davis" / clip
    out = into / variant / clip
    inputs = [folder / "frames", "--masks", folder / "masks", "--fps", 24]
    wall = dmt(source, "run", *inputs, "-o", out, "-q", "--force", *VARIANTS[variant])
    record = json.loads((out / "run.json").read_text())
    scores_file = out / "eval.json"
    env = {**os.environ, "PYTHONPATH": str(scorer)}
    evaluation = ["eval", out / "animation.dmt", "--video", folder / "frames", *inputs[1:]]
    done = subprocess.run(
        [sys.executable, "-m", "dmt_cli", *map(str, evaluation), "--json", "-q"],
        capture_output=True,
        text=True,
        env=env,
    )
    if done.returncode:
        raise RuntimeError(done.stderr[-2000:])
    scores_file.write_text(done.stdout)
    scores = json.loads(done.stdout)
    return {
        "wall_s": round(wall, 2),
        "timings": record["timings"],
        "steps": len(record["losses"]),
        "settled": record.get("settled"),
        **{key: scores[key] for key in KEYS},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before-src", type=Path)
    parser.add_argument("--after-src", type=Path)
    parser.add_argument("--clips", default=",".join(CLIPS))
    parser.add_argument("--variants", default=",".join(VARIANTS))
    parser.add_argument("--output", type=Path, default=Path("benchmarks/results/speedup.json"))
    parser.add_argument("--sheets", action="store_true", help="only draw the contact sheets")
    args = parser.parse_args()
    into = args.output.parent / "speedup"
    if args.sheets:  # one row per variant, as benchmarks/shape.py draws them
        from shape import sheet

        for clip in args.clips.split(","):
            print(sheet(clip, args.variants.split(","), root=into))
        return
    if args.before_src is None or args.after_src is None:
        parser.error("--before-src and --after-src are needed to run the clips")
    results: dict[str, dict] = {}
    for clip in args.clips.split(","):
        for variant in args.variants.split(","):
            source = args.before_src if variant == "before" else args.after_src
            results.setdefault(clip, {})[variant] = measure(
                clip, variant, source, args.after_src, into
            )
            print(clip, variant, results[clip][variant], flush=True)
            args.output.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
