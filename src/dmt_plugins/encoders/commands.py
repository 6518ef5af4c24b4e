"""``dmt encoder``: tools for encoder files (exporting CLIP to the ``clip-onnx`` contract)."""

from __future__ import annotations

from pathlib import Path

import click


@click.group()
def encoder() -> None:
    """Prepare encoder files."""


def _blocks(_ctx: click.Context, _param: click.Parameter, value: str | None):
    if value is None:
        return None
    try:
        blocks = tuple(int(part) for part in value.split(",") if part.strip())
    except ValueError:
        raise click.BadParameter(
            f"{value!r} is not a comma-separated list of block numbers"
        ) from None
    if not blocks:
        raise click.BadParameter("give at least one block number")
    return blocks


@encoder.command("export-clip")
@click.argument("weights", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="The ONNX file to write (for -O encoder.model=...).",
)
@click.option(
    "--blocks",
    callback=_blocks,
    default=None,
    metavar="I,J",
    help="ViT blocks (default depth/3, 2 depth/3) or ResNet stages (default 2,3) whose "
    "outputs feed the geometric loss.",
)
@click.option(
    "--activation",
    type=click.Choice(["quick-gelu", "gelu"]),
    default="quick-gelu",
    show_default=True,
    help="MLP activation: quick-gelu for OpenAI's weights, gelu for most open_clip trainings.",
)
@click.option(
    "--heads",
    type=click.IntRange(min=1),
    default=None,
    help="Attention heads (default: width / 64, as in every released CLIP ViT).",
)
@click.option(
    "--dynamo",
    is_flag=True,
    help="Use torch's dynamo exporter (needs onnxscript) instead of the classic one.",
)
@click.option("--force", is_flag=True, help="Overwrite an existing output.")
def export_clip(
    weights: Path,
    output: Path,
    blocks: tuple[int, ...] | None,
    activation: str,
    heads: int | None,
    dynamo: bool,
    force: bool,
) -> None:
    """Export the visual tower (ViT or ResNet) of a CLIP checkpoint (WEIGHTS: open_clip / OpenAI
    state dict as .safetensors, .bin or .pt) to an ONNX file the clip-onnx encoder reads."""
    from dmt_core.data.atomic import atomic_path, check_writable
    from dmt_plugins.encoders.clip_export import export_tower, load_tower
    from dmt_plugins.encoders.clip_towers import ClipVisionConfig

    check_writable(output, force)
    model = load_tower(weights, blocks, heads, activation)
    with atomic_path(output, force=force, keep_suffix=True) as temporary:
        names = export_tower(model, temporary, dynamo=dynamo)
    c = model.config
    if isinstance(c, ClipVisionConfig):
        sizes = f"ViT width {c.width}, {c.depth} blocks, patch {c.patch}"
    else:
        sizes = f"ResNet width {c.width}, stages of {'/'.join(map(str, c.layers))} blocks"
    click.echo(
        f"{output}: {sizes}, input {c.image_size}, embedding {c.embedding_dim}; outputs "
        f"{', '.join(names)}"
    )
