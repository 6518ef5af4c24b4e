"""The sketch-animation pipeline (paper sections 4.1-4.5): video in, vector animation out.

:func:`run` composes the plugins: masks and tracks of the clip, a motion-aware density map,
strokes initialised on sampled tracks with fitted trajectories, then Adam on the trajectory
coefficients against the weighted losses, frame chunks backpropagated one at a time.
"""

from dmt_core.pipeline.config import RunConfig
from dmt_core.pipeline.run import RunResult, run

__all__ = ["RunConfig", "RunResult", "run"]
