"""The options of every command that writes files, so each means the same everywhere:
where (``-o/--output``), whether what is there may be replaced (``--force``) and a preview
video (``--preview``). ``-q`` is the progress display's own
(:func:`dmt_cli.progress.quiet_option`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import click

Decorator = Any


def output_option(
    help: str,
    writes: Literal["file", "folder", "either"],
    metavar: str | None = None,
    default: Path | None = None,
    required: bool | None = None,
) -> Decorator:
    """``-o/--output``: the file, folder or either that the command writes; required unless
    it has a ``default`` (shown in the help) or ``required=False``."""
    types = {
        "file": click.Path(dir_okay=False, path_type=Path),
        "folder": click.Path(file_okay=False, path_type=Path),
        "either": click.Path(path_type=Path),
    }
    extra: dict[str, Any] = {"default": default, "show_default": True} if default else {}
    return click.option(
        "-o",
        "--output",
        type=types[writes],
        required=default is None if required is None else required,
        metavar=metavar,
        help=help,
        **extra,
    )


def force_option(help: str = "Overwrite existing outputs.") -> Decorator:
    """``--force``: replace outputs that exist (without it the command refuses, in one line)."""
    return click.option("--force", is_flag=True, help=help)


def preview_option(drawn: str, metavar: str | None = None) -> Decorator:
    """``--preview FILE``: also write an mp4 with ``drawn`` drawn over the video."""
    return click.option(
        "--preview",
        type=click.Path(dir_okay=False, path_type=Path),
        metavar=metavar,
        help=f"Also write an mp4 with {drawn} drawn over the video.",
    )
