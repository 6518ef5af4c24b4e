"""Speed, memory and accuracy of the ``soft`` rasterizer against a naive dense yardstick and
diffvg's recorded figures.

Scenes: the four diffvg reference scenes (224 x 224, 16 and 64 strokes, "uniform" long strokes
and "clipasso" short ones; regenerated from their recipe, so no file is needed), drawn 3 px wide
(diffvg's half-width 1.5); then the same recipes at 512 x 512 (6.9 px wide) and a batch of 8
frames. Per scene, in one run: forward and forward+backward medians of `soft` and of the naive
implementation (`naive_raster.py`: every pixel x every segment, plain autograd), the allocator
peak of one forward+backward and the bytes autograd saves (`measure.py`; RSS is reported beside
them but overstates on CPU). Where `../shared/reference/diffvg/` is present, also ink IoU
(pixels darker than 0.5) and mean absolute difference against diffvg's own renders.

    python benchmarks/raster.py [--repeat 7] [--device cpu] [--output FILE.json]
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

from measure import max_rss_bytes, median_ms, peak_allocated_bytes, saved_bytes
from naive_raster import naive_render

from dmt_core.testing.samples import stroke_scene
from dmt_plugins.rasterizers.soft import SoftRasterizer

REFERENCE = Path(__file__).resolve().parents[2] / "shared/reference/diffvg"
#: diffvg (CPU build) forward+backward medians recorded on this kind of machine, ms
#: (../shared/reference/diffvg/README.md).
DIFFVG_FORWARD_BACKWARD_MS = {
    "uniform_16": 1258,
    "uniform_64": 3853,
    "clipasso_16": 219,
    "clipasso_64": 284,
}
NAIVE_LIMIT_ELEMENTS = 64 * 32 * 224 * 224  # the largest dense problem the yardstick is run on

Renderer = Callable[[torch.Tensor, torch.Tensor, tuple[int, int]], torch.Tensor]


def measure(
    render: Renderer,
    points: torch.Tensor,
    widths: torch.Tensor,
    size: tuple[int, int],
    repeat: int,
    device: str,
) -> dict[str, float]:
    def forward() -> torch.Tensor:
        with torch.no_grad():
            return render(points, widths, size)

    def forward_backward() -> None:
        p = points.clone().requires_grad_(True)
        w = widths.clone().requires_grad_(True)
        image = render(p, w, size)
        ((image - 0.5) ** 2).sum().backward()

    def graph() -> torch.Tensor:
        return render(
            points.clone().requires_grad_(True), widths.clone().requires_grad_(True), size
        )

    return {
        "forward_ms": round(median_ms(forward, repeat, device), 2),
        "forward_backward_ms": round(median_ms(forward_backward, repeat, device), 2),
        "peak_mib": round(peak_allocated_bytes(forward_backward, device) / 2**20, 2),
        "saved_for_backward_mib": round(saved_bytes(graph) / 2**20, 2),
    }


def accuracy(image: np.ndarray, name: str) -> dict[str, float] | None:
    file = REFERENCE / f"img_{name}.png"
    if not file.exists():
        return None
    from PIL import Image

    reference = np.asarray(Image.open(file).convert("L"), dtype=np.float64) / 255
    ours, theirs = image < 0.5, reference < 0.5
    return {
        "ink_iou": round(float((ours & theirs).sum() / (ours | theirs).sum()), 4),
        "mean_abs_diff": round(float(np.abs(image - reference).mean()), 4),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--output", type=Path, default=Path("benchmarks/results/raster.json"))
    args = parser.parse_args()
    soft = SoftRasterizer()
    cases = [(kind, n, 224, 1) for kind in ("uniform", "clipasso") for n in (16, 64)]
    cases += [("uniform", 16, 512, 1), ("uniform", 64, 512, 1), ("clipasso", 64, 512, 1)]
    cases += [("uniform", 16, 224, 8), ("clipasso", 64, 224, 8)]
    rows = []
    for kind, strokes, size, batch in cases:
        name = f"{kind}_{strokes}"
        base = stroke_scene(kind, strokes, size) - 0.5
        # A batch: the scene drifting by up to 2 px, as consecutive frames would.
        drift = torch.linspace(0, 2, batch).view(batch, 1, 1, 1)
        points = (base.unsqueeze(0) + drift).to(args.device)
        widths = torch.full((batch, strokes), 3.0 * size / 224, device=args.device)
        canvas = (size, size)
        row: dict[str, object] = {"scene": name, "size": size, "batch": batch}
        row["soft"] = measure(soft.render, points, widths, canvas, args.repeat, args.device)
        if batch * strokes * 32 * size * size <= NAIVE_LIMIT_ELEMENTS:
            row["naive"] = measure(
                naive_render, points, widths, canvas, max(3, args.repeat // 2), args.device
            )
            row["soft_speedup_vs_naive"] = round(
                row["naive"]["forward_backward_ms"] / row["soft"]["forward_backward_ms"], 1
            )
        else:
            row["naive"] = "not run: its dense tensors would need several GiB"
        if size == 224 and batch == 1:
            row["diffvg_recorded_forward_backward_ms"] = DIFFVG_FORWARD_BACKWARD_MS[name]
            row["soft_speedup_vs_diffvg_recorded"] = round(
                DIFFVG_FORWARD_BACKWARD_MS[name] / row["soft"]["forward_backward_ms"], 1
            )
            with torch.no_grad():
                image = soft.render(points, widths, canvas)[0, 0].cpu().double().numpy()
            row["vs_diffvg_render"] = accuracy(image, name)
        rows.append(row)
        print(json.dumps(row))
    result = {
        "benchmark": "raster",
        "device": args.device,
        "threads": torch.get_num_threads(),
        "process_max_rss_mib": round(max_rss_bytes() / 2**20, 1),
        "rows": rows,
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
