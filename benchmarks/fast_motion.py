"""Where the ink off a fast object comes from (issue 53): per clip, from runs of
``benchmarks/shape.py`` (true masks), what the ink outside the mask is made of.

    python benchmarks/fast_motion.py causes --variant base53 --init init53 [--clips a,b]
        # -> benchmarks/results/fast_motion/causes-VARIANT.json and the markdown table
    python benchmarks/fast_motion.py choose --variants base53,box,boxout
        # leave-one-out: each clip scored under the variant best on the other fourteen

``choose`` reads ``shape.py score``'s results; a clip meets the issue's target where it meets
``shape.meets`` and draws at most ``MAX_CROSSINGS`` crossings per stroke; the best variant
on the other clips meets it on the most of them, ties going to the lower mean crossings.

Everything is measured on the optimisation canvas against the run's own canvas masks
(``masks.npz``), over every frame; "outside" is ink more than ``NEAR`` of the object's size
outside its frame's mask, as ``dmt eval``'s ``ink_outside`` (which scores 16 frames in video
pixels, so the two differ a little). Columns:

- ``outside``: share of the ink outside, median over frames; ``init``: the same for the
  run's starting strokes (the same run at ``--iterations 0``).
- ``left``: share of the outside ink on strokes with over half their length outside (strokes
  that left the object); the rest is ends of strokes reaching past the outline.
- ``long``: share of the outside ink on strokes longer than half the object's size.
- ``far``: share of the outside ink whose nearest track the consistency loss can use (visible,
  on the object) is farther than ``FAR`` of the object's size: ink with no track to follow.
- ``covered``: share of the mask within ``FAR`` of such a track, median over frames.
- ``stiff``: share of the on-object track positions whose fit in the run's basis and degree
  (the initialisation's fit) lies outside the mask; ``stiff_bspline``: the cubic B-spline's
  fit with as many coefficients.
- ``fast``: outside in the fastest third of frames (mask centre speed over object size)
  over outside in the slowest third.
- ``side``: the object's side over the canvas's, median over frames.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from shape import RESULTS as SHAPE_RESULTS
from shape import clip_source

RESULTS = Path("benchmarks/results/fast_motion")
FAILING = ("dog-agility", "mallard-fly", "parkour", "rollerblade", "swing")
#: The issue's crossings per stroke at most (dmt eval's ``crossings``).
MAX_CROSSINGS = 1.0
#: A track farther than this share of the object's size gives a stroke point nothing to follow.
FAR = 0.1


def outside_maps(masks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(F, C, C) distance outside each mask, px, and (F,) object sizes, px."""
    from dmt_core.pipeline.initialisation.drawing import distance_outside, object_size

    distance = np.stack([distance_outside(m) for m in masks])
    sizes = np.array([object_size(m) if m.any() else 0.0 for m in masks])
    return distance, sizes


def lookup(image: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Nearest-pixel values of an (H, W) image at (..., 2) x, y points (clipped to it)."""
    height, width = image.shape
    x = np.clip(np.round(points[..., 0]).astype(int), 0, width - 1)
    y = np.clip(np.round(points[..., 1]).astype(int), 0, height - 1)
    return image[y, x]


def ink_parts(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(S, K, 2) samples -> (S, K - 1, 2) segment middles and (S, K - 1) lengths."""
    return 0.5 * (points[:, 1:] + points[:, :-1]), np.linalg.norm(np.diff(points, axis=1), axis=-1)


def outside_share(samples: np.ndarray, distance: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """(F,) share of the ink outside per frame of (F, S, K, 2) samples (NaN: empty mask)."""
    from dmt_core.evaluation.shape import NEAR

    shares = np.full(len(samples), np.nan)
    for frame, points in enumerate(samples):
        if sizes[frame] == 0:
            continue
        middles, lengths = ink_parts(points)
        outside = lookup(distance[frame], middles) > NEAR * sizes[frame]
        shares[frame] = (lengths * outside).sum() / max(lengths.sum(), 1e-9)
    return shares


def fitted_outside(
    positions: np.ndarray, visible: np.ndarray, distance, sizes, basis: str, degree: int
) -> float:
    """Share of the visible track positions whose fit in ``basis`` lies outside the mask."""
    import torch

    from dmt_core.evaluation.shape import NEAR
    from dmt_core.motion.fitting import fit
    from dmt_core.motion.trajectory import evaluate

    frames = len(positions)
    used = visible.sum(0) >= min(frames, degree + 2)
    if not used.any():
        return float("nan")
    t = torch.linspace(0, 1, frames, dtype=torch.float64)
    samples = torch.from_numpy(np.nan_to_num(positions[:, used]).transpose(1, 0, 2).copy())
    weights = torch.from_numpy(visible[:, used].T.astype(np.float64))
    coefficients = fit(t, samples, degree, weights, basis=basis)
    fitted = evaluate(coefficients, t, basis).numpy().transpose(1, 0, 2)  # (F, N, 2)
    seen = visible[:, used]
    off = np.stack([lookup(distance[f], fitted[f]) > NEAR * sizes[f] for f in range(frames)])
    return float((off & seen).sum() / seen.sum())


def centre_speeds(masks: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """(F,) mask centre's speed per frame over the object's size (the first frame's: the
    second's)."""
    centres = np.array(
        [np.argwhere(m).mean(0) if m.any() else (np.nan, np.nan) for m in masks], float
    )
    step = np.linalg.norm(np.diff(centres, axis=0), axis=-1) / np.maximum(sizes[1:], 1)
    return np.concatenate([step[:1], step])


def causes(name: str, variant: str, init_variant: str | None) -> dict:
    from dmt_core import SketchAnimation, Tracks
    from dmt_core.data.video import ImageFolder
    from dmt_core.evaluation.evaluate import SHAPE_SAMPLES, canvas_tracks, placement
    from dmt_core.motion.bezier import stroke_samples
    from dmt_core.pipeline.canvas.prepare import on_object
    from dmt_core.pipeline.output.run_folder import load_canvas_masks

    frames_folder, _, _ = clip_source(name)
    folder = SHAPE_RESULTS / variant / name
    record = json.loads((folder / "run.json").read_text())
    animation = SketchAnimation.load(folder / "animation.dmt")
    masks, _ = load_canvas_masks(folder / "masks.npz")
    video = ImageFolder(frames_folder)
    where = placement(animation, video, record)
    times = animation.frame_times()
    samples = stroke_samples(animation.control_points(times), per_segment=SHAPE_SAMPLES)
    distance, sizes = outside_maps(masks)
    positions, visible = canvas_tracks(Tracks.load(folder / "tracks.npz"), video, where)
    visible = visible & on_object(np.where(visible[..., None], positions, np.nan), masks)

    from dmt_core.evaluation.shape import NEAR

    left = long = far = total = 0.0
    covered = []
    for frame, points in enumerate(samples):
        if sizes[frame] == 0:
            continue
        size = sizes[frame]
        middles, lengths = ink_parts(points)
        outside = lookup(distance[frame], middles) > NEAR * size
        ink_off = lengths * outside
        total += ink_off.sum()
        stroke_off = ink_off.sum(1) / np.maximum(lengths.sum(1), 1e-9)
        left += ink_off[stroke_off > 0.5].sum()
        long += ink_off[lengths.sum(1) > 0.5 * size].sum()
        anchors = positions[frame][visible[frame]]
        if len(anchors):
            gaps = np.linalg.norm(middles[..., None, :] - anchors, axis=-1).min(-1)
            far += ink_off[gaps > FAR * size].sum()
            pixels = np.argwhere(masks[frame])[:, ::-1][::7]  # every 7th pixel, x, y
            near = np.linalg.norm(pixels[:, None] - anchors[None], axis=-1).min(1)
            covered.append(float((near <= FAR * size).mean()))
        else:
            far += ink_off.sum()
            covered.append(0.0)
    shares = outside_share(samples, distance, sizes)
    speeds = centre_speeds(masks, sizes)
    order = np.argsort(speeds)
    third = max(1, len(order) // 3)
    slow, fast = np.nanmean(shares[order[:third]]), np.nanmean(shares[order[-third:]])
    basis, degree = record["config"]["basis"], int(record["degree"])
    row = {
        "clip": name,
        "outside": float(np.nanmedian(shares)),
        "left": left / total if total else 0.0,
        "long": long / total if total else 0.0,
        "far": far / total if total else 0.0,
        "covered": float(np.median(covered)),
        "basis": basis,
        "degree": degree,
        "stiff": fitted_outside(positions, visible, distance, sizes, basis, degree),
        "stiff_bspline": fitted_outside(positions, visible, distance, sizes, "bspline", degree),
        "fast": float(fast / slow) if slow > 0 else float("inf") if fast > 0 else 1.0,
        "speed": float(np.median(speeds)),
        "side": float(np.median(sizes[sizes > 0]) / masks.shape[-1]),
    }
    if init_variant:
        start = SketchAnimation.load(SHAPE_RESULTS / init_variant / name / "animation.dmt")
        start_samples = stroke_samples(start.control_points(times), per_segment=SHAPE_SAMPLES)
        row["init"] = float(np.nanmedian(outside_share(start_samples, distance, sizes)))
    return row


def meets_all(row: dict) -> bool:
    """The issue's per-clip target: the shape target and few crossings."""
    from shape import meets

    return meets(row) and row["crossings"] <= MAX_CROSSINGS


def choose(variants: list[str]) -> dict:
    """Leave-one-out over the clips: per clip the variant best on the others, and its row."""
    scored = {
        v: {r["clip"]: r for r in json.loads((SHAPE_RESULTS / f"{v}.json").read_text())["rows"]}
        for v in variants
    }
    clips = sorted(set.intersection(*(set(rows) for rows in scored.values())))

    def merit(variant: str, held_out: str) -> tuple[int, float]:
        others = [scored[variant][c] for c in clips if c != held_out]
        return sum(map(meets_all, others)), -float(np.mean([r["crossings"] for r in others]))

    picked = {clip: max(variants, key=lambda v: merit(v, clip)) for clip in clips}
    rows = [{**scored[picked[clip]][clip], "variant": picked[clip]} for clip in clips]
    return {
        "picked": picked,
        "meets": sum(map(meets_all, rows)),
        "meets_shape": sum(r["meets"] for r in rows),
        "per_variant": {v: sum(meets_all(scored[v][c]) for c in clips) for v in variants},
        "rows": rows,
    }


def table(rows: list[dict]) -> str:
    keys = ("outside", "init", "left", "long", "far", "covered", "stiff", "stiff_bspline")
    head = "| clip | " + " | ".join(keys) + " | fast | speed | side | basis |"
    lines = [head, "|---" * (len(keys) + 5) + "|"]
    for row in rows:
        cells = [f"{row.get(k, float('nan')):.2f}" for k in keys]
        lines.append(
            f"| {row['clip']} | " + " | ".join(cells) + f" | {row['fast']:.1f}x | "
            f"{row['speed']:.3f} | {row['side']:.2f} | {row['basis']} {row['degree']} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("action", choices=("causes", "choose"))
    parser.add_argument("--variant", default="base53")
    parser.add_argument("--variants", default="base53,box")
    parser.add_argument("--init", default=None, help="the variant run at --iterations 0")
    parser.add_argument("--clips", default=",".join(FAILING))
    args = parser.parse_args()
    RESULTS.mkdir(parents=True, exist_ok=True)
    if args.action == "choose":
        found = choose(args.variants.split(","))
        (RESULTS / "choose.json").write_text(json.dumps(found, indent=1) + "\n")
        print(json.dumps({k: found[k] for k in ("picked", "meets", "meets_shape", "per_variant")}))
        return
    rows = [causes(name, args.variant, args.init) for name in args.clips.split(",")]
    saved = RESULTS / f"causes-{args.variant}.json"
    saved.write_text(json.dumps(rows, indent=1) + "\n")
    print(table(rows))


if __name__ == "__main__":
    main()
