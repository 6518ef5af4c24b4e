"""Measuring sketch animations: metrics (pure functions) and their evaluation on a video."""

from dmt_core.evaluation.evaluate import Evaluation, Placement, evaluate, placement, read_record

__all__ = ["Evaluation", "Placement", "evaluate", "placement", "read_record"]
