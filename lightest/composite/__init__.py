"""The headless compositor: virtual objects on the real plane, shadowed by estimated lights."""

from lightest.composite.meshes import TriangleSoup, scene_mesh
from lightest.composite.renderer import Composite, Compositor, Lighting, PointLight
from lightest.composite.scene import SHAPES, VirtualObject, load_scene, parse_scene

__all__ = [
    "SHAPES",
    "Composite",
    "Compositor",
    "Lighting",
    "PointLight",
    "TriangleSoup",
    "VirtualObject",
    "load_scene",
    "parse_scene",
    "scene_mesh",
]
