"""Random R200-like scenes: camera pair, textured table, occluders, lights and a timeline.

All randomness of a recording except the per-frame sensor noise is drawn here, from one
``numpy.random.Generator``, so a :class:`Scene` *is* the ground truth; :mod:`render` only
evaluates it. Units: metres, seconds, kelvin; positions in the color camera's optical frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from lightest.synth.layout import (
    draw_cameras,
    draw_lights,
    draw_material,
    draw_occluders,
    draw_plane,
    draw_radii,
)
from lightest.synth.timeline import draw_timeline, segments_of

if TYPE_CHECKING:
    from lightest.interfaces import Extrinsics, Intrinsics
    from lightest.synth.config import SceneConfig
    from lightest.synth.layout import SceneLight
    from lightest.synth.shapes import Occluder, ScenePlane
    from lightest.synth.textures import PlaneMaterial
    from lightest.synth.timeline import FrameState, Segment

#: Depth units of the R200 (uint16 millimetres).
DEPTH_UNITS = 0.001


@dataclass(frozen=True, eq=False)
class Scene:
    """A complete synthetic recording before rendering: the ground truth."""

    config: SceneConfig
    color: Intrinsics
    depth: Intrinsics
    depth_to_color: Extrinsics
    plane: ScenePlane
    material: PlaneMaterial
    occluders: tuple[Occluder, ...]
    lights: tuple[SceneLight, ...]
    frames: tuple[FrameState, ...]
    segments: tuple[Segment, ...]
    #: Seeds the per-frame sensor noise of :func:`lightest.synth.render.render`.
    noise_seed: int
    seed: int | None = None
    depth_units: float = DEPTH_UNITS
    device: dict[str, Any] = field(default_factory=dict)

    @property
    def reference_frames(self) -> tuple[int, int]:
        """``[start, stop)`` of the reference (shadowless, E = 1) frames."""
        segment = next(s for s in self.segments if s.name == "reference")
        return segment.start, segment.stop


def generate_scene(config: SceneConfig, rng: np.random.Generator | int) -> Scene:
    """Draw a scene. ``rng``: a generator, or an int seed (then recorded in the truth)."""
    seed = int(rng) if isinstance(rng, int | np.integer) else None
    rng = np.random.default_rng(rng)
    color, depth, depth_to_color = draw_cameras(config, rng)
    plane = draw_plane(config, rng)
    material = draw_material(config, rng)
    occluders = draw_occluders(config, plane, color, rng)
    lights, ambient, ambient_color = draw_lights(config, plane, rng)
    segments = segments_of(config)
    frames = draw_timeline(config, plane, lights, ambient, ambient_color, segments, rng)
    noise_seed = int(rng.integers(2**63))
    # Last, so that the lamps' sizes change nothing else the seed gives.
    lights = draw_radii(config, lights, rng)
    return Scene(
        config=config,
        color=color,
        depth=depth,
        depth_to_color=depth_to_color,
        plane=plane,
        material=material,
        occluders=occluders,
        lights=lights,
        frames=frames,
        segments=segments,
        noise_seed=noise_seed,
        seed=seed,
        # librealsense's camera_info keys, which its recordings store as device info.
        device={
            "Name": "Intel RealSense R200",
            "Serial Number": "lightest-synth",
            "Product Line": "R200",
        },
    )
