"""Point lights, ambient and their colors from illumination ratio maps (Jiddi et al., 3.2-3.3).

Inputs are arrays over the N working pixels of the main plane: the candidate lights' shadow
maps (a :class:`ShadowBank`), one ratio map per frame, and optionally a render callable giving
the visibility of arbitrary positions. :class:`LightSolver` runs one frame's stages over its
explicit :class:`SolverState`; the stages underneath are pure functions.
"""

from __future__ import annotations

from lightest.solve.correlate import ShadowBank
from lightest.solve.hold import sample_blocks
from lightest.solve.joint import JointConfig
from lightest.solve.select import SelectConfig
from lightest.solve.solver import LightSolver, SearchLevel, SolverConfig
from lightest.solve.state import TrackedLight

__all__ = [
    "JointConfig",
    "LightSolver",
    "SearchLevel",
    "SelectConfig",
    "ShadowBank",
    "SolverConfig",
    "TrackedLight",
    "sample_blocks",
]
