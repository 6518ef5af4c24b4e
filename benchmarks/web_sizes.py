"""Web-grade vector output: bytes of every format before and after keyframe fitting, and the
error each file really plays with.

For the demo and three real runs (blackswan, dog, Fox_Walk at the defaults; made once into
--runs and reused), at 24 and 60 fps: raw and gzip bytes of Lottie and animated SVG *before*
(tolerance 0: a keyframe every frame, today's output; Lottie at its old precision, 3) and
*after* (the defaults: tolerance 0.25 px), of the .lottie container (after), of GIF and MP4, and
the largest distance of any control point and width from the exact animation at any output
frame, read back from each file by dmt_plugins.exporters.playback. Targets: after <= 1/4 of
before, error <= tolerance, Lottie at 60 fps no larger than at 24. Beside them, the motion's
own floor: the share of the per-frame values that the lowest-degree polynomials within the
tolerance need (see motion_floor).

With ``--before-python``, *before* is the real thing: the Lottie and SVG exporters of an
earlier build, run by that interpreter (build the commit before the keyframe work into its own
venv from a git worktree, e.g. ``pip install --no-deps WORKTREE`` into a venv whose .pth adds
this project's site-packages for the dependencies).

    python benchmarks/web_sizes.py [--runs DIR] [--before-python PYTHON]
                                   [--output benchmarks/results/web_sizes.json]
"""

from __future__ import annotations

import argparse
import gzip
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from dmt_core.data.animation import SketchAnimation
from dmt_plugins.exporters.dotlottie import DotLottieExporter
from dmt_plugins.exporters.frame_based import sample
from dmt_plugins.exporters.keyframes import DEFAULT_TOLERANCE
from dmt_plugins.exporters.lottie import LottieExporter
from dmt_plugins.exporters.playback import Played, play_lottie, play_svg
from dmt_plugins.exporters.raster import GifExporter, Mp4Exporter
from dmt_plugins.exporters.svg import AnimatedSvgExporter

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
REAL = {
    "blackswan": ["--masks", DATA / "davis/blackswan/masks"],
    "dog": ["--masks", DATA / "davis/dog/masks"],
    "Fox_Walk": ["--masks", DATA / "render3d/Fox_Walk/mask"],
}
VIDEOS = {
    "blackswan": DATA / "davis/blackswan/frames",
    "dog": DATA / "davis/dog/frames",
    "Fox_Walk": DATA / "render3d/Fox_Walk/frames",
}
FRAME_RATES = (24, 60)


def animations(runs: Path) -> dict[str, SketchAnimation]:
    """``dmt demo``'s animation and the real runs' (made at the defaults where missing)."""
    commands = {"demo": ["demo"]} | {
        name: ["run", VIDEOS[name], *options] for name, options in REAL.items()
    }
    found = {}
    for name, command in commands.items():
        target = runs / name / "animation.dmt"
        if not target.is_file():
            subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "dmt_cli",
                    *map(str, command),
                    "-o",
                    str(runs / name),
                    "-q",
                    "--exporter",
                    "dmt",
                ],
                check=True,
            )
        found[name] = SketchAnimation.load(target)
    return found


def sizes(path: Path) -> dict[str, int]:
    data = path.read_bytes()
    return {"bytes": len(data), "gzip_bytes": len(gzip.compress(data, mtime=0))}


def played_error(played: Played, animation: SketchAnimation, fps: float) -> dict[str, float]:
    exact = sample(animation, fps)
    point = np.linalg.norm(played.points - exact.points, axis=-1).max()
    width = np.abs(played.widths - exact.widths).max()
    return {
        "max_point_error_px": round(float(point), 4),
        "max_width_error_px": round(float(width), 4),
    }


def motion_floor(animation: SketchAnimation, fps: float, tolerance: float) -> float:
    """The share of the per-frame control-point values that the motion itself needs: each
    coordinate's lowest-degree polynomial (Chebyshev least squares over the output frames)
    within ``tolerance`` at every frame, its coefficients counted against the frames' values.
    Neither format can write a polynomial, so no keyframe file can go much below this share of
    a keyframe-every-frame file's values."""
    values = sample(animation, fps).points
    frames = values.shape[0]
    times = np.linspace(-1.0, 1.0, frames)
    needed = 0
    for channel in values.reshape(frames, -1).T:
        for degree in range(frames):
            fit = np.polynomial.chebyshev.Chebyshev.fit(times, channel, degree)
            if np.abs(fit(times) - channel).max() <= tolerance:
                break
        needed += degree + 1
    return round(needed / values.size, 4)


EARLIER_BUILD = """
import sys
from dmt_core.data.animation import SketchAnimation
from dmt_plugins.exporters.lottie import LottieExporter
from dmt_plugins.exporters.svg import AnimatedSvgExporter
animation = SketchAnimation.load(sys.argv[1])
LottieExporter().export(animation, sys.argv[2] + ".json", float(sys.argv[3]))
AnimatedSvgExporter().export(animation, sys.argv[2] + ".svg", float(sys.argv[3]))
"""


def export_before(
    python: str | None, animation: SketchAnimation, source: Path, fps: float, folder: Path
) -> dict[str, Path]:
    """The *before* Lottie and SVG: an earlier build's defaults, or this build at tolerance 0
    (Lottie at the old precision, 3)."""
    stem = folder / f"before-{fps}"
    if python:
        subprocess.run([python, "-c", EARLIER_BUILD, str(source), str(stem), str(fps)], check=True)
    else:
        every = LottieExporter.Options(precision=3, tolerance=0)
        LottieExporter(every).export(animation, stem.with_suffix(".json"), fps)
        discrete = AnimatedSvgExporter.Options(tolerance=0)
        AnimatedSvgExporter(discrete).export(animation, stem.with_suffix(".svg"), fps)
    return {"lottie_before": stem.with_suffix(".json"), "svg_before": stem.with_suffix(".svg")}


def measure(
    animation: SketchAnimation, fps: float, folder: Path, before: dict[str, Path]
) -> dict[str, dict]:
    """Every format's bytes (and the vector ones' played error) for one animation and rate."""
    exporters = {
        "lottie_after": (LottieExporter(), ".json"),
        "svg_after": (AnimatedSvgExporter(), ".svg"),
        "dotlottie_after": (DotLottieExporter(), ".lottie"),
        "gif": (GifExporter(), ".gif"),
        "mp4": (Mp4Exporter(), ".mp4"),
    }
    paths = dict(before)
    for name, (exporter, suffix) in exporters.items():
        paths[name] = folder / f"{name}-{fps}{suffix}"
        exporter.export(animation, paths[name], fps)
    result: dict[str, dict | float] = {
        "motion_floor": motion_floor(animation, fps, DEFAULT_TOLERANCE)
    }
    for name, path in paths.items():
        result[name] = sizes(path)
        if name.startswith("lottie"):
            result[name] |= played_error(play_lottie(path), animation, fps)
        elif name.startswith("svg"):
            result[name] |= played_error(play_svg(path), animation, fps)
    for kind in ("lottie", "svg"):
        result[f"{kind}_after_over_before"] = round(
            result[f"{kind}_after"]["bytes"] / result[f"{kind}_before"]["bytes"], 4
        )
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, default=Path(tempfile.gettempdir()) / "dmt-web-runs")
    parser.add_argument("--before-python", help="interpreter of an earlier build, for *before*")
    parser.add_argument("--output", type=Path, default=Path("benchmarks/results/web_sizes.json"))
    args = parser.parse_args()
    results: dict[str, dict] = {}
    with tempfile.TemporaryDirectory() as scratch:
        for name, animation in animations(args.runs).items():
            results[name] = {
                "strokes": int(animation.coefficients.shape[0]),
                "duration_s": round(animation.duration, 3),
                "canvas": list(animation.canvas_size),
            }
            for fps in FRAME_RATES:
                source = args.runs / name / "animation.dmt"
                before = export_before(args.before_python, animation, source, fps, Path(scratch))
                results[name][f"{fps}fps"] = measure(animation, fps, Path(scratch), before)
            results[name]["lottie_60_over_24"] = round(
                results[name]["60fps"]["lottie_after"]["bytes"]
                / results[name]["24fps"]["lottie_after"]["bytes"],
                4,
            )
    before = "an earlier build's defaults" if args.before_python else "tolerance 0, precision 3"
    record = {
        "benchmark": "web_sizes",
        "tolerance_px": DEFAULT_TOLERANCE,
        "before": before,
        "clips": results,
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(record, indent=2) + "\n")
    for name, row in results.items():
        for fps in FRAME_RATES:
            cell = row[f"{fps}fps"]
            print(
                f"{name:10s} {fps}fps lottie {cell['lottie_before']['bytes']:>8} -> "
                f"{cell['lottie_after']['bytes']:>7} ({cell['lottie_after_over_before']:.3f}, "
                f"err {cell['lottie_after']['max_point_error_px']})  svg "
                f"{cell['svg_before']['bytes']:>8} -> {cell['svg_after']['bytes']:>7} "
                f"({cell['svg_after_over_before']:.3f}, err "
                f"{cell['svg_after']['max_point_error_px']})  motion floor "
                f"{cell['motion_floor']:.3f}"
            )


if __name__ == "__main__":
    main()
