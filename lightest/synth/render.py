"""Exact rendering of a :class:`~lightest.synth.scene.Scene`, frame by frame.

The cameras and the geometry are static, so every pixel's surface point, normal and albedo is
ray cast once; per light position the visibility and falloff are cast once and cached. A frame
is then a weighted sum of cached terms plus sensor noise:

``I(p) = albedo(p) * (La * c_a + sum_i L_i * c_i * g_i(p) * O_i(p))``, with ``g_i`` the
``n·w / r²`` falloff normalized to 1 at the plane centre and ``O_i`` the share of light ``i``
that ``p`` sees. A point light is seen or not (0 or 1). A lamp of radius r > 0 is a sphere:
``O`` is the share of :data:`LAMP_SAMPLES` fixed points on its disc seen from the plane centre
(perpendicular to the line to it) that ``p`` sees, so shadows get penumbrae. Its falloff is
that of its centre, exact for a Lambertian sphere wholly above ``p``'s horizon (a fully lit
point gets the irradiance of the point light); within a penumbra, weighing the visible share
by the centre's falloff errs by O(r / distance). From points away from the plane centre the
disc is foreshortened by the cosine between the two lines of sight, which narrows their
penumbrae along one direction as much (under the default layout the cosine is above 0.83 on
99% of the table in view, 0.47 at worst).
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
    from collections.abc import Iterator, Sequence

    import numpy.typing as npt

    from lightest.synth.scene import Scene
    from lightest.synth.shapes import Occluder
    from lightest.synth.timeline import FrameState, LightState


@dataclass(frozen=True)
class SynthFrame:
    """One rendered frame with its exact truth.

    ``color``: (H, W, 3) uint8 sRGB. ``depth``: (Hd, Wd) uint16 raw depth of the DEPTH camera
    (``scene.depth_units`` m per unit, 0 invalid). ``irradiance``: (H, W, 3) float32 exact
    linear E per color pixel (0 where no surface). ``visible_fraction``: (n_lights, H, W)
    float32 share of each light that each pixel's surface point sees (geometry only, whether
    or not the light is on; 0 or 1 for a point light). ``visibility``: (n_lights, H, W) where
    that share is at least :data:`SHADOW_FRACTION`. ``shadow``: (H, W) plane pixels seeing
    less than that share of at least one light that is on: for a lamp, the umbra and the inner
    half of the penumbra.
    """

    state: FrameState
    color: npt.NDArray[np.uint8]
    depth: npt.NDArray[np.uint16]
    irradiance: npt.NDArray[np.float32]
    shadow: npt.NDArray[np.bool_]
    visibility: npt.NDArray[np.bool_]
    visible_fraction: npt.NDArray[np.float32]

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


#: Points sampling a lamp's disc: its visible share moves in steps of 1 / LAMP_SAMPLES.
LAMP_SAMPLES = 32

#: A surface point is in a light's shadow where it sees less than this share of it.
SHADOW_FRACTION = 0.5


class LightTerm(NamedTuple):
    """What one light does to the surface points (N,): the share of it each sees, and the
    unit-power irradiance ``max(n·w, 0) / r³`` (``w`` the unnormalized vector to the light's
    centre) times that share."""

    visibility: npt.NDArray[np.float64]
    falloff: npt.NDArray[np.float64]


def lamp_points(
    centre: npt.NDArray[np.float64], radius: float, seen_from: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """(S, 3) points standing for a light: its ``centre`` for a point light (``radius`` 0),
    else :data:`LAMP_SAMPLES` points of equal area on the disc of ``radius`` about ``centre``
    facing ``seen_from`` (a sunflower spiral, the same for every light)."""
    if radius == 0:
        return centre[None]
    axis = (centre - seen_from) / np.linalg.norm(centre - seen_from)
    helper = np.eye(3)[np.argmin(np.abs(axis))]
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    k = np.arange(LAMP_SAMPLES) + 0.5
    rho = radius * np.sqrt(k / LAMP_SAMPLES)
    theta = k * np.pi * (3.0 - np.sqrt(5.0))
    return centre + (rho * np.cos(theta))[:, None] * e1 + (rho * np.sin(theta))[:, None] * e2


def visible_fraction(
    occluders: Sequence[Occluder],
    points: npt.NDArray[np.float64],
    normals: npt.NDArray[np.float64],
    lamp: npt.NDArray[np.float64],
) -> npt.NDArray[np.float64]:
    """Share (N,) of the (S, 3) ``lamp`` points that each of (N, 3) surface ``points`` sees:
    in front of its ``normals`` and with no occluder in between."""
    seen = np.zeros(len(points))
    for target in lamp:
        facing = np.einsum("ij,ij->i", normals, target - points) > 0
        lit = facing.copy()
        lit[facing] = ~segment_blocked(occluders, points[facing], target)
        seen += lit
    return seen / len(lamp)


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
        self._radius = {light.id: light.radius for light in scene.lights}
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

    def light_term(self, position: tuple[float, float, float], radius: float = 0.0) -> LightTerm:
        """Visibility and unit-power falloff of a light at ``position`` of ``radius`` (m; 0 a
        point light), cast once."""
        target = np.asarray(position, dtype=np.float64)
        key = np.append(target, radius).tobytes()
        term = self._terms.get(key)
        if term is None:
            to_light = target - self._points
            r2 = np.einsum("ij,ij->i", to_light, to_light)
            cosine = np.einsum("ij,ij->i", self._normals, to_light)
            lamp = lamp_points(target, radius, self.scene.plane.centre)
            visible = visible_fraction(self.scene.occluders, self._points, self._normals, lamp)
            falloff = visible * (np.maximum(cosine, 0.0) / (r2 * np.sqrt(r2)))
            term = LightTerm(visible, falloff)
            self._terms[key] = term
        return term

    def _term(self, light: LightState) -> LightTerm:
        return self.light_term(light.position, self._radius[light.id])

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
        return power * self._term(light).falloff

    def frame(self, state: FrameState) -> SynthFrame:
        scene = self.scene
        h, w = scene.color.height, scene.color.width
        rng = np.random.default_rng([scene.noise_seed, state.index])
        e = self.irradiance(state)
        linear = np.full((h * w, 3), scene.config.background * state.exposure, dtype=np.float32)
        linear[self._hit] = state.exposure * self._albedo * e
        color = encode_color(linear.reshape(h, w, 3), rng, noise=scene.config.color_noise)
        depth = self._depth(rng)
        fraction = np.zeros((len(state.lights), h * w), dtype=np.float32)
        visibility = np.zeros((len(state.lights), h * w), dtype=bool)
        shadowed = np.zeros(len(self._points), dtype=bool)
        for i, light in enumerate(state.lights):
            seen = self._term(light).visibility
            fraction[i, self._hit] = seen
            visibility[i, self._hit] = seen >= SHADOW_FRACTION
            if light.on:
                shadowed |= seen < SHADOW_FRACTION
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
            visible_fraction=fraction.reshape(-1, h, w),
        )

    def frames(self) -> Iterator[SynthFrame]:
        for state in self.scene.frames:
            yield self.frame(state)


def render(scene: Scene) -> Iterator[SynthFrame]:
    """Render every frame of ``scene`` in order (deterministic: noise is seeded per frame)."""
    return Renderer(scene).frames()
