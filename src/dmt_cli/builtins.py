"""dmt's own commands: their names, and where each one lives.

The table is what the CLI registers (:mod:`dmt_cli.main`) and what a plugin command may not be
named (``dmt plugins`` lists one so named as refused, ``dmt plugins new`` will not write one),
so the two can never disagree. Commands are imported only when the CLI registers them.
"""

from __future__ import annotations

import importlib

import click

#: Command name -> "module:attribute" of its click command.
BUILTIN_COMMANDS: dict[str, str] = {
    "plugins": "dmt_cli.plugins_cmd:plugins",
    "run": "dmt_cli.run_cmd:run_command",
    "demo": "dmt_cli.run_cmd:demo",
    "track": "dmt_cli.track_cmd:track",
    "mask": "dmt_cli.mask_cmd:mask",
    "export": "dmt_cli.export_cmd:export",
    "eval": "dmt_cli.eval_cmd:eval_command",
    "report": "dmt_cli.report_cmd:report",
}


def builtin_command(name: str) -> click.Command:
    """The click command of builtin ``name`` (imports its module)."""
    module, attribute = BUILTIN_COMMANDS[name].split(":")
    return getattr(importlib.import_module(module), attribute)


def shadowing_problem(name: str) -> str | None:
    """Why a plugin command called ``name`` is refused (it is named like a builtin), or None."""
    if name not in BUILTIN_COMMANDS:
        return None
    return f"refused: named like dmt's own command {name!r}, which always wins; rename it"
