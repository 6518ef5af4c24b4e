"""``dmt mask``: write the masks a run would use, one PNG per frame, to look at and fix."""

from __future__ import annotations

from pathlib import Path

import click

from dmt_cli.config_options import fps_option, frames_option
from dmt_cli.file_options import force_option, output_option, preview_option
from dmt_cli.plugin_options import mask_input, mask_options, plugin_options, plugin_selection
from dmt_cli.progress import RichProgress, quiet_option
from dmt_core.data.frames import FrameRange
from dmt_core.data.video import mask_file_names


@click.command(name="mask", short_help="Write the masks a run would use, one PNG per frame.")
@click.argument("video_path", metavar="VIDEO", type=click.Path(path_type=Path))
@mask_options
@plugin_options("masker")
@frames_option("Only these frames (END exclusive).")
@fps_option()
@output_option("Folder to write, one PNG per frame (white = object).", "folder", "MASKDIR")
@preview_option("the masks", "FILE.mp4")
@force_option("Replace existing outputs.")
@quiet_option()
def mask(
    video_path: Path,
    mask: Path | None,
    masks: Path | None,
    span: FrameRange,
    fps: float | None,
    output: Path,
    preview: Path | None,
    force: bool,
    quiet: bool,
    **plugin_params: object,
) -> None:
    """Write the object masks of VIDEO that `dmt run` would use into MASKDIR, one PNG per frame
    named like the frames: from --mask FILE (propagated), --masks DIR, --masker NAME, or the
    masker dmt run chooses without them."""
    import cv2
    import numpy as np

    from dmt_cli.preview import write_mask_preview
    from dmt_core.data.atomic import atomic_path, check_writable
    from dmt_core.data.video import Video
    from dmt_core.pipeline.canvas.mask_checks import frames_to_correct
    from dmt_core.pipeline.canvas.prepare import checked_masks

    chosen = plugin_selection(plugin_params, ("masker",), mask_input(mask, masks))
    video = Video.open(video_path, fps=fps)
    masker = chosen.with_frame_count(len(video)).create_one("masker")
    masker.validate()
    for path in (output, preview):
        if path is not None:
            check_writable(path, force)
    first, stop = span.bounds(len(video), repr(str(video.path)))
    with RichProgress(quiet) as progress:
        found, problems = checked_masks(masker, video, span, progress)
        with atomic_path(output, force=force, directory=True) as folder:
            for name, image in zip(mask_file_names(video, first, stop), found, strict=True):
                if not cv2.imwrite(str(folder / name), image.astype(np.uint8) * 255):
                    raise click.ClickException(f"cannot write {str(output / name)!r}")
            if preview is not None:  # before the folder is renamed: both or neither
                write_mask_preview(video, found, first, preview, force=force, progress=progress)
    share = 100 * float(found.mean())
    click.echo(
        f"{output}: {len(found)} masks ({masker.name}), object {share:.1f}% of the video frame"
    )
    if preview is not None:
        click.echo(f"  {preview}")
    if problems:
        trusted = tuple(masker.trusted_frames(video, span))
        proposed = frames_to_correct(problems, first, stop - first, trusted)
        how = ""
        if trusted:  # propagated from the user's frames: a corrected frame becomes one
            kept = f"frame{'s' * (len(trusted) > 1)} {', '.join(map(str, trusted))}"
            how = (
                f" (put the corrected masks in a folder with those of {kept} from {output} and "
                "pass --masks FOLDER: each is propagated to both sides)"
            )
        said = ", ".join(map(str, proposed))
        click.echo(f"  correct first: frame{'s' * (len(proposed) > 1)} {said}{how}")
