"""``dmt run``'s options as plain values: the one vocabulary of its command line, a batch
manifest's columns, the options after ``dmt batch ... --`` and library callers.

An option is named by its long name on the command line, hyphens or underscores alike
(``strokes``, ``lr``, ``weight``, ``cache-targets``, ``fps-out``, ``tracker``, ``exporter``,
``option`` for ``-O``, ``no-consistency``), its value as TOML or a CSV cell gives it (``strokes =
32``, ``weight = ["consistency=0"]``, ``option = "exporter.precision=2"``). :func:`run_values`
turns a sequence of them into the TOML-shaped tables of a layer
(:func:`dmt_core.pipeline.settings.selection.resolve`) and the file options' paths. Later options
replace earlier ones, except the repeatable ones (``exporter``, ``weight``, ``option``), which
add to them, as on a command line. The settings' long names are derived from
:class:`~dmt_core.pipeline.settings.run_config.RunConfig`'s and
:class:`~dmt_core.pipeline.settings.run_config.OutputSettings`' declarations.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, get_origin

from dmt_core.errors import OptionError
from dmt_core.pipeline.settings.run_config import RUN_TYPES, OutputSettings, RunConfig
from dmt_core.plugin.interfaces import PLUGIN_TYPES
from dmt_core.plugin.options import convert

#: Options whose values are files or folders (the clip, its masks, tracks and a config file).
PATH_OPTIONS = ("video", "mask", "masks", "tracks", "config")


@dataclass(frozen=True)
class Shorthand:
    """A flag that stands for another option with a value: ``no-consistency`` is ``weight
    consistency=0`` (given where the flag is, so a repeatable option adds it)."""

    flag: str
    option: str
    value: str

    @property
    def help(self) -> str:
        return f"Shorthand for --{self.option} {self.value}."


#: ``dmt run``'s shorthand flags (the CLI's options are made from these).
SHORTHANDS = (
    Shorthand("no-consistency", "weight", "consistency=0"),
    Shorthand("no-motion-map", "motion-weight", "0"),
)


@dataclass(frozen=True)
class RunValues:
    """What :func:`run_values` returns.

    Attributes:
        given: TOML-shaped tables (``{"run": {...}, "tracker": {"name": ...}, ...}``).
        paths: file option -> its path as given (``video``, ``mask``, ``masks``, ``tracks``,
            ``config``), not resolved.
    """

    given: dict[str, Any] = field(default_factory=dict)
    paths: dict[str, Path] = field(default_factory=dict)


def settings_flags() -> dict[str, tuple[str, str, Any]]:
    """Long name -> (table, field, its type) for every ``[run]`` and ``[output]`` field."""

    flags = {}
    for table, settings in (("run", RunConfig), ("output", OutputSettings)):
        hints = typing.get_type_hints(settings)
        for f in dataclasses.fields(settings):
            flags[flag_name(f)] = (table, f.name, hints[f.name])
    return flags


def flag_name(settings_field: dataclasses.Field[Any]) -> str:
    """A settings field's long name: its declared ``flag`` or the field's name, hyphenated."""
    flag = settings_field.metadata.get("flag") or settings_field.name.replace("_", "-")
    return str(flag).removeprefix("--")


def run_values(options: Iterable[tuple[str, Any]], types: Iterable[str] = RUN_TYPES) -> RunValues:
    """The values of ``options`` (long name, value), in order (see the module docstring);
    ``types``: the plugin types the command uses (``option`` for another is refused).

    Raises:
        OptionError: an unknown option, a malformed ``option``, or a value its setting cannot
            take as a table (a ``weight`` that is not ``NAME=W``); its ``key`` is the option's
            long name.
    """
    types = tuple(types)
    flags = settings_flags()
    shorthands = {s.flag: s for s in SHORTHANDS}
    values = RunValues()

    def take(raw_key: str, value: Any) -> None:
        key = raw_key.replace("_", "-")
        if key in PATH_OPTIONS:
            values.paths[key] = Path(str(value)).expanduser()
        elif key in RUN_TYPES:
            _choose(values.given, key, value)
        elif key == "option":
            for text in value if isinstance(value, list | tuple) else [value]:
                put_option(values.given, str(text), types)
        elif key in ("box", "point"):
            texts = value if isinstance(value, list | tuple) else [value]
            select_object(values.given, **{key: [str(t) for t in texts]})
        elif key in shorthands:
            if convert(value, bool):
                put_shorthand(values.given, key)
        elif key in flags:
            table, name, annotation = flags[key]
            _set(values.given, table, name, _value(key, value, annotation), annotation)
        else:
            known = sorted(
                {*PATH_OPTIONS, *RUN_TYPES, "option", "box", "point", *shorthands, *flags}
            )
            raise OptionError(f"unknown dmt run option {raw_key!r}; options: {', '.join(known)}")

    for raw_key, value in options:
        try:
            take(raw_key, value)
        except OptionError as error:
            raise OptionError(str(error), key=error.key or raw_key.replace("_", "-")) from None
    return values


def put_shorthand(given: dict[str, Any], flag: str) -> None:
    """Shorthand ``flag`` (one of :data:`SHORTHANDS`, e.g. ``no-consistency``) into ``given``'s
    tables as the setting it stands for: merged over a mapping's values given beside it,
    replacing any other setting's value (the shorthand wins)."""
    shorthand = next(s for s in SHORTHANDS if s.flag == flag)
    table, name, annotation = settings_flags()[shorthand.option]
    _set(given, table, name, _value(shorthand.option, shorthand.value, annotation), annotation)


def _value(key: str, value: Any, annotation: Any) -> Any:
    """A mapping setting as a dict (so repeated ones merge); any other value as given (its
    setting converts and checks it)."""
    if get_origin(annotation) is not dict:
        return value
    try:
        return convert(value, annotation)
    except (TypeError, ValueError) as error:
        raise OptionError(f"option {key!r}: {error}", key=key) from None


def _set(given: dict[str, Any], table: str, key: str, value: Any, annotation: Any) -> None:
    content = given.setdefault(table, {})
    if get_origin(annotation) is dict and key in content:
        content[key] = {**_value(key, content[key], annotation), **value}
    else:
        content[key] = value


def _choose(given: dict[str, Any], kind: str, value: Any) -> None:
    table = given.setdefault(kind, {})
    if kind != "exporter":
        table["name"] = str(value)
        return
    names = table.setdefault("names", [])
    for name in value if isinstance(value, list | tuple) else [value]:
        if str(name) not in names:
            names.append(str(name))


def select_object(
    given: dict[str, Any], box: list[str] | None = None, point: list[str] | None = None
) -> None:
    """``--box`` and ``--point`` into ``given``: the ``select`` masker with those options (a
    later box replaces an earlier one; points add up).

    Raises:
        OptionError: another masker chosen as well.
    """
    table = given.setdefault("masker", {})
    if table.get("name", "select") != "select":
        raise OptionError(
            f"--box/--point choose the masker ('select'); they cannot be combined with "
            f"--masker {table['name']}"
        )
    table["name"] = "select"
    if box:
        table["box"] = box[-1]
    if point:
        table["points"] = " ".join(filter(None, [table.get("points", ""), *point]))


def put_option(given: dict[str, Any], text: str, types: Iterable[str] = PLUGIN_TYPES) -> None:
    """``TYPE.KEY=VALUE`` or ``TYPE.NAME.KEY=VALUE`` (``-O``) into the tables of ``given``.

    Raises:
        OptionError: not of that form, or a type that is not among ``types``.
    """
    types = tuple(types)
    target, sep, value = text.partition("=")
    parts = target.strip().split(".")
    if not sep or len(parts) not in (2, 3) or not all(parts):
        raise OptionError(f"{text!r} is not TYPE.KEY=VALUE (e.g. exporter.precision=2)")
    if parts[0] not in PLUGIN_TYPES:
        raise OptionError(
            f"{text!r}: unknown plugin type {parts[0]!r}; types: {', '.join(PLUGIN_TYPES)}"
        )
    if parts[0] not in types:
        raise OptionError(
            f"{text!r}: this command uses no {parts[0]}; it takes options for {', '.join(types)}"
        )
    table = given.setdefault(parts[0], {})
    if len(parts) == 3:
        table = table.setdefault(parts[1], {})
    table[parts[-1]] = value
