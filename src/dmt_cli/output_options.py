"""The options of what the exports look like, shared by ``dmt run``, ``dmt demo`` and
``dmt export`` so each means the same in all three: the fields of
:class:`dmt_core.pipeline.settings.selection.OutputSettings`, declared there once."""

from __future__ import annotations

from typing import Any

from dmt_cli.config_options import dataclass_options, flag_error, given_values
from dmt_core.errors import OptionError
from dmt_core.pipeline.settings.run_config import OUTPUT_OWNER, OutputSettings
from dmt_core.plugin.options import build_options

#: What ``dmt export`` takes of them (a run's checkpoints mean nothing to it).
EXPORT_FIELDS = ("fps_out", "placement", "force")


def output_options(function: Any) -> Any:
    """``--fps-out`` (the exports' frame rate; ``--fps`` is always the input's),
    ``--placement`` and ``--force``."""
    return dataclass_options(OutputSettings, EXPORT_FIELDS)(function)


def output_settings(params: dict[str, Any]) -> OutputSettings:
    """The settings the command line gave (removed from ``params``), defaults for the rest."""
    given = given_values(OutputSettings, params)
    try:
        return build_options(OutputSettings, given, OUTPUT_OWNER)
    except OptionError as error:
        raise flag_error(error, OutputSettings, OUTPUT_OWNER) from None
