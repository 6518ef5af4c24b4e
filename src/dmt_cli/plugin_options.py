"""Choosing plugins and their options on the command line, shared by every command.

``--tracker NAME`` (and ``--encoder``, ``--rasterizer``, ``--masker``; ``--exporter`` repeats)
picks a plugin; ``-O TYPE.KEY=VALUE`` or ``-O TYPE.NAME.KEY=VALUE`` sets one of its options;
``--config FILE.toml`` holds the same in one table per type::

    [tracker]
    name = "lk"          # the plugin to use (a command-line --tracker wins)
    points = 4000        # options for lk only

    [exporter]
    names = ["svg", "lottie"]
    [exporter.lottie]    # options for one exporter of several
    precision = 2

    [run]                # dmt run / dmt demo settings: any RunConfig field
    strokes = 32
    weights = { consistency = 0 }

    [output]             # how dmt run writes its folder: any OutputSettings field
    placement = "video"

Later sources win: defaults < config file < ``-O`` (or the command's own options). Plugins
not chosen anywhere are :data:`dmt_core.pipeline.settings.run_plugins.DEFAULT_PLUGINS`. The
combining is the core's (:mod:`dmt_core.pipeline.settings.selection`), and so is the reading of the
values (:func:`~dmt_core.pipeline.settings.vocabulary.run_values`, which reads batch manifests too);
this module only hands it click's parameters as (long name, value) pairs.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import click

from dmt_core.errors import DmtError, OptionError
from dmt_core.pipeline.settings.selection import (
    COMMAND_LINE,
    Layer,
    MaskInput,
    PluginSelection,
    file_layers,
    resolve_plugins,
)
from dmt_core.pipeline.settings.vocabulary import RunValues, run_values
from dmt_core.plugin.interfaces import PLUGIN_TYPES
from dmt_core.plugin.registry import default_registry

F = TypeVar("F", bound=Callable[..., Any])


def mask_options(function: F) -> F:
    """``--mask FILE`` and ``--masks DIR``
    (:class:`~dmt_core.pipeline.settings.selection.MaskInput`), ``--box`` and ``--point`` (the
    ``select`` masker)."""
    function = click.option(
        "--point",
        multiple=True,
        metavar="+X,Y|-X,Y",
        help="A click on the box's frame: +X,Y on the object, -X,Y off it (repeatable).",
    )(function)
    function = click.option(
        "--box",
        metavar="X0,Y0,X1,Y1[@FRAME]",
        help="The object's box in pixels, on the first frame used or on FRAME: the object "
        "is segmented there (masker 'select') and propagated.",
    )(function)
    function = click.option(
        "--masks",
        type=click.Path(file_okay=False, path_type=Path),
        help="Folder of object masks: one per frame, or some frames' masks named by frame "
        "number (propagated).",
    )(function)
    return click.option(
        "--mask",
        type=click.Path(dir_okay=False, path_type=Path),
        help="Object mask of the first frame used, propagated to every frame.",
    )(function)


class PluginOption(click.Option):
    """``--TYPE NAME``: its help ends with the default (where the command has one) and the
    names installed now, read from the registry when the help is shown (never at import)."""

    def __init__(self, *args: Any, plugin_type: str, shown_default: str = "", **kwargs: Any):
        super().__init__(*args, **kwargs)
        self.plugin_type = plugin_type
        self.shown_default = shown_default

    def get_help_record(self, ctx: click.Context) -> tuple[str, str] | None:
        record = super().get_help_record(ctx)
        if record is None:
            return None
        try:
            names = ", ".join(default_registry().names(self.plugin_type))
        except DmtError:  # a broken plugin under DMT_STRICT_PLUGINS: help still shows
            names = f"see `dmt plugins --type {self.plugin_type}`"
        default = f"default: {self.shown_default}; " if self.shown_default else ""
        return record[0], f"{record[1]} [{default}one of: {names}]"


def plugin_options(*types: str, defaults: Mapping[str, str] | None = None) -> Callable[[F], F]:
    """Add ``--TYPE`` for each type in ``types``, plus ``-O/--option`` and ``--config``;
    ``defaults`` (type -> what the command uses unchosen) is shown in the help."""
    shown = dict(defaults or {})

    def decorate(function: F) -> F:
        decorated: Any = function
        decorated = click.option(
            "--config",
            "config_file",
            type=click.Path(dir_okay=False, path_type=Path),
            help="TOML file with one table per plugin type (plugin names and options).",
        )(decorated)
        decorated = click.option(
            "-O",
            "--option",
            "plugin_option",
            multiple=True,
            metavar="TYPE.KEY=VALUE",
            help="Set a plugin option, e.g. -O exporter.precision=2 (repeatable; "
            "TYPE.NAME.KEY=VALUE targets one of several exporters).",
        )(decorated)
        for plugin_type in reversed(types):
            many = plugin_type == "exporter"
            decorated = click.option(
                f"--{plugin_type}",
                plugin_type,
                cls=PluginOption,
                plugin_type=plugin_type,
                shown_default=shown.get(plugin_type, ""),
                multiple=many,
                metavar="NAME",
                default=None,
                help="Output format (repeatable)." if many else f"The {plugin_type} plugin.",
            )(decorated)
        return decorated

    return decorate


def plugin_selection(
    params: dict[str, Any], types: Sequence[str], masks: MaskInput | None = None
) -> PluginSelection:
    """The plugins a command line asked for (:func:`plugin_options`' parameters, ``--box``
    and ``--point``): read as ``dmt run``'s vocabulary
    (:func:`~dmt_core.pipeline.settings.vocabulary.run_values`) over the ``--config`` file's tables.

    Args:
        types: the plugin types the command uses; ``-O`` for any other type is an error (a
            config file may hold tables for other commands, which are ignored).
        masks: ``--mask`` / ``--masks``, which choose the masker once the clip is open.
    """
    pairs = [(kind, params[kind]) for kind in PLUGIN_TYPES if params.get(kind)]
    pairs += [(name, params[key]) for key, name in PLUGIN_WORDS.items() if params.get(key)]
    given = command_line_values(pairs, types).given
    config_path = params.get("config_file")
    try:
        return resolve_plugins(command_layers(given, config_path), types, masks)
    except OptionError as error:
        raise usage_error(error, config_path) from None


#: click's parameter names of :func:`plugin_options` and :func:`mask_options` -> the
#: vocabulary's long names.
PLUGIN_WORDS = {"plugin_option": "option", "box": "box", "point": "point"}


def command_line_values(
    pairs: Sequence[tuple[str, Any]], types: Sequence[str] = PLUGIN_TYPES
) -> RunValues:
    """``run_values`` of the command line's (long name, value) pairs, a mistake named by its
    flag."""
    try:
        return run_values(pairs, types)
    except OptionError as error:
        hint = "-O/--option" if error.key == "option" else f"--{error.key}"
        raise click.BadParameter(str(error), param_hint=hint) from None


def command_layers(
    given: Mapping[str, Any],
    config_path: Path | None,
    layered: Callable[..., tuple[Layer, ...]] = file_layers,
) -> tuple[Layer, ...]:
    """The command line's ``given`` values over the ``--config`` file's tables, as
    ``layered`` (:func:`~dmt_core.pipeline.settings.selection.file_layers`, or ``run_layers``
    with the preset beneath) puts them."""
    return layered(given, read_config(config_path), repr(str(config_path)), COMMAND_LINE)


def usage_error(error: OptionError, config_path: Path | None) -> click.UsageError:
    """``error`` named by where it came from: ``-O`` on the command line, the ``--config``
    file, or the options together."""
    if error.source == COMMAND_LINE and error.table in PLUGIN_TYPES:
        return click.BadParameter(str(error), param_hint="-O/--option")
    if config_path is not None and error.source not in (None, COMMAND_LINE):
        return click.BadParameter(error.located(), param_hint="--config")
    return click.UsageError(error.located())


def mask_input(mask: Path | None, masks: Path | None) -> MaskInput:
    """``--mask`` / ``--masks`` (refused together)."""
    try:
        return MaskInput(mask, masks)
    except OptionError as error:
        raise click.UsageError(str(error)) from None


def read_config(path: Path | None) -> dict[str, Any]:
    """The tables of the ``--config`` file ``path`` ({} without one)."""
    if path is None:
        return {}
    from dmt_core.data.text_files import read_toml

    try:
        return read_toml(Path(path), repr(str(path)))
    except DmtError as error:
        raise click.BadParameter(str(error), param_hint="--config") from None
