"""The pipeline: one-time scene set-up, then per-frame estimates (ratio map, lights).

:func:`open_replay` opens a recording, sets its scene up and gives the frames to estimate;
:class:`LightEstimator` turns each into a :class:`~lightest.interfaces.LightEstimate`, and
:func:`open_live` gives one that does it with the solver in its own process
(:mod:`lightest.pipeline.background`).
"""

from __future__ import annotations

from lightest.pipeline.background import LIVE_BUDGET, open_live
from lightest.pipeline.estimator import EstimatorConfig, LightEstimator
from lightest.pipeline.setup import Replay, SetupError, open_replay, prepare_scene

__all__ = [
    "LIVE_BUDGET",
    "EstimatorConfig",
    "LightEstimator",
    "Replay",
    "SetupError",
    "open_live",
    "open_replay",
    "prepare_scene",
]
