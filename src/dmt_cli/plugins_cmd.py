"""``dmt plugins``: what is installed, where it comes from, and whether it loads."""

from __future__ import annotations

import contextlib
import dataclasses
import json
from pathlib import Path

import click

from dmt_cli.file_options import output_option
from dmt_core.errors import PluginError
from dmt_core.plugin.interfaces import COMMAND, REGISTERED_KINDS
from dmt_core.plugin.options import describe_options, format_value
from dmt_core.plugin.registry import PluginRecord, default_registry


class PluginsGroup(click.Group):
    """``dmt plugins [NAME] [options]`` lists; ``dmt plugins new ...`` runs a subcommand. A
    first word that is not a subcommand is the NAME to show, wherever the options are."""

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        words = [
            i
            for i, a in enumerate(args)
            if not a.startswith("-") and not (i and args[i - 1] == "--type")
        ]
        if words and args[words[0]] not in self.commands:
            ctx.meta["plugins.name"] = args[words[0]]
            args = args[: words[0]] + args[words[0] + 1 :]
        return super().parse_args(ctx, args)

    def format_usage(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        formatter.write_usage(ctx.command_path, "[NAME] [OPTIONS] | new KIND NAME [-o DIR]")


@click.group(
    cls=PluginsGroup,
    invoke_without_command=True,
    short_help="List plugins and commands: where from, whether they load.",
)
@click.option("--type", "plugin_type", type=click.Choice(REGISTERED_KINDS), help="Only this type.")
@click.option("--json", "as_json", is_flag=True, help="Print a JSON list instead of a table.")
@click.option(
    "--check", is_flag=True, help="Import every plugin now so that its status is verified."
)
@click.pass_context
def plugins(ctx: click.Context, plugin_type: str | None, as_json: bool, check: bool) -> None:
    """List installed plugins: type, name, summary, distribution, version, status.

    With NAME, also show that plugin's options (key, type, default, help). A broken plugin is
    listed as `failed: <reason>`; it never stops dmt from running. `dmt plugins new KIND NAME`
    writes a package to start a plugin from.
    """
    if ctx.invoked_subcommand is None:
        show(ctx.meta.get("plugins.name"), plugin_type, as_json, check)


@plugins.command(name="new")
@click.argument("kind", type=click.Choice(REGISTERED_KINDS), metavar="KIND")
@click.argument("name")
@output_option(
    "Folder to create (default: ./dmt-NAME); it must not exist.", "folder", required=False
)
def new(kind: str, name: str, output: Path | None) -> None:
    """Write a ready plugin package: a working KIND plugin called NAME, its contract test,
    pyproject.toml with the entry point, a README.

    KIND is one of tracker, encoder, rasterizer, exporter, loss, masker, command. Then:
    `pip install -e DIR` and `pytest` in DIR pass as written.
    """
    from dmt_cli.scaffold import new_package

    folder = new_package(kind, name, output)
    click.echo(f"wrote {kind} {name!r} in {folder}: pip install -e {folder}; cd {folder}; pytest")


def show(name: str | None, plugin_type: str | None, as_json: bool, check: bool) -> None:
    """The listing: every plugin, or the one called ``name`` with its options."""
    registry = default_registry()
    if check:
        registry.check()
    elif name:
        # Import only the plugins asked about, so their status (and options) are real.
        for record in registry.records(plugin_type):
            if record.name == name and record.ok:
                with contextlib.suppress(PluginError):
                    registry.plugin_class(record.type, record.name)
    records = [_refused_if_shadowing(r) for r in registry.records(plugin_type)]
    if name is not None:
        records = [r for r in records if r.name == name]
        if not records:
            raise click.UsageError(f"no plugin named {name!r} (see `dmt plugins`)")
    if as_json:
        click.echo(json.dumps([r.as_dict() for r in records], indent=2))
        return
    from rich.console import Console

    console = Console()
    if not console.is_terminal:
        click.echo("\n".join(plain_lines(records)))
    else:
        console.print(_table(records))
    if name is not None:
        for record in records:
            if record.ok and record.type != COMMAND:
                console.print(_options_table(record))


def _refused_if_shadowing(record: PluginRecord) -> PluginRecord:
    """A plugin command named like a builtin is listed as refused: it can never run."""
    from dmt_cli.builtins import shadowing_problem

    problem = shadowing_problem(record.name) if record.type == COMMAND else None
    return dataclasses.replace(record, status=problem) if problem and record.ok else record


def _table(records: list[PluginRecord]) -> object:
    """A compact table: the summary takes what the other columns leave (they never wrap)."""
    from rich import box
    from rich.table import Table

    table = Table(title="dmt plugins", title_justify="left", box=box.SIMPLE_HEAD, expand=True)
    for column in ("type", "name", "status", "from"):
        table.add_column(column, no_wrap=True)
    table.add_column("summary", ratio=1, overflow="fold")
    for r in records:
        status = "[green]ok[/green]" if r.ok else f"[red]{_escape(r.status)}[/red]"
        origin = f"{r.distribution} {r.version}".strip()
        table.add_row(r.type, r.name, status, _escape(origin), _escape(r.summary))
    return table


def plain_lines(records: list[PluginRecord]) -> list[str]:
    """One line per plugin, columns aligned, nothing wrapped: for pipes and files."""
    rows = [("type", "name", "status", "from", "summary")]
    rows += [
        (r.type, r.name, r.status, f"{r.distribution} {r.version}".strip(), r.summary)
        for r in records
    ]
    widths = [max(len(row[i]) for row in rows) for i in range(4)]
    return [
        "  ".join([*(c.ljust(w) for c, w in zip(row, widths, strict=False)), row[4]]).rstrip()
        for row in rows
    ]


def _options_table(record: PluginRecord) -> object:
    from rich.table import Table

    cls = default_registry().plugin_class(record.type, record.name)
    table = Table(title=f"{record.type} {record.name!r} options (-O {record.type}.KEY=VALUE)")
    for column in ("key", "type", "default", "help"):
        table.add_column(column, overflow="fold")
    for info in describe_options(cls.Options):
        default = (
            "(required)" if info.default is dataclasses.MISSING else format_value(info.default)
        )
        table.add_row(info.key, _escape(info.type), _escape(default), _escape(info.help))
    if not table.rows:
        table.add_row("-", "-", "-", "this plugin has no options")
    return table


def _escape(text: str) -> str:
    from rich.markup import escape

    return escape(text)
