"""Candidate lights and their shadow maps on the main plane (Jiddi et al., sections 3.2-3.3)."""

from __future__ import annotations

from lightest.shadows.candidates import candidate_lights
from lightest.shadows.maps import candidate_shadow_maps
from lightest.shadows.mesh import Mesh, occluder_mesh, simplify_mesh
from lightest.shadows.render import ShadowRenderer
from lightest.shadows.samples import (
    PlaneSamples,
    SampleGrid,
    block_pooling,
    edge_band,
    finite_mean,
    plane_samples,
)

__all__ = [
    "Mesh",
    "PlaneSamples",
    "SampleGrid",
    "ShadowRenderer",
    "block_pooling",
    "candidate_lights",
    "candidate_shadow_maps",
    "edge_band",
    "finite_mean",
    "occluder_mesh",
    "plane_samples",
    "simplify_mesh",
]
