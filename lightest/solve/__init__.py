"""Point lights, ambient and their colors from illumination ratio maps (Jiddi et al., 3.2-3.3).

Inputs are arrays over the N working pixels of the main plane: the candidate lights' shadow
maps (a :class:`ShadowBank`), one ratio map per frame, and optionally a render callable giving
the visibility of arbitrary positions. :class:`LightSolver` runs one frame's stages over its
explicit :class:`SolverState`; the stages underneath are pure functions.
"""

from __future__ import annotations

from lightest.solve.color import light_colors
from lightest.solve.correlate import Matching, ShadowBank, pearson
from lightest.solve.intensities import (
    IntensityConfig,
    IntensityFit,
    simplex_qp,
    solve_channels,
    solve_intensities,
)
from lightest.solve.refine import PartialCorrelation, RefineConfig, Refined, refine_position
from lightest.solve.select import Pick, SelectConfig, select_lights, subgrid_position
from lightest.solve.solver import BudgetConfig, LightSolver, SearchLevel, SolverConfig
from lightest.solve.state import SolverState, TrackConfig, TrackedLight
from lightest.solve.types import Light, LightEstimate

__all__ = [
    "BudgetConfig",
    "IntensityConfig",
    "IntensityFit",
    "Light",
    "LightEstimate",
    "LightSolver",
    "Matching",
    "PartialCorrelation",
    "Pick",
    "RefineConfig",
    "Refined",
    "SearchLevel",
    "SelectConfig",
    "ShadowBank",
    "SolverConfig",
    "SolverState",
    "TrackConfig",
    "TrackedLight",
    "light_colors",
    "pearson",
    "refine_position",
    "select_lights",
    "simplex_qp",
    "solve_channels",
    "solve_intensities",
    "subgrid_position",
]
