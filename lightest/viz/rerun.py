"""A run in the rerun viewer (``--rerun``): the scene as it was set up (the registered point
cloud, the plane, the occluder mesh, the camera), then per frame the color image with the
chosen lights' shadow outlines, the ratio map, each light as a point with a line to the
plane centre, and its intensity, the ambient and the stage timings as time series, on one
timeline of the recording's timestamps.

rerun-sdk is an optional extra (``pip install 'lightest[rerun]'``), imported here only and
only once a log is opened, so that ``lightest`` runs without it.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

from lightest.atomic import atomic_path
from lightest.ratio.drawing import BACKGROUND_RGB, OCCLUDER_RGB, UNMATCHED_RGB
from lightest.viz.contours import light_color, shadow_outlines

if TYPE_CHECKING:
    from types import ModuleType, TracebackType

    import numpy.typing as npt

    from lightest.interfaces import LightEstimate, RGBDFrame
    from lightest.pipeline import LightEstimator
    from lightest.shadows import Mesh

log = logging.getLogger(__name__)

#: How to get rerun-sdk, for the error of a run that asks for a log without it.
INSTALL = "pip install 'lightest[rerun]'"
APPLICATION_ID = "lightest"
#: URL schemes of a viewer's gRPC endpoint (``rerun+http://127.0.0.1:9876/proxy``).
VIEWER_SCHEMES = ("rerun://", "rerun+http://", "rerun+https://")

#: The one timeline: each frame's timestamp, as a date where the recording's timestamps are
#: Unix times (from :data:`EPOCH_FROM_S` s on, 2001-09-09), else as a time since its start.
TIMELINE = "time"
EPOCH_FROM_S = 1e9

#: Entity paths: the scene (static) in the color camera's optical frame, metres.
WORLD = "world"
POINTS = "world/points"
PLANE = "world/plane"
OCCLUDERS = "world/occluders"
CAMERA = "world/camera"
#: Per frame: the color image, and under it ``shadows/<id>``, each light's shadow outline.
IMAGE = "world/camera/image"
SHADOWS = "world/camera/image/shadows"
#: Per frame, per light ``<id>``: its position, and ``<id>/to_centre`` a line to the plane
#: centre; cleared in the frames the light is not in.
LIGHTS = "world/lights"
#: Per frame: the ratio map the solver took the frame's lights from (:func:`_ratio`).
RATIO = "ratio"
#: Time series: ``intensity/<id>`` and ``intensity/ambient`` (shares of the full light),
#: ``timing_ms/<stage>`` (each key of the estimate's ``timing_ms``).
INTENSITY = "intensity"
TIMING = "timing_ms"

JPEG_QUALITY = 90
LIGHT_RADIUS_M = 0.03
PLANE_RGBA = (170, 170, 180, 90)
MESH_RGB = (120, 150, 200)
AMBIENT_RGB = (90, 90, 90)


class RerunError(Exception):
    """A log that cannot be made: rerun-sdk missing, a viewer that never took it."""


def import_rerun() -> ModuleType:
    """The ``rerun`` module; :class:`RerunError` naming the extra when it is missing.

    rerun's own log goes to stderr past Python's logging, in several lines where a viewer
    does not answer, which the :class:`RerunError` then says in one: it is shown where
    lightest logs at INFO (``lightest -v``), or as ``RUST_LOG`` says.
    """
    if "RUST_LOG" not in os.environ and not log.isEnabledFor(logging.INFO):
        os.environ["RUST_LOG"] = "off"  # read when rerun is first imported
    try:
        import rerun
    except ImportError as err:
        msg = f"rerun-sdk is not installed ({INSTALL})"
        raise RerunError(msg) from err
    return rerun


@dataclass(frozen=True)
class RerunSink:
    """Where a run's log goes: ``file``, an .rrd written under a temporary name that it takes
    when the run ends well; else the viewer at gRPC ``url``; else a viewer spawned for it."""

    file: Path | None = None
    url: str | None = None


class RunLog:
    """The rerun log of one run: :meth:`scene` once, then :meth:`frame` for each estimate.

    A context manager: entering imports rerun and opens the sink; leaving flushes it (a
    viewer that never took the log is a :class:`RerunError`), and a file takes its name
    only when no error left the block.
    """

    def __init__(self, sink: RerunSink, *, name: str) -> None:
        self.sink, self.name = sink, name
        self._stack = contextlib.ExitStack()
        self._shown: set[int] = set()
        self._styled: set[int] = set()
        self._epoch: bool | None = None
        self._last = -math.inf
        self._step = 0.0
        self._offset = 0.0

    def __enter__(self) -> RunLog:
        self.rr = rr = import_rerun()
        with self._stack as stack:
            self.rec = rec = rr.RecordingStream(APPLICATION_ID)
            # The recording's timestamps are the timeline, not when rerun was called.
            rec.set_log_time_enabled(False)
            rec.set_log_tick_enabled(False)
            if self.sink.file is not None:
                rec.save(stack.enter_context(atomic_path(self.sink.file)))
            elif self.sink.url is not None:
                rec.connect_grpc(self.sink.url)
            else:
                # The viewer of this environment, even where its bin/ is not on PATH.
                script = Path(sys.executable).with_name("rerun")
                rr.spawn(recording=rec, executable_path=str(script) if script.exists() else None)
            stack.callback(rec.disconnect)
            stack.callback(self._flush)
            rec.send_recording_name(self.name)
            self._stack = stack.pop_all()
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self._stack.__exit__(kind, error, traceback)

    def _flush(self) -> None:
        try:
            self.rec.flush()
        except RuntimeError as err:  # what rerun raises when no viewer took the log
            where = f"rerun viewer {self.sink.url}" if self.sink.url else "spawned rerun viewer"
            msg = f"{where}: {err}"
            raise RerunError(msg) from err

    def scene(self, estimator: LightEstimator) -> None:
        """The scene ``estimator`` was set up on, static: its points in the reference's
        colors, the plane over its inliers' extent, the occluder mesh, the camera."""
        rr, rec = self.rr, self.rec
        scene = estimator.scene
        geometry = scene.geometry
        plane = geometry.plane
        rec.log(WORLD, rr.ViewCoordinates.RDF, static=True)
        known = np.all(np.isfinite(geometry.points), axis=2)
        colors = np.clip(np.rint(scene.reference), 0, 255).astype(np.uint8)
        rec.log(POINTS, rr.Points3D(geometry.points[known], colors=colors[known]), static=True)
        to_camera = plane.frame
        local = to_camera.inverse().apply(geometry.points[known & plane.inliers])
        (x0, y0), (x1, y1) = local[:, :2].min(axis=0), local[:, :2].max(axis=0)
        corners = to_camera.apply(np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]]))
        corners -= plane.signed_distance(corners)[:, None] * plane.normal
        quad = rr.Mesh3D(
            vertex_positions=corners,
            triangle_indices=[[0, 1, 2], [0, 2, 3]],
            albedo_factor=PLANE_RGBA,
        )
        rec.log(PLANE, quad, static=True)
        mesh = estimator.mesh
        occluders = rr.Mesh3D(
            vertex_positions=mesh.vertices,
            triangle_indices=mesh.faces,
            vertex_normals=vertex_normals(mesh),
            albedo_factor=MESH_RGB,
        )
        rec.log(OCCLUDERS, occluders, static=True)
        intrinsics = geometry.intrinsics
        pinhole = rr.Pinhole(
            focal_length=[intrinsics.fx, intrinsics.fy],
            # rerun's pixel centres are at half-integers, lightest's at integers.
            principal_point=[intrinsics.cx + 0.5, intrinsics.cy + 0.5],
            resolution=[intrinsics.width, intrinsics.height],
            camera_xyz=rr.ViewCoordinates.RDF,
        )
        rec.log(CAMERA, pinhole, static=True)
        rec.log(
            f"{INTENSITY}/ambient", rr.SeriesLines(colors=AMBIENT_RGB, names="ambient"), static=True
        )
        blocks = estimator.pooling.mask
        self._ratio_base = np.zeros((*blocks.shape, 3), dtype=np.uint8)
        for where, rgb in (
            (geometry.background, BACKGROUND_RGB),
            (geometry.occluders, OCCLUDER_RGB),
        ):
            size = blocks.shape[::-1]
            small = cv2.resize(where.view(np.uint8), size, interpolation=cv2.INTER_NEAREST)
            self._ratio_base[small > 0] = rgb

    def frame(self, estimator: LightEstimator, frame: RGBDFrame, estimate: LightEstimate) -> None:
        """``frame`` and its ``estimate`` by ``estimator``, at the frame's timestamp."""
        rr, rec = self.rr, self.rec
        self._set_time(frame.timestamp)
        rec.log(IMAGE, _encoded(rr, frame.color, ".jpg"))
        rec.log(RATIO, _encoded(rr, self._ratio(estimator, frame), ".png"))
        centre = estimator.space.centre
        shape = frame.color.shape[:2]
        for light, mask in zip(estimate.lights, estimator.shadow_masks(estimate), strict=True):
            color = light_color(light.id)
            path = f"{LIGHTS}/{light.id}"
            label = f"light {light.id}"
            point = rr.Points3D(
                [light.position], colors=color, labels=label, radii=LIGHT_RADIUS_M, show_labels=True
            )
            rec.log(path, point)
            rec.log(f"{path}/to_centre", rr.LineStrips3D([[light.position, centre]], colors=color))
            # Closed, on rerun's pixel centres.
            outlines = [np.vstack([c[:, 0], c[:1, 0]]) + 0.5 for c in shadow_outlines(mask, shape)]
            rec.log(f"{SHADOWS}/{light.id}", rr.LineStrips2D(outlines, colors=color, labels=label))
            if light.id not in self._styled:
                style = rr.SeriesLines(colors=color, names=label)
                rec.log(f"{INTENSITY}/{light.id}", style, static=True)
                self._styled.add(light.id)
            rec.log(f"{INTENSITY}/{light.id}", rr.Scalars(light.intensity))
        shown = {light.id for light in estimate.lights}
        for gone in sorted(self._shown - shown):
            rec.log(f"{LIGHTS}/{gone}", rr.Clear(recursive=True))
            rec.log(f"{SHADOWS}/{gone}", rr.Clear(recursive=False))
        self._shown = shown
        rec.log(f"{INTENSITY}/ambient", rr.Scalars(estimate.ambient))
        for stage, ms in estimate.timing_ms.items():
            rec.log(f"{TIMING}/{stage}", rr.Scalars(ms))

    def _ratio(self, estimator: LightEstimator, frame: RGBDFrame) -> npt.NDArray[np.uint8]:
        """(h, w, 3) uint8 RGB picture of the ratio map the solver selected ``frame``'s
        lights on, a pixel per block of its working samples, in the colors of
        :func:`~lightest.ratio.ratio_image`: the ratio as grey (lit white), blocks without
        one green, background red, occluders blue. The estimator keeps no frame's ratios,
        so they are taken again."""
        blocks = estimator.sample_ratios.soft_ratio(frame.color)
        grey = np.rint(255 * np.clip(np.nan_to_num(blocks), 0.0, 1.0)).astype(np.uint8)
        colors = np.repeat(grey[:, None], 3, axis=1)
        colors[np.isnan(blocks)] = UNMATCHED_RGB
        picture = self._ratio_base.copy()
        picture[estimator.pooling.mask] = colors
        return picture

    def _set_time(self, seconds: float) -> None:
        """The timeline at ``seconds``, shifted past the last frame where the recording
        starts over (``lightest serve --loop``), so that it only goes forward."""
        if self._epoch is None:
            self._epoch = seconds >= EPOCH_FROM_S
        if seconds + self._offset < self._last:
            self._offset = self._last + self._step - seconds
        now = seconds + self._offset
        if self._last > -math.inf:
            self._step = now - self._last
        self._last = now
        if self._epoch:
            self.rec.set_time(TIMELINE, timestamp=now)
        else:
            self.rec.set_time(TIMELINE, duration=now)


def _encoded(rr: ModuleType, rgb: npt.NDArray[np.uint8], suffix: str) -> Any:
    """An ``rr.EncodedImage`` of (H, W, 3) uint8 RGB: JPEG or PNG by ``suffix``."""
    params = [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY] if suffix == ".jpg" else []
    ok, data = cv2.imencode(suffix, cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), params)
    if not ok:
        msg = f"{suffix} encoding of a {rgb.shape} image failed"
        raise OSError(msg)
    media_type = "image/jpeg" if suffix == ".jpg" else "image/png"
    return rr.EncodedImage(contents=data.tobytes(), media_type=media_type)


def vertex_normals(mesh: Mesh) -> npt.NDArray[np.float32]:
    """(V, 3) unit normals of ``mesh``'s vertices, the area-weighted mean of their faces'
    (a viewer shades a mesh without normals flat, its shape lost)."""
    corners = mesh.vertices[mesh.faces].astype(np.float64)
    faces = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normals = np.zeros((len(mesh.vertices), 3))
    for k in range(3):
        np.add.at(normals, mesh.faces[:, k], faces)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.divide(normals, length, out=np.zeros_like(normals), where=length > 0).astype(
        np.float32
    )
