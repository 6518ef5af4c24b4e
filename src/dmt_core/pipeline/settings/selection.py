"""Resolving what a run uses: from layers of plain values to its plugins, configuration and
output settings, each layer converted once and each setting constructed once.

A :class:`Layer` is one source of values, in the shape of a ``--config`` TOML file::

    {"tracker": {"name": "lk", "points": 4000},      # a plugin and its options
     "exporter": {"names": ["svg", "lottie"], "lottie": {"precision": 2}},
     "run": {"strokes": 32, "weights": {"consistency": 0}},   # RunConfig fields
     "output": {"placement": "video"}}                        # OutputSettings fields

Layers come lowest first and later ones win (:func:`run_layers`: the preset ``quality`` names,
a config file, then what the user gave: a command line, a manifest's row, the studio's form).
A file's layer is lenient: scalars beside ``name`` configure that plugin only, and tables of
plugins not chosen are ignored, as one file may serve several commands. A user's layer is
strict: options for a plugin not chosen are refused. Plugins chosen nowhere are
:data:`~dmt_core.pipeline.settings.run_plugins.DEFAULT_PLUGINS`. ``--mask`` / ``--masks``
(:class:`MaskInput`) choose the masker once the clip's frame count is known
(:meth:`PluginSelection.with_frame_count`).

Every mistake is an :class:`~dmt_core.errors.OptionError` whose ``source``, ``table`` and
``key`` say which layer, table and key were at fault, so a command can name its own flag.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dmt_core.errors import OptionError, UnknownPluginError
from dmt_core.pipeline.settings.presets import PRESETS, quality_of
from dmt_core.pipeline.settings.run_config import (
    HINT,
    OUTPUT_OWNER,
    OWNER,
    RUN_TYPES,
    SETTINGS_TABLES,
    OutputSettings,
    RunConfig,
)
from dmt_core.pipeline.settings.run_plugins import (
    DEFAULT_EXPORTERS,
    DEFAULT_PLUGINS,
    Plugins,
    create_losses,
)
from dmt_core.plugin.interfaces import PLUGIN_TYPES
from dmt_core.plugin.options import construct_options, convert_options

#: How errors name the layer of ``--mask`` / ``--masks``.
MASKS_SOURCE = "--mask/--masks"
#: How errors name the options typed on a command line (the user's layer, unless a caller
#: names its own: a manifest's clip, the studio's page).
COMMAND_LINE = "command line"


@dataclass(frozen=True)
class Layer:
    """One source of values (see the module docstring).

    Attributes:
        source: how errors name it: ``"command line"``, ``"config 'run.toml'"``,
            ``"preset 'draft'"``, ``"batch.toml clip 3"``.
        tables: TOML-shaped values.
        strict: the user's own values (options for a plugin not chosen are refused); False
            for a file's or a preset's.
    """

    source: str
    tables: Mapping[str, Any]
    strict: bool = True


@dataclass(frozen=True)
class MaskInput:
    """``--mask FILE`` / ``--masks DIR``, with the same meaning in every command: a folder
    with one image per frame is read as it is (masker ``files``); one mask, or a folder
    holding masks of some frames named by frame number, is propagated (``propagate``), or
    given to a masker chosen besides that takes keyframes itself (its options have ``first``
    and ``folder``, as ``sam``'s)."""

    mask: Path | None = None
    folder: Path | None = None

    def __post_init__(self) -> None:
        if self.mask is not None and self.folder is not None:
            raise OptionError("give --mask FILE or --masks DIR, not both", source=MASKS_SOURCE)

    @property
    def given(self) -> bool:
        return self.mask is not None or self.folder is not None


@dataclass(frozen=True)
class _Routed:
    """One layer's values sorted by what they set (nothing converted yet).

    Attributes:
        names: type -> the names it chooses.
        options: scope (``"type"``: every chosen plugin of the type; ``"type.name"``: one)
            -> key -> value.
        settings: ``"run"`` / ``"output"`` -> its values.
    """

    layer: Layer
    names: dict[str, tuple[str, ...]] = field(default_factory=dict)
    options: dict[str, dict[str, Any]] = field(default_factory=dict)
    settings: dict[str, dict[str, Any]] = field(default_factory=dict)


def _route(layer: Layer, types: Sequence[str]) -> _Routed:
    routed = _Routed(layer)
    for table, content in layer.tables.items():
        if table not in (*PLUGIN_TYPES, *SETTINGS_TABLES):
            known = ", ".join((*PLUGIN_TYPES, *SETTINGS_TABLES))
            raise _error(layer, table, None, f"unknown table [{table}]; tables: {known}")
        if not isinstance(content, Mapping):
            raise _error(layer, table, None, f"[{table}] must be a table")
        if table in SETTINGS_TABLES:
            routed.settings[table] = dict(content)
        elif table in types:
            _route_plugin_table(routed, table, content)
        elif layer.strict:
            uses = ", ".join(types)
            raise _error(
                layer, table, None, f"this command uses no {table}; it takes options for {uses}"
            )
    return routed


def _route_plugin_table(routed: _Routed, kind: str, table: Mapping[str, Any]) -> None:
    named = table.get("name")
    # A file's scalars beside `name` configure that plugin only, so choosing another one
    # elsewhere does not inherit options it may not have.
    lenient = not routed.layer.strict and isinstance(named, str)
    scalar_scope = f"{kind}.{named}" if lenient else kind
    for key, value in table.items():
        if key == "name" and isinstance(value, str):
            routed.names[kind] = (value,)
        elif key == "names" and kind == "exporter" and isinstance(value, list | tuple):
            routed.names[kind] = tuple(str(v) for v in value)
        elif isinstance(value, Mapping):
            routed.options.setdefault(f"{kind}.{key}", {}).update(value)
        else:
            routed.options.setdefault(scalar_scope, {})[key] = value


def _error(layer: Layer, table: str | None, key: str | None, message: str) -> OptionError:
    return OptionError(message, key=key, source=layer.source, table=table)


def _located(error: OptionError, layer: Layer, table: str) -> OptionError:
    """``error`` (raised converting ``layer``'s ``table``) with its source and table."""
    return OptionError(str(error), key=error.key, source=layer.source, table=table)


@dataclass(frozen=True)
class PluginChoice:
    """The plugins chosen for one type, each with its options built.

    Attributes:
        names: the chosen names (several for exporters).
        built: (class, its Options) per name.
        named: whether a layer chose them (False: the command's defaults).
    """

    names: tuple[str, ...]
    built: tuple[tuple[type, Any], ...]
    named: bool

    def create(self) -> list[Any]:
        return [cls(options) for cls, options in self.built]


@dataclass(frozen=True)
class PluginSelection:
    """Every plugin type a command uses, resolved: names and built options, nothing created.

    Attributes:
        choices: type -> its :class:`PluginChoice` (the masker is missing while ``masks`` wait
            for the frame count).
        masks: the ``--mask`` / ``--masks`` still to choose the masker, or None.
    """

    choices: Mapping[str, PluginChoice]
    masks: MaskInput | None = None
    _routed: tuple[_Routed, ...] = field(default=(), repr=False, compare=False)

    def with_frame_count(self, frame_count: int) -> PluginSelection:
        """The selection with the masker ``masks`` choose for a clip of ``frame_count``
        frames (itself when there are none).

        Raises:
            OptionError: another masker chosen besides that takes no keyframes.
        """
        if self.masks is None:
            return self
        from dmt_core.data.video import list_images

        name, key, value = "propagate", "first", self.masks.mask
        folder = self.masks.folder
        if folder is not None:
            complete = folder.is_dir() and len(list_images(folder)) == frame_count
            name, key, value = ("files" if complete else "propagate"), "folder", folder
        chosen = _chosen_names(self._routed, "masker")
        if chosen is not None and chosen != (name,):
            if not _takes("masker", chosen, key):
                raise OptionError(
                    f"--mask/--masks choose the masker ({name!r}); they cannot be combined "
                    f"with --masker {chosen[0]}",
                    source=MASKS_SOURCE,
                )
            name = chosen[0]  # a masker of keyframes of its own (``sam``) takes them
        masks = Layer(MASKS_SOURCE, {"masker": {"name": name, key: str(value)}})
        # Beneath the user's own layers: a masker option given there wins.
        first_strict = next((i for i, r in enumerate(self._routed) if r.layer.strict), None)
        at = len(self._routed) if first_strict is None else first_strict
        routed = (*self._routed[:at], _route(masks, ("masker",)), *self._routed[at:])
        choice = _resolve_type(routed, "masker")
        return PluginSelection({**self.choices, "masker": choice}, None, self._routed)

    def create(self, kind: str) -> list[Any]:
        """Instances of the chosen plugins of ``kind``, with their options."""
        if kind not in self.choices:
            raise ValueError(f"{kind} is not resolved (masks wait for with_frame_count)")
        return self.choices[kind].create()

    def create_one(self, kind: str) -> Any:
        """The single plugin of ``kind``."""
        return self.create(kind)[0]

    def create_if_chosen(self, kind: str) -> Any:
        """The single plugin of ``kind`` if a layer chose it, else None."""
        return self.create_one(kind) if self.choices[kind].named else None

    def named(self, kind: str) -> bool:
        """Whether a layer chose the plugins of ``kind`` (or masks chose the masker)."""
        return (kind == "masker" and self.masks is not None) or self.choices[kind].named


@dataclass(frozen=True)
class RunSelection:
    """What a run uses besides the clip, the output folder and the tracks: every setting
    constructed once, every plugin's options built once (:func:`resolve`)."""

    config: RunConfig
    output: OutputSettings
    plugins: PluginSelection

    def create_plugins(self, frame_count: int) -> Plugins:
        """The run's plugin instances for a clip of ``frame_count`` frames (which the masks,
        where given, need), and one loss per non-zero weight."""
        from dmt_core.plugin.registry import default_registry

        chosen = self.plugins.with_frame_count(frame_count)
        return Plugins(
            **{kind: chosen.create_one(kind) for kind in DEFAULT_PLUGINS},
            exporters=tuple(chosen.create("exporter")),
            losses=create_losses(self.config.weights, default_registry()),
        )


def file_layers(
    given: Mapping[str, Any],
    config: Mapping[str, Any] | None = None,
    config_source: str = "config",
    given_source: str = COMMAND_LINE,
) -> tuple[Layer, ...]:
    """A config file's tables (where it has any) beneath the user's ``given`` ones."""
    below = (Layer(config_source, config, strict=False),) if config else ()
    return (*below, Layer(given_source, given))


def run_layers(
    given: Mapping[str, Any],
    config: Mapping[str, Any] | None = None,
    config_source: str = "config",
    given_source: str = COMMAND_LINE,
) -> tuple[Layer, ...]:
    """A run's layers: the preset the ``quality`` of ``config`` or ``given`` names beneath
    :func:`file_layers`."""
    quality = quality_of(config or {}, given)
    preset = PRESETS.get(quality, {})
    below = (Layer(f"preset {quality!r}", preset, strict=False),) if preset else ()
    return (*below, *file_layers(given, config, config_source, given_source))


def resolve(layers: Sequence[Layer], masks: MaskInput | None = None) -> RunSelection:
    """A run's settings and plugins from ``layers`` (lowest first; see the module docstring).

    Raises:
        OptionError: a value, key, table or combination that cannot be used, with its
            ``source``, ``table`` and ``key``.
        UnknownPluginError: an unknown plugin name, or a weight for a loss no plugin provides.
        PluginError: a plugin that fails to import.
    """
    routed = tuple(_route(layer, RUN_TYPES) for layer in layers)
    config = _run_config(routed)
    _check_losses(config)
    output = _settings(routed, "output", OutputSettings, OUTPUT_OWNER)
    return RunSelection(config, output, _plugins(routed, RUN_TYPES, masks))


def resolve_plugins(
    layers: Sequence[Layer], types: Sequence[str], masks: MaskInput | None = None
) -> PluginSelection:
    """The plugins of ``types`` from ``layers`` (settings tables are a run's; they are left
    alone here). Raises as :func:`resolve`."""
    return _plugins(tuple(_route(layer, types) for layer in layers), types, masks)


def _run_config(routed: Sequence[_Routed]) -> RunConfig:
    """The ``[run]`` settings: each layer's values converted on their own (so an error names
    its layer), ``weights`` merged over the defaults, then constructed once."""
    converted = [(layer, _converted(layer, "run", RunConfig, OWNER, HINT)) for layer in routed]
    try:
        return construct_options(RunConfig, RunConfig.merged(v for _, v in converted), OWNER)
    except OptionError as error:  # settings that do not go together: whose?
        raise OptionError(str(error), source=_combination_source(converted), table="run") from None


def _combination_source(converted: Sequence[tuple[_Routed, dict[str, Any]]]) -> str | None:
    """The file (or preset) whose ``[run]`` values cannot go together on their own, else None
    (the layers' values together). Looked at only once the settings failed so."""
    files = [(routed.layer, values) for routed, values in converted if not routed.layer.strict]
    setting = [layer for layer, values in files if values]
    try:
        construct_options(RunConfig, RunConfig.merged(v for _, v in files), OWNER)
    except OptionError:
        return setting[-1].source if setting else None
    return None


def _settings(routed: Sequence[_Routed], table: str, cls: type, owner: str) -> Any:
    merged: dict[str, Any] = {}
    for layer in routed:
        merged.update(_converted(layer, table, cls, owner))
    try:
        return construct_options(cls, merged, owner)
    except OptionError as error:
        raise OptionError(str(error), table=table) from None


def _converted(routed: _Routed, table: str, cls: type, owner: str, hint: str = "") -> Any:
    try:
        return convert_options(cls, routed.settings.get(table, {}), owner, *([hint] * bool(hint)))
    except OptionError as error:
        raise _located(error, routed.layer, table) from None


def _check_losses(config: RunConfig) -> None:
    from dmt_core.plugin.registry import default_registry

    known = default_registry().names("loss")
    unknown = [name for name in config.weights if name not in known]
    if unknown:
        raise UnknownPluginError("loss", unknown[0], known)


def _plugins(
    routed: tuple[_Routed, ...], types: Sequence[str], masks: MaskInput | None
) -> PluginSelection:
    waiting = masks is not None and masks.given
    choices = {
        kind: _resolve_type(routed, kind) for kind in types if not (waiting and kind == "masker")
    }
    return PluginSelection(choices, masks if waiting else None, routed)


def _chosen_names(routed: Sequence[_Routed], kind: str) -> tuple[str, ...] | None:
    """The names the last layer that chooses ``kind`` gives, or None."""
    chosen = None
    for layer in routed:
        chosen = layer.names.get(kind, chosen)
    return chosen


def _default_names(kind: str) -> tuple[str, ...]:
    return DEFAULT_EXPORTERS if kind == "exporter" else (DEFAULT_PLUGINS[kind],)


def _resolve_type(routed: Sequence[_Routed], kind: str) -> PluginChoice:
    """``kind``'s chosen (or default) plugins with their options: each layer's converted on
    its own, merged (later layers win), constructed once per plugin."""
    from dmt_core.plugin.registry import default_registry

    chosen = _chosen_names(routed, kind)
    names = chosen if chosen is not None else _default_names(kind)
    registry = default_registry()
    built = []
    fields = []
    for name in names:
        cls = registry.plugin_class(kind, name)
        known = set(getattr(cls.Options, "__dataclass_fields__", {}))
        owner = f"{kind} {name!r}"
        merged: dict[str, Any] = {}
        for layer in routed:
            # With several plugins of a type, a shared key goes to those that have it.
            shared = layer.options.get(kind, {})
            values = {k: v for k, v in shared.items() if len(names) == 1 or k in known}
            values.update(layer.options.get(f"{kind}.{name}", {}))
            try:
                merged.update(convert_options(cls.Options, values, owner))
            except OptionError as error:
                raise _located(error, layer.layer, kind) from None
        try:
            built.append((cls, construct_options(cls.Options, merged, owner)))
        except OptionError as error:
            raise OptionError(str(error), table=kind) from None
        fields.append(known)
    _refuse_unused(routed, kind, names, fields)
    return PluginChoice(tuple(names), tuple(built), named=chosen is not None)


def _refuse_unused(
    routed: Sequence[_Routed], kind: str, names: Sequence[str], fields: Sequence[set[str]]
) -> None:
    """Options no chosen plugin takes: a shared key none of several has (any layer), and a
    user's options for a plugin not chosen."""
    for layer in routed:
        for key in layer.options.get(kind, {}):
            if len(names) > 1 and not any(key in f for f in fields):
                message = (
                    f"no chosen {kind} ({', '.join(names)}) has option {key!r} (see `dmt plugins`)"
                )
                raise _error(layer.layer, kind, key, message)
        if not layer.layer.strict:
            continue
        for scope in layer.options:
            head, _, name = scope.partition(".")
            if head == kind and name and name not in names:
                raise _error(
                    layer.layer,
                    kind,
                    None,
                    f"options given for {kind} {name!r}, which is not selected "
                    f"(selected: {', '.join(names) or 'none'})",
                )


def _takes(kind: str, names: Sequence[str], key: str) -> bool:
    """Whether the one plugin ``names`` holds has option ``key``."""
    from dmt_core.plugin.registry import default_registry

    if len(names) != 1:
        return False
    cls = default_registry().plugin_class(kind, names[0])
    return key in getattr(cls.Options, "__dataclass_fields__", {})
