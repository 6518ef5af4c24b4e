"""Command help in named groups of options, laid out by click's own help formatter.

Why not rich-click: it replaces click's error output with boxed panels (our errors are one
line, tests hold them to it) and restyles every command, plugin commands included; grouping
needs only :meth:`click.Command.format_options`, which click documents for overriding.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import click

#: The group a command's options fall in when no group names them.
OTHER = "Other options"


class GroupedCommand(click.Command):
    """A command whose ``--help`` lists its options under ``groups`` (title -> parameter
    names, in order); options no group names come last under :data:`OTHER`."""

    def __init__(
        self, *args: Any, groups: Mapping[str, Sequence[str]] | None = None, **kwargs: Any
    ) -> None:
        super().__init__(*args, **kwargs)
        self.groups = {title: tuple(names) for title, names in (groups or {}).items()}

    def grouped_params(self, ctx: click.Context) -> dict[str, list[click.Option]]:
        """Title -> the command's options in that group (``--help`` under :data:`OTHER`)."""
        params = {p.name: p for p in self.get_params(ctx) if isinstance(p, click.Option)}
        grouped = {
            title: [params.pop(name) for name in names if name in params]
            for title, names in self.groups.items()
        }
        grouped[OTHER] = list(params.values())
        return {title: found for title, found in grouped.items() if found}

    def format_options(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        for title, params in self.grouped_params(ctx).items():
            records = [r for r in (p.get_help_record(ctx) for p in params) if r is not None]
            with formatter.section(title):
                formatter.write_dl(records)
