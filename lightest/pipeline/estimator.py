"""The light estimator: set up once per static scene, then one :class:`LightEstimate` per frame.

Set-up: reference and geometry (:mod:`lightest.pipeline.setup`), the ratio estimator's pair
table, the occluder mesh, candidate lights and their cached shadow maps, the solver. Per
frame: ratio map on the working samples, per-channel ratios, selection, refinement,
intensities and colours, all vectorized.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from lightest.geometry import organized_points
from lightest.ratio import RatioConfig, RatioEstimator
from lightest.shadows import (
    ShadowRenderer,
    candidate_lights,
    candidate_shadow_maps,
    occluder_mesh,
    plane_samples,
    simplify_mesh,
)
from lightest.solve import LightSolver, ShadowBank, SolverConfig

if TYPE_CHECKING:
    from pathlib import Path

    import numpy.typing as npt

    from lightest.interfaces import Intrinsics, RGBDFrame
    from lightest.pipeline.setup import SceneSetup
    from lightest.shadows import Mesh, PlaneSamples
    from lightest.solve import LightEstimate

#: Ratio at or above which a sample counts as fully lit when measuring the lit colour.
LIT_RATIO = 0.97
#: Lowest height above the plane (m) at which refinement may probe a light.
MIN_LIGHT_HEIGHT = 0.05


@dataclass(frozen=True)
class EstimatorConfig:
    """Options of the whole per-frame estimate.

    ``candidates``: candidate lights on the shells above the plane. ``max_faces``: the
    occluder mesh is simplified to this many triangles (set-up time is linear in it).
    ``refine``: continuous position refinement beyond the candidate grid.
    ``cache_dir``: where candidate shadow maps are cached (default ``$XDG_CACHE_HOME/lightest``).
    """

    ratio: RatioConfig = field(default_factory=RatioConfig)
    solver: SolverConfig = field(default_factory=SolverConfig)
    candidates: int = 512
    max_faces: int = 4000
    refine: bool = True
    cache_dir: Path | None = None

    def with_max_lights(self, count: int) -> EstimatorConfig:
        select = dataclasses.replace(self.solver.select, max_lights=count)
        return dataclasses.replace(self, solver=dataclasses.replace(self.solver, select=select))


class LightEstimator:
    """Point lights and ambient of the frames of one static scene."""

    def __init__(
        self,
        scene: SceneSetup,
        intrinsics: Intrinsics,
        *,
        config: EstimatorConfig | None = None,
    ) -> None:
        self.config = config = config or EstimatorConfig()
        self.scene = scene
        timing: dict[str, float] = {}
        clock = time.perf_counter()
        plane = scene.geometry.plane
        self.ratio = RatioEstimator(scene.geometry, scene.reference, config=config.ratio)
        clock = _lap(timing, "pair_table", clock)
        factor = round(1 / config.ratio.scale)
        self.samples: PlaneSamples = plane_samples(
            plane.inliers,
            intrinsics,
            plane.normal,
            plane.offset,
            factor=factor,
            mask=self.ratio.work_plane,
        )
        points = organized_points(scene.depth, intrinsics)
        self.mesh: Mesh = simplify_mesh(
            occluder_mesh(
                points,
                np.isfinite(points).all(axis=2),
                scene.geometry.occluders,
                plane.normal,
                plane.offset,
            ),
            max_faces=config.max_faces,
        )
        clock = _lap(timing, "mesh", clock)
        self.renderer = ShadowRenderer(self.mesh, plane.normal, plane.offset, self.samples)
        positions = candidate_lights(
            plane.normal, plane.offset, plane.centroid, count=config.candidates
        )
        maps = candidate_shadow_maps(
            self.mesh,
            plane.normal,
            plane.offset,
            self.samples,
            positions,
            cache_dir=config.cache_dir,
            renderer=self.renderer,
        )
        clock = _lap(timing, "shadow_maps", clock)
        bank = ShadowBank.from_visibility(positions, maps.visibility)
        render = self._render if config.refine else None
        self.solver = LightSolver(bank, render, config=config.solver)
        _lap(timing, "solver", clock)
        self.setup_ms = timing

    def _render(self, positions: npt.NDArray[np.floating]) -> npt.NDArray[np.uint8]:
        """Visibility of arbitrary positions; ones below the plane cast no shadow map."""
        positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        plane = self.scene.geometry.plane
        above = positions @ plane.normal + plane.offset > MIN_LIGHT_HEIGHT
        out = np.ones((len(positions), len(self.samples)), dtype=np.uint8)
        if above.any():
            out[above] = self.renderer.render(positions[above])
        return out

    def sample_ratios(
        self, color: npt.NDArray[np.uint8]
    ) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32], npt.NDArray[np.float32]]:
        """Ratio (N,), per-channel ratios (N, 3) and the lit colour (3,) of a frame's samples.

        Per channel, a sample's shading is its linear value over the near-ambient reference
        (the albedo cancels); shading over that of the fully lit samples is its ratio.
        """
        delta = self.ratio.sample_ratios(color)
        with np.errstate(divide="ignore", invalid="ignore"):
            shading = self.ratio.sample_linear(color) / self.ratio.reference_linear
        lit = (delta >= LIT_RATIO) & np.isfinite(shading).all(axis=1)
        if lit.sum() < 16:
            return delta, np.full_like(shading, np.nan), np.ones(3, dtype=np.float32)
        lit_rgb = np.median(shading[lit], axis=0).astype(np.float32)
        delta_rgb = (shading / np.maximum(lit_rgb, 1e-6)).astype(np.float32)
        delta_rgb[np.isnan(delta)] = np.nan
        return delta, delta_rgb, lit_rgb

    def estimate(self, frame: RGBDFrame) -> LightEstimate:
        start = time.perf_counter()
        delta, delta_rgb, lit_rgb = self.sample_ratios(frame.color)
        ratio_ms = 1e3 * (time.perf_counter() - start)
        estimate = self.solver.step(
            delta, delta_rgb, frame=frame.index, timestamp=frame.timestamp, lit_rgb=lit_rgb
        )
        timing = {"ratio": ratio_ms, **estimate.timing_ms}
        timing["total"] = 1e3 * (time.perf_counter() - start)
        return dataclasses.replace(estimate, timing_ms=timing)

    def shadow_masks(self, estimate: LightEstimate) -> list[npt.NDArray[np.bool_]]:
        """(h, w) working-resolution shadow mask of each estimated light (for pictures)."""
        if not estimate.lights:
            return []
        visibility = self._render(np.stack([light.position for light in estimate.lights]))
        masks = []
        for row in visibility:
            mask = np.zeros(self.samples.mask.shape, dtype=bool)
            mask[self.samples.mask] = row == 0
            masks.append(mask)
        return masks

    def close(self) -> None:
        self.renderer.close()

    def __enter__(self) -> LightEstimator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _lap(timing: dict[str, float], name: str, since: float) -> float:
    now = time.perf_counter()
    timing[name] = 1e3 * (now - since)
    return now
