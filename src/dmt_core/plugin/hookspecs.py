"""Hook specifications: how a package adds plugins to dmt.

A package exposes a module (or any object) through the ``dmt`` entry-point group::

    [project.entry-points.dmt]
    my-exporters = "my_package.dmt_plugin"

and that module implements one or more of the hooks below, marked with :data:`hookimpl`::

    from dmt_core import hookimpl

    @hookimpl
    def dmt_register_exporters(register):
        register(CsvExporter)                                   # a class, or lazily:
        register("my_package.heavy:HeavyExporter", name="heavy", summary="...")

Every hook receives a single ``register`` callable. It accepts either a plugin class, or a
``"module:Class"`` string together with the ``name`` and ``summary`` keywords; a string is imported
only when the plugin is first used, so ``dmt plugins`` and ``--help`` never import torch or a
model runtime on a plugin's behalf. The name and summary live on the class (so that an imported
class describes itself, as ``WholeFrameMasker.name``); a lazy registration repeats them for the
listing, and the class is checked against them when it is imported (a different name or
summary is refused, and ``dmt plugins`` says why).

The hooks are called once per process, on the first use of any plugin, in an unspecified order.
dmt's own builtin plugins are registered by the very same hooks, through the same entry-point
group, so they get no privileges a third-party package lacks.
"""

from __future__ import annotations

from collections.abc import Callable

import pluggy

from dmt_core.plugin.interfaces import COMMAND, COMMAND_HOOK, KINDS

PROJECT_NAME = "dmt"
ENTRY_POINT_GROUP = "dmt"

hookspec = pluggy.HookspecMarker(PROJECT_NAME)
hookimpl = pluggy.HookimplMarker(PROJECT_NAME)

#: The signature of the ``register`` argument every hook receives.
Register = Callable[..., None]


@hookspec
def dmt_register_trackers(register: Register) -> None:
    """Register track sources: classes implementing :class:`dmt_core.plugin.interfaces.Tracker`.

    :param register: call ``register(TrackerClass)``, or ``register("module:Class")`` to
        import the class only when it is used (its ``name`` and ``summary``, string literals
        in the class body, are read from the source for listing:
        :mod:`dmt_core.plugin.declared`), once per tracker.

    Called once, the first time dmt needs any plugin (``dmt plugins``, ``--tracker``, or
    :func:`dmt_core.get_plugin`). Trackers are selected with ``--tracker NAME``.
    """


@hookspec
def dmt_register_encoders(register: Register) -> None:
    """Register image encoders: classes implementing :class:`dmt_core.plugin.interfaces.Encoder`.

    :param register: as for :func:`dmt_register_trackers`.

    Called once, on first plugin use. Encoders are selected with ``--encoder NAME`` and feed the
    semantic and geometric losses and the saliency part of the initial density map.
    """


@hookspec
def dmt_register_rasterizers(register: Register) -> None:
    """Register differentiable rasterizers: classes implementing
    :class:`dmt_core.plugin.interfaces.Rasterizer`.

    :param register: as for :func:`dmt_register_trackers`.

    Called once, on first plugin use. Selected with ``--rasterizer NAME``.
    """


@hookspec
def dmt_register_exporters(register: Register) -> None:
    """Register output formats: classes implementing :class:`dmt_core.plugin.interfaces.Exporter`.

    :param register: as for :func:`dmt_register_trackers`.

    Called once, on first plugin use. Selected with ``--exporter NAME`` (repeatable).
    """


@hookspec
def dmt_register_losses(register: Register) -> None:
    """Register loss terms: classes implementing :class:`dmt_core.plugin.interfaces.Loss`.

    :param register: as for :func:`dmt_register_trackers`.

    Called once, on first plugin use. A loss joins the objective with ``--weight NAME=W``.
    """


@hookspec
def dmt_register_maskers(register: Register) -> None:
    """Register object maskers: classes implementing :class:`dmt_core.plugin.interfaces.Masker`.

    :param register: as for :func:`dmt_register_trackers`.

    Called once, on first plugin use. Selected with ``--masker NAME``.
    """


@hookspec
def dmt_register_commands(register: Register) -> None:
    """Register ``dmt`` subcommands: :class:`click.Command` objects (a group for several).

    :param register: call ``register(command)`` with a click command, or lazily
        ``register("module:attribute", name=..., summary=...)`` (the module is imported only
        when the command runs or shows its own help, so ``dmt --help`` stays fast and never
        imports torch).

    Called once, the first time the ``dmt`` command line is built. A command is run as
    ``dmt NAME ...``; its name must not be a builtin command's. A command that fails to import
    is listed by ``dmt plugins`` as failed and answers with one line when run; it never stops
    the other commands. Commands raise :class:`dmt_core.errors.DmtError` (or click's
    exceptions) for a one-line error, like the builtins.
    """


#: Hook name -> the kind it registers (derived from :data:`dmt_core.plugin.interfaces.KINDS`).
HOOK_TYPES: dict[str, str] = {
    **{kind.hook: kind.name for kind in KINDS.values()},
    COMMAND_HOOK: COMMAND,
}
#: Kind -> the hook that registers it.
HOOK_OF_KIND: dict[str, str] = {kind: hook for hook, kind in HOOK_TYPES.items()}
