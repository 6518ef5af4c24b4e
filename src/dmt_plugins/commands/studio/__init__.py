"""``dmt studio``: pick the object, correct its masks, watch the sketch form and export it, in
a browser (the optional ``studio`` extra: Starlette and uvicorn)."""

from __future__ import annotations

from dmt_core import hookimpl
from dmt_core.plugin.hookspecs import Register


@hookimpl
def dmt_register_commands(register: Register) -> None:
    register(
        "dmt_plugins.commands.studio.command:studio",
        name="studio",
        summary="A local web studio: masks, live runs, exports (extra: studio).",
    )
