"""Mask propagation measured as DAVIS does: region similarity J (IoU) and boundary F, mean over
frames, from frame 0's mask only, on the DAVIS dev clips in ../shared/data.

    python benchmarks/masks.py [--output benchmarks/results/masks.json]

Frame 0 (the given mask) is not scored. F follows the DAVIS definition: boundary pixels matched
within 0.008 x the image diagonal, F = 2PR / (P + R).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from dmt_core import Video, get_plugin

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
CLIPS = ("blackswan", "car-roundabout", "car-shadow", "dog", "horsejump-high")


def region_j(found: np.ndarray, truth: np.ndarray) -> float:
    union = (found | truth).sum()
    return 1.0 if union == 0 else float((found & truth).sum() / union)


def boundary(mask: np.ndarray) -> np.ndarray:
    import cv2

    eroded = cv2.erode(mask.astype(np.uint8), np.ones((3, 3), np.uint8))
    return mask & ~(eroded > 0)


def boundary_f(found: np.ndarray, truth: np.ndarray) -> float:
    import cv2

    radius = int(np.ceil(0.008 * np.hypot(*found.shape)))
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    edge_found, edge_truth = boundary(found), boundary(truth)
    if not edge_found.any() and not edge_truth.any():
        return 1.0
    if not edge_found.any() or not edge_truth.any():
        return 0.0
    near_truth = cv2.dilate(edge_truth.astype(np.uint8), disc) > 0
    near_found = cv2.dilate(edge_found.astype(np.uint8), disc) > 0
    precision = (edge_found & near_truth).sum() / edge_found.sum()
    recall = (edge_truth & near_found).sum() / edge_truth.sum()
    return 0.0 if precision + recall == 0 else float(2 * precision * recall / (precision + recall))


def measure(clip: str) -> dict:
    folder = DATA / "davis" / clip
    video = Video.open(folder / "frames", fps=24)
    truth = get_plugin("masker", "files", folder=str(folder / "masks")).masks(video)
    start = time.perf_counter()
    found = get_plugin("masker", "propagate", first=str(folder / "masks" / "00000.png")).masks(
        video
    )
    seconds = time.perf_counter() - start
    j = [region_j(f, t) for f, t in zip(found[1:], truth[1:], strict=True)]
    f = [boundary_f(a, b) for a, b in zip(found[1:], truth[1:], strict=True)]
    last_third = j[-(len(j) // 3) :]
    return {"clip": clip, "frames": len(video), "J": round(float(np.mean(j)), 4),
            "F": round(float(np.mean(f)), 4), "J_last_third": round(float(np.mean(last_third)), 4),
            "seconds_per_frame": round(seconds / len(video), 3)}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, default=Path("benchmarks/results/masks.json"))
    args = parser.parse_args()
    rows = [measure(clip) for clip in CLIPS]
    result = {
        "benchmark": "masks",
        "masker": "propagate (from frame 0's mask)",
        "clips": rows,
        "mean_J": round(float(np.mean([r["J"] for r in rows])), 4),
        "mean_F": round(float(np.mean([r["F"] for r in rows])), 4),
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
