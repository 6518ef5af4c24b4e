"""``dmt batch``: many clips through ``dmt run`` on Ray (the optional ``batch`` extra)."""

from __future__ import annotations

from dmt_core import hookimpl
from dmt_core.plugin.hookspecs import Register


@hookimpl
def dmt_register_commands(register: Register) -> None:
    register(
        "dmt_plugins.commands.batch.command:batch",
        name="batch",
        summary="Many clips through dmt run on Ray, resumable (extra: batch).",
    )
