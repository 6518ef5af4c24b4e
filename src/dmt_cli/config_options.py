"""Command-line options derived from a settings dataclass (``RunConfig``), field by field.

Each field declared with :func:`dmt_core.plugin.options.option` becomes one option: ``--field-name``
(or the field's ``flag``), its help and default from the declaration, a choice list for a
``Literal``, an on/off pair for a bool, ``NAME=W`` (repeatable) for a mapping. Every option
defaults to "not given" so that a ``--config`` table can sit between the declared default and
the command line; :func:`given_values` collects what the command line did give, as the strings
and numbers :meth:`RunConfig.from_values` converts and checks.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Literal, get_args, get_origin

import click

from dmt_core.data.frames import FrameRange
from dmt_core.pipeline.settings.vocabulary import flag_name
from dmt_core.plugin.options import format_value, type_name


class FrameRangeType(click.ParamType):
    """``START:END`` on the command line -> a :class:`FrameRange` (the whole video if absent)."""

    name = "START:END"

    def convert(self, value: Any, param: Any, ctx: Any) -> FrameRange:
        if isinstance(value, FrameRange):
            return value
        try:
            return FrameRange.parse(value)
        except ValueError as error:
            self.fail(str(error), param, ctx)


def frames_option(help_text: str) -> Callable[[Any], Any]:
    """``--frames START:END`` as a :class:`FrameRange` parameter named ``span``."""
    return click.option(
        "--frames", "span", type=FrameRangeType(), default="", metavar="START:END", help=help_text
    )


def fps_option() -> Callable[[Any], Any]:
    """``--fps``, a frame rate parameter named ``fps``, with the help ``dmt run``'s
    (:class:`~dmt_core.pipeline.settings.run_config.RunConfig`'s ``fps``) has."""
    from dmt_core.pipeline.settings.run_config import RunConfig

    field = next(f for f in dataclasses.fields(RunConfig) if f.name == "fps")
    return click.option(
        "--fps", type=click.FloatRange(min=0, min_open=True), help=field.metadata["help"]
    )


def flag_of(field: dataclasses.Field[Any]) -> str:
    """The option's name on the command line (the core's long name, with its dashes)."""
    return "--" + flag_name(field)


def dataclass_options(settings: type, only: Sequence[str] | None = None) -> Callable[[Any], Any]:
    """A decorator adding one click option per field of ``settings`` (or of those ``only``)."""
    hints = typing.get_type_hints(settings)
    chosen = [f for f in dataclasses.fields(settings) if only is None or f.name in only]

    def decorate(function: Any) -> Any:
        for field in reversed(chosen):
            function = _option_for(field, hints[field.name])(function)
        return function

    return decorate


def _option_for(field: dataclasses.Field[Any], annotation: Any) -> Callable[[Any], Any]:
    flag, name = flag_of(field), field.name
    default = _default(field)
    shown = format_value(default) if default is not None else "none"
    help_text = f"{field.metadata.get('help', '')} [default: {shown}]"
    if annotation is bool:
        negative = "--no-" + flag.removeprefix("--")
        return click.option(f"{flag}/{negative}", name, default=None, help=help_text)
    if get_origin(annotation) is dict:
        key, value = (type_name(a).upper() for a in get_args(annotation))
        return click.option(flag, name, multiple=True, metavar=f"{key}={value}", help=help_text)
    if get_origin(annotation) is Literal:
        choice = click.Choice([format_value(c) for c in get_args(annotation)])
        return click.option(flag, name, type=choice, default=None, help=help_text)
    return click.option(
        flag, name, default=None, metavar=type_name(annotation).upper(), help=help_text
    )


def _default(field: dataclasses.Field[Any]) -> Any:
    if field.default_factory is not dataclasses.MISSING:
        return field.default_factory()
    return field.default


def given_values(settings: type, params: dict[str, Any]) -> dict[str, Any]:
    """Remove the fields of ``settings`` from ``params``; return those the command line gave."""
    given: dict[str, Any] = {}
    for field in dataclasses.fields(settings):
        value = params.pop(field.name, None)
        if value is None or value == ():
            continue
        given[field.name] = list(value) if isinstance(value, tuple) else value
    return given


def flag_error(error: Any, settings: type, owner: str) -> click.BadParameter:
    """An :class:`~dmt_core.errors.OptionError` about field ``error.key`` of ``settings`` (as
    ``owner`` names it), reworded to name the flag the user typed."""
    message = str(error).replace(f"{owner} option {error.key!r}", "", 1).lstrip(": ")
    return click.BadParameter(message, param_hint=option_names(settings)[error.key])


def option_names(settings: type) -> Mapping[str, str]:
    """Field name -> command-line flag (what ``--help`` lists; tested to cover every field)."""
    return {field.name: flag_of(field) for field in dataclasses.fields(settings)}
