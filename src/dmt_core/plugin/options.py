"""Plugin options: frozen dataclasses whose fields document themselves.

A plugin's ``Options`` is a frozen dataclass; each field has a default and help text in its
metadata, written with :func:`option`::

    @dataclass(frozen=True)
    class Options:
        precision: int = option(3, "decimals kept in coordinates", minimum=0)

Values arrive as Python objects (API, TOML) or as strings (``-O exporter.precision=2``); both go
through :func:`build_options`, which converts strings by the field's type and names the plugin,
key and expected type in every error.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import types
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Union, get_args, get_origin

from dmt_core.data.frames import FrameRange
from dmt_core.errors import OptionError

_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"0", "false", "no", "off"}
_NONE = {"none", "null", ""}


def option(
    default: Any,
    help: str,
    *,
    minimum: float | None = None,
    maximum: float | None = None,
    above: float | None = None,
    flag: str | None = None,
) -> Any:
    """Declare an Options field with its default, help text and optional numeric bounds.

    Args:
        default: the value when none is given; a mutable default (a dict) is copied for
            each instance.
        minimum, maximum: inclusive bounds; ``above``: an exclusive lower bound.
        flag: the command-line name where a command derives options from the fields
            (default ``--field-name``).
    """
    metadata = {"help": help, "minimum": minimum, "maximum": maximum, "above": above, "flag": flag}
    if isinstance(default, list | set):
        raise TypeError("option defaults must be immutable (use a tuple)")
    if isinstance(default, dict):
        frozen = dict(default)
        return dataclasses.field(default_factory=lambda: dict(frozen), metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


@dataclass(frozen=True)
class OptionInfo:
    """What ``dmt plugins`` shows about one option."""

    key: str
    type: str
    default: Any
    help: str


@dataclass(frozen=True)
class NoOptions:
    """Options of a plugin that has none."""


def describe_options(options_cls: type) -> list[OptionInfo]:
    """List the fields of an Options dataclass with their type, default and help."""
    hints = typing.get_type_hints(options_cls)
    return [
        OptionInfo(f.name, type_name(hints[f.name]), _default_of(f), f.metadata.get("help", ""))
        for f in dataclasses.fields(options_cls)
    ]


def build_options(
    options_cls: type,
    values: Mapping[str, Any],
    owner: str,
    hint: str = "see `dmt plugins`",
) -> Any:
    """Construct ``options_cls`` from ``values``, converting and checking each one
    (:func:`convert_options`, then :func:`construct_options`).

    Args:
        options_cls: a (frozen) dataclass.
        values: key -> value; strings are parsed by the field's type, other values checked.
        owner: how errors name the plugin, e.g. ``"exporter 'lottie'"``.
        hint: where the message sends the user for the valid keys.

    Raises:
        OptionError: unknown key (listing the valid ones), wrong type or out of range.
    """
    return construct_options(options_cls, convert_options(options_cls, values, owner, hint), owner)


def convert_options(
    options_cls: type,
    values: Mapping[str, Any],
    owner: str,
    hint: str = "see `dmt plugins`",
) -> dict[str, Any]:
    """``values`` converted to their fields' types and checked against their bounds, one by
    one, without constructing ``options_cls`` (arguments and errors as :func:`build_options`)."""
    fields = {f.name: f for f in dataclasses.fields(options_cls)}
    hints = typing.get_type_hints(options_cls)
    converted: dict[str, Any] = {}
    for key, raw in values.items():
        if key not in fields:
            valid = ", ".join(sorted(fields)) or "none"
            raise OptionError(f"{owner} has no option {key!r}; its options: {valid} ({hint})", key)
        try:
            value = convert(raw, hints[key])
        except (TypeError, ValueError) as error:
            raise OptionError(
                f"{owner} option {key!r}: {error} (expected {type_name(hints[key])})", key
            ) from None
        _check_bounds(value, fields[key], owner)
        converted[key] = value
    return converted


def construct_options(options_cls: type, converted: Mapping[str, Any], owner: str) -> Any:
    """``options_cls(**converted)``: values :func:`convert_options` gave; the class's own
    checks of combinations (``__post_init__``) raise :class:`OptionError` naming ``owner``."""
    try:
        return options_cls(**converted)
    except TypeError as error:
        raise OptionError(f"{owner}: {error}") from None
    except ValueError as error:
        # Options.__post_init__ may validate combinations of fields.
        raise OptionError(f"{owner}: {error}") from None


def format_value(value: Any) -> str:
    """The string that :func:`convert` turns back into ``value`` (used by ``-O`` round trips)."""
    if value is None:
        return "none"
    if isinstance(value, FrameRange):
        return str(value)
    if isinstance(value, dict):
        return ",".join(f"{k}={format_value(v)}" for k, v in value.items())
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, enum.Enum):
        return str(value.value)
    if isinstance(value, tuple):
        return ",".join(format_value(v) for v in value)
    return str(value)


def convert(value: Any, annotation: Any) -> Any:
    """Convert ``value`` to ``annotation`` (strings parsed, other values checked)."""
    origin = get_origin(annotation)
    if annotation is Any:
        return value
    if origin in (Union, types.UnionType):
        return _convert_union(value, annotation)
    if origin is dict:
        return _convert_mapping(value, *get_args(annotation))
    if origin is Literal:
        return _convert_choice(value, get_args(annotation))
    if origin is tuple:
        return _convert_tuple(value, get_args(annotation))
    if annotation in _SCALARS:
        return _SCALARS[annotation](value)
    if isinstance(annotation, type) and issubclass(annotation, enum.Enum):
        return _convert_enum(value, annotation)
    raise TypeError(f"options of type {annotation!r} are not supported")


def _convert_union(value: Any, annotation: Any) -> Any:
    """The first member of the union that takes ``value`` (``none`` for an optional one)."""
    members = [a for a in get_args(annotation) if a is not type(None)]
    if type(None) in get_args(annotation) and (
        value is None or (isinstance(value, str) and value.strip().lower() in _NONE)
    ):
        return None
    errors = []
    for member in members:
        try:
            return convert(value, member)
        except (TypeError, ValueError) as error:
            errors.append(str(error))
    raise ValueError("; ".join(errors))


def _convert_choice(value: Any, choices: tuple[Any, ...]) -> Any:
    """The choice (a Literal's value, an enum's member) ``value`` is or is written as."""
    for choice in choices:
        if value == choice or (isinstance(value, str) and value == format_value(choice)):
            return choice
    raise ValueError(f"{value!r} is not one of {', '.join(format_value(c) for c in choices)}")


def _convert_enum(value: Any, annotation: type[enum.Enum]) -> enum.Enum:
    for member in annotation:
        if value == member or format_value(member) == str(value):
            return member
    raise ValueError(f"{value!r} is not one of {', '.join(format_value(m) for m in annotation)}")


def _convert_tuple(value: Any, args: tuple[Any, ...]) -> tuple[Any, ...]:
    items = _split(value)
    if len(args) == 2 and args[1] is Ellipsis:
        return tuple(convert(v, args[0]) for v in items)
    if len(items) != len(args):
        raise ValueError(f"need {len(args)} comma-separated values, got {len(items)}")
    return tuple(convert(v, a) for v, a in zip(items, args, strict=True))


def _to_bool(value: Any) -> bool:
    if isinstance(value, bool):
        return value
    if isinstance(value, str) and value.strip().lower() in _TRUE | _FALSE:
        return value.strip().lower() in _TRUE
    raise ValueError(f"{value!r} is not a boolean (true/false)")


def _to_int(value: Any) -> int:
    if isinstance(value, int) and not isinstance(value, bool):
        return value
    if isinstance(value, str):
        try:
            return int(value.strip())
        except ValueError:
            raise ValueError(f"{value!r} is not an integer") from None
    raise ValueError(f"{value!r} is not an integer")


def _to_float(value: Any) -> float:
    if isinstance(value, int | float) and not isinstance(value, bool):
        result = float(value)
    elif isinstance(value, str):
        try:
            result = float(value.strip())
        except ValueError:
            raise ValueError(f"{value!r} is not a number") from None
    else:
        raise ValueError(f"{value!r} is not a number")
    if not math.isfinite(result):
        raise ValueError(f"{value!r} is not a finite number")
    return result


def _to_str(value: Any) -> str:
    if isinstance(value, str):
        return value
    raise ValueError(f"{value!r} is not a string")


def _to_path(value: Any) -> Path:
    if isinstance(value, str | Path) and str(value):
        return Path(value)
    raise ValueError(f"{value!r} is not a path")


def _to_frames(value: Any) -> FrameRange:
    if isinstance(value, FrameRange):
        return value
    if isinstance(value, str):
        return FrameRange.parse(value)
    raise ValueError(f"{value!r} is not a frame range START:END")


#: The scalar types an option may have, and how a value becomes one.
_SCALARS: dict[Any, Callable[[Any], Any]] = {
    bool: _to_bool,
    int: _to_int,
    float: _to_float,
    str: _to_str,
    Path: _to_path,
    FrameRange: _to_frames,
}


def type_name(annotation: Any) -> str:
    """A short, user-facing name for an option type: ``int``, ``float | none``, ``a|b``."""
    origin = get_origin(annotation)
    if origin in (Union, types.UnionType):
        return " | ".join("none" if a is type(None) else type_name(a) for a in get_args(annotation))
    if origin is Literal:
        return "|".join(format_value(c) for c in get_args(annotation))
    if annotation is FrameRange:
        return "START:END"
    if origin is dict:
        key, value = get_args(annotation)
        return f"{type_name(key)}={type_name(value)},..."
    if origin is tuple:
        args = get_args(annotation)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"{type_name(args[0])},..."
        return ",".join(type_name(a) for a in args)
    if isinstance(annotation, type) and issubclass(annotation, enum.Enum):
        return "|".join(format_value(m) for m in annotation)
    if annotation is Path:
        return "path"
    return getattr(annotation, "__name__", str(annotation))


def _convert_mapping(value: Any, key_type: Any, value_type: Any) -> dict[Any, Any]:
    """A mapping from a mapping (TOML table, API), from ``"a=1,b=2"``, or from a sequence of
    such strings (a repeated command-line flag: ``--weight a=1 --weight b=2``)."""
    if isinstance(value, Mapping):
        pairs = list(value.items())
    elif isinstance(value, str | list | tuple):
        texts = [value] if isinstance(value, str) else list(value)
        if not all(isinstance(text, str) for text in texts):
            raise ValueError(f"{value!r} is not a table of KEY=VALUE")
        pairs = []
        for item in (part for text in texts for part in _split(text)):
            key, sep, text = item.partition("=")
            if not sep or not key.strip():
                raise ValueError(f"{item!r} is not KEY=VALUE")
            pairs.append((key.strip(), text))
    else:
        raise ValueError(f"{value!r} is not a table of KEY=VALUE")
    return {convert(k, key_type): convert(v, value_type) for k, v in pairs}


def _split(value: Any) -> list[Any]:
    if isinstance(value, str):
        return [v.strip() for v in value.split(",")] if value.strip() else []
    if isinstance(value, list | tuple):
        return list(value)
    raise ValueError(f"{value!r} is not a list")


def _default_of(f: dataclasses.Field[Any]) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return dataclasses.MISSING


def _check_bounds(value: Any, f: dataclasses.Field[Any], owner: str) -> None:
    problem = bounds_problem(value, f)
    if problem:
        raise OptionError(f"{owner} option {problem}", f.name)


def bounds_problem(value: Any, f: dataclasses.Field[Any]) -> str | None:
    """``"'name' must be >= 1, got 0"`` where ``value`` breaks the field's declared bounds."""
    low, high = f.metadata.get("minimum"), f.metadata.get("maximum")
    above = f.metadata.get("above")
    values = value if isinstance(value, tuple) else (value,)
    for item in values:
        if not isinstance(item, int | float) or isinstance(item, bool):
            continue
        if low is not None and item < low:
            return f"{f.name!r} must be >= {low}, got {item}"
        if above is not None and not item > above:
            return f"{f.name!r} must be > {above}, got {item}"
        if high is not None and item > high:
            return f"{f.name!r} must be <= {high}, got {item}"
    return None
