"""``dmt batch INPUT -o OUTROOT [-- RUN OPTIONS]``."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click
from click.core import ParameterSource

from dmt_cli.file_options import output_option
from dmt_cli.progress import quiet_option

if TYPE_CHECKING:
    from dmt_plugins.commands.batch.driver import ClipRecord


@click.command(
    short_help="Many clips through dmt run on Ray, resumable (extra: batch).",
    context_settings={"ignore_unknown_options": True},
)
@click.argument("source", metavar="INPUT", type=click.Path(exists=True, path_type=Path))
@output_option(
    "Folder that receives one folder per clip (what dmt run writes).", "folder", "OUTROOT"
)
@click.option(
    "--address",
    metavar="ADDRESS",
    help="Join a Ray cluster: auto, HOST:PORT, ray://HOST:PORT; default: embedded.",
)
@click.option(
    "--cpus-per-clip",
    type=click.FloatRange(min=0, min_open=True),
    default=1.0,
    show_default=True,
    help="CPUs each clip asks for (fractions allowed).",
)
@click.option(
    "--gpus-per-clip",
    type=click.FloatRange(min=0),
    default=0.0,
    show_default=True,
    help="GPUs each clip asks for (fractions; add --device cuda after --).",
)
@click.option(
    "--retries",
    type=click.IntRange(min=0),
    default=3,
    show_default=True,
    help="Retries of a clip whose worker or node died.",
)
@click.option(
    "--report/--no-report",
    default=True,
    show_default=True,
    help="Write each clip's dmt report (linked from the gallery).",
)
@click.option(
    "--shared-files",
    is_flag=True,
    help="Workers see the inputs at the driver's paths: send no copies.",
)
@quiet_option()
@click.argument("run_arguments", nargs=-1, type=click.UNPROCESSED, metavar="[-- RUN OPTIONS]")
def batch(
    source: Path,
    output: Path,
    address: str | None,
    cpus_per_clip: float,
    gpus_per_clip: float,
    retries: int,
    report: bool,
    shared_files: bool,
    quiet: bool,
    run_arguments: tuple[str, ...],
) -> None:
    """Run every clip of INPUT (a folder of videos and frame folders, or a .toml / .csv
    manifest with per-clip options) through `dmt run` into OUTROOT/NAME, as Ray tasks.

    Options after -- go to every clip's dmt run; a manifest's own win over them. Clips already
    in OUTROOT are skipped, so an interrupted batch is resumed by running it again. A clip that
    fails is recorded in OUTROOT/batch.json with its error, the others go on; the exit code is
    1 when any failed."""
    from dmt_plugins.commands.batch.cluster import require_ray
    from dmt_plugins.commands.batch.driver import BatchSettings, run_batch
    from dmt_plugins.commands.batch.manifest import read_jobs

    require_ray()
    jobs = read_jobs(source, run_options(run_arguments))
    settings = BatchSettings(
        address, cpus_per_clip, gpus_per_clip, retries, report, ship_inputs=not shared_files
    )
    try:
        with _Display(quiet, len(jobs)) as display:
            records = run_batch(jobs, output, settings, display)
    except KeyboardInterrupt:  # Ctrl-C, SIGTERM
        from dmt_cli.main import InterruptedByUser

        finished = sum((output / job.name).is_dir() for job in jobs)
        raise InterruptedByUser(
            f"interrupted with {finished} of {len(jobs)} clips finished in {str(output)!r}: run "
            "the same command again to do the rest (running clips resume from checkpoints)"
        ) from None
    from dmt_plugins.commands.batch.gallery import write_gallery

    write_gallery(output, jobs, records)
    _summary(records, output)
    if any(r.status == "failed" for r in records):
        raise click.exceptions.Exit(1)


def run_options(arguments: Sequence[str]) -> list[tuple[str, Any]]:
    """``dmt run`` arguments (those after ``--``) as the options of a manifest (long name,
    value), read by dmt run's own parser so they mean what they mean there."""
    from dmt_cli.run_cmd import run_command

    # dmt run needs its VIDEO and -o: placeholders, which are not kept.
    try:
        context = run_command.make_context("dmt run", ["VIDEO", "-o", "OUT", *arguments])
    except click.UsageError as error:
        raise click.UsageError(f"after --: {error.format_message()}") from None
    options = []
    for param in run_command.params:
        given = context.get_parameter_source(param.name) is ParameterSource.COMMANDLINE
        if not given or param.name in ("video_path", "output"):
            continue
        value = context.params[param.name]
        value = list(value) if isinstance(value, tuple) else value
        options.append((_long_name(param), str(value) if isinstance(value, Path) else value))
    return options


def _long_name(param: click.Parameter) -> str:
    """The option's long name without dashes (``--weight`` -> ``weight``, ``-O`` ->
    ``option``)."""
    names = [name for name in param.opts if name.startswith("--")]
    return max(names, key=len).removeprefix("--") if names else str(param.name)


class _Display:
    """One live line: clips done / failed / running of the total, and each running clip's
    stage (``fish optimising 120/300``)."""

    def __init__(self, quiet: bool, total: int) -> None:
        self.quiet, self.total = quiet, total
        self.progress: Any = None  # a rich Progress while shown

    def __enter__(self) -> _Display | None:
        if self.quiet:
            return None
        from rich.progress import Progress

        self.progress = Progress(transient=True)
        self.progress.start()
        self.task = self.progress.add_task("clips", total=self.total)
        return self

    def __call__(self, counts: dict[str, int], running: dict[str, str]) -> None:
        """The driver's :data:`~.driver.Display`: counts, and running clip -> its stage."""
        finished = counts["done"] + counts["failed"]
        self.progress.update(self.task, completed=finished, description=line(counts, running))

    def __exit__(self, *exc: object) -> None:
        if self.progress is not None:
            self.progress.stop()


def line(counts: dict[str, int], running: dict[str, str]) -> str:
    """``clips: 2 done, 0 failed, 2 running (fish optimising 120/300, dog tracking 40/80)``."""
    text = f"clips: {counts['done']} done, {counts['failed']} failed, {counts['running']} running"
    stages = ", ".join(f"{name} {stage}" for name, stage in sorted(running.items()))
    return f"{text} ({stages})" if stages else text


def _summary(records: list[ClipRecord], output: Path) -> None:
    """One line per clip (status, time and loss, or the error), then the totals."""
    width = max(len(r.name) for r in records)
    for r in records:
        loss = "" if r.final_loss is None else f"loss {r.final_loss:.4f}"
        time = "" if r.wall_s is None else f"{r.wall_s:.1f} s"
        detail = r.error if r.status == "failed" else " ".join(filter(None, [time, loss]))
        click.echo(f"{r.name:<{width}}  {r.status:<7}  {detail}")
    failed = sum(r.status == "failed" for r in records)
    click.echo(
        f"{len(records)} clips, {failed} failed: {output / 'batch.json'}, {output / 'index.html'}"
    )
