"""Is an encoder fit to compare sketches with photos? Retrieval of a frame from its sketch.

On the object crops (mask onto white, square, 224 px) of frames 0, 3, 6, 9 of each DAVIS clip,
each frame gets a sparse sketch (its 12 longest edge contours, 1 px) misaligned as a hand would
be (shift <= 8 px, turn <= 4 degrees, scale 0.93-1.0). Each sketch's embedding is compared by
cosine similarity with every frame's; top-1 retrieval is the share of sketches whose own frame
scores highest. The baseline is a plain blurred-Sobel descriptor pooled on the same grid.
Also: 16 strokes optimised against the encoder (soft rasterizer, Adam) must come closer to the
frame's edges (mean chamfer distance from ink to edges, before and after).

    python benchmarks/encoder_retrieval.py [--encoder kornia] [--output FILE.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from dmt_core import get_plugin
from dmt_core.testing import samples

DAVIS = Path(__file__).resolve().parents[2] / "shared/data/davis"
FRAMES = (0, 3, 6, 9)
SEEDS = 5


def load_crops() -> tuple[list[str], list[np.ndarray]]:
    import cv2

    names, crops = [], []
    for clip in sorted(p for p in DAVIS.iterdir() if p.is_dir()):
        for index in FRAMES:
            frame = cv2.cvtColor(
                cv2.imread(str(clip / "frames" / f"{index:05d}.jpg")), cv2.COLOR_BGR2RGB
            )
            mask = cv2.imread(str(clip / "masks" / f"{index:05d}.png"), cv2.IMREAD_GRAYSCALE) > 127
            names.append(f"{clip.name}/{index}")
            crops.append(samples.object_crop(frame, mask))
    return names, crops


def to_tensor(images: list[np.ndarray]) -> torch.Tensor:
    return torch.from_numpy(np.stack(images)).permute(0, 3, 1, 2).float() / 255


def sobel_baseline(images: torch.Tensor, grid: int = 7) -> torch.Tensor:
    import kornia

    grey = kornia.color.rgb_to_grayscale(images)
    blurred = kornia.filters.gaussian_blur2d(grey, (9, 9), (2.0, 2.0))
    magnitude = kornia.filters.sobel(blurred)
    return torch.nn.functional.normalize(
        torch.nn.functional.adaptive_avg_pool2d(magnitude, grid).flatten(1), dim=1
    )


def top1(sketch_embeddings: torch.Tensor, frame_embeddings: torch.Tensor) -> float:
    similarity = sketch_embeddings @ frame_embeddings.T
    return float((similarity.argmax(1) == torch.arange(len(similarity))).float().mean())


def chamfer_to_edges(ink: np.ndarray, edges: np.ndarray) -> float:
    """Mean distance (px) from ink pixels to the nearest edge pixel."""
    import cv2

    distance = cv2.distanceTransform((~edges).astype(np.uint8), cv2.DIST_L2, 3)
    return float(distance[ink].mean()) if ink.any() else float("inf")


def optimise_strokes(
    encoder, crop: np.ndarray, iterations: int = 150, seed: int = 0
) -> dict[str, float]:
    import cv2

    from dmt_plugins.rasterizers.soft import SoftRasterizer

    renderer = SoftRasterizer(SoftRasterizer.Options(channels=3))
    target = to_tensor([crop])
    with torch.no_grad():
        goal = encoder.encode(target)
    generator = torch.Generator().manual_seed(seed)
    centre = 40 + 144 * torch.rand(1, 16, 1, 2, generator=generator)
    points = (centre + 12 * torch.randn(1, 16, 4, 2, generator=generator)).requires_grad_(True)
    widths = torch.full((1, 16), 2.0)
    edges = cv2.Canny(cv2.cvtColor(crop, cv2.COLOR_RGB2GRAY), 50, 150) > 0

    def distance() -> float:
        with torch.no_grad():
            ink = renderer.render(points, widths, (224, 224))[0, 0].numpy() < 0.5
        return chamfer_to_edges(ink, edges)

    before = distance()
    optimiser = torch.optim.Adam([points], lr=1.0)
    for _ in range(iterations):
        optimiser.zero_grad()
        encoding = encoder.encode(renderer.render(points, widths, (224, 224)))
        loss = 1 - (encoding.embedding * goal.embedding).sum()
        loss = loss + sum(
            (a - b).square().mean() for a, b in zip(encoding.layers, goal.layers, strict=True)
        )
        loss.backward()
        optimiser.step()
    return {"chamfer_before_px": round(before, 2), "chamfer_after_px": round(distance(), 2)}


def separability(names: list[str], crops: list[np.ndarray]) -> dict[str, dict[str, float]]:
    """Per clip, in chamfer px to a frame's Canny edges: its own sketch as misaligned, its own
    sketch aligned, and the aligned sketches of the clip's other frames. Where the last is below
    the first, a correct sketch of another frame fits better than the hand-drawn one: no
    descriptor that forgives the misalignment can tell those frames apart reliably."""
    from dmt_core.evaluation.metrics import edge_fidelity, frame_edges

    rng = np.random.default_rng(0)
    edges = [frame_edges(c) for c in crops]
    aligned = [samples.contour_sketch(c)[..., 0] < 128 for c in crops]
    misaligned = [
        samples.hand_misalign(samples.contour_sketch(c), rng)[..., 0] < 128 for c in crops
    ]
    result = {}
    for first in range(0, len(crops), len(FRAMES)):
        block = range(first, first + len(FRAMES))
        result[names[first].split("/")[0]] = {
            "own_misaligned_px": round(
                float(np.mean([edge_fidelity(misaligned[i], edges[i])[0] for i in block])), 2
            ),
            "own_aligned_px": round(
                float(np.mean([edge_fidelity(aligned[i], edges[i])[0] for i in block])), 2
            ),
            "other_frames_aligned_px": round(
                float(
                    np.mean(
                        [
                            edge_fidelity(aligned[i], edges[j])[0]
                            for i in block
                            for j in block
                            if i != j
                        ]
                    )
                ),
                2,
            ),
        }
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--encoder", default="kornia")
    parser.add_argument(
        "--output", type=Path, default=Path("benchmarks/results/encoder_retrieval.json")
    )
    parser.add_argument("--frames", default="0,3,6,9", help="frames of each clip, e.g. 0,12,24,36")
    args = parser.parse_args()
    global FRAMES
    FRAMES = tuple(int(f) for f in args.frames.split(","))
    names, crops = load_crops()
    encoder = get_plugin("encoder", args.encoder)
    ours, baseline = [], []
    # One draw of 20 misalignments moves top-1 by 0.1; report several.
    for seed in range(SEEDS):
        rng = np.random.default_rng(seed)
        sketches = [samples.hand_misalign(samples.contour_sketch(c), rng) for c in crops]
        with torch.no_grad():
            frames_e = encoder.encode(to_tensor(crops)).embedding
            ours.append(top1(encoder.encode(to_tensor(sketches)).embedding, frames_e))
            baseline.append(
                top1(sobel_baseline(to_tensor(sketches)), sobel_baseline(to_tensor(crops)))
            )
    result = {
        "benchmark": "encoder_retrieval",
        "encoder": args.encoder,
        "pairs": len(names),
        "misalignment_seeds": SEEDS,
        "top1": round(float(np.mean(ours)), 3),
        "top1_per_seed": [round(v, 3) for v in ours],
        "top1_blurred_sobel_baseline": round(float(np.mean(baseline)), 3),
        "top1_baseline_per_seed": [round(v, 3) for v in baseline],
        "frames": list(FRAMES),
        "separability": separability(names, crops),
        "optimisation": [optimise_strokes(encoder, crops[i]) for i in (0, 8, 16)],
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
