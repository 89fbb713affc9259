"""The headless compositor: virtual objects on the real plane, shadowed by estimated lights."""

from lightest.composite.renderer import Compositor, Lighting, PointLight
from lightest.composite.scene import VirtualObject, load_scene

__all__ = ["Compositor", "Lighting", "PointLight", "VirtualObject", "load_scene"]
