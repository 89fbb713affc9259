"""Candidate shadow maps on the plane samples, rasterized on the GPU (moderngl, headless EGL).

A plane point X is in the shadow of light L iff it lies inside the central projection from L
onto the plane of some occluder triangle. That projection composed with the camera is one
projective map per light, so the mesh is drawn once per light (instanced) straight into the
camera image of the plane: one atlas tile per light at the working resolution, coverage =
shadow. The samples are the tiles' pixel centres, so the result is exact (up to the
rasterizer's sub-pixel snapping, 1/256 pixel on llvmpipe), without the aliasing of depth
shadow maps. Works on Mesa llvmpipe (CPU) and on GPUs alike.

A closed mesh (:attr:`~lightest.shadows.mesh.Mesh.closed`) is drawn with the faces turned away
from the light culled: a ray from a plane point to the light that meets the solid leaves it
through a face turned toward the light, so the shadow is the same, and the rasterizer, which
is most of the cost on a CPU, covers each shadow about half as often.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import moderngl
import numpy as np

from lightest.gl import build_program, create_context, shader_sources, uniform

if TYPE_CHECKING:
    from types import TracebackType

    import numpy.typing as npt

    from lightest.shadows.mesh import Mesh
    from lightest.shadows.samples import PlaneSamples

#: Shader program (files in ``shaders/``).
PROGRAM = "shadow_atlas"

#: Largest atlas side in pixels: one batch of tiles fits a 64 MB R8 framebuffer.
MAX_ATLAS_SIDE = 8192

_CLIP_DISTANCE0 = 0x3000  # GL_CLIP_DISTANCE0
_CLIP_DISTANCES = 5


class ShadowRenderer:
    """Visibility of plane samples from any light positions, for one static occluder mesh.

    ``mesh``: occluders in the camera frame; the plane is ``normal . x + offset = 0`` with
    ``normal`` toward the camera; ``samples``: the receivers. ``context``: an existing
    moderngl context (default: a new headless EGL one, released by :meth:`close`).
    ``max_atlas_side``: the atlas framebuffer's largest side in pixels; lights beyond the
    tiles it holds (``batch``) are rendered in several passes.
    Set-up uploads the mesh once, so rendering a few lights (continuous refinement) is cheap.
    Tiles are the pinhole image of the working camera: with lens distortion each sample reads
    the tile pixel nearest its undistorted projection (exact without distortion).
    """

    def __init__(
        self,
        mesh: Mesh,
        normal: npt.ArrayLike,
        offset: float,
        samples: PlaneSamples,
        *,
        context: moderngl.Context | None = None,
        max_atlas_side: int = MAX_ATLAS_SIDE,
    ) -> None:
        sources = shader_sources(PROGRAM)
        length = float(np.linalg.norm(normal))
        self.plane = np.append(np.asarray(normal, dtype=np.float64) / length, offset / length)
        self.samples = samples
        camera = samples.intrinsics
        self.tile = (camera.width, camera.height)
        u = camera.fx * samples.points[:, 0] / samples.points[:, 2] + camera.cx
        v = camera.fy * samples.points[:, 1] / samples.points[:, 2] + camera.cy
        column = np.clip(np.rint(u), 0, camera.width - 1).astype(np.intp)
        row = np.clip(np.rint(v), 0, camera.height - 1).astype(np.intp)
        self._pixels = row * camera.width + column
        self._own_context = context is None
        self.ctx = create_context() if context is None else context
        self._fbo: moderngl.Framebuffer | None = None
        with self.ctx:
            side = min(max_atlas_side, int(self.ctx.info["GL_MAX_TEXTURE_SIZE"]))
            self._columns = max(1, side // self.tile[0])
            self.batch = self._columns * max(1, side // self.tile[1])
            self._program = build_program(self.ctx, PROGRAM, sources)
            uniform(self._program, "plane").value = tuple(self.plane)
            uniform(self._program, "camera").value = (camera.fx, camera.fy, camera.cx, camera.cy)
            uniform(self._program, "tile_size").value = self.tile
            self._instances = self.ctx.buffer(reserve=self.batch * 6 * 4)
            self._buffers = [self._instances]
            self._vao = None if len(mesh.faces) == 0 else self._vertex_array(mesh)
        self._cull = mesh.closed

    def render(self, lights: npt.ArrayLike) -> npt.NDArray[np.uint8]:
        """(M, N) uint8 visibility of the N samples from (M, 3) lights: 1 lit, 0 in shadow.

        Lights must be above the plane (on the side of its normal).
        """
        lights = np.asarray(lights, dtype=np.float64).reshape(-1, 3)
        heights = lights @ self.plane[:3] + self.plane[3]
        if np.any(~(heights > 0)):
            msg = "lights must be above the plane (positive side of its normal)"
            raise ValueError(msg)
        out = np.ones((len(lights), len(self.samples)), dtype=np.uint8)
        vao = self._vao
        if vao is None:
            return out
        with self.ctx:
            for start in range(0, len(lights), self.batch):
                stop = min(start + self.batch, len(lights))
                out[start:stop] = self._render_batch(vao, lights[start:stop], heights[start:stop])
        return out

    def _render_batch(
        self,
        vao: moderngl.VertexArray,
        lights: npt.NDArray[np.float64],
        heights: npt.NDArray[np.float64],
    ) -> npt.NDArray[np.uint8]:
        count = len(lights)
        columns = min(count, self._columns)
        rows = -(-count // columns)
        width, height = columns * self.tile[0], rows * self.tile[1]
        slot = np.arange(count)
        tiles = np.stack([slot % columns * self.tile[0], slot // columns * self.tile[1]], axis=1)
        instances = np.concatenate([lights, heights[:, None], tiles], axis=1).astype(np.float32)
        self._instances.write(instances)
        fbo = self._framebuffer(width, height)
        fbo.use()
        fbo.viewport = (0, 0, width, height)
        fbo.clear(0.0, viewport=(0, 0, width, height))
        uniform(self._program, "atlas_size").value = (width, height)
        for i in range(_CLIP_DISTANCES):
            self.ctx.enable_direct(_CLIP_DISTANCE0 + i)
        if self._cull:
            # The projection through the light keeps the mesh's orientation: faces turned
            # toward the light wind counter-clockwise in the atlas, as toward the camera.
            self.ctx.front_face, self.ctx.cull_face = "ccw", "back"
            self.ctx.enable(moderngl.CULL_FACE)
        else:
            self.ctx.disable(moderngl.CULL_FACE)
        vao.render(instances=count)
        atlas = np.frombuffer(
            fbo.read(viewport=(0, 0, width, height), components=1, dtype="f1"), dtype=np.uint8
        )
        # (rows, tile h, columns, tile w) -> (tiles, tile pixels), then the samples of each tile.
        tiles_first = atlas.reshape(rows, self.tile[1], columns, self.tile[0]).transpose(0, 2, 1, 3)
        per_tile = tiles_first.reshape(rows * columns, -1)[:count]
        return np.equal(np.take(per_tile, self._pixels, axis=1), 0).view(np.uint8)

    def _vertex_array(self, mesh: Mesh) -> moderngl.VertexArray:
        vertices = self.ctx.buffer(np.ascontiguousarray(mesh.vertices, np.float32))
        faces = self.ctx.buffer(np.ascontiguousarray(mesh.faces, np.int32))
        self._buffers += [vertices, faces]
        return self.ctx.vertex_array(
            self._program,
            [(vertices, "3f", "position"), (self._instances, "4f 2f/i", "light", "tile")],
            index_buffer=faces,
            index_element_size=4,
        )

    def _framebuffer(self, width: int, height: int) -> moderngl.Framebuffer:
        """An R8 framebuffer of at least ``width`` x ``height``, kept for the next batches."""
        fbo = self._fbo
        if fbo is None or fbo.width < width or fbo.height < height:
            if fbo is not None:
                width, height = max(width, fbo.width), max(height, fbo.height)
                self._release_framebuffer()
            target = self.ctx.renderbuffer((width, height), components=1, dtype="f1")
            fbo = self._fbo = self.ctx.framebuffer(color_attachments=[target])
        return fbo

    def _release_framebuffer(self) -> None:
        if self._fbo is not None:
            attachment = self._fbo.color_attachments[0]
            self._fbo.release()
            attachment.release()
            self._fbo = None

    @property
    def error(self) -> str:
        """The GL error state (``"GL_NO_ERROR"`` when all went well)."""
        with self.ctx:
            return self.ctx.error

    def close(self) -> None:
        """Release the GL objects (and the context if this renderer made it)."""
        with self.ctx:
            self._release_framebuffer()
            if self._vao is not None:
                self._vao.release()
            for buffer in self._buffers:
                buffer.release()
            self._program.release()
        if self._own_context:
            self.ctx.release()

    def __enter__(self) -> ShadowRenderer:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()
