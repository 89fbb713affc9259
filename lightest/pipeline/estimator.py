"""The light estimator: set up once per static scene, then one :class:`LightEstimate` per frame.

Set-up: reference and geometry (:mod:`lightest.pipeline.setup`), the ratio estimator's pair
table, the occluder mesh, candidate lights and their cached shadow maps, the solver. Per
frame: ratio map and shading on the working samples, selection on the ratio, refinement,
then intensities, distances and colours fitted to the shading, all vectorized.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from lightest.color import LUMINANCE_WEIGHTS
from lightest.interfaces import FrameRatios
from lightest.ratio import RatioConfig, RatioEstimator
from lightest.shadows import (
    SampleGrid,
    ShadowRenderer,
    block_pooling,
    candidate_lights,
    candidate_shadow_maps,
    finite_mean,
    occluder_mesh,
    plane_samples,
    simplify_mesh,
)
from lightest.solve import (
    BudgetConfig,
    JointConfig,
    LightSolver,
    RefineConfig,
    SearchLevel,
    SelectConfig,
    ShadowBank,
    SolverConfig,
    sample_blocks,
)

if TYPE_CHECKING:
    from pathlib import Path

    import numpy.typing as npt

    from lightest.interfaces import Intrinsics, LightEstimate, RGBDFrame
    from lightest.pipeline.setup import SceneSetup
    from lightest.shadows import Mesh, PlaneSamples

#: Ratio at or above which a sample counts as fully lit when measuring the lit colour.
LIT_RATIO = 0.97
#: Most lit samples the lit colour's median is taken over.
LIT_COLOUR_SAMPLES = 8192
#: Fewest fully lit samples for a lit level (else the frame has no usable ratios).
MIN_LIT_SAMPLES = 64
#: Refits of the lit level, and how far below it (log shading) a sample leaves the fit.
LEVEL_ITERATIONS = 3
LEVEL_SHADOW_LOG = 0.06
#: The lit level (six coefficients) is fitted on every LEVEL_STRIDE-th sample, and only those
#: are voted on: the soft ratio needs the votes for nothing else (4x cheaper, as accurate).
LEVEL_STRIDE = 4
#: Lowest height above the plane (m) at which refinement may probe a light.
MIN_LIGHT_HEIGHT = 0.05
#: Farthest a light may be refined from the plane centre, over the outermost candidate shell:
#: shadows of slightly oversized occluders shrink as a light recedes, so an unbounded search
#: can drift toward infinity along the weakly constrained distance.
MAX_LIGHT_REACH = 1.25
#: Samples per block of the falloff, whose temporaries stay in cache (1.4x faster than all at once).
FALLOFF_BLOCK = 16384


#: The solver options of an estimator, which always fits the positions to the measured
#: shading (:mod:`lightest.solve.joint`): its pattern search need only pin the directions,
#: and stopping it at 8 mm and 12 rounds, not 4 mm and 24, cut the p99 of the bench suite's
#: frames from 1.10 to 0.83 s at the same accuracy. Its soft ratio keeps the shadows of weak
#: lights, so a new light needs a coefficient of 0.17, not 0.3: a suite recording's overhead
#: light (share 0.23), whose shadow lies mostly in two others', correlates 0.18, and at 0.3
#: was found only in some frames (the slowest response of the suite went from 9 frames to 2).
#: Every refinement runs to its end in the frame it is due in (see :func:`bounded_solver`).
SHADED_SOLVER = SolverConfig(
    select=SelectConfig(threshold=0.17),
    refine=RefineConfig(min_step=0.008, max_rounds=12),
    budget=BudgetConfig.unbounded(),
)


def bounded_solver(units: int) -> SolverConfig:
    """:data:`SHADED_SOLVER` with ``units`` of refinement work a frame
    (:class:`~lightest.solve.BudgetConfig`). A new light's search runs across its direction
    alone, a few rounds a frame, and the joint fit, its edge states decided on 4096 pixels,
    gives its distance: searched in space over a few frames, with the joint fit waiting for
    the search's end, the first light of a bench recording stayed 1.4 m off along its
    direction for 14 frames; searched across it, it was 4 mm off from its first frame."""
    return dataclasses.replace(
        SHADED_SOLVER,
        refine=dataclasses.replace(SHADED_SOLVER.refine, lateral=True),
        joint=JointConfig(decide_pixels=4096, iterations=10, pass_tol=0.005),
        budget=BudgetConfig(units=units),
    )


@dataclass(frozen=True)
class EstimatorConfig:
    """Options of the whole per-frame estimate.

    ``candidates``: candidate lights on the shells above the plane. ``max_faces``: the
    occluder mesh is simplified to this many triangles (set-up time is linear in it).
    ``refine``: continuous position refinement beyond the candidate grid.
    ``soft_ratio``: ratios from the shading over a smooth lit level (see
    :meth:`LightEstimator.sample_ratios`) rather than the votes' ratio.
    ``pool``: the solver works on blocks of ``pool`` x ``pool`` ratio samples (their mean
    ratio), which divides its per-frame and refinement cost by ``pool²``.
    ``cache_dir``: where candidate shadow maps are cached (default ``$XDG_CACHE_HOME/lightest``).
    ``search_pool`` and ``search_faces``: refinements search on blocks of that many samples
    a side, with the occluder mesh simplified to that many triangles (None: on the working
    samples and the mesh itself): on llvmpipe a round of 15 maps takes about 3 ms so, 27 ms
    on the working samples and a 4000-face mesh.
    """

    ratio: RatioConfig = field(default_factory=RatioConfig)
    solver: SolverConfig = field(default_factory=lambda: SHADED_SOLVER)
    candidates: int = 512
    max_faces: int = 4000
    refine: bool = True
    soft_ratio: bool = True
    pool: int = 1
    cache_dir: Path | None = None
    search_pool: int | None = None
    search_faces: int | None = None

    def with_max_lights(self, count: int) -> EstimatorConfig:
        select = dataclasses.replace(self.solver.select, max_lights=count)
        return dataclasses.replace(self, solver=dataclasses.replace(self.solver, select=select))

    def with_budget(self, units: int) -> EstimatorConfig:
        """This configuration with ``units`` of refinement work a frame (:func:`bounded_solver`),
        its searches on blocks of 2 x 2 samples and a 300-face mesh."""
        solver = dataclasses.replace(bounded_solver(units), select=self.solver.select)
        return dataclasses.replace(self, solver=solver, search_pool=2, search_faces=300)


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
        terms = _quadratic_terms(self.pooling.mask)
        self._level_terms = terms.astype(np.float32)
        # The soft ratio votes on the lit level's samples alone; the votes' ratio on all.
        blocks = len(self.pooling.members)
        self._fit_blocks = np.arange(0, blocks, LEVEL_STRIDE if config.soft_ratio else 1)
        self._fit_table = self.ratio.table.subset(self.pooling.members[self._fit_blocks].ravel())
        self._fit_terms = terms[:, self._fit_blocks]
        self._fit_normal = self._fit_terms @ self._fit_terms.T
        self._matched = np.isfinite(
            self.pooling.mean(np.where(self.ratio.table.matched, 1.0, np.nan))
        )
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
                np.isfinite(points).all(axis=2),
                scene.geometry.occluders,
                plane.normal,
                plane.offset,
                camera=scene.geometry.intrinsics,
            ),
            max_faces=config.max_faces,
        )
        clock = _lap(timing, "mesh", clock)
        self.renderer = ShadowRenderer(self.mesh, plane.normal, plane.offset, self.samples)
        self.search_renderer: ShadowRenderer | None = None
        search_blocks = block_pooling(self.pooling.mask, config.search_pool or 1)
        if config.search_pool is not None or config.search_faces is not None:
            self.search_renderer = ShadowRenderer(
                simplify_mesh(self.mesh, max_faces=config.search_faces or config.max_faces),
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
        bank = ShadowBank.from_visibility(positions, maps.visibility)
        render = self._render if config.refine else None
        search = None
        if config.refine and self.search_renderer is not None:
            search_render = functools.partial(self._render, renderer=self.search_renderer)
            search = SearchLevel(search_render, search_blocks.mean)
        self._points = self.samples.points.astype(np.float64)
        self._point_norms = np.einsum("ni,ni->n", self._points, self._points)
        centre = plane.centroid - (plane.centroid @ plane.normal + plane.offset) * plane.normal
        self._centre = centre
        self._reach = MAX_LIGHT_REACH * float(np.max(np.linalg.norm(positions - centre, axis=1)))
        self._centre_sample = int(np.argmin(np.linalg.norm(self._points - centre, axis=1)))
        self.solver = LightSolver(
            bank,
            render,
            search=search,
            falloff=self._falloff,
            centre=centre,
            blocks=sample_blocks(self.pooling.mask),
            grid=SampleGrid(self.pooling.mask),
            config=config.solver,
        )
        _lap(timing, "solver", clock)
        self.setup_ms = timing

    def _searched(self, positions: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        """Which (K, 3) positions lie in the searched space: above the plane, within reach."""
        plane = self.scene.geometry.plane
        above = positions @ plane.normal + plane.offset > MIN_LIGHT_HEIGHT
        return above & (np.linalg.norm(positions - self._centre, axis=1) <= self._reach)

    def _render(
        self, positions: npt.NDArray[np.floating], *, renderer: ShadowRenderer | None = None
    ) -> npt.NDArray[np.uint8]:
        """Visibility of arbitrary positions on the samples of ``renderer`` (the working
        ones by default); ones (no shadow) outside the searched space."""
        renderer = self.renderer if renderer is None else renderer
        positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        inside = self._searched(positions)
        out = np.ones((len(positions), len(renderer.samples)), dtype=np.uint8)
        if inside.any():
            out[inside] = renderer.render(positions[inside])
        return out

    def _falloff(
        self,
        positions: npt.NDArray[np.floating],
        pixels: npt.NDArray[np.intp] | None = None,
    ) -> npt.NDArray[np.float64]:
        """(K, N) unshadowed cosine / r² irradiance of (K, 3) lights over that at the plane
        centre, on the samples ``pixels`` (all if None): the intensities are shares at the
        centre, as the lights' falloff varies the shares across the plane (0 outside the
        searched space).

        On the plane ``n . (x - p)`` is the light's height ``h`` for every point p, so the
        factor is ``h / r³`` and, over the centre's, ``(r_c / r)³``.
        """
        positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        points, norms = self._points, self._point_norms
        if pixels is not None:
            points, norms = points[pixels], norms[pixels]
        squares = np.einsum("ki,ki->k", positions, positions)[:, None]
        r2_centre = np.sum((positions - self._centre) ** 2, axis=1)[:, None]
        factor = np.empty((len(positions), len(points)))
        # By blocks of samples, in place: K x N temporaries cost more than the arithmetic.
        for start in range(0, len(points), FALLOFF_BLOCK):
            block = slice(start, start + FALLOFF_BLOCK)
            r2 = squares - 2.0 * positions @ points[block].T
            r2 += norms[block]
            ratio = np.divide(r2_centre, np.maximum(r2, 1e-12, out=r2), out=r2)
            np.sqrt(ratio, out=factor[:, block])
            factor[:, block] *= ratio
        factor[~self._searched(positions)] = 0.0
        return factor

    def sample_ratios(self, color: npt.NDArray[np.uint8]) -> FrameRatios:
        """The ratios and shading of a frame's samples (see :class:`FrameRatios`).

        A sample's shading is its linear value over the near-ambient reference (the albedo
        cancels); samples with no partner of their albedo have no ratio. The votes decide
        which samples are fully lit; the lit shading varies smoothly over the table
        (point-light falloff), so a quadratic fitted to it robustly is the lit level, and
        shading over that level is the ratio: soft, free of the falloff, and it keeps the
        shadows of weak lights that are shallower than the vote's eps_L step. Six
        coefficients need few samples, so only every ``LEVEL_STRIDE``-th is voted on.
        ``soft_ratio=False`` keeps the votes' own ratio, on every sample.
        """
        linear = self.ratio.sample_linear(color)
        with np.errstate(divide="ignore", invalid="ignore"):
            shading_rgb = self.pooling.mean(linear / self.ratio.reference_linear)
        shading = shading_rgb @ LUMINANCE_WEIGHTS.astype(np.float32)
        known = self._matched & np.isfinite(shading) & (shading > 0)
        fit = self._fit_blocks
        votes = self.ratio.ratios(linear, self._fit_table).reshape(len(fit), -1)
        fit_delta = finite_mean(votes)
        lit = known[fit] & (fit_delta >= LIT_RATIO)
        if lit.sum() < MIN_LIT_SAMPLES:
            delta = self.pooling.mean(self.ratio.ratios(linear))
            return FrameRatios(delta, None, None, np.ones(3, dtype=np.float32))
        log_shading = np.log(np.where(known[fit], shading[fit], np.float32(1.0)))
        level = np.exp(self._lit_level(log_shading, lit, known[fit], fit_delta))
        if self.config.soft_ratio:
            delta = np.where(known, np.minimum(shading / level, 1.0), np.nan).astype(np.float32)
        else:
            delta = fit_delta
        # A regular subsample of the lit samples is as robust and several times cheaper.
        lit_samples = fit[np.flatnonzero(lit)[:: max(1, int(lit.sum()) // LIT_COLOUR_SAMPLES)]]
        # Channels-major, so each channel's median is one partition of a contiguous row.
        lit_colours = np.ascontiguousarray(np.take(shading_rgb, lit_samples, axis=0).T)
        lit_colours /= level[lit_samples]
        middle = lit_colours.shape[1] // 2
        lit_rgb = np.partition(lit_colours, middle, axis=1)[:, middle].astype(np.float32)
        centre = level[self._centre_sample]
        shading = np.where(known, shading / centre, np.float32(np.nan))
        # Channel by channel: numpy broadcasts a (3,) factor over (N, 3) three times slower.
        for channel, factor in enumerate(1.0 / (centre * np.maximum(lit_rgb, 1e-6))):
            shading_rgb[:, channel] *= factor
        shading_rgb[~known] = np.nan
        return FrameRatios(delta, shading, shading_rgb, lit_rgb)

    def _lit_level(
        self,
        log_shading: npt.NDArray[np.floating],
        lit: npt.NDArray[np.bool_],
        known: npt.NDArray[np.bool_],
        delta: npt.NDArray[np.float32],
    ) -> npt.NDArray[np.float32]:
        """Log lit shading level of every sample: a quadratic in image coordinates fitted to
        the log shading of the fit samples, refitted without those well below it (shadows
        the votes missed). Arguments are (F,) over the fit samples."""
        # Terms-major (6, F) normal equations, kept up to date by the samples whose weight
        # changes (a few hundred a refit) instead of summed over all of them each time.
        terms = self._fit_terms
        usable = known & (delta >= 0.5)
        kept = lit
        # Most samples are lit: all samples' normal matrix less the few that are not.
        normal = self._fit_normal - _normal_sums(terms, log_shading, ~kept)[0]
        rhs = terms @ np.where(kept, log_shading, 0.0)
        regularizer = 1e-9 * np.eye(len(terms))
        for _ in range(LEVEL_ITERATIONS - 1):
            log_level = np.linalg.solve(normal + regularizer, rhs) @ terms
            refit = usable & (log_shading - log_level > -LEVEL_SHADOW_LOG)
            added, add_rhs = _normal_sums(terms, log_shading, refit & ~kept)
            removed, remove_rhs = _normal_sums(terms, log_shading, kept & ~refit)
            normal, rhs, kept = normal + added - removed, rhs + add_rhs - remove_rhs, refit
        coefficients = np.linalg.solve(normal + regularizer, rhs).astype(np.float32)
        return coefficients @ self._level_terms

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
        if self.search_renderer is not None:
            self.search_renderer.close()
        self.renderer.close()

    def __enter__(self) -> LightEstimator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _normal_sums(
    terms: npt.NDArray[np.float64],
    values: npt.NDArray[np.floating],
    rows: npt.NDArray[np.bool_],
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Normal matrix (T, T) and right-hand side (T,) of the least-squares fit of ``values``
    by the (T, N) ``terms`` over the True samples of ``rows``."""
    picked = terms[:, rows]
    return picked @ picked.T, picked @ values[rows]


def _quadratic_terms(mask: npt.NDArray[np.bool_]) -> np.ndarray:
    """(6, N) terms 1, u, v, u², uv, v² of the image coordinates, scaled to [-1, 1], of the
    True pixels of ``mask``."""
    rows, cols = np.nonzero(mask)
    u = 2 * cols / mask.shape[1] - 1
    v = 2 * rows / mask.shape[0] - 1
    return np.stack([np.ones_like(u), u, v, u * u, u * v, v * v]).astype(np.float64)


def _lap(timing: dict[str, float], name: str, since: float) -> float:
    now = time.perf_counter()
    timing[name] = 1e3 * (now - since)
    return now
