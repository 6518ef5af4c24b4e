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

Later sources win: defaults < config file < ``-O`` (or the command's own options). Plugins
not chosen anywhere are :data:`dmt_core.pipeline.plugins.DEFAULT_PLUGINS`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import click

from dmt_core.errors import DmtError, OptionError, PluginError, UnknownPluginError
from dmt_core.interfaces import PLUGIN_TYPES
from dmt_core.registry import default_registry
from dmt_core.video import list_images

F = TypeVar("F", bound=Callable[..., Any])

SINGLE_TYPES = ("tracker", "encoder", "rasterizer", "masker")
#: Config-file tables that are not plugin types: settings of a command.
SETTINGS_TABLES = ("run",)


def mask_options(function: F) -> F:
    """``--mask FILE`` and ``--masks DIR`` (see :meth:`PluginSelection.use_masks`)."""
    function = click.option(
        "--masks",
        type=click.Path(file_okay=False, path_type=Path),
        help="Folder of object masks: one per frame, or some frames' masks named by frame "
        "number (propagated).",
    )(function)
    return click.option(  # type: ignore[no-any-return]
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
        return decorated  # type: ignore[no-any-return]

    return decorate


@dataclass
class PluginSelection:
    """The plugins and options a command line asked for."""

    names: dict[str, list[str]] = field(default_factory=dict)
    # Scope ("type" for every chosen plugin of the type, "type.name" for one) -> key -> value.
    config_options: dict[str, dict[str, Any]] = field(default_factory=dict)
    cli_options: dict[str, dict[str, Any]] = field(default_factory=dict)
    types: tuple[str, ...] = PLUGIN_TYPES
    #: The config file's ``[run]`` table (RunConfig fields), for the commands that take it.
    run_values: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_params(
        cls, params: Mapping[str, Any], types: Sequence[str] = PLUGIN_TYPES
    ) -> PluginSelection:
        """Build from a click command's parameters (as produced by :func:`plugin_options`).

        Args:
            types: the plugin types the command uses; ``-O`` for any other type is an error
                (a config file may hold tables for other commands, which are ignored).
        """
        selection = cls(types=tuple(types))
        config = params.get("config_file")
        if config is not None:
            selection._apply_config(Path(config))
        for plugin_type in PLUGIN_TYPES:
            given = params.get(plugin_type)
            if given:
                selection.names[plugin_type] = list(given) if plugin_type == "exporter" else [given]
        for text in params.get("plugin_option") or ():
            selection._apply_option(text)
        return selection

    def _apply_config(self, path: Path) -> None:
        from dmt_core.text_files import read_toml

        try:
            data = read_toml(path, repr(str(path)))
        except DmtError as error:
            raise click.BadParameter(str(error), param_hint="--config") from None
        for plugin_type, table in data.items():
            if plugin_type not in (*PLUGIN_TYPES, *SETTINGS_TABLES):
                raise click.BadParameter(
                    f"{str(path)!r}: unknown table [{plugin_type}]; "
                    f"tables: {', '.join((*PLUGIN_TYPES, *SETTINGS_TABLES))}",
                    param_hint="--config",
                )
            if not isinstance(table, dict):
                raise click.BadParameter(
                    f"{str(path)!r}: {plugin_type} must be a table", param_hint="--config"
                )
            if plugin_type == "run":
                self.run_values.update(table)
                continue
            named = table.get("name")
            # Scalars beside `name` configure that plugin only, so choosing another one on the
            # command line does not inherit options it may not have.
            scalar_scope = f"{plugin_type}.{named}" if isinstance(named, str) else plugin_type
            for key, value in table.items():
                if key == "name" and isinstance(value, str):
                    self.names[plugin_type] = [value]
                elif key == "names" and plugin_type == "exporter" and isinstance(value, list):
                    self.names[plugin_type] = [str(v) for v in value]
                elif isinstance(value, dict):
                    self.config_options.setdefault(f"{plugin_type}.{key}", {}).update(value)
                else:
                    self.config_options.setdefault(scalar_scope, {})[key] = value

    def _apply_option(self, text: str) -> None:
        target, sep, value = text.partition("=")
        parts = target.strip().split(".")
        if not sep or len(parts) not in (2, 3) or not all(parts):
            raise click.BadParameter(
                f"{text!r} is not TYPE.KEY=VALUE (e.g. exporter.precision=2)",
                param_hint="-O/--option",
            )
        if parts[0] not in PLUGIN_TYPES:
            raise click.BadParameter(
                f"{text!r}: unknown plugin type {parts[0]!r}; types: {', '.join(PLUGIN_TYPES)}",
                param_hint="-O/--option",
            )
        if parts[0] not in self.types:
            raise click.BadParameter(
                f"{text!r}: this command uses no {parts[0]}; it takes options for "
                f"{', '.join(self.types)}",
                param_hint="-O/--option",
            )
        scope = ".".join(parts[:-1])
        self.cli_options.setdefault(scope, {})[parts[-1]] = value

    def use_masks(self, mask: Path | None, folder: Path | None, frame_count: int) -> None:
        """``--mask FILE`` / ``--masks DIR``, with the same meaning in every command: a folder
        with one image per frame is read as it is (masker ``files``); one mask, or a folder
        holding masks of some frames named by frame number, is propagated to every frame
        (masker ``propagate``).

        Raises:
            click.UsageError: both given, or another masker chosen as well.
        """
        if mask is None and folder is None:
            return
        if mask is not None and folder is not None:
            raise click.UsageError("give --mask FILE or --masks DIR, not both")
        name, key, value = "propagate", "first", mask
        if folder is not None:
            complete = folder.is_dir() and len(list_images(folder)) == frame_count
            name, key, value = ("files" if complete else "propagate"), "folder", folder
        chosen = self.names.get("masker", [name])
        if chosen != [name]:
            raise click.UsageError(
                f"--mask/--masks choose the masker ({name!r}); they cannot be combined with "
                f"--masker {chosen[0]}"
            )
        self.names["masker"] = [name]
        self.cli_options.setdefault(f"masker.{name}", {}).setdefault(key, str(value))

    def chosen(self, plugin_type: str, default: str | Sequence[str] | None) -> list[str]:
        """The names chosen for ``plugin_type``, else ``default``."""
        if plugin_type in self.names:
            return list(self.names[plugin_type])
        if default is None:
            return []
        return [default] if isinstance(default, str) else list(default)

    def create(self, plugin_type: str, default: str | Sequence[str] | None = None) -> list[Any]:
        """Instantiate the chosen plugins of ``plugin_type`` with their options.

        Raises:
            click.UsageError: unknown name, unknown option key or bad value (exit code 2).
        """
        names = self.chosen(plugin_type, default)
        registry = default_registry()
        layers = (self.config_options, self.cli_options)  # later layers win
        instances = []
        for name in names:
            try:
                cls = registry.plugin_class(plugin_type, name)
                known = set(getattr(cls.Options, "__dataclass_fields__", {}))
                values: dict[str, Any] = {}
                for layer in layers:
                    # With several plugins of a type, a shared key goes to those that have it.
                    shared = layer.get(plugin_type, {})
                    values.update(
                        {k: v for k, v in shared.items() if len(names) == 1 or k in known}
                    )
                    values.update(layer.get(f"{plugin_type}.{name}", {}))
                instances.append(registry.create(plugin_type, name, values))
            except (UnknownPluginError, OptionError) as error:
                raise click.UsageError(str(error)) from None
            except PluginError as error:
                raise click.ClickException(str(error)) from None
        fields = [set(getattr(i.options, "__dataclass_fields__", {})) for i in instances]
        for layer in layers:
            for key in layer.get(plugin_type, {}):
                if len(names) > 1 and not any(key in f for f in fields):
                    raise click.UsageError(
                        f"no chosen {plugin_type} ({', '.join(names)}) has option {key!r} "
                        "(see `dmt plugins`)"
                    )
        for scope in self.cli_options:
            head, _, name = scope.partition(".")
            if head == plugin_type and name and name not in names:
                raise click.UsageError(
                    f"options given for {plugin_type} {name!r}, which is not selected "
                    f"(selected: {', '.join(names) or 'none'})"
                )
        return instances

    def create_if_chosen(self, plugin_type: str) -> Any:
        """The single plugin of ``plugin_type`` if one was chosen (option, config, --masks),
        else None."""
        return self.create_one(plugin_type) if plugin_type in self.names else None

    def create_one(self, plugin_type: str, default: str | None = None) -> Any:
        """Instantiate the single plugin of ``plugin_type``: the chosen one, else ``default``,
        else the type's entry in :data:`DEFAULT_PLUGINS`."""
        from dmt_core.pipeline.plugins import DEFAULT_PLUGINS

        instances = self.create(plugin_type, default or DEFAULT_PLUGINS[plugin_type])
        return instances[0]
