"""Candidate lights and their shadow maps on the main plane (Jiddi et al., sections 3.2-3.3)."""

from __future__ import annotations

from lightest.shadows.candidates import candidate_lights, plane_axes
from lightest.shadows.falloff import LightSpace, PlaneFalloff
from lightest.shadows.maps import ShadowMaps, candidate_shadow_maps, default_cache_dir
from lightest.shadows.mesh import Mesh, occluder_mesh, simplify_mesh
from lightest.shadows.render import ShadowRenderer
from lightest.shadows.samples import (
    PlaneSamples,
    SampleGrid,
    edge_band,
    interior,
    plane_samples,
    signed_distance,
)

__all__ = [
    "LightSpace",
    "Mesh",
    "PlaneFalloff",
    "PlaneSamples",
    "SampleGrid",
    "ShadowMaps",
    "ShadowRenderer",
    "candidate_lights",
    "candidate_shadow_maps",
    "default_cache_dir",
    "edge_band",
    "interior",
    "occluder_mesh",
    "plane_axes",
    "plane_samples",
    "signed_distance",
    "simplify_mesh",
]
