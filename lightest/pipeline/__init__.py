"""The pipeline: one-time scene set-up, then per-frame estimates (ratio map, lights).

:func:`open_replay` opens a recording, sets its scene up and gives the frames to estimate;
:class:`LightEstimator` turns each into a :class:`~lightest.interfaces.LightEstimate`, and
:class:`LiveEstimator` does it with the solver in a :class:`BackgroundSolver` process.
"""

from __future__ import annotations

from lightest.pipeline.background import LIVE_BUDGET, BackgroundSolver, LiveEstimator, open_live
from lightest.pipeline.estimator import EstimatorConfig, LightEstimator
from lightest.pipeline.setup import Replay, SetupError, open_replay, prepare_scene

__all__ = [
    "LIVE_BUDGET",
    "BackgroundSolver",
    "EstimatorConfig",
    "LightEstimator",
    "LiveEstimator",
    "Replay",
    "SetupError",
    "open_live",
    "open_replay",
    "prepare_scene",
]
