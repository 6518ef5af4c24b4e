"""What makes a class a plugin of its kind, or an object a ``dmt`` command: one validator,
used by the registry when it loads a plugin and by the contract kit's first checks.

Each function returns the problems it finds as one-line strings (empty: none), so that the
registry can list a refused plugin with every reason at once.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from dmt_core.plugin.interfaces import COMMAND, KINDS, NAME_PATTERN, SUMMARY_MAX

#: Checked by :func:`name_problems`, :func:`summary_problems` and :func:`options_problems`,
#: with their own messages, rather than as missing members.
_DESCRIPTION = ("name", "summary", "Options")


def target_problems(target: Any, kind: str) -> list[str]:
    """Problems with a registered plugin class or command (empty if none)."""
    if kind == COMMAND:
        return command_problems(target)
    return plugin_problems(target, kind)


def command_problems(command: Any) -> list[str]:
    """Problems that keep ``command`` from being a ``dmt`` subcommand (empty if none)."""
    import click

    if not isinstance(command, click.Command):
        return [f"expected a click command, got {type(command).__name__}"]
    if not command.name:
        return ["the command has no name"]
    return []


def plugin_problems(cls: Any, kind: str) -> list[str]:
    """Problems that keep ``cls`` from being a plugin of ``kind`` (empty if none)."""
    if not isinstance(cls, type):
        return [f"expected a class, got {type(cls).__name__}"]
    return [
        *name_problems(cls),
        *summary_problems(cls),
        *options_problems(cls),
        *member_problems(cls, kind),
    ]


def name_problems(cls: type) -> list[str]:
    """``name`` is a string matching :data:`~dmt_core.plugin.interfaces.NAME_PATTERN`."""
    name = getattr(cls, "name", None)
    if not isinstance(name, str):
        return [f"{cls.__qualname__} lacks a 'name' string attribute"]
    if not NAME_PATTERN.match(name):
        return [f"{cls.__qualname__}.name {name!r} does not match {NAME_PATTERN.pattern}"]
    return []


def summary_problems(cls: type) -> list[str]:
    """``summary`` is one non-empty line of at most :data:`SUMMARY_MAX` characters."""
    summary = getattr(cls, "summary", None)
    if not isinstance(summary, str) or not summary.strip() or "\n" in summary.strip():
        return [f"{cls.__qualname__}.summary must be one non-empty line"]
    if len(summary) > SUMMARY_MAX:
        return [
            f"{cls.__qualname__}.summary is {len(summary)} characters; keep it <= {SUMMARY_MAX}"
        ]
    return []


def options_problems(cls: type) -> list[str]:
    """``Options`` is a frozen dataclass whose every field has a default and help text (what
    ``option()`` declares)."""
    options = getattr(cls, "Options", None)
    where = f"{cls.__qualname__}.Options"
    if not (isinstance(options, type) and dataclasses.is_dataclass(options)):
        return [f"{where} must be a dataclass"]
    # __dataclass_params__ is set by @dataclass at run time; no stub declares it.
    if not options.__dataclass_params__.frozen:  # type: ignore[attr-defined]
        return [f"{where} must be a frozen dataclass"]
    problems = []
    for field in dataclasses.fields(options):
        missing = dataclasses.MISSING
        if field.default is missing and field.default_factory is missing:
            problems.append(f"{where} option {field.name!r} needs a default")
        elif not field.metadata.get("help"):
            problems.append(
                f"{where} option {field.name!r} needs help text (declare it with option())"
            )
    return problems


def member_problems(cls: type, kind: str) -> list[str]:
    """Every member of the kind's protocol is defined on the class or a base, and nothing
    abstract is left."""
    members = [m for m in KINDS[kind].members if m not in _DESCRIPTION]
    # Looked up in the classes' own dictionaries: ``hasattr(cls, "__call__")`` is true of
    # every class (type.__call__), whether its instances are callable or not.
    missing = [m for m in members if not any(m in vars(base) for base in cls.__mro__)]
    problems = []
    if missing:
        problems.append(
            f"{cls.__qualname__} lacks the {kind} member(s) {', '.join(missing)} (see "
            f"dmt_core.plugin.interfaces.{KINDS[kind].protocol.__name__}; "
            f"{KINDS[kind].base.__name__} supplies defaults for the optional ones)"
        )
    abstract = sorted(getattr(cls, "__abstractmethods__", ()))
    if abstract:
        problems.append(
            f"{cls.__qualname__} leaves abstract methods unimplemented: {', '.join(abstract)}"
        )
    return problems


def registration_problems(cls: type, name: str, summary: str | None = None) -> list[str]:
    """A class declares the name (and, where given, the summary) it was registered with: a
    lazy ``module:Class`` registration's, which ``dmt plugins`` listed before importing it, or
    a ``name=`` given beside a class."""
    problems = []
    declared = getattr(cls, "name", None)
    if declared != name:
        problems.append(f"registered as {name!r} but the class declares name {declared!r}")
    described = getattr(cls, "summary", None)
    if summary is not None and isinstance(described, str) and described != summary:
        problems.append(f"registered with summary {summary!r} but the class declares {described!r}")
    return problems
