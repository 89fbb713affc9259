"""Candidate lights and their shadow maps on the main plane (Jiddi et al., sections 3.2-3.3)."""

from __future__ import annotations

from lightest.shadows.candidates import candidate_lights
from lightest.shadows.falloff import LightSpace, PlaneFalloff
from lightest.shadows.maps import candidate_shadow_maps
from lightest.shadows.mesh import Mesh, occluder_mesh, simplify_mesh
from lightest.shadows.render import ShadowRenderer
from lightest.shadows.samples import (
    PlaneSamples,
    SampleGrid,
    edge_band,
    plane_samples,
)

__all__ = [
    "LightSpace",
    "Mesh",
    "PlaneFalloff",
    "PlaneSamples",
    "SampleGrid",
    "ShadowRenderer",
    "candidate_lights",
    "candidate_shadow_maps",
    "edge_band",
    "occluder_mesh",
    "plane_samples",
    "simplify_mesh",
]
