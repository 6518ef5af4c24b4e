"""The paper's central claims, measured with our builtins (issue 9; results in docs/claims.md).

Parts (``--parts``, default all), each written to ``benchmarks/results/claims_<part>.json`` as it
finishes, and all of them to ``claims.md``:

- ``representation``: DMT against ``--representation per-frame`` at the same budget, on the five
  DAVIS clips and two Fox renders, at 4, 8, 16 and 32 strokes: jitter, popping and edge fidelity
  (``dmt eval``). Claim: jitter and popping <= 0.25x per-frame's, edge fidelity >= 0.9x.
- ``basis``: Bernstein against power basis on the 104-frame Fox_Survey render after 50, 100 and
  500 iterations (one run resumed from its checkpoints): loss, and edge chamfer / error against
  the exact vertex tracks over the first and the last third of the frames (the paper's figure 8:
  the power basis distorts late frames).
- ``ablation``: with and without the motion heatmap and the consistency loss, on Fox_Walk and
  Fox_Run with ``lk`` tracks, scored against the exact vertex tracks (held out): track adherence
  and the share of strokes on moving parts (strokes whose nearest ground-truth points move faster
  than the median point).
- ``long``: the 309-frame render and the 289-frame real clip run to completion; torch allocator
  peak and process RSS against the first 50 frames of the same clip (bound: <= 1.15x).

Budgets are smaller than the paper's (``--size``, ``--iterations``: 2 CPU cores); they are
recorded in the JSON.

    python benchmarks/claims.py [--parts representation,basis,ablation,long] [--size 128]
        [--iterations 60] [--strokes 4,8,16,32]
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parents[2] / "shared/data"
RESULTS = Path("benchmarks/results")
DAVIS = ("blackswan", "car-roundabout", "car-shadow", "dog", "horsejump-high")
RENDERS = ("Fox_Walk", "Fox_Run")
CLIP_FRAMES = "0:24"


def dmt(*args: object, python: str = sys.executable) -> str:
    """``dmt ARGS`` run by ``python`` (this one, or an earlier build's); its stdout."""
    done = subprocess.run(
        [python, "-m", "dmt_cli", *map(str, args)], capture_output=True, text=True
    )
    if done.returncode:
        raise RuntimeError(f"dmt {' '.join(map(str, args))} failed: {done.stderr[-2000:]}")
    return done.stdout


def clip_args(name: str) -> list[str]:
    """Video, masks and frame rate of a DAVIS clip or a render (lk tracks for both)."""
    if name in DAVIS:
        folder = DATA / "davis" / name
        return [folder / "frames", "--masks", folder / "masks", "--fps", 24]
    folder = DATA / "render3d" / name
    return [folder / "frames", "--masks", folder / "mask", "--fps", 30]


def truth_tracks(name: str, into: Path) -> Path:
    """The render's exact vertex tracks as a dmt tracks file (pixel centres at integers)."""
    from dmt_core import Tracks

    with np.load(DATA / "render3d" / name / "tracks.npz", allow_pickle=False) as data:
        tracks = Tracks(
            (data["positions"] - 0.5).astype(np.float32),
            data["visible"],
            float(data["fps"]),
            tuple(int(v) for v in data["size"]),
        )
    path = into / f"{name}_truth.npz"
    tracks.save(path)
    return path


def evaluate(out: Path, name: str, tracks: Path | None = None) -> dict:
    video = clip_args(name)
    args = ["eval", out / "animation.dmt", "--video", *video, "--json", "-q"]
    return json.loads(dmt(*args, *(["--tracks", tracks] if tracks else [])))


def representation(args, scratch: Path) -> dict:
    rows = []
    for name in args.clips or (*DAVIS, *RENDERS):
        # Compensated popping needs tracks: the renders' exact ones; on DAVIS, the lk tracks of
        # the DMT run (the same for both: the tracker does not depend on the representation).
        reference = truth_tracks(name, scratch) if name in RENDERS else scratch / f"{name}.npz"
        for strokes in args.strokes:
            row = {"clip": name, "strokes": strokes}
            for kind in ("dmt", "per-frame"):
                out = scratch / f"{name}-{strokes}-{kind}"
                dmt(
                    "run",
                    *clip_args(name),
                    "--frames",
                    CLIP_FRAMES,
                    "--size",
                    args.size,
                    "--iterations",
                    args.iterations,
                    "--settle",  # the same budget for both: every step
                    0,
                    "--strokes",
                    strokes,
                    "--representation",
                    kind,
                    "-o",
                    out,
                    "-q",
                    "--force",
                )
                if not reference.exists():
                    shutil.copy(out / "tracks.npz", reference)
                scores = evaluate(out, name, reference)
                keys = (
                    "jitter",
                    "popping",
                    "popping_compensated",
                    "edge_chamfer",
                    "edge_precision",
                    "encoder_similarity",
                )
                row[kind] = {k: scores[k] for k in keys}
                shutil.rmtree(out)
            d, p = row["dmt"], row["per-frame"]
            row["jitter_ratio"] = d["jitter"] / p["jitter"]
            row["popping_ratio"] = d["popping"] / p["popping"]
            row["popping_compensated_ratio"] = d["popping_compensated"] / p["popping_compensated"]
            # Fidelity ratio >= 0.9 means "no worse than 0.9x": chamfer is a distance, so invert.
            row["chamfer_fidelity_ratio"] = p["edge_chamfer"] / d["edge_chamfer"]
            row["precision_ratio"] = d["edge_precision"] / p["edge_precision"]
            rows.append(row)
            print(json.dumps(row), flush=True)
    ratios = {
        k: float(np.median([r[k] for r in rows]))
        for k in (
            "jitter_ratio",
            "popping_ratio",
            "popping_compensated_ratio",
            "chamfer_fidelity_ratio",
            "precision_ratio",
        )
    }
    holds = {
        "jitter": all(r["jitter_ratio"] <= 0.25 for r in rows),
        "popping": all(r["popping_ratio"] <= 0.25 for r in rows),
        "popping_compensated": all(r["popping_compensated_ratio"] <= 0.25 for r in rows),
        "fidelity": all(
            r["chamfer_fidelity_ratio"] >= 0.9 and r["precision_ratio"] >= 0.9 for r in rows
        ),
    }
    return {"rows": rows, "median_ratios": ratios, "claim_holds_everywhere": holds}


def thirds(animation_path: Path, name: str, truth: Path) -> dict:
    """Edge chamfer and track error over the first and the last third of the frames."""
    from dmt_core import SketchAnimation, Tracks, Video, get_plugin
    from dmt_core.evaluation import metrics
    from dmt_core.evaluation.evaluate import (
        canvas_frames,
        canvas_tracks,
        masks_under,
        placement,
        render_ink,
    )
    from dmt_core.motion.bezier import stroke_samples

    animation = SketchAnimation.load(animation_path)
    folder = DATA / "render3d" / name
    video = Video.open(folder / "frames", fps=30)
    where = placement(animation, video)
    masks = masks_under(get_plugin("masker", "files", folder=str(folder / "mask")), video, where)
    times = animation.frame_times()
    ink = render_ink(animation, times, get_plugin("rasterizer", "soft"))
    frames, placed = canvas_frames(video, where, masks)
    positions, visible = canvas_tracks(Tracks.load(truth), video, where)
    points = stroke_samples(animation.control_points(times))
    count = len(times)
    result = {}
    for label, part in (
        ("first_third", range(count // 3)),
        ("last_third", range(count - count // 3, count)),
    ):
        chamfer = [
            metrics.edge_fidelity(ink[i] < 0.5, metrics.frame_edges(frames[i], placed[i]))[0]
            for i in part
        ]
        result[label] = {
            "edge_chamfer": float(np.nanmean(chamfer)),
            "track_error": metrics.track_error(points, positions, visible, np.array(list(part))),
        }
    return result


def basis(args, scratch: Path) -> dict:
    name = "Fox_Survey"
    folder = DATA / "render3d" / name
    truth = truth_tracks(name, scratch)
    rows = {}
    for kind in ("bernstein", "power"):
        out = scratch / f"basis-{kind}"
        stages = {}
        for iterations in (50, 100, 500):
            dmt(
                "run",
                folder / "frames",
                "--masks",
                folder / "mask",
                "--fps",
                30,
                "--tracker",
                "vertices",
                "-O",
                f"tracker.file={folder / 'tracks.npz'}",
                "--basis",
                kind,
                "--size",
                args.size,
                "--iterations",
                iterations,
                "--checkpoint-every",
                50,
                "-o",
                out,
                "-q",
                "--force",
                *(["--resume"] if iterations > 50 else []),
            )
            record = json.loads((out / "run.json").read_text())
            last = record["losses"][-10:]
            stages[iterations] = {
                "loss": float(np.mean([r["total"] for r in last])),
                **thirds(out / "animation.dmt", name, truth),
            }
            print(kind, iterations, json.dumps(stages[iterations]), flush=True)
        rows[kind] = stages
    return {"clip": name, "frames": 104, "stages": rows}


def moving_share(animation_path: Path, name: str, truth: Path) -> float:
    """Share of strokes whose nearest ground-truth points (at frame 0) move faster, over the
    clip, than the median visible point."""
    from scipy.spatial import cKDTree

    from dmt_core import SketchAnimation, Tracks, Video
    from dmt_core.evaluation.evaluate import canvas_tracks, placement
    from dmt_core.motion.bezier import stroke_samples

    animation = SketchAnimation.load(animation_path)
    video = Video.open(DATA / "render3d" / name / "frames", fps=30)
    positions, visible = canvas_tracks(Tracks.load(truth), video, placement(animation, video))
    steps = np.linalg.norm(np.diff(positions, axis=0), axis=-1)
    both = visible[1:] & visible[:-1]
    speed = np.where(both, steps, 0).sum(0) / np.maximum(both.sum(0), 1)  # (N,)
    seen = np.flatnonzero(visible[0])
    threshold = np.median(speed[seen])
    points = stroke_samples(animation.control_points(np.zeros(1)))[0]  # (S, K, 2)
    _, nearest = cKDTree(positions[0, seen]).query(points.reshape(-1, 2))
    stroke_speed = speed[seen[nearest]].reshape(points.shape[:2]).mean(1)
    return float((stroke_speed > threshold).mean())


def ablation(args, scratch: Path) -> dict:
    variants = {
        "full": [],
        "no_motion_map": ["--no-motion-map"],
        "no_consistency": ["--no-consistency"],
    }
    rows = []
    for name in RENDERS:
        truth = truth_tracks(name, scratch)
        for label, flags in variants.items():
            out = scratch / f"ablation-{name}-{label}"
            dmt(
                "run",
                *clip_args(name),
                "--size",
                args.size,
                "--iterations",
                args.iterations,
                "--strokes",
                16,
                *flags,
                "-o",
                out,
                "-q",
                "--force",
            )
            scores = evaluate(out, name, truth)
            row = {
                "clip": name,
                "variant": label,
                "track_error_vs_truth": scores["track_error"],
                "moving_stroke_share": moving_share(out / "animation.dmt", name, truth),
                "jitter": scores["jitter"],
                "edge_chamfer": scores["edge_chamfer"],
            }
            rows.append(row)
            print(json.dumps(row), flush=True)
    return {"rows": rows}


CHILD = r"""
import json, sys, resource
sys.path.insert(0, {bench!r})
from measure import peak_allocated_bytes
from dmt_cli.main import cli
peak = peak_allocated_bytes(lambda: cli.main(args={args!r}, standalone_mode=False))
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps({{"allocator_peak_mib": round(peak / 2**20, 1), "peak_rss_mib": round(rss, 1)}}))
"""


def measured_run(args: list[object]) -> dict:
    code = CHILD.format(bench=str(Path(__file__).parent), args=[str(a) for a in args])
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    if done.returncode:
        raise RuntimeError(done.stderr[-2000:])
    return json.loads(done.stdout.strip().splitlines()[-1])


def long(args, scratch: Path) -> dict:
    fox = DATA / "render3d" / "Fox_Survey_long"
    clips = {
        "Fox_Survey_long": [
            fox / "frames",
            "--masks",
            fox / "mask",
            "--fps",
            30,
            "--tracker",
            "vertices",
            "-O",
            f"tracker.file={fox / 'tracks.npz'}",
        ],
        "sam2_dog_long": [DATA / "videos" / "sam2_dog_long.mp4", "--masker", "tracks"],
    }
    rows = {}
    for name, clip in clips.items():
        row = {}
        for label, frames in (("first_50", ["--frames", "0:50"]), ("whole", [])):
            out = scratch / f"long-{name}-{label}"
            row[label] = measured_run(
                [
                    "run",
                    *clip,
                    *frames,
                    "--iterations",
                    args.long_iterations,
                    "-o",
                    out,
                    "-q",
                    "--force",
                ]
            )
            record = json.loads((out / "run.json").read_text())
            row[label]["frames"] = len(record["frames"]["video_indices"])
            row[label]["wall_s"] = record["timings"]["total_s"]
            row[label]["final_loss"] = record["losses"][-1]["total"]
            print(name, label, json.dumps(row[label]), flush=True)
        row["allocator_ratio"] = (
            row["whole"]["allocator_peak_mib"] / row["first_50"]["allocator_peak_mib"]
        )
        row["rss_ratio"] = row["whole"]["peak_rss_mib"] / row["first_50"]["peak_rss_mib"]
        rows[name] = row
    return {"iterations": args.long_iterations, "size": 224, "clips": rows}


PARTS = {"representation": representation, "basis": basis, "ablation": ablation, "long": long}


def _f(value: float | None, digits: int = 3) -> str:
    return "-" if value is None else f"{value:.{digits}g}"


def markdown() -> str:
    """Tables of every claims_<part>.json present in the results folder."""
    out = []
    part = RESULTS / "claims_representation.json"
    if part.exists():
        data = json.loads(part.read_text())
        out += [
            "## DMT vs per-frame (same budget)",
            "",
            "| clip | strokes | jitter dmt / per-frame | popping dmt / per-frame | "
            "compensated popping dmt / per-frame | chamfer dmt / per-frame | ink on edges "
            "dmt / per-frame | jitter ratio | popping ratio | compensated popping ratio |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in data["rows"]:
            d, p = r["dmt"], r["per-frame"]
            out.append(
                f"| {r['clip']} | {r['strokes']} | {_f(d['jitter'])} / {_f(p['jitter'])} | "
                f"{_f(d['popping'])} / {_f(p['popping'])} | {_f(d.get('popping_compensated'))} "
                f"/ {_f(p.get('popping_compensated'))} | {_f(d['edge_chamfer'])} / "
                f"{_f(p['edge_chamfer'])} | {_f(d['edge_precision'])} / {_f(p['edge_precision'])} "
                f"| {_f(r['jitter_ratio'], 2)} | {_f(r['popping_ratio'], 2)} | "
                f"{_f(r.get('popping_compensated_ratio'), 2)} |"
            )
        out += [
            "",
            f"Median ratios: {json.dumps(data['median_ratios'])}; claim holds on every "
            f"row: {json.dumps(data['claim_holds_everywhere'])}",
            "",
        ]
    part = RESULTS / "claims_basis.json"
    if part.exists():
        data = json.loads(part.read_text())
        out += [
            f"## Bernstein vs power basis ({data['clip']}, {data['frames']} frames)",
            "",
            "| basis | iterations | loss | chamfer first third | chamfer last third | "
            "track error first third | track error last third |",
            "|---|---|---|---|---|---|---|",
        ]
        for basis, stages in data["stages"].items():
            for iterations, row in stages.items():
                first, last = row["first_third"], row["last_third"]
                out.append(
                    f"| {basis} | {iterations} | {_f(row['loss'])} | {_f(first['edge_chamfer'])} "
                    f"| {_f(last['edge_chamfer'])} | {_f(first['track_error'])} | "
                    f"{_f(last['track_error'])} |"
                )
        out.append("")
    part = RESULTS / "claims_ablation.json"
    if part.exists():
        data = json.loads(part.read_text())
        out += [
            "## Motion heatmap and consistency ablations (lk tracks, scored against exact "
            "vertex tracks)",
            "",
            "| clip | variant | track error px | strokes on moving parts | jitter | chamfer |",
            "|---|---|---|---|---|---|",
        ]
        for r in data["rows"]:
            out.append(
                f"| {r['clip']} | {r['variant']} | {_f(r['track_error_vs_truth'])} | "
                f"{_f(r['moving_stroke_share'], 2)} | {_f(r['jitter'])} | {_f(r['edge_chamfer'])} |"
            )
        out.append("")
    part = RESULTS / "claims_long.json"
    if part.exists():
        data = json.loads(part.read_text())
        out += [
            "## Long clips",
            "",
            "| clip | frames | allocator peak MiB (first 50 / whole) | ratio | peak RSS MiB "
            "(first 50 / whole) | ratio | wall s (whole) |",
            "|---|---|---|---|---|---|---|",
        ]
        for name, r in data["clips"].items():
            a, b = r["first_50"], r["whole"]
            out.append(
                f"| {name} | {b['frames']} | {a['allocator_peak_mib']} / {b['allocator_peak_mib']} "
                f"| {r['allocator_ratio']:.3f} | {a['peak_rss_mib']} / {b['peak_rss_mib']} | "
                f"{r['rss_ratio']:.3f} | {b['wall_s']:.0f} |"
            )
        out.append("")
    return "\n".join(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--parts", default=",".join(PARTS))
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument("--iterations", type=int, default=60)
    parser.add_argument("--long-iterations", type=int, default=10)
    parser.add_argument("--strokes", default="4,8,16,32")
    parser.add_argument("--clips", default="", help="representation part: these clips only")
    parser.add_argument("--markdown-only", action="store_true", help="rewrite claims.md only")
    args = parser.parse_args()
    if args.markdown_only:
        (RESULTS / "claims.md").write_text(markdown())
        return
    args.strokes = [int(s) for s in args.strokes.split(",")]
    args.clips = [c for c in args.clips.split(",") if c]
    RESULTS.mkdir(parents=True, exist_ok=True)
    budget = {"size": args.size, "iterations": args.iterations, "frames": CLIP_FRAMES}
    with tempfile.TemporaryDirectory() as folder:
        for part in args.parts.split(","):
            result = {
                "benchmark": f"claims_{part}",
                "budget": budget,
                **PARTS[part](args, Path(folder)),
            }
            (RESULTS / f"claims_{part}.json").write_text(json.dumps(result, indent=2) + "\n")
            (RESULTS / "claims.md").write_text(markdown())


if __name__ == "__main__":
    main()
