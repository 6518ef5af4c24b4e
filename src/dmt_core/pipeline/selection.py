"""Plugin selection: from plain values to a run's plugins, configuration and output settings.

This is the one place where a config file's tables, ``-O`` options, ``--mask`` / ``--masks`` /
``--masker`` and the defaults are combined; ``dmt run``, ``dmt batch``, the other commands and
library users all call it. Values have the shape of a ``--config`` TOML file::

    {"tracker": {"name": "lk", "points": 4000},      # a plugin and its options
     "exporter": {"names": ["svg", "lottie"], "lottie": {"precision": 2}},
     "run": {"strokes": 32, "weights": {"consistency": 0}},   # RunConfig fields
     "output": {"placement": "video"}}                        # OutputSettings fields

Two layers of them: ``config`` (a file: scalars beside ``name`` configure that plugin only, and
tables of plugins not chosen are ignored, as a file may serve several commands) and ``given``
(what the user typed, which wins; options for a plugin not chosen are refused). Plugins not
chosen anywhere are :data:`~dmt_core.pipeline.run_plugins.DEFAULT_PLUGINS`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dmt_core.errors import ConfigTableError, OptionError
from dmt_core.pipeline.presets import beneath, quality_of
from dmt_core.pipeline.run_plugins import DEFAULT_EXPORTERS, DEFAULT_PLUGINS, Plugins, create_losses
from dmt_core.pipeline.settings import (
    OUTPUT_OWNER,
    RUN_TYPES,
    SETTINGS_TABLES,
    OutputSettings,
    RunConfig,
)
from dmt_core.plugin.interfaces import PLUGIN_TYPES
from dmt_core.plugin.options import build_options, convert_options


@dataclass(frozen=True)
class Selection:
    """What :func:`select` returns: everything :func:`dmt_core.pipeline.run` needs besides the
    video, the output folder and the tracks."""

    plugins: Plugins
    config: RunConfig
    output: OutputSettings


@dataclass
class Choices:
    """The plugins and options asked for, before any is created (see the module docstring).

    Attributes:
        types: the plugin types the caller uses; options for another type are refused.
        names: type -> the chosen names (several for exporters).
        config_options, given_options: scope (``"type"`` for every chosen plugin of the type,
            ``"type.name"`` for one) -> key -> value, from the two layers.
        config_settings, given_settings: table (``"run"``, ``"output"``) -> its values, from
            the two layers.
    """

    types: tuple[str, ...] = PLUGIN_TYPES
    names: dict[str, list[str]] = field(default_factory=dict)
    config_options: dict[str, dict[str, Any]] = field(default_factory=dict)
    given_options: dict[str, dict[str, Any]] = field(default_factory=dict)
    config_settings: dict[str, dict[str, Any]] = field(default_factory=dict)
    given_settings: dict[str, dict[str, Any]] = field(default_factory=dict)
    #: The settings last built, by the layers they were built from: a command asks for them
    #: more than once (to name a bad flag before the progress display, then to run).
    _built: dict[str, tuple[str, Any]] = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def from_values(
        cls,
        given: Mapping[str, Any] | None = None,
        config: Mapping[str, Any] | None = None,
        types: Sequence[str] = PLUGIN_TYPES,
    ) -> Choices:
        """Choices from the two layers of TOML-shaped values (``given`` wins), over the
        preset their ``[run]`` tables' ``quality`` names (:mod:`~dmt_core.pipeline.presets`).

        Raises:
            OptionError: an unknown table, or a table that is not a table.
        """
        given, config = given or {}, config or {}
        choices = cls(types=tuple(types))
        choices._apply(beneath(quality_of(config, given), config), given=False)
        choices._apply(given, given=True)
        return choices

    def _apply(self, values: Mapping[str, Any], given: bool) -> None:
        where = "" if given else "config "
        for table, content in values.items():
            if table not in (*PLUGIN_TYPES, *SETTINGS_TABLES):
                known = ", ".join((*PLUGIN_TYPES, *SETTINGS_TABLES))
                raise OptionError(f"{where}unknown table [{table}]; tables: {known}")
            if not isinstance(content, Mapping):
                raise OptionError(f"{where}[{table}] must be a table")
            if table in SETTINGS_TABLES:
                layer = self.given_settings if given else self.config_settings
                layer.setdefault(table, {}).update(content)
                continue
            if given and table not in self.types:
                raise OptionError(
                    f"this command uses no {table}; it takes options for {', '.join(self.types)}"
                )
            self._apply_plugin_table(table, content, given)

    def _apply_plugin_table(self, kind: str, table: Mapping[str, Any], given: bool) -> None:
        layer = self.given_options if given else self.config_options
        named = table.get("name")
        # A file's scalars beside `name` configure that plugin only, so choosing another one
        # on the command line does not inherit options it may not have.
        scalar_scope = f"{kind}.{named}" if isinstance(named, str) and not given else kind
        for key, value in table.items():
            if key == "name" and isinstance(value, str):
                self.names[kind] = [value]
            elif key == "names" and kind == "exporter" and isinstance(value, list | tuple):
                self.names[kind] = [str(v) for v in value]
            elif isinstance(value, Mapping):
                layer.setdefault(f"{kind}.{key}", {}).update(value)
            else:
                layer.setdefault(scalar_scope, {})[key] = value

    def use_masks(self, mask: Path | None, folder: Path | None, frame_count: int) -> None:
        """``--mask FILE`` / ``--masks DIR``, with the same meaning in every command: a folder
        with one image per frame is read as it is (masker ``files``); one mask, or a folder
        holding masks of some frames named by frame number, is propagated (``propagate``), or
        given to the masker chosen with ``--masker`` where it takes keyframes itself (its
        options have ``first`` and ``folder``, as ``sam``'s).

        Raises:
            OptionError: both given, or another masker chosen as well.
        """
        from dmt_core.data.video import list_images

        if mask is None and folder is None:
            return
        if mask is not None and folder is not None:
            raise OptionError("give --mask FILE or --masks DIR, not both")
        name, key, value = "propagate", "first", mask
        if folder is not None:
            complete = folder.is_dir() and len(list_images(folder)) == frame_count
            name, key, value = ("files" if complete else "propagate"), "folder", folder
        chosen = self.names.get("masker", [name])
        if chosen != [name] and self._takes("masker", chosen, key):
            name = chosen[0]  # a masker of keyframes of its own (``sam``) takes them
        elif chosen != [name]:
            raise OptionError(
                f"--mask/--masks choose the masker ({name!r}); they cannot be combined with "
                f"--masker {chosen[0]}"
            )
        self.names["masker"] = [name]
        self.given_options.setdefault(f"masker.{name}", {}).setdefault(key, str(value))

    def _takes(self, kind: str, names: list[str], key: str) -> bool:
        """Whether the one plugin ``names`` holds has option ``key``."""
        from dmt_core.plugin.registry import default_registry

        if len(names) != 1:
            return False
        cls = default_registry().plugin_class(kind, names[0])
        return key in getattr(cls.Options, "__dataclass_fields__", {})

    def chosen(self, kind: str, default: str | Sequence[str] | None = None) -> list[str]:
        """The names chosen for ``kind``, else ``default``, else the kind's default plugin."""
        if kind in self.names:
            return list(self.names[kind])
        if default is None:
            default = DEFAULT_PLUGINS.get(kind, DEFAULT_EXPORTERS if kind == "exporter" else ())
        return [default] if isinstance(default, str) else list(default)

    def check(self, kinds: Sequence[str] | None = None, masks_given: bool = False) -> None:
        """Every chosen (or default) plugin of ``kinds`` exists and takes the options given,
        without creating any: usage mistakes come before any input is read. With
        ``masks_given`` (``--mask``/``--masks``, which choose the masker once the clip is
        open: :meth:`use_masks`) the masker is left out; creating it checks its options."""
        for kind in kinds or self.types:
            if not (masks_given and kind == "masker"):
                self._resolved(kind, self.chosen(kind))

    def create(self, kind: str, default: str | Sequence[str] | None = None) -> list[Any]:
        """Instances of the chosen plugins of ``kind``, with their options.

        Raises:
            UnknownPluginError, OptionError: an unknown name or option key, or a bad value.
            PluginError: a plugin that fails to import.
        """
        return [cls(options) for cls, options in self._resolved(kind, self.chosen(kind, default))]

    def create_one(self, kind: str, default: str | None = None) -> Any:
        """The single plugin of ``kind``: the chosen one, else ``default``, else the default."""
        return self.create(kind, default)[0]

    def create_if_chosen(self, kind: str) -> Any:
        """The single plugin of ``kind`` if one was chosen (option, config, --masks), else
        None."""
        return self.create_one(kind) if kind in self.names else None

    def _resolved(self, kind: str, names: list[str]) -> list[tuple[type, Any]]:
        """(class, its Options built from the layers) per chosen plugin, every key checked;
        once per names and layers (``dmt run`` checks its plugins before the progress display,
        then creates them)."""
        mine = [
            {scope: values for scope, values in layer.items() if scope.partition(".")[0] == kind}
            for layer in (self.config_options, self.given_options)
        ]  # what this kind's options depend on: its own tables only
        return self._once(f"{kind} plugins", (names, mine), lambda: self._resolve(kind, names))

    def _resolve(self, kind: str, names: list[str]) -> list[tuple[type, Any]]:
        from dmt_core.plugin.registry import default_registry

        registry = default_registry()
        layers = (self.config_options, self.given_options)  # later layers win
        resolved, fields = [], []
        for name in names:
            cls = registry.plugin_class(kind, name)
            known = set(getattr(cls.Options, "__dataclass_fields__", {}))
            values: dict[str, Any] = {}
            for layer in layers:
                # With several plugins of a type, a shared key goes to those that have it.
                shared = layer.get(kind, {})
                values.update({k: v for k, v in shared.items() if len(names) == 1 or k in known})
                values.update(layer.get(f"{kind}.{name}", {}))
            resolved.append((cls, build_options(cls.Options, values, f"{kind} {name!r}")))
            fields.append(known)
        for layer in layers:
            for key in layer.get(kind, {}):
                if len(names) > 1 and not any(key in f for f in fields):
                    raise OptionError(
                        f"no chosen {kind} ({', '.join(names)}) has option {key!r} "
                        "(see `dmt plugins`)"
                    )
        for scope in self.given_options:
            head, _, name = scope.partition(".")
            if head == kind and name and name not in names:
                raise OptionError(
                    f"options given for {kind} {name!r}, which is not selected "
                    f"(selected: {', '.join(names) or 'none'})"
                )
        return resolved

    def run_config(self) -> RunConfig:
        """The ``[run]`` settings: declared defaults < the config layer < the given layer.

        Raises:
            OptionError: with ``key`` set where the given layer's value is at fault.
            ConfigTableError: the config layer's value is at fault.
        """
        config_layer = self.config_settings.get("run", {})
        given_layer = self.given_settings.get("run", {})

        def build() -> RunConfig:
            try:
                RunConfig.layered_values(config_layer)  # the file's own values: its errors
            except OptionError as error:
                raise ConfigTableError(f"config [run]: {error}") from None
            try:
                return RunConfig.from_values(config_layer, given_layer)  # the one construction
            except OptionError as error:
                if error.key is None:  # a combination of settings: the file's alone?
                    self._refuse_config_combination(config_layer)
                raise

        return self._once("run", (config_layer, given_layer), build)

    def output_settings(self) -> OutputSettings:
        """The ``[output]`` settings, layered as :meth:`run_config`."""
        config_layer = self.config_settings.get("output", {})
        given_layer = self.given_settings.get("output", {})

        def build() -> OutputSettings:
            try:
                convert_options(OutputSettings, config_layer, OUTPUT_OWNER)
            except OptionError as error:
                raise ConfigTableError(f"config [output]: {error}") from None
            return build_options(OutputSettings, {**config_layer, **given_layer}, OUTPUT_OWNER)

        return self._once("output", (config_layer, given_layer), build)

    @staticmethod
    def _refuse_config_combination(config_layer: Mapping[str, Any]) -> None:
        """A ConfigTableError where the ``[run]`` table's settings cannot go together on their
        own (looked at only when the run's settings failed so: a run constructs them once)."""
        try:
            RunConfig.from_values(config_layer)
        except OptionError as error:
            raise ConfigTableError(f"config [run]: {error}") from None

    def _once(self, table: str, layers: tuple[Any, ...], build: Callable[[], Any]) -> Any:
        """``build()``, unless the settings of ``table`` were built from these ``layers``."""
        key = repr(layers)
        if table not in self._built or self._built[table][0] != key:
            self._built[table] = (key, build())
        return self._built[table][1]

    def plugins(self, config: RunConfig) -> Plugins:
        """The run's plugins: the chosen (or default) single plugins, the exporters, and one
        loss per non-zero weight.

        Raises:
            UnknownPluginError: an unknown name, or a weight for a loss no plugin provides.
        """
        from dmt_core.errors import UnknownPluginError
        from dmt_core.plugin.registry import default_registry

        registry = default_registry()
        unknown = [name for name in config.weights if name not in registry.names("loss")]
        if unknown:
            raise UnknownPluginError("loss", unknown[0], registry.names("loss"))
        singles = {kind: self.create_one(kind) for kind in DEFAULT_PLUGINS}
        return Plugins(
            **singles,
            exporters=tuple(self.create("exporter")),
            losses=create_losses(config.weights, registry),
        )


def select(
    given: Mapping[str, Any] | None = None,
    config: Mapping[str, Any] | None = None,
    *,
    frame_count: int | None = None,
    mask: Path | None = None,
    masks: Path | None = None,
) -> Selection:
    """A run's plugins, configuration and output settings from plain values.

    Args:
        given: TOML-shaped values the user gave (they win; see the module docstring).
        config: TOML-shaped values of a config file.
        frame_count: the clip's frame count, needed to read ``masks`` (a folder of every
            frame's masks, or some frames' to propagate).
        mask, masks: ``--mask FILE`` / ``--masks DIR`` (see :meth:`Choices.use_masks`).

    Raises:
        OptionError, UnknownPluginError: a usage mistake (unknown name, key or value).
        PluginError: a plugin that fails to import.
    """
    choices = Choices.from_values(given, config, RUN_TYPES)
    if mask is not None or masks is not None:
        if masks is not None and frame_count is None:
            raise ValueError("select(masks=...) needs frame_count")
        choices.use_masks(mask, masks, frame_count or 0)
    run_config = choices.run_config()
    return Selection(choices.plugins(run_config), run_config, choices.output_settings())
