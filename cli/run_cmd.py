"""``dmt run`` (a clip to a sketch animation) and ``dmt demo`` (the same on a generated clip)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from dmt_cli.progress import RichProgress
from dmt_cli.selection import PluginSelection, plugin_options

DEFAULT_EXPORTERS = ("svg", "lottie", "gif")
DEFAULTS = {"tracker": "lk", "masker": "none", "encoder": "kornia", "rasterizer": "soft"}
TYPES = ("tracker", "masker", "encoder", "rasterizer", "exporter")


def parse_range(text: str | None) -> tuple[int, int | None]:
    if not text:
        return (0, None)
    start, _, stop = text.partition(":")
    try:
        return (int(start or 0), int(stop) if stop else None)
    except ValueError:
        raise click.BadParameter(
            f"{text!r} is not START:END (e.g. 0:120)", param_hint="--frames"
        ) from None


def parse_weights(items: tuple[str, ...]) -> dict[str, float]:
    from dmt_core.pipeline import RunConfig

    weights = dict(RunConfig().weights)
    for item in items:
        name, sep, value = item.partition("=")
        try:
            weights[name.strip()] = float(value)
        except ValueError:
            raise click.BadParameter(f"{item!r} is not NAME=W", param_hint="--weight") from None
        if not sep:
            raise click.BadParameter(f"{item!r} is not NAME=W", param_hint="--weight")
    return weights


def run_options(function: Any) -> Any:
    options = [
        click.option(
            "--strokes",
            type=click.IntRange(min=1),
            default=16,
            show_default=True,
            help="Number of strokes.",
        ),
        click.option(
            "--iterations",
            type=click.IntRange(min=0),
            default=300,
            show_default=True,
            help="Optimisation steps.",
        ),
        click.option(
            "--lr",
            "learning_rate",
            type=click.FloatRange(min=0, min_open=True),
            default=1.0,
            show_default=True,
            help="Adam learning rate (pixels).",
        ),
        click.option(
            "--degree", type=click.IntRange(min=1), help="Trajectory degree (default: frames / 4)."
        ),
        click.option(
            "--basis",
            type=click.Choice(["bernstein", "power", "bspline"]),
            default="bernstein",
            show_default=True,
        ),
        click.option(
            "--size",
            type=click.IntRange(min=16),
            default=224,
            show_default=True,
            help="Square canvas side.",
        ),
        click.option(
            "--crop", type=click.Choice(["object", "none"]), default="object", show_default=True
        ),
        click.option(
            "--weight",
            "weight",
            multiple=True,
            metavar="NAME=W",
            help="Loss weight, e.g. consistency=0 (repeatable).",
        ),
        click.option(
            "--no-consistency", is_flag=True, help="Drop the consistency loss (ablation)."
        ),
        click.option(
            "--no-motion-map", is_flag=True, help="Density without the motion heatmap (ablation)."
        ),
        click.option(
            "--augmentations",
            type=click.IntRange(min=0),
            default=0,
            show_default=True,
            help="Random views (CLIPasso perspective + crop) compared besides the original.",
        ),
        click.option(
            "--representation",
            type=click.Choice(["dmt", "per-frame"]),
            default="dmt",
            show_default=True,
            help="per-frame: independent strokes per frame (CLIPasso-style ablation).",
        ),
        click.option(
            "--fps-out",
            type=click.FloatRange(min=0, min_open=True),
            help="Frame rate of the exports.",
        ),
        click.option("--seed", type=int, default=0, show_default=True),
        click.option("--device", default="cpu", show_default=True, help="cpu or cuda."),
        click.option("--force", is_flag=True, help="Overwrite existing outputs."),
        click.option(
            "--resume", is_flag=True, help="Continue from OUTDIR/checkpoint.npz (same options)."
        ),
        click.option(
            "--checkpoint-every",
            type=click.IntRange(min=1),
            default=50,
            show_default=True,
            help="Iterations between checkpoints.",
        ),
        click.option("-q", "--quiet", is_flag=True, help="No progress display."),
    ]
    for decorate in reversed(options):
        function = decorate(function)
    return function


def execute(
    video_path: Path,
    output: Path,
    masks: Path | None,
    tracks_file: Path | None,
    fps: float | None,
    frames: str | None,
    stride: int,
    params: dict[str, Any],
) -> None:
    from dmt_core.pipeline import RunConfig, run
    from dmt_core.registry import default_registry
    from dmt_core.tracks import Tracks
    from dmt_core.video import Video

    selection = PluginSelection.from_params(params, types=TYPES)
    if masks is not None:
        selection.names.setdefault("masker", ["files"])
        selection.cli_options.setdefault("masker", {}).setdefault("folder", str(masks))
    weights = parse_weights(params.pop("weight", ()))
    if params.get("no_consistency"):
        weights["consistency"] = 0.0
    try:
        config = RunConfig(
            strokes=params["strokes"],
            iterations=params["iterations"],
            learning_rate=params["learning_rate"],
            degree=params["degree"],
            basis=params["basis"],
            size=params["size"],
            crop=params["crop"],
            frames=parse_range(frames),
            stride=stride,
            fps=fps,
            weights=weights,
            motion_weight=0.0 if params.get("no_motion_map") else 0.5,
            seed=params["seed"],
            representation=params.get("representation", "dmt"),
            augmentations=params.get("augmentations", 0),
            device=params["device"],
        )
    except ValueError as error:
        raise click.UsageError(str(error)) from None
    registry = default_registry()
    plugins = {kind: selection.create_one(kind, DEFAULTS[kind]) for kind in DEFAULTS}
    plugins["exporters"] = selection.create("exporter", list(DEFAULT_EXPORTERS))
    unknown = [name for name in weights if name not in registry.names("loss")]
    if unknown:
        raise click.UsageError(
            f"unknown loss {', '.join(unknown)}; losses: {', '.join(registry.names('loss'))}"
        )
    plugins["losses"] = {
        name: registry.create("loss", name) for name, w in weights.items() if w != 0
    }
    video = Video.open(video_path, fps=fps)
    tracks = Tracks.load(tracks_file) if tracks_file is not None else None
    with RichProgress(params["quiet"]) as progress:
        result = run(
            video,
            output,
            plugins,
            config,
            tracks=tracks,
            fps_out=params.get("fps_out"),
            force=params["force"],
            progress=progress,
            resume=params.get("resume", False),
            checkpoint_every=params.get("checkpoint_every", 50),
        )
    last = result.record["losses"][-1]["total"] if result.record["losses"] else float("nan")
    frames_used = len(result.record["frames"]["video_indices"])
    click.echo(f"{output}: {config.strokes} strokes x {frames_used} frames, final loss {last:.4f}")
    for path in result.outputs:
        click.echo(f"  {path}")


@click.command(name="run")
@click.argument("video_path", metavar="VIDEO", type=click.Path(path_type=Path))
@click.option(
    "-o",
    "--output",
    type=click.Path(file_okay=False, path_type=Path),
    required=True,
    help="Output folder.",
)
@click.option(
    "--masks",
    type=click.Path(file_okay=False, path_type=Path),
    help="Folder of object masks (selects the files masker).",
)
@click.option(
    "--tracks",
    "tracks_file",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Use this tracks file instead of tracking.",
)
@click.option(
    "--fps",
    type=click.FloatRange(min=0, min_open=True),
    help="Frame rate (image folders; overrides a file's).",
)
@click.option("--frames", metavar="START:END", help="Frame range of the video to use.")
@click.option(
    "--stride",
    type=click.IntRange(min=1),
    default=1,
    show_default=True,
    help="Use every k-th frame.",
)
@plugin_options(*TYPES)
@run_options
def run_command(
    video_path: Path,
    output: Path,
    masks: Path | None,
    tracks_file: Path | None,
    fps: float | None,
    frames: str | None,
    stride: int,
    **params: Any,
) -> None:
    """Turn VIDEO (a file or a folder of frames) into a vector sketch animation in OUTPUT."""
    execute(video_path, output, masks, tracks_file, fps, frames, stride, params)


@click.command()
@click.option(
    "-o",
    "--output",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("out/demo"),
    show_default=True,
    help="Output folder.",
)
@plugin_options(*TYPES)
@run_options
def demo(output: Path, **params: Any) -> None:
    """Run the whole default pipeline on a generated clip (no data, no downloads)."""
    from dmt_core.samples import write_demo_clip

    frames, masks = write_demo_clip(output / "clip")
    params["force"] = True
    execute(frames, output, masks, None, 12.0, None, 1, params)
