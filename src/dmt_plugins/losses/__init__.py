"""Builtin loss terms."""

from __future__ import annotations

from dmt_core import hookimpl
from dmt_core.plugin.hookspecs import Register


@hookimpl
def dmt_register_losses(register: Register) -> None:
    register("dmt_plugins.losses.terms:SemanticLoss")
    register("dmt_plugins.losses.terms:GeometricLoss")
    register("dmt_plugins.losses.terms:ConsistencyLoss")
    register("dmt_plugins.losses.terms:OutsideLoss")
