"""An example dmt plugin package: one exporter and one command, registered through the ``dmt``
entry points."""

from __future__ import annotations

from dmt_core import hookimpl
from dmt_core.plugin.hookspecs import Register


@hookimpl
def dmt_register_exporters(register: Register) -> None:
    # Lazy registration: the exporter module is imported only when the exporter is used; its
    # name and summary are read from the class body.
    register("dmt_plugin_example.exporter:CsvTrajectoryExporter")


@hookimpl
def dmt_register_commands(register: Register) -> None:
    # `dmt strokes ANIMATION`; the module (and numpy) load only when the command runs.
    register(
        "dmt_plugin_example.command:strokes",
        name="strokes",
        summary="Per-stroke width and travel of an animation, as CSV.",
    )
