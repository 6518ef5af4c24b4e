"""Builtin loss terms."""

from __future__ import annotations

from dmt_core import hookimpl
from dmt_core.plugin.hookspecs import Register


@hookimpl
def dmt_register_losses(register: Register) -> None:
    register(
        "dmt_plugins.losses.terms:SemanticLoss",
        name="semantic",
        summary="cosine distance of sketch and frame embeddings (paper L_sem)",
    )
    register(
        "dmt_plugins.losses.terms:GeometricLoss",
        name="geometric",
        summary="L2 distance of sketch and frame intermediate features (paper L_geo)",
    )
    register(
        "dmt_plugins.losses.terms:ConsistencyLoss",
        name="consistency",
        summary="stroke points move with the sparse tracks over time (paper L_cons)",
    )
    register(
        "dmt_plugins.losses.terms:OutsideLoss",
        name="outside",
        summary="stroke points outside the frame's object mask, by their distance",
    )
