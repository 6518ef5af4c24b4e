"""The builtin loss terms pass the loss contract (zero on a match, growing with the mismatch:
the contract's graded contexts reach every term, the consistency loss through the tracks)."""

from __future__ import annotations

from dmt_core.testing import LossContract
from dmt_plugins.losses.terms import ConsistencyLoss, GeometricLoss, SemanticLoss


class TestSemantic(LossContract):
    plugin = SemanticLoss
    distribution = "dmt-sketch"


class TestGeometric(LossContract):
    plugin = GeometricLoss
    distribution = "dmt-sketch"


class TestConsistency(LossContract):
    plugin = ConsistencyLoss
    distribution = "dmt-sketch"
