"""The compositor: virtual objects lit by the estimated lights, their shadows on the real plane.

Two passes per frame (the textbook shadow-map shape): the virtual objects' depth from each
point light into one tile of a shadow atlas, then the color camera's view. In that view a far
full-screen triangle casts each pixel's ray onto the real plane and darkens the real frame by
the differential ratio (ambient + sum_i L_i g_i O_i) / (ambient + sum_i L_i g_i), per channel
in linear light; the objects are shaded by the same lights, shadowing each other. Lens
distortion is not modelled (pinhole intrinsics).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

import moderngl
import numpy as np

from lightest.composite.meshes import scene_mesh
from lightest.gl import build_program, create_context, shader_sources, uniform

if TYPE_CHECKING:
    from collections.abc import Sequence

    import numpy.typing as npt

    from lightest.composite.scene import VirtualObject
    from lightest.interfaces import Extrinsics, Intrinsics, LightEstimate

#: Lights the shaders take (the atlas is 2 x 2 tiles); weaker ones beyond are dropped.
MAX_LIGHTS = 4
#: Camera depth range (m) of the composite view.
NEAR_M, FAR_M = 0.02, 100.0
#: Below this cosine at the plane centre a light grazes the plane: it lights nothing there.
MIN_COSINE = 1e-3


def _white() -> npt.NDArray[np.float64]:
    return np.ones(3)


@dataclass(frozen=True)
class PointLight:
    """``position`` (3,) m in the color camera frame; ``intensity``: share of the fully lit
    irradiance at the plane centre; ``color``: (3,) linear RGB."""

    position: npt.NDArray[np.float64]
    intensity: float
    color: npt.NDArray[np.float64] = field(default_factory=_white)


@dataclass(frozen=True)
class Lighting:
    """Point lights plus ambient (share and linear RGB color), shares summing to ~1."""

    lights: tuple[PointLight, ...]
    ambient: float
    ambient_color: npt.NDArray[np.float64] = field(default_factory=_white)

    @classmethod
    def from_estimate(cls, estimate: LightEstimate) -> Lighting:
        lights = tuple(PointLight(x.position, x.intensity, x.color) for x in estimate.lights)
        return cls(lights, estimate.ambient, estimate.ambient_color)


class Composite(NamedTuple):
    """``image``: (H, W, 3) uint8 sRGB; ``objects``: (H, W) bool, pixels of virtual surfaces."""

    image: npt.NDArray[np.uint8]
    objects: npt.NDArray[np.bool_]


class Compositor:
    """Renders ``objects`` standing on the plane into frames of one camera.

    ``plane_to_camera``: the plane frame (origin on the plane, z its normal toward the
    camera). ``exposure``: the linear value a white surface shows under the full light (so
    virtual albedos map to the frame's brightness). ``shadow_size``: pixels per atlas tile.
    """

    def __init__(
        self,
        intrinsics: Intrinsics,
        plane_to_camera: Extrinsics,
        objects: Sequence[VirtualObject],
        *,
        exposure: float = 1.0,
        shadow_size: int = 512,
        ctx: moderngl.Context | None = None,
    ) -> None:
        sources = shader_sources("composite")
        receiver = dict(sources)
        version, _, rest = receiver["fragment_shader"].partition("\n")
        receiver["fragment_shader"] = f"{version}\n#define RECEIVER\n{rest}"
        shadow_sources = shader_sources("composite_shadow")
        self.intrinsics = intrinsics
        self.normal = plane_to_camera.rotation[:, 2].copy()
        self.centre = plane_to_camera.translation.copy()
        self._owns_ctx = ctx is None
        self.ctx = ctx = ctx or create_context()
        with ctx:  # several contexts may live in one process: make this one current
            self.program = build_program(ctx, "composite", sources)
            self.receiver = build_program(ctx, "composite (RECEIVER)", receiver)
            self.shadow_program = build_program(ctx, "composite_shadow", shadow_sources)
            mesh = scene_mesh(objects, plane_to_camera)
            corners = mesh.positions.astype(np.float64)
            self._target = corners.mean(axis=0) if len(corners) else self.centre
            self._radius = float(np.linalg.norm(corners - self._target, axis=1).max(initial=0.0))
            interleaved = np.hstack(mesh).astype("f4")
            self._objects = ctx.buffer(interleaved.tobytes())
            self._count = len(interleaved)
            layout = [(self._objects, "3f 3f 3f", "position", "normal", "albedo")]
            self._object_vao = ctx.vertex_array(self.program, layout)
            self._shadow_vao = ctx.vertex_array(
                self.shadow_program, [(self._objects, "3f 24x", "position")]
            )
            self._background = ctx.buffer(self._far_triangle().tobytes())
            self._background_vao = ctx.vertex_array(
                self.receiver, [(self._background, "3f 24x", "position")]
            )
            size = (intrinsics.width, intrinsics.height)
            self._frame = ctx.texture(size, 3, alignment=1)
            self._frame.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self._color = ctx.renderbuffer(size, 4)
            self._depth = ctx.depth_renderbuffer(size)
            self._fbo = ctx.framebuffer([self._color], self._depth)
            self._tile = shadow_size
            self._atlas = ctx.depth_texture((2 * shadow_size, 2 * shadow_size))
            self._atlas.compare_func = "<="
            self._atlas.filter = (moderngl.LINEAR, moderngl.LINEAR)
            self._shadow_fbo = ctx.framebuffer(depth_attachment=self._atlas)
            d = -float(self.normal @ self.centre)
            self._uniforms(
                camera=(intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy),
                image_size=size,
                depth_range=(NEAR_M, FAR_M),
                plane=(*self.normal, d),
                exposure=exposure,
                depth_bias=2e-4,
                frame=0,
                shadow_atlas=1,
            )

    def _uniforms(self, **values: object) -> None:
        """Set uniforms on both color programs (arrays as numpy; each keeps what it uses)."""
        for program in (self.program, self.receiver):
            for name, value in values.items():
                if name not in program:
                    continue
                if isinstance(value, np.ndarray):
                    uniform(program, name).write(value.astype("f4").tobytes())
                else:
                    uniform(program, name).value = value

    def _far_triangle(self) -> npt.NDArray[np.float32]:
        """One triangle covering the image at 90% of the far distance (rows of 9 floats)."""
        intr = self.intrinsics
        w, h, z = intr.width, intr.height, 0.9 * FAR_M
        pixels = np.array([[-1.0, -1.0], [2.0 * w + 1, -1.0], [-1.0, 2.0 * h + 1]])
        x = (pixels[:, 0] - intr.cx) / intr.fx * z
        y = (pixels[:, 1] - intr.cy) / intr.fy * z
        rows = np.zeros((3, 9), dtype=np.float32)
        rows[:, :3] = np.stack([x, y, np.full(3, z)], axis=1)
        return rows

    def render(self, color: npt.NDArray[np.uint8], lighting: Lighting) -> Composite:
        """Composite of the (H, W, 3) uint8 sRGB ``color`` frame under ``lighting``."""
        intr = self.intrinsics
        if color.shape != (intr.height, intr.width, 3):
            msg = f"frame is {color.shape}, the camera is {intr.width}x{intr.height}"
            raise ValueError(msg)
        with self.ctx:
            rgba = self._draw(color, lighting)
        return Composite(rgba[..., :3].copy(), rgba[..., 3] > 127)

    def _draw(self, color: npt.NDArray[np.uint8], lighting: Lighting) -> npt.NDArray[np.uint8]:
        intr = self.intrinsics
        ctx = self.ctx
        lights = self._usable(lighting)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE | moderngl.BLEND)
        clips = np.zeros((MAX_LIGHTS, 4, 4), dtype="f4")
        positions = np.zeros((MAX_LIGHTS, 3), dtype="f4")
        powers = np.zeros((MAX_LIGHTS, 3), dtype="f4")
        self._shadow_fbo.use()
        self._shadow_fbo.clear(depth=1.0)
        ctx.polygon_offset = 2.0, 4.0
        tile = self._tile
        for i, (light, power) in enumerate(lights):
            clips[i] = self._light_clip(light.position).T  # GLSL matrices are column-major
            positions[i], powers[i] = light.position, power
            self._shadow_fbo.viewport = ((i % 2) * tile, (i // 2) * tile, tile, tile)
            uniform(self.shadow_program, "light_clip").write(clips[i].tobytes())
            self._shadow_vao.render(moderngl.TRIANGLES, vertices=self._count)
        ctx.polygon_offset = 0.0, 0.0
        self._uniforms(
            light_clip=clips,
            light_position=positions,
            light_power=powers,
            light_count=len(lights),
            ambient=tuple(lighting.ambient * np.asarray(lighting.ambient_color)),
        )
        self._frame.write(np.ascontiguousarray(color, dtype=np.uint8))
        self._frame.use(0)
        self._atlas.use(1)
        self._fbo.use()
        self._fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        self._background_vao.render(moderngl.TRIANGLES, vertices=3)
        self._object_vao.render(moderngl.TRIANGLES, vertices=self._count)
        rgba = np.frombuffer(self._fbo.read(components=4, alignment=1), dtype=np.uint8)
        return rgba.reshape(intr.height, intr.width, 4)

    def _usable(self, lighting: Lighting) -> list[tuple[PointLight, npt.NDArray[np.float64]]]:
        """The strongest lights above the plane with their powers: share x color x the
        inverse of the cosine / r^2 falloff at the plane centre (so g = 1 there)."""
        usable = []
        for light in sorted(lighting.lights, key=lambda x: -x.intensity)[:MAX_LIGHTS]:
            offset = np.asarray(light.position, dtype=np.float64) - self.centre
            r2 = float(offset @ offset)
            cosine = float(self.normal @ offset) / math.sqrt(r2) if r2 > 0 else 0.0
            if cosine > MIN_COSINE and light.intensity > 0:
                scale = light.intensity * r2 / cosine
                usable.append((light, scale * np.asarray(light.color, dtype=np.float64)))
        return usable

    def _light_clip(self, position: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """4x4 camera frame -> clip space of a perspective view from ``position`` that just
        encloses the objects' bounding sphere."""
        eye = np.asarray(position, dtype=np.float64)
        forward = self._target - eye
        distance = float(np.linalg.norm(forward))
        forward /= distance
        radius = max(self._radius, 1e-3) * 1.05
        half = math.asin(min(radius / distance, math.sin(math.radians(80.0))))
        near = max(distance - radius, 0.01)
        far = distance + radius
        up = np.array([0.0, 0.0, 1.0]) if abs(forward[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        right = np.cross(forward, up)
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        view = np.eye(4)
        view[:3, :3] = np.stack([right, up, -forward])
        view[:3, 3] = -view[:3, :3] @ eye
        f = 1.0 / math.tan(half)
        projection = np.array(
            [
                [f, 0.0, 0.0, 0.0],
                [0.0, f, 0.0, 0.0],
                [0.0, 0.0, (far + near) / (near - far), 2 * far * near / (near - far)],
                [0.0, 0.0, -1.0, 0.0],
            ]
        )
        return projection @ view

    def close(self) -> None:
        with self.ctx:
            for resource in (
                self._object_vao,
                self._shadow_vao,
                self._background_vao,
                self._objects,
                self._background,
                self._frame,
                self._color,
                self._depth,
                self._fbo,
                self._atlas,
                self._shadow_fbo,
                self.program,
                self.receiver,
                self.shadow_program,
            ):
                resource.release()
        if self._owns_ctx:
            self.ctx.release()

    def __enter__(self) -> Compositor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
