"""Per-frame light estimation with state carried across frames.

``LightSolver.step`` runs, on one ratio map: the greedy selection over grid candidates and
tracked maps (new or moved lights are refined off the grid with the render callable), the
robust constrained intensities, per-channel colours when an RGB ratio map is given (which
make the intensities shares of ``intensity × color``, not of luminance), and the tracker
that assigns ids. Refinement is the costly stage, and it runs only when a grid candidate
beats every tracked map (a light appears or moves), or when the maps rendered around a
tracked light say it moved by less than the grid resolves (:mod:`lightest.solve.drift`); a
static light is re-chosen through its cached map at the cost of a few dot products. Picks
that refine onto an already chosen light (the fringe of a shadow the occluder mesh does not
quite reproduce) end their search there, and are remembered and not refined again while the
lights stay put. Whenever a light changed, all the lights' positions are then fitted
together to the falloff of the measured shading, which fixes the distances their shadows
hardly do, on maps whose edge pixels the frame itself decides (:mod:`lightest.solve.joint`,
:mod:`lightest.solve.observed`). While the ratio map has not changed since the last
selection but in the depth of its shadows (:mod:`lightest.solve.hold`), the selection itself
is skipped and the last frame's lights are kept, their intensities and colours fitted anew.
Lights fitted fainter than ``IntensityConfig.min_reported`` stay tracked and in the fit but
are not reported; their shares count as ambient.
"""

from __future__ import annotations

import operator
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from lightest.solve.colour import colour_shares, light_colours, rgb_to_cct
from lightest.solve.correlate import SHADOW_LEVEL, sequential_correlations
from lightest.solve.drift import DriftConfig, Probes, make_probes, moved
from lightest.solve.hold import HoldConfig, unchanged
from lightest.solve.intensities import (
    IntensityConfig,
    fit_pixels,
    solve_channels,
    solve_intensities,
)
from lightest.solve.joint import JointConfig, fit_positions
from lightest.solve.observed import MAX_LIGHTS, ObservedConfig, observed_maps
from lightest.solve.refine import PartialCorrelation, RefineConfig, refine_position
from lightest.solve.select import Pick, SelectConfig, near_any, select_lights
from lightest.solve.track import TrackConfig, Tracker
from lightest.solve.types import Light, LightEstimate

#: How many of the latest pixel sets lit by all picks but one are kept for reuse.
REMEMBERED_OTHERS_LIT = 8

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

    import numpy.typing as npt

    from lightest.solve.correlate import ShadowBank
    from lightest.solve.refine import Render
    from lightest.solve.track import Track

    Array = npt.NDArray[np.float64]

    #: Unshadowed irradiance (K, N) of (K, 3) unit lights relative to a reference point,
    #: on the given pixel indices only (all N if None).
    Falloff = Callable[[Array, npt.NDArray[np.intp] | None], Array]
    #: (N,) pixels within a width (samples) of the edge of an (N,) shadow mask.
    EdgeBand = Callable[[npt.NDArray[np.bool_], int], npt.NDArray[np.bool_]]


@dataclass(frozen=True)
class SolverConfig:
    """Options of every stage."""

    select: SelectConfig = field(default_factory=SelectConfig)
    refine: RefineConfig = field(default_factory=RefineConfig)
    intensity: IntensityConfig = field(default_factory=IntensityConfig)
    track: TrackConfig = field(default_factory=TrackConfig)
    drift: DriftConfig = field(default_factory=DriftConfig)
    hold: HoldConfig = field(default_factory=HoldConfig)
    observed: ObservedConfig = field(default_factory=ObservedConfig)
    joint: JointConfig = field(default_factory=JointConfig)


class LightSolver:
    """Lights of successive frames of one static scene.

    ``bank``: the candidate lights and their shadow maps on the N working pixels. ``render``:
    visibility (K, N) of (K, 3) positions, for refinement; without it positions stay at the
    sub-grid estimate. ``falloff``: unshadowed irradiance (K, N) of (K, 3) unit lights
    relative to a reference point; with it and a frame's measured ``shading`` the intensities
    are shares at that point, fitted to ``shading = s (L_a + sum_i L_i g_i O_i)`` (a light's
    share of the irradiance varies across the plane with its falloff ``g_i``; ``s`` absorbs
    exposure). Without them the fit is the paper's, ``delta = L_a + sum_i L_i O_i``.
    ``centre``: the scene centre, which lights' directions are seen from (see
    :func:`~lightest.solve.select.too_near`). ``blocks``: (N,) index of each pixel's patch
    of the plane, over which a frame is compared with the last selection's to hold the
    lights of an unchanged scene (:mod:`lightest.solve.hold`); None compares pixels.
    ``edge_band``: the pixels near a shadow's edge (they need the image layout); with it the
    positions are fitted on maps whose edges the frame decides (:mod:`lightest.solve.observed`).
    """

    def __init__(
        self,
        bank: ShadowBank,
        render: Render | None = None,
        *,
        falloff: Falloff | None = None,
        centre: npt.ArrayLike | None = None,
        blocks: npt.NDArray[np.intp] | None = None,
        edge_band: EdgeBand | None = None,
        config: SolverConfig | None = None,
    ) -> None:
        self.bank = bank
        self.blocks = blocks
        self.edge_band = edge_band
        self.centre = None if centre is None else np.asarray(centre, dtype=np.float64)
        self.render = render
        self.falloff = falloff
        self.config = SolverConfig() if config is None else config
        self.tracker = Tracker(self.config.track)
        # Grid candidates that refined onto a chosen light, while the lights stay put.
        self._fringe: set[int] = set()
        # Maps around each tracked light, by track id, to notice sub-grid moves.
        self._probes: dict[int, Probes] = {}
        # The ratio map the lights were last selected or refitted on, and their track ids.
        self._anchor: npt.NDArray[np.float32] | None = None
        self._last_ids: list[int] = []
        # The last fit's light positions, pixels and falloff there.
        self._last_gains: tuple[Array, npt.NDArray[np.intp], Array] | None = None
        # The latest (other picks' maps, the pixels they leave lit), to spare held frames the
        # dilations (the maps are the tracks' own arrays while held).
        self._others_lit: list[tuple[list[np.ndarray], npt.NDArray[np.bool_]]] = []

    def reset(self) -> None:
        """Forget the tracks (a cut in the recording)."""
        self.tracker = Tracker(self.config.track)
        self._fringe = set()
        self._probes = {}
        self._anchor = None
        self._last_ids = []
        self._last_gains = None
        self._others_lit = []

    def _fit_gains(self, positions: Array, pixels: npt.NDArray[np.intp] | None) -> Array:
        """``falloff`` of the lights of the intensity fit, the last one's again while the
        lights and the pixels are the same (every held frame)."""
        assert self.falloff is not None
        last = self._last_gains
        if pixels is None:
            return self.falloff(positions, None)
        if (
            last is not None
            and np.array_equal(last[0], positions)
            and np.array_equal(last[1], pixels)
        ):
            return last[2]
        gains = self.falloff(positions, pixels)
        self._last_gains = (positions, pixels, gains)
        return gains

    @staticmethod
    def _fit_maps(
        picks: Sequence[Pick],
        falloff: Falloff | None,
        pixels: npt.NDArray[np.intp] | None = None,
    ) -> list[Array]:
        """The design columns of ``picks``: their visibility, times their falloff if given,
        on ``pixels`` (all if None)."""
        maps = [p.visibility if pixels is None else p.visibility[pixels] for p in picks]
        if falloff is None or not picks:
            return maps
        return list(falloff(np.stack([p.position for p in picks]), pixels) * np.stack(maps))

    def _fit_positions(self, picks: list[Pick], target: Array, falloff: Falloff) -> set[int]:
        """Every pick's position fitted jointly to the falloff model (:mod:`lightest.solve.joint`)
        on maps whose edge pixels the frame decides (:mod:`lightest.solve.observed`), rendered
        anew after each pass; the indices moved."""
        render = self.render
        assert render is not None
        config = self.config
        if not config.joint.enabled or len(picks) > MAX_LIGHTS:
            return set()
        refitted: set[int] = set()
        # Where selection put them: their shadows' directions, for the fit's prior.
        anchors = np.stack([p.position for p in picks])
        for _ in range(config.joint.passes):
            positions = np.stack([p.position for p in picks])
            maps = np.stack([p.visibility for p in picks]).astype(np.float64)
            gains = falloff(positions, None)
            seen, excluded = maps, np.zeros(len(target), dtype=bool)
            if config.observed.enabled and self.edge_band is not None:
                band = config.observed.band
                unsure = np.stack([self.edge_band(m < SHADOW_LEVEL, band) for m in maps])
                seen, excluded = observed_maps(
                    maps,
                    gains,
                    target,
                    unsure,
                    outlier_sigmas=config.observed.outlier_sigmas,
                    intensity=config.intensity,
                )
            shares = solve_intensities(list(gains * seen), target, config=config.intensity)
            fitted = fit_positions(
                falloff,
                positions,
                seen,
                np.where(excluded, np.nan, target),
                shares.values[1:] >= config.joint.min_share,
                anchors=anchors,
                centre=self.centre,
                config=config.joint,
            )
            changed = np.flatnonzero(np.abs(fitted - positions).max(axis=1) > config.joint.tol)
            if not len(changed):
                break
            for i, visibility in zip(changed, render(fitted[changed]), strict=True):
                picks[i] = picks[i]._replace(
                    position=fitted[i], visibility=visibility.astype(np.float32)
                )
            refitted.update(int(i) for i in changed)
        return refitted

    def _follow_moves(
        self, picks: list[Pick], delta: npt.NDArray[np.float32], timing: dict[str, float]
    ) -> set[int]:
        """Refit the tracked picks whose probes say they moved (:mod:`lightest.solve.drift`);
        their indices."""
        assert self.render is not None
        refitted = set()
        for i, pick in enumerate(picks):
            if pick.track is None:
                continue
            probes = self._probes.get(self.tracker.tracks[pick.track].id)
            if probes is None:
                continue
            toward = moved(probes, delta, self._lit_by_others(picks, i), self.config.drift)
            if toward is None:
                continue
            begin = time.perf_counter()
            others = [p.visibility for j, p in enumerate(picks) if j != i]
            result = refine_position(
                self.render,
                PartialCorrelation(delta, others),
                np.stack([pick.position + probes.offsets[toward], pick.position]),
                # A local search: the light moved by about a probe offset.
                step=float(np.linalg.norm(probes.offsets[toward])),
                config=self.config.refine,
            )
            picks[i] = pick._replace(
                position=result.position,
                visibility=result.visibility,
                correlation=result.correlation,
            )
            refitted.add(i)
            timing["refine"] += 1e3 * (time.perf_counter() - begin)
        return refitted

    def _lit_by_others(self, picks: Sequence[Pick], i: int) -> npt.NDArray[np.bool_] | None:
        """(N,) pixels that no pick but the ``i``-th shadows, and that lie more than
        ``config.drift.clearance`` samples from the edges of those shadows (the real shadow of
        a moving light overruns its map there, and would read as a move); None without other
        picks."""
        others = [p.visibility for j, p in enumerate(picks) if j != i]
        if not others:
            return None
        for maps, lit in self._others_lit:
            if len(maps) == len(others) and all(map(operator.is_, maps, others)):
                return lit
        shadowed = np.logical_or.reduce([v < SHADOW_LEVEL for v in others])
        clearance = self.config.drift.clearance
        if self.edge_band is not None and clearance > 0:
            shadowed |= self.edge_band(shadowed, clearance)
        self._others_lit = [*self._others_lit[-REMEMBERED_OTHERS_LIT + 1 :], (others, ~shadowed)]
        return self._others_lit[-1][1]

    def _update_probes(
        self,
        tracks: Sequence[Track],
        picks: Sequence[Pick],
        fitted: set[int],
        delta: npt.NDArray[np.float32],
        timing: dict[str, float],
    ) -> None:
        """New probes around the lights fitted this frame; none for retired tracks."""
        assert self.render is not None
        begin = time.perf_counter()
        for i in fitted:
            self._probes[tracks[i].id] = make_probes(
                picks[i].position,
                picks[i].visibility,
                delta,
                self.render,
                others_lit=self._lit_by_others(picks, i),
                centre=self.centre,
                config=self.config.drift,
            )
        if fitted:
            timing["refine"] += 1e3 * (time.perf_counter() - begin)
        live = {track.id for track in self.tracker.tracks}
        self._probes = {k: v for k, v in self._probes.items() if k in live}

    def _select(
        self, delta: npt.NDArray[np.float32], timing: dict[str, float]
    ) -> tuple[list[Pick], set[int]]:
        """The greedy selection over the grid and the tracked maps, new lights refined; the
        picks and the indices of the new ones."""
        refine = None
        if self.render is not None:
            render = self.render
            step = self.config.refine.step or self.bank.spacing / 2

            def refine(
                position: Array,
                candidate: int,
                others: list[np.ndarray],
                passed_over: Callable[[Array], bool],
            ) -> tuple[Array, np.ndarray]:
                begin = time.perf_counter()
                starts = np.stack([position, self.bank.positions[candidate]])
                result = refine_position(
                    render,
                    PartialCorrelation(delta, others),
                    starts,
                    step=step,
                    config=self.config.refine,
                    # A pick that runs onto a chosen light is that light's fringe.
                    abandon=passed_over,
                )
                timing["refine"] += 1e3 * (time.perf_counter() - begin)
                return result.position, result.visibility

        pool, pool_maps = self.tracker.pool()
        seen = np.array([track.missed == 0 for track in self.tracker.tracks], dtype=bool)
        known_fringe = set(self._fringe)
        picks = select_lights(
            self.bank,
            delta,
            pool=pool,
            pool_maps=pool_maps,
            config=self.config.select,
            refine=refine,
            centre=self.centre,
            fringe=self._fringe,
            pool_seen=seen,
        )
        # Tracked picks carry their tracks' own maps (the same values), which the pixels
        # lit by the other picks are remembered by.
        tracks = self.tracker.tracks
        picks = [
            p if p.track is None else p._replace(visibility=tracks[p.track].visibility)
            for p in picks
        ]
        fresh = {i for i, pick in enumerate(picks) if pick.track is None}
        if fresh:
            # The lights changed: only what was passed over given this frame's still holds.
            self._fringe -= known_fringe
        return picks, fresh

    def _held(self, delta: npt.NDArray[np.float32]) -> list[Pick] | None:
        """The last frame's lights, as tracked picks in its order, if the ratio map has not
        changed since they were selected but in the depth of shadows it had then and has
        now (:mod:`lightest.solve.hold`), and each still correlates as selection would keep
        it; None otherwise."""
        if self._anchor is None or not self._last_ids:
            return None
        index = {track.id: k for k, track in enumerate(self.tracker.tracks)}
        if any(i not in index for i in self._last_ids):
            return None
        shaded = 1.0 - self.config.hold.change
        still_in_shadow = (delta < shaded) & (self._anchor < shaded)
        if not unchanged(delta, self._anchor, self.blocks, self.config.hold, still_in_shadow):
            return None
        tracks = [index[i] for i in self._last_ids]
        held = [self.tracker.tracks[k] for k in tracks]
        correlations = sequential_correlations(np.stack([t.visibility for t in held]), delta)
        if (correlations < self.config.select.keep_threshold).any():
            return None
        # The tracks' own maps, which stay the same arrays while the lights are held.
        return [
            Pick(k, None, float(r), track.fitted, track.visibility)
            for k, track, r in zip(tracks, held, correlations, strict=True)
        ]

    def step(
        self,
        delta: npt.ArrayLike,
        delta_rgb: npt.ArrayLike | None = None,
        *,
        frame: int,
        timestamp: float,
        lit_rgb: npt.ArrayLike | None = None,
        shading: npt.ArrayLike | None = None,
        shading_rgb: npt.ArrayLike | None = None,
    ) -> LightEstimate:
        """Lights of one frame.

        ``delta``: (N,) illumination ratio (1 = fully lit, NaN = unknown), which the lights
        are selected on; ``delta_rgb``: optional (N, 3) per linear RGB channel, for colours
        in the paper's fit; ``lit_rgb``: (3,) linear irradiance colour of fully lit pixels,
        up to scale (default white). ``shading``: (N,) measured irradiance, any scale (needs
        ``falloff``), and ``shading_rgb`` (N, 3) per channel over ``lit_rgb``: the physical
        fit's targets, used instead of ``delta`` and ``delta_rgb`` when given.
        """
        timing: dict[str, float] = {"refine": 0.0}
        start = time.perf_counter()
        delta = np.asarray(delta, dtype=np.float32)
        falloff = self.falloff if shading is not None else None
        target = delta
        if falloff is not None:
            target = np.asarray(shading, dtype=np.float64)
            delta_rgb = shading_rgb
        held = self._held(delta)
        if held is None:
            picks, fresh = self._select(delta, timing)
        else:
            picks, fresh = held, set()
        if self.render is not None:
            fresh |= self._follow_moves(picks, delta, timing)
        if held is None or fresh:
            self._anchor = delta.copy()  # the caller may reuse its buffer
        if falloff is not None and self.render is not None and fresh:
            begin = time.perf_counter()
            fresh |= self._fit_positions(picks, target, falloff)
            timing["refine"] += 1e3 * (time.perf_counter() - begin)
        separated = _separated(picks, self.config.select, self.centre)
        fresh = {k for k, i in enumerate(separated) if i in fresh}
        picks = [picks[i] for i in separated]
        mark = time.perf_counter()
        timing["select"] = 1e3 * (mark - start) - timing["refine"]

        # The fits run on a subsample of the pixels: build their columns there alone.
        pixels = fit_pixels(target, self.config.intensity.max_pixels)
        maps = self._fit_maps(picks, None if falloff is None else self._fit_gains, pixels)
        fit = solve_intensities(maps, target[pixels], config=self.config.intensity)
        timing["intensities"] = 1e3 * (time.perf_counter() - mark)

        mark = time.perf_counter()
        if delta_rgb is None:
            colours = np.ones((len(picks) + 1, 3))
            kelvin = np.full(len(picks) + 1, np.nan)
            shares = fit.values
        else:
            channels = solve_channels(maps, np.take(delta_rgb, pixels, axis=0), fit.weights)
            colours = light_colours(channels, lit_rgb)
            kelvin = rgb_to_cct(colours)
            shares = colour_shares(fit.values, colours)
        timing["colour"] = 1e3 * (time.perf_counter() - mark)

        mark = time.perf_counter()
        tracks = self.tracker.update(picks)
        self._last_ids = [track.id for track in tracks]
        timing["track"] = 1e3 * (time.perf_counter() - mark)
        if self.render is not None:
            self._update_probes(tracks, picks, fresh, delta, timing)
        reported = fit.values[1:] >= self.config.intensity.min_reported
        lights = tuple(
            Light(
                track.id,
                track.position,
                shares[i + 1],
                colours[i + 1],
                kelvin[i + 1],
                pick.correlation,
            )
            for i, (track, pick) in enumerate(zip(tracks, picks, strict=True))
            if reported[i]
        )
        # What the faint lights add is as good as ambient, and the shares still sum to 1.
        ambient = shares[0] + float(np.sum(shares[1:][~reported]))
        timing["total"] = 1e3 * (time.perf_counter() - start)
        return LightEstimate(
            frame, timestamp, lights, ambient, colours[0], timing, held=held is not None
        )


def _separated(picks: list[Pick], config: SelectConfig, centre: Array | None) -> list[int]:
    """Indices of ``picks`` not too near an earlier (better) one
    (:func:`~lightest.solve.select.too_near`).

    Selection keeps new lights apart, but polishing moves them, and a tracked light is not
    checked again: two picks this close are one light whose shadow the occluder mesh does
    not quite reproduce, split in two to fill the difference.
    """
    kept: list[int] = []
    for i, pick in enumerate(picks):
        if not near_any([picks[k].position for k in kept], config, centre, pick.position):
            kept.append(i)
    return kept
