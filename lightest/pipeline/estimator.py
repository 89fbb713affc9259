"""The light estimator: set up once per static scene, then one :class:`LightEstimate` per frame.

Set-up: reference and geometry (:mod:`lightest.pipeline.setup`), the ratio estimator's pair
table, the occluder mesh, candidate lights and their cached shadow maps, the solver. Per
frame: ratio map and shading on the working samples (:mod:`lightest.ratio.shading`), then
the solver (:mod:`lightest.solve`): selection on the ratio, refinement, intensities,
distances and colors fitted to the shading (:mod:`lightest.shadows.falloff`).
"""

from __future__ import annotations

import dataclasses
import functools
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from lightest.pooling import block_pooling
from lightest.ratio import RatioConfig, RatioEstimator
from lightest.ratio.shading import ShadingConfig, ShadingSampler
from lightest.shadows import (
    LightSpace,
    PlaneFalloff,
    SampleGrid,
    ShadowRenderer,
    candidate_lights,
    candidate_shadow_maps,
    occluder_mesh,
    plane_samples,
    simplify_mesh,
)
from lightest.solve import (
    LightSolver,
    SearchLevel,
    ShadowBank,
    SolverConfig,
    sample_blocks,
)
from lightest.solve.discover import DirectionBank, DiscoverConfig, Discovery, block_shadows

if TYPE_CHECKING:
    from pathlib import Path

    import numpy.typing as npt

    from lightest.interfaces import Intrinsics, LightEstimate, RGBDFrame
    from lightest.pipeline.setup import SceneSetup
    from lightest.shadows import Mesh, PlaneSamples


@dataclass(frozen=True)
class EstimatorConfig:
    """Options of the whole per-frame estimate.

    ``candidates``: candidate lights on the shells above the plane. ``max_faces``: the
    occluder mesh is simplified to this many triangles (set-up time is linear in it).
    ``refine``: continuous position refinement beyond the candidate grid.
    ``shading``: how the ratios and shading of a frame's samples are taken
    (:mod:`lightest.ratio.shading`).
    ``pool``: the solver works on blocks of ``pool`` x ``pool`` ratio samples (their mean
    ratio), which divides its per-frame and refinement cost by ``pool²``.
    ``cache_dir``: where candidate shadow maps are cached (default ``$XDG_CACHE_HOME/lightest``).
    ``search_pool`` and ``search_faces``: refinements search on blocks of that many samples
    a side, with the occluder mesh simplified to that many triangles (None: on the working
    samples and the mesh itself), about 9x cheaper a round (docs/tuning.md).
    ``min_light_height`` (m): lowest a light may be refined to above the plane;
    ``light_reach``: farthest from the plane centre, over the outermost candidate shell
    (shadows of slightly oversized occluders shrink as a light recedes, so an unbounded
    search can drift away along the weakly constrained distance).
    ``waited_solver``: options of the solver of a frame whose lights are waited for (the
    first after a start or a cut, :mod:`lightest.pipeline.background`), which runs on the
    working samples and the whole mesh; None: ``solver``'s, on the search level.
    """

    ratio: RatioConfig = field(default_factory=RatioConfig)
    solver: SolverConfig = field(default_factory=SolverConfig)
    candidates: int = 512
    max_faces: int = 4000
    refine: bool = True
    shading: ShadingConfig = field(default_factory=ShadingConfig)
    pool: int = 1
    cache_dir: Path | None = None
    search_pool: int | None = None
    search_faces: int | None = None
    min_light_height: float = 0.05
    light_reach: float = 1.25
    waited_solver: SolverConfig | None = None

    def with_max_lights(self, count: int) -> EstimatorConfig:
        select = dataclasses.replace(self.solver.select, max_lights=count)
        return dataclasses.replace(self, solver=dataclasses.replace(self.solver, select=select))

    def with_budget(self, units: int) -> EstimatorConfig:
        """This configuration with ``units`` of refinement work a frame
        (:meth:`~lightest.solve.SolverConfig.with_budget`), its searches on blocks of 2 x 2
        samples and a 300-face mesh; a frame that is waited for is solved as before, to
        the end of its refinements (``waited_solver``)."""
        return dataclasses.replace(
            self,
            solver=self.solver.with_budget(units),
            search_pool=2,
            search_faces=300,
            waited_solver=self.waited_solver or self.solver,
        )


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
        self.pooling = block_pooling(self.ratio.work_plane, config.pool)
        self.samples: PlaneSamples = plane_samples(
            plane.inliers,
            intrinsics,
            plane.normal,
            plane.offset,
            factor=round(1 / config.ratio.scale) * config.pool,
            mask=self.pooling.mask,
        )
        points = scene.geometry.points
        self.mesh: Mesh = simplify_mesh(
            occluder_mesh(
                points,
                np.all(np.isfinite(points), axis=2),
                scene.geometry.occluders,
                plane.normal,
                plane.offset,
                camera=scene.geometry.intrinsics,
            ),
            max_faces=config.max_faces,
        )
        clock = _lap(timing, "mesh", clock)
        self.renderer = ShadowRenderer(self.mesh, plane.normal, plane.offset, self.samples)
        self.intrinsics = intrinsics
        self.search_renderer: ShadowRenderer | None = None
        self.aim_renderer: ShadowRenderer | None = None
        self.search_mesh = self.mesh
        # The working samples pooled into the search level's blocks (themselves if none).
        self.search_blocks = search_blocks = block_pooling(
            self.pooling.mask, config.search_pool or 1
        )
        if config.search_pool is not None or config.search_faces is not None:
            self.search_mesh = simplify_mesh(
                self.mesh, max_faces=config.search_faces or config.max_faces
            )
            self.search_renderer = ShadowRenderer(
                self.search_mesh,
                plane.normal,
                plane.offset,
                plane_samples(
                    plane.inliers,
                    intrinsics,
                    plane.normal,
                    plane.offset,
                    factor=self.samples.factor * (config.search_pool or 1),
                    mask=search_blocks.mask,
                ),
                context=self.renderer.ctx,
            )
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
        self.bank = ShadowBank.from_visibility(positions, maps.visibility)
        search = None
        if config.refine and self.search_renderer is not None:
            search_render = functools.partial(self._render, renderer=self.search_renderer)
            search = SearchLevel(search_render, search_blocks.mean)
        centre = plane.centroid - (plane.centroid @ plane.normal + plane.offset) * plane.normal
        self.space = LightSpace(
            plane.normal,
            plane.offset,
            centre,
            reach=config.light_reach * float(np.max(np.linalg.norm(positions - centre, axis=1))),
            min_height=config.min_light_height,
        )
        self.falloff = PlaneFalloff(self.samples.points, self.space)
        middle = int(np.argmin(np.linalg.norm(self.falloff.points - centre, axis=1)))
        self.sample_ratios = ShadingSampler(self.ratio, self.pooling, middle, config.shading)
        self.solver = self.solver_of(config.solver, search)
        _lap(timing, "solver", clock)
        self.setup_ms = timing

    def solver_of(self, config: SolverConfig, search: SearchLevel | None = None) -> LightSolver:
        """A solver of this scene with ``config`` on its candidate bank, refining on the
        working samples, or searching on ``search``."""
        return LightSolver(
            self.bank,
            self._render if self.config.refine else None,
            search=search,
            falloff=self.falloff,
            centre=self.space.centre,
            blocks=sample_blocks(self.pooling.mask),
            grid=SampleGrid(self.pooling.mask),
            config=config,
        )

    def discovery(self, config: DiscoverConfig | None = None) -> Discovery:
        """The frame path's bank of directions (:mod:`lightest.solve.discover`) at the
        candidates' median distance, its shadows rendered on the search level's samples
        when there is one (several times cheaper), from the cache when present. Where the
        config aims a light found, its shadows are drawn on two by two samples a block (13
        maps and their block means in 1.2 ms on llvmpipe, about 2 ms on the search level's
        four by four)."""
        config = DiscoverConfig() if config is None else config
        renderer = self.search_renderer or self.renderer
        blocks = block_pooling(
            self.search_blocks.mask, max(1, config.block // (self.config.search_pool or 1))
        )
        plane = self.scene.geometry.plane
        centre = self.space.centre
        radius = float(np.median(np.linalg.norm(self.bank.positions - centre, axis=1)))
        plane_equation = (plane.normal, plane.offset)
        positions = DirectionBank.positions(plane_equation, centre, radius, config.count)
        maps = candidate_shadow_maps(
            self.search_mesh,
            plane.normal,
            plane.offset,
            renderer.samples,
            positions,
            cache_dir=self.config.cache_dir,
            renderer=renderer,
        )
        inside = self.space.contains(positions)
        visibility = np.where(inside[:, None], maps.visibility, np.uint8(1))
        bank = DirectionBank.of_visibility(positions, visibility, blocks.mean_of_maps, centre)
        # The first draw compiles the renderer's shaders (tens of ms on llvmpipe): here,
        # not in the frame of the first jump.
        self.renderer.render(self.bank.positions[:1])

        if not config.aim_degrees:
            return Discovery(bank, self.search_blocks.then(blocks), config)
        aim_pool = max(1, config.block // 2)
        aim_level = block_pooling(self.pooling.mask, aim_pool)
        aim_blocks = block_pooling(aim_level.mask, config.block // aim_pool)
        if self.aim_renderer is None:
            self.aim_renderer = ShadowRenderer(
                self.search_mesh,
                plane.normal,
                plane.offset,
                plane_samples(
                    plane.inliers,
                    self.intrinsics,
                    plane.normal,
                    plane.offset,
                    factor=self.samples.factor * aim_pool,
                    mask=aim_level.mask,
                ),
                context=self.renderer.ctx,
            )
        aim = self.aim_renderer
        aim.render(self.bank.positions[:1])  # its own shaders, compiled here too

        def shadows(at: npt.NDArray[np.float64]) -> npt.NDArray[np.float32]:
            return block_shadows(self._render(at, renderer=aim), aim_blocks.mean_of_maps)

        return Discovery(bank, self.search_blocks.then(blocks), config, shadows)

    def _render(
        self, positions: npt.NDArray[np.floating], *, renderer: ShadowRenderer | None = None
    ) -> npt.NDArray[np.uint8]:
        """Visibility of arbitrary positions on the samples of ``renderer`` (the working
        ones by default); ones (no shadow) outside the searched space."""
        renderer = self.renderer if renderer is None else renderer
        positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        inside = self.space.contains(positions)
        out = np.ones((len(positions), len(renderer.samples)), dtype=np.uint8)
        if inside.any():
            out[inside] = renderer.render(positions[inside])
        return out

    def estimate(self, frame: RGBDFrame) -> LightEstimate:
        start = time.perf_counter()
        ratios = self.sample_ratios(frame.color)
        ratio_ms = 1e3 * (time.perf_counter() - start)
        estimate = self.solver.step(ratios, frame=frame.index, timestamp=frame.timestamp)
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
        for renderer in (self.aim_renderer, self.search_renderer):
            if renderer is not None:
                renderer.close()
        self.renderer.close()

    def __enter__(self) -> LightEstimator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _lap(timing: dict[str, float], name: str, since: float) -> float:
    now = time.perf_counter()
    timing[name] = 1e3 * (now - since)
    return now
