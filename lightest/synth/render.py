"""Exact rendering of a :class:`~lightest.synth.scene.Scene`, frame by frame.

The cameras and the geometry are static, so every pixel's surface point, normal and albedo is
ray cast once; per light position the visibility and falloff are cast once and cached. A frame
is then a weighted sum of cached terms plus sensor noise:

``I(p) = albedo(p) * (La * c_a + sum_i L_i * c_i * g_i(p) * O_i(p))``, with ``g_i`` the
``n·w / r²`` falloff normalized to 1 at the plane centre and ``O_i`` binary visibility.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from lightest.camera import pixel_rays
from lightest.synth.layout import centre_irradiance
from lightest.synth.sensor import DepthSensor, encode_color
from lightest.synth.shapes import nearest_hit, segment_blocked, surface_normals
from lightest.synth.textures import occluder_albedo

if TYPE_CHECKING:
    from collections.abc import Iterator

    import numpy.typing as npt

    from lightest.synth.scene import Scene
    from lightest.synth.timeline import FrameState, LightState


@dataclass(frozen=True)
class SynthFrame:
    """One rendered frame with its exact truth.

    ``color``: (H, W, 3) uint8 sRGB. ``depth``: (Hd, Wd) uint16 raw depth of the DEPTH camera
    (``scene.depth_units`` m per unit, 0 invalid). ``irradiance``: (H, W, 3) float32 exact
    linear E per color pixel (0 where no surface). ``shadow``: (H, W) plane pixels occluded
    from at least one light that is on. ``visibility``: (n_lights, H, W) whether each pixel's
    surface point sees each light (geometry only, whether or not the light is on).
    """

    state: FrameState
    color: npt.NDArray[np.uint8]
    depth: npt.NDArray[np.uint16]
    irradiance: npt.NDArray[np.float32]
    shadow: npt.NDArray[np.bool_]
    visibility: npt.NDArray[np.bool_]

    @property
    def index(self) -> int:
        return self.state.index

    @property
    def segment(self) -> str:
        return self.state.segment

    @property
    def timestamp(self) -> float:
        return self.state.timestamp

    @property
    def depth_timestamp(self) -> float:
        return self.state.depth_timestamp


class LightTerm(NamedTuple):
    """What one light position does to the surface points (N,): binary visibility, and the
    unit-power irradiance ``max(n·w, 0) / r³`` (``w`` the unnormalized vector to the light)
    where visible, 0 elsewhere."""

    visible: npt.NDArray[np.bool_]
    falloff: npt.NDArray[np.float64]


class Renderer:
    """The static ray casts of a scene; :meth:`frames` renders its timeline."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        plane, occluders = scene.plane, scene.occluders
        h, w = scene.color.height, scene.color.width
        rays = pixel_rays(scene.color).reshape(-1, 3).astype(np.float64)
        t, labels = nearest_hit(plane, occluders, np.zeros(3), rays)
        #: (H, W) int16: -1 no surface, 0 plane, k + 1 occluder k.
        self.labels = labels.reshape(h, w)
        self._hit = np.flatnonzero(labels >= 0)
        self._labels = labels[self._hit]
        self._points = rays[self._hit] * t[self._hit, None]
        self._normals = surface_normals(plane, occluders, self._points, self._labels)
        self._albedo = self._surface_albedo()
        self._is_plane = self._labels == 0
        self._terms: dict[bytes, LightTerm] = {}
        self._depth = self._depth_sensor()

    @property
    def plane_mask(self) -> npt.NDArray[np.bool_]:
        return self.labels == 0

    @property
    def occluder_mask(self) -> npt.NDArray[np.bool_]:
        return self.labels > 0

    def _surface_albedo(self) -> npt.NDArray[np.float32]:
        scene = self.scene
        albedo = np.zeros((len(self._points), 3), dtype=np.float32)
        on_plane = self._labels == 0
        albedo[on_plane] = scene.material(scene.plane.coords(self._points[on_plane]))
        for k, occluder in enumerate(scene.occluders):
            on = self._labels == k + 1
            albedo[on] = occluder_albedo(occluder, self._points[on], self._normals[on])
        return albedo

    def _depth_sensor(self) -> DepthSensor:
        scene, cfg = self.scene, self.scene.config
        pose = scene.depth_to_color
        rays = pixel_rays(scene.depth).reshape(-1, 3).astype(np.float64)
        dirs = pose.apply(rays) - pose.translation
        t, labels = nearest_hit(scene.plane, scene.occluders, pose.translation, dirs)
        hit = labels >= 0
        # Rays have unit z in the depth camera, so the ray parameter is the depth.
        z = np.where(hit, t, 0.0)
        cos_incidence = np.zeros_like(z)
        hidden = np.zeros(z.shape, dtype=bool)
        points = pose.translation + dirs[hit] * t[hit, None]
        normals = surface_normals(scene.plane, scene.occluders, points, labels[hit])
        unit = dirs[hit] / np.linalg.norm(dirs[hit], axis=1, keepdims=True)
        cos_incidence[hit] = np.abs(np.einsum("ij,ij->i", normals, unit))
        if cfg.ir_baseline_m > 0:
            imager = pose.apply(np.array([cfg.ir_baseline_m, 0.0, 0.0]))
            hidden[hit] = segment_blocked(scene.occluders, points, imager)
        shape = (scene.depth.height, scene.depth.width)
        return DepthSensor(
            z.reshape(shape),
            cos_incidence.reshape(shape),
            hidden.reshape(shape),
            cfg,
            units=scene.depth_units,
        )

    def light_term(self, position: tuple[float, float, float]) -> LightTerm:
        """Visibility and unit-power falloff of a light at ``position``, cast once."""
        target = np.asarray(position, dtype=np.float64)
        key = target.tobytes()
        term = self._terms.get(key)
        if term is None:
            to_light = target - self._points
            r2 = np.einsum("ij,ij->i", to_light, to_light)
            cosine = np.einsum("ij,ij->i", self._normals, to_light)
            facing = cosine > 0
            visible = facing.copy()
            visible[facing] = ~segment_blocked(self.scene.occluders, self._points[facing], target)
            falloff = np.where(visible, np.maximum(cosine, 0.0) / (r2 * np.sqrt(r2)), 0.0)
            term = LightTerm(visible, falloff)
            self._terms[key] = term
        return term

    def irradiance(self, state: FrameState) -> npt.NDArray[np.float64]:
        """Exact linear irradiance (N, 3) of the surface points in frame ``state``."""
        n = len(self._points)
        if state.is_reference:
            return np.ones((n, 3))
        e = np.broadcast_to(state.ambient * np.asarray(state.ambient_color), (n, 3)).copy()
        for light in state.lights:
            if light.on and light.intensity > 0:
                e += np.outer(self._weighted_falloff(light), light.color)
        return e

    def _weighted_falloff(self, light: LightState) -> npt.NDArray[np.float64]:
        # intensity * g(p) = intensity * falloff(p) / falloff(plane centre).
        power = light.intensity / centre_irradiance(self.scene.plane, np.asarray(light.position))
        return power * self.light_term(light.position).falloff

    def frame(self, state: FrameState) -> SynthFrame:
        scene = self.scene
        h, w = scene.color.height, scene.color.width
        rng = np.random.default_rng([scene.noise_seed, state.index])
        e = self.irradiance(state)
        linear = np.full((h * w, 3), scene.config.background * state.exposure, dtype=np.float32)
        linear[self._hit] = state.exposure * self._albedo * e
        color = encode_color(linear.reshape(h, w, 3), rng, noise=scene.config.color_noise)
        depth = self._depth(rng)
        visibility = np.zeros((len(state.lights), h * w), dtype=bool)
        shadowed = np.zeros(len(self._points), dtype=bool)
        for i, light in enumerate(state.lights):
            visible = self.light_term(light.position).visible
            visibility[i, self._hit] = visible
            if light.on:
                shadowed |= ~visible
        shadow = np.zeros(h * w, dtype=bool)
        shadow[self._hit[self._is_plane]] = shadowed[self._is_plane]
        irradiance = np.zeros((h * w, 3), dtype=np.float32)
        irradiance[self._hit] = e
        return SynthFrame(
            state=state,
            color=color,
            depth=depth,
            irradiance=irradiance.reshape(h, w, 3),
            shadow=shadow.reshape(h, w),
            visibility=visibility.reshape(-1, h, w),
        )

    def frames(self) -> Iterator[SynthFrame]:
        for state in self.scene.frames:
            yield self.frame(state)


def render(scene: Scene) -> Iterator[SynthFrame]:
    """Render every frame of ``scene`` in order (deterministic: noise is seeded per frame)."""
    return Renderer(scene).frames()
