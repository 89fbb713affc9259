"""Per-frame light estimation as flat stages over an explicit :class:`SolverState`.

One frame runs, in order:

1. **hold** (:mod:`lightest.solve.hold`): while the ratio map has not changed since the last
   selection but in the depth of its shadows, the last frame's lights are kept;
2. **select** (:mod:`lightest.solve.select`): otherwise the greedy selection over the grid
   candidates and the tracked lights' maps. Each grid pick starts a pattern search
   (:mod:`lightest.solve.refine`) and runs its first rounds before the next pick is chosen;
   one that runs onto a light already chosen is that light's shadow fringe, passed over;
3. **identify**: a grid pick near a tracked light not chosen this frame is that light,
   moved (it keeps its id); the others are new lights, and the joint fit is due;
4. **follow** (:mod:`lightest.solve.drift`): a settled light whose probes say it moved less
   than the grid resolves starts a local search, or aligns its shadow's edges with the
   frame's (:mod:`lightest.solve.align`);
5. **fit jointly** (:mod:`lightest.solve.joint`, :mod:`lightest.solve.observed`): while passes
   are due, the positions of the frame's lights are fitted together to the falloff of the
   measured shading, which fixes the distances their shadows hardly do;
6. **refine**: the searches in progress go on, a round for each light in turn, resumed on
   the next frame where the budget stops them (on the search level: a cheaper render of
   fewer samples when one is given); one that ends makes the joint fit due, which may run
   again now;
7. **align** and **probe**: aligning lights take a step; settled lights get maps rendered
   around them, which notice their later moves;
8. **intensities** and **colors** (:mod:`lightest.solve.intensities`,
   :mod:`lightest.solve.color`), then the report: smoothed positions, misses counted, lights
   unseen too long retired.

Stages 5-7 spend a budget of work counted per frame (:class:`BudgetConfig`). Unbounded, each
refinement runs to its end in the frame that needs it: the most accurate, and a frame in
which a light appears or moves takes tenths of a second on a CPU renderer. Bounded, a light
that appears or moves is reported at once and refined over the next frames under the same
id, and no frame does more than its budget pays for. The work is counted, not timed, so a
run is the same run to run either way. Lights fitted fainter than
``IntensityConfig.min_reported`` stay tracked and in the fit but are not reported; their
shares count as ambient.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple, TypeVar

import numpy as np

from lightest.color import rgb_to_cct
from lightest.interfaces import Light, LightEstimate
from lightest.solve.align import AlignConfig, align_step, at_distance, lateral_axes
from lightest.solve.color import color_shares, light_colors
from lightest.solve.correlate import SHADOW_LEVEL, sequential_correlations
from lightest.solve.drift import DriftConfig, make_probes, moved
from lightest.solve.hold import HoldConfig, unchanged
from lightest.solve.intensities import (
    IntensityConfig,
    fit_pixels,
    solve_channels,
    solve_intensities,
)
from lightest.solve.joint import JointConfig, JointFit, Prior, fit_positions
from lightest.solve.observed import MAX_LIGHTS, ObservedConfig, observed_maps
from lightest.solve.refine import (
    PartialCorrelation,
    RefineConfig,
    search_done,
    search_round,
    start_search,
)
from lightest.solve.select import SelectConfig, near_any, select_lights
from lightest.solve.state import SolverState, TrackConfig, TrackedLight, match_tracks, smoothed

if TYPE_CHECKING:
    from collections.abc import Callable, Mapping, Sequence

    import numpy.typing as npt

    from lightest.interfaces import FrameRatios
    from lightest.shadows import SampleGrid
    from lightest.solve.correlate import ShadowBank
    from lightest.solve.refine import Render, Search
    from lightest.solve.select import Pick

    Array = npt.NDArray[np.float64]

    #: Unshadowed irradiance (K, N) of (K, 3) unit lights relative to a reference point,
    #: on the given pixel indices only (all N if None).
    Falloff = Callable[[Array, npt.NDArray[np.intp] | None], Array]

#: Samples from the plane's border within which an edge may be the border's, not a shadow's.
INTERIOR_SAMPLES = 2
#: How many sets of lights' shadows (which shadow each pixel, each one's own) are
#: remembered, by the lights' positions.
REMEMBERED_SHADOWS = 8

T = TypeVar("T")


class SearchLevel(NamedTuple):
    """Where refinements search: ``render`` gives the visibility (K, M) of (K, 3) positions
    on M samples, and ``pool`` takes (..., N) values of the working samples to those M
    samples (a mean over blocks). Coarser than the working samples, each round is cheaper."""

    render: Render
    pool: Callable[[npt.NDArray[np.floating]], npt.NDArray[np.floating]]


@dataclass(frozen=True)
class BudgetConfig:
    """Work per frame, counted rather than timed so that a run is the same run to run.

    ``units`` of work a frame, spent by the joint passes due, the searches in progress, the
    aligning lights and the probes, in that order, each step only while it fits. A unit is
    a pattern-search round on the search level (one render call there: about 3 ms on
    llvmpipe for the estimator's); an alignment step costs ``align_cost`` (three maps on
    the working samples and their edges), a joint pass ``joint_cost``, a light's probes
    ``probe_cost`` (six maps). ``select_rounds``: rounds of each light found anew, run in
    the selection itself, so that its first estimate and the pixels it explains are off the
    grid. None (the default): no limit, every refinement runs to its end in the frame it is
    due in.
    """

    units: int | None = None
    select_rounds: int | None = None
    align_cost: int = 4
    joint_cost: int = 5
    probe_cost: int = 3

    def __post_init__(self) -> None:
        costs = (self.align_cost, self.joint_cost, self.probe_cost)
        if self.units is not None and self.units < max(costs):
            msg = f"a budget of {self.units} units a frame cannot pay for a step of {max(costs)}"
            raise ValueError(msg)


@dataclass(frozen=True)
class SolverConfig:
    """Options of every stage. ``relight_pixels``: the frame path's intensity fit
    (:meth:`LightSolver.relight`) runs on at most this many pixels (None: as the solver's),
    in 1.6 ms where 8192 take 2.7 ms, shares within about 1e-3. It decides nothing the
    solver keeps; in the solver's own fits, 4096 pixels moved the default recording's
    median error from 16 to 19 cm.
    """

    select: SelectConfig = field(default_factory=SelectConfig)
    refine: RefineConfig = field(default_factory=RefineConfig)
    intensity: IntensityConfig = field(default_factory=IntensityConfig)
    track: TrackConfig = field(default_factory=TrackConfig)
    drift: DriftConfig = field(default_factory=DriftConfig)
    hold: HoldConfig = field(default_factory=HoldConfig)
    observed: ObservedConfig = field(default_factory=ObservedConfig)
    joint: JointConfig = field(default_factory=JointConfig)
    align: AlignConfig = field(default_factory=AlignConfig)
    budget: BudgetConfig = field(default_factory=BudgetConfig)
    relight_pixels: int | None = 4096

    def with_budget(self, units: int, *, select_rounds: int = 2) -> SolverConfig:
        """These options with ``units`` of refinement work a frame and ``select_rounds``
        rounds for a light found anew. A new light's search then runs across its direction
        alone, a few rounds a frame, and the joint fit, its edge states decided on 4096
        pixels, gives its distance, which it holds once settled (see docs/tuning.md)."""
        return dataclasses.replace(
            self,
            refine=dataclasses.replace(self.refine, lateral=True),
            joint=dataclasses.replace(
                self.joint, decide_pixels=4096, iterations=10, pass_tol=0.005
            ),
            budget=BudgetConfig(units=units, select_rounds=select_rounds),
        )


class Selection(NamedTuple):
    """A frame's selection: its ``picks``, best first; the ``searches`` of its grid picks,
    by candidate; the grid candidates it found to be ``fringe`` (new to the fringe)."""

    picks: list[Pick]
    searches: dict[int, Search]
    fringe: frozenset[int]


class _Frame(NamedTuple):
    """One frame's inputs as the stages use them: ``delta`` float32 (N,); ``target``: what
    the intensities are fitted to (the shading with a falloff model, else ``delta``);
    ``channels`` (N, 3) the per-channel target, or None; ``lit_rgb`` or None."""

    delta: npt.NDArray[np.float32]
    target: npt.NDArray[np.floating]
    channels: npt.NDArray[np.floating] | None
    lit_rgb: npt.NDArray[np.floating] | None
    shaded: bool


class _Clock:
    """Milliseconds per stage of one frame, returned with its estimate."""

    def __init__(self) -> None:
        self.timing: dict[str, float] = {}
        self._start = self._mark = time.perf_counter()

    def total(self) -> float:
        return 1e3 * (time.perf_counter() - self._start)

    def lap(self, stage: str) -> None:
        now = time.perf_counter()
        self.timing[stage] = self.timing.get(stage, 0.0) + 1e3 * (now - self._mark)
        self._mark = now


class LightSolver:
    """Lights of successive frames of one static scene.

    ``bank``: the candidate lights and their shadow maps on the N working pixels. ``render``:
    visibility (K, N) of (K, 3) positions, for refinement; without it positions stay at the
    sub-grid estimate. ``search``: where refinements search (default: ``render`` on the
    working samples). ``falloff``: unshadowed irradiance (K, N) of (K, 3) unit lights
    relative to a reference point; with it and a frame's measured ``shading`` the
    intensities are shares at that point, fitted to ``shading = s (L_a + sum_i L_i g_i O_i)``
    (a light's share varies across the plane with its falloff ``g_i``; ``s`` absorbs
    exposure), and the positions are fitted to it jointly. Without them the fit is the
    paper's, ``delta = L_a + sum_i L_i O_i``. ``centre``: the scene centre, which lights'
    directions are seen from (see :func:`~lightest.solve.select.too_near`). ``blocks``: (N,)
    index of each pixel's patch of the plane, over which a frame is compared with the last
    selection's to hold the lights (:mod:`lightest.solve.hold`); None compares pixels.
    ``grid``: the samples' layout on their image grid, for what needs neighbours: with it
    the positions are fitted on maps whose edges the frame decides
    (:mod:`lightest.solve.observed`), and a light that moves a little can be followed by
    aligning its shadow's edges with the frame's (:mod:`lightest.solve.align`).

    :attr:`state` is all the solver carries between frames; :meth:`step` replaces it.
    """

    def __init__(
        self,
        bank: ShadowBank,
        render: Render | None = None,
        *,
        search: SearchLevel | None = None,
        falloff: Falloff | None = None,
        centre: npt.ArrayLike | None = None,
        blocks: npt.NDArray[np.intp] | None = None,
        grid: SampleGrid | None = None,
        config: SolverConfig | None = None,
    ) -> None:
        self.bank = bank
        self.render = render
        if search is None and render is not None:
            search = SearchLevel(render, lambda values: values)
        self.search = search
        self.falloff = falloff
        self.centre = None if centre is None else np.asarray(centre, dtype=np.float64)
        self.blocks = blocks
        self.grid = grid
        self._interior = None if grid is None else grid.interior(INTERIOR_SAMPLES)
        # The regions of a light that is alone: one inside the plane's rim.
        self._alone = None if self._interior is None else np.where(self._interior, 0, -1)
        self.config = SolverConfig() if config is None else config
        self.state = SolverState()
        # Memos keyed by values, not identities: the falloff on the fit's pixels, and which
        # of a set of lights shadow each pixel.
        self._gains: tuple[bytes, Array] | None = None
        self._shadowed: dict[bytes, tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]] = {}
        self._own: dict[bytes, list[npt.NDArray[np.intp]]] = {}

    def reset(self) -> None:
        """Forget the lights (a cut in the recording)."""
        self.state = SolverState()

    # -- the frame ------------------------------------------------------------------------

    def step(self, ratios: FrameRatios, *, frame: int, timestamp: float) -> LightEstimate:
        """Lights of one frame (see :class:`~lightest.interfaces.FrameRatios`)."""
        clock = _Clock()
        now = self._frame(ratios)
        state = self.state
        kept = self.held(state, now.delta)
        held = kept is not None
        # A held frame's coefficients are the estimate's while no refinement changes a map.
        chosen, correlations = kept if kept is not None else ([], None)
        if kept is None:
            state, chosen = self.identify(state, self.select(state, now.delta))
            state = dataclasses.replace(state, anchor=now.delta.copy())
            if set(chosen) != set(state.chosen):
                state = _unobserved(state, chosen)
        clock.lap("select")
        before = _progress(state)
        state = self.follow(state, chosen, now.delta)
        units = _limit(self.config.budget.units)
        # Passes due run first (they give the distances searches leave), and again after
        # the refinements (for those that ended this frame), as far as the units go.
        state, units = self.fit_jointly(state, chosen, now, units)
        state, chosen, units = self.refine(state, chosen, now.delta, units)
        state, units = self.fit_jointly(state, chosen, now, units)
        state, units = self.align(state, chosen, now.delta, units)
        state, units = self.probe(state, chosen, now.delta, units)
        if _progress(state) == before:
            clock.lap("select")  # the drift check alone: no refinement work
            clock.timing["refine"] = 0.0
        else:
            clock.lap("refine")
            correlations = None
            if held:  # the lights moved: later frames are held against this one
                state = dataclasses.replace(state, anchor=now.delta.copy())
        separated = self.separated(state, chosen)
        if separated != chosen:
            correlations = None
        chosen = separated
        self.state = state = self.report(state, chosen)
        clock.lap("track")
        lights = [state.light(i) for i in chosen]
        return self._estimate(lights, now, clock, correlations, (frame, timestamp), held=held)

    def relight(
        self,
        ratios: FrameRatios,
        lights: Sequence[TrackedLight],
        *,
        frame: int,
        timestamp: float,
    ) -> LightEstimate:
        """This frame's intensities and colors of ``lights`` where an earlier frame's
        :meth:`step` put them (:meth:`chosen`): the frame path of a solver whose selection
        and refinement run elsewhere (:mod:`lightest.pipeline.background`). It carries no
        state: a light that went out gets a share near 0 and is not reported, one that
        moved keeps its old shadow until the refinement catches up."""
        clock = _Clock()
        now, stamp = self._frame(ratios), (frame, timestamp)
        return self._estimate(lights, now, clock, None, stamp, pixels=self.config.relight_pixels)

    def chosen(self) -> list[TrackedLight]:
        """The last frame's lights, positions and maps only (what :meth:`relight` needs),
        in selection order, faint ones included."""
        return [
            TrackedLight(light.id, light.position, light.fitted, light.visibility)
            for light in map(self.state.light, self.state.chosen)
        ]

    def _estimate(
        self,
        lights: Sequence[TrackedLight],
        now: _Frame,
        clock: _Clock,
        correlations: Array | None,
        stamp: tuple[int, float],
        *,
        held: bool = False,
        pixels: int | None = None,
    ) -> LightEstimate:
        """The estimate of ``lights`` on frame ``now``, numbered and timed by ``stamp``
        (the correlations computed if not given), its intensities fitted on at most
        ``pixels`` (None: the intensity options')."""
        shares, colors, kelvin, reported = self.intensities(lights, now, clock, pixels)
        if correlations is None:
            correlations = (
                sequential_correlations(np.stack([x.visibility for x in lights]), now.delta)
                if lights
                else np.zeros(0)
            )
        out = tuple(
            Light(
                x.id,
                x.position,
                shares[k + 1],
                colors[k + 1],
                kelvin[k + 1],
                float(np.clip(r, -1, 1)),
            )
            for k, (x, r) in enumerate(zip(lights, correlations, strict=True))
            if reported[k]
        )
        # What the faint lights add is as good as ambient, and the shares still sum to 1.
        ambient = shares[0] + float(np.sum(shares[1:][~reported]))
        timing = {**clock.timing, "total": clock.total()}
        return LightEstimate(*stamp, out, ambient, colors[0], timing, held=held)

    def intensities(
        self,
        lights: Sequence[TrackedLight],
        now: _Frame,
        clock: _Clock,
        max_pixels: int | None = None,
    ) -> tuple[Array, Array, Array, npt.NDArray[np.bool_]]:
        """The robust constrained intensities (ambient first), per-channel colors when the
        frame has them (the shares are then of ``intensity x color``), their color
        temperatures, and which lights are bright enough to report; on at most
        ``max_pixels`` (None: the intensity options')."""
        pixels = fit_pixels(now.target, max_pixels or self.config.intensity.max_pixels)
        maps = self._design(lights, pixels, shaded=now.shaded)
        fit = solve_intensities(maps, now.target[pixels], config=self.config.intensity)
        clock.lap("intensities")
        if now.channels is None:
            colors = np.ones((len(lights) + 1, 3))
            kelvin = np.full(len(lights) + 1, np.nan)
            shares = fit.values
        else:
            channels = solve_channels(maps, np.take(now.channels, pixels, axis=0), fit.weights)
            colors = light_colors(channels, now.lit_rgb)
            kelvin = rgb_to_cct(colors)
            shares = color_shares(fit.values, colors)
            # A source that lights nothing has no color to tell: white, no temperature.
            colors = np.where(np.isfinite(colors), colors, 1.0)
        clock.lap("color")
        config = self.config.intensity
        fitted = fit.values[1:]
        reported = fitted >= config.min_reported
        faint = reported & (fitted < config.unseen_share)
        if faint.any():
            own = _own_shadow_medians(self._own_shadows(lights), faint, now.delta)
            lit = own >= 1.0 - config.min_reported
            reported &= ~(lit | (1.0 - own > config.deepest_shadow * fitted))
        return shares, colors, kelvin, reported

    def _frame(self, ratios: FrameRatios) -> _Frame:
        delta = np.asarray(ratios.delta, dtype=np.float32)
        if ratios.shading is not None and self.falloff is not None:
            target = np.asarray(ratios.shading, dtype=np.float64)
            return _Frame(delta, target, ratios.shading_rgb, ratios.lit_rgb, True)
        return _Frame(delta, delta, ratios.delta_rgb, ratios.lit_rgb, False)

    # -- stages ---------------------------------------------------------------------------

    def held(
        self, state: SolverState, delta: npt.NDArray[np.float32]
    ) -> tuple[list[int], Array] | None:
        """The last frame's lights and their coefficients, if the ratio map has not changed
        since they were selected but in the depth of shadows it had then and has now, and
        each still correlates as selection would keep it; None otherwise."""
        if state.anchor is None or not state.chosen:
            return None
        index = state.index()
        if any(i not in index for i in state.chosen):
            return None
        shaded = 1.0 - self.config.hold.change
        still_in_shadow = (delta < shaded) & (state.anchor < shaded)
        if not unchanged(delta, state.anchor, self.blocks, self.config.hold, still_in_shadow):
            return None
        maps = np.stack([state.light(i).visibility for i in state.chosen])
        correlations = sequential_correlations(maps, delta)
        if (correlations < self.config.select.keep_threshold).any():
            return None
        return list(state.chosen), correlations

    def select(self, state: SolverState, delta: npt.NDArray[np.float32]) -> Selection:
        """The greedy selection over the grid and the tracked lights' maps. Each grid pick's
        refinement runs its first ``budget.select_rounds`` rounds before the pixels in its
        shadow are dropped, so the lights after it are chosen on what it leaves, and a pick
        that runs onto a light already chosen is passed over at once (that light's fringe)."""
        lights = state.lights
        pool = np.stack([light.fitted for light in lights]) if lights else None
        maps = np.stack([light.visibility for light in lights]) if lights else None
        searches: dict[int, Search] = {}
        level = self.search
        refine = None
        if level is not None:
            pooled = level.pool(delta)
            config = self.config
            step = config.refine.step or self.bank.spacing / 2
            rounds = _limit(config.budget.select_rounds)

            def refine(
                position: Array,
                candidate: int,
                others: list[np.ndarray],
                passed_over: Callable[[Array], bool],
            ) -> tuple[Array, np.ndarray]:
                search = start_search(
                    np.stack([position, self.bank.positions[candidate]]),
                    step=step,
                    axes=lateral_axes(position, self.centre) if config.refine.lateral else None,
                )
                objective = PartialCorrelation(pooled, [level.pool(o) for o in others])
                for _ in range(rounds):
                    if search_done(search, config.refine):
                        break
                    search = search_round(
                        search, level.render, objective, config=config.refine, abandon=passed_over
                    )
                searches[candidate] = search
                if search.starts is not None:  # no round ran
                    return position, self.bank.visibility(candidate)
                return search.position, self._working_maps([search])[0]

        fringe = set(state.fringe)
        picks = select_lights(
            self.bank,
            delta,
            pool=pool,
            pool_maps=maps,
            pool_ids=[light.id for light in lights],
            pool_seen=np.array([light.missed == 0 for light in lights], dtype=bool),
            config=self.config.select,
            refine=refine,
            centre=self.centre,
            fringe=fringe,
        )
        return Selection(picks, searches, frozenset(fringe - state.fringe))

    def identify(self, state: SolverState, selection: Selection) -> tuple[SolverState, list[int]]:
        """Ids of the picks: a tracked pick's own; a grid pick near a light not chosen this
        frame is that light moved, the rest are new lights. Grid picks carry their
        refinements from the selection. The fringe gains this frame's; a new light leaves
        only those (the lights changed: what was passed over given them alone holds)."""
        picks, searches = selection.picks, selection.searches
        tracked = {p.track for p in picks if p.track is not None}
        loose = [k for k, p in enumerate(picks) if p.track is None]
        spare = [light for light in state.lights if light.id not in tracked]
        # Searches that leave distances to the joint fit take a moved light's (below).
        centre = self.centre if self.config.refine.lateral else None
        matched = match_tracks(
            [picks[k].position for k in loose], spare, self.config.track, centre=centre
        )
        lights = list(state.lights)
        index = state.index()
        next_id = state.next_id
        chosen: list[int] = []
        fringe, joint_passes = state.fringe | selection.fringe, state.joint_passes
        for k, pick in enumerate(picks):
            if pick.track is not None:
                chosen.append(pick.track)
                continue
            j = loose.index(k)
            found = self._found(pick, searches.get(pick.candidate))  # type: ignore[arg-type]
            if j in matched:
                old = lights[index[matched[j]]]
                found = self._at_distance_of(found, old)
                if not self.config.refine.lateral:
                    joint_passes = self.config.joint.passes  # its distance moved too
                lights[index[old.id]] = dataclasses.replace(found, id=old.id, position=old.position)
                chosen.append(old.id)
            else:
                # A new light: its distance is the shading's to fit.
                joint_passes = self.config.joint.passes
                lights.append(dataclasses.replace(found, id=next_id, missed=-1))
                chosen.append(next_id)
                next_id += 1
                fringe = selection.fringe
        state = dataclasses.replace(
            state,
            lights=tuple(lights),
            next_id=next_id,
            fringe=fringe,
            joint_passes=joint_passes,
        )
        return state, chosen

    def _at_distance_of(self, found: TrackedLight, old: TrackedLight) -> TrackedLight:
        """``found``, a grid pick taken for the tracked light ``old`` moved, at ``old``'s
        distance from the scene centre along its own direction, when searches leave
        distances to the joint fit (``refine.lateral``): a moving lamp keeps its distance
        better than a grid pick finds it."""
        if not self.config.refine.lateral or self.centre is None or self.render is None:
            return found
        position = at_distance(found.fitted, self.centre, np.linalg.norm(old.fitted - self.centre))
        search = found.search
        if search is not None:
            search = search._replace(position=position, proposal=np.zeros((0, 3)))
            if search.starts is not None:
                search = search._replace(starts=position[None])
        visibility = self.render(position[None])[0].astype(np.float32)
        return dataclasses.replace(found, fitted=position, visibility=visibility, search=search)

    def _found(self, pick: Pick, search: Search | None) -> TrackedLight:
        """A light at a grid pick with its refinement (id and history set by the caller)."""
        assert pick.candidate is not None
        done = search is None or search_done(search, self.config.refine)
        return TrackedLight(
            -1,
            pick.position,
            pick.position,
            np.asarray(pick.visibility, dtype=np.float32),
            search=None if done else search,
            candidate=None if done else pick.candidate,
            anchor=pick.position if done else None,
        )

    def follow(
        self, state: SolverState, chosen: Sequence[int], delta: npt.NDArray[np.float32]
    ) -> SolverState:
        """Settled lights whose probes say they moved start aligning (``align.enabled``,
        with a grid) or a local search, a probe offset long, from that probe and from where
        they were."""
        if self.search is None:
            return state
        changed = []
        for k, light_id in enumerate(chosen):
            light = state.light(light_id)
            if light.probes is None or not light.settled:
                continue
            lit = self._lit_by_others(state, chosen, k)
            toward, suspect, probes = moved(
                light.probes, delta, lit, self.config.drift, suspect=light.suspect
            )
            if toward is None:
                if suspect != light.suspect or probes is not light.probes:
                    changed.append(dataclasses.replace(light, suspect=suspect, probes=probes))
                continue
            if self.grid is not None and self.config.align.enabled:
                changed.append(
                    dataclasses.replace(light, aligning=True, steps=0, still=0, probes=None)
                )
                continue
            offset = light.probes.offsets[toward]
            lateral = self.config.refine.lateral
            search = start_search(
                np.stack([light.fitted + offset, light.fitted]),
                step=float(np.linalg.norm(offset)),
                axes=lateral_axes(light.fitted, self.centre) if lateral else None,
            )
            changed.append(dataclasses.replace(light, search=search, probes=None))
        return state.with_lights(changed)

    def align(
        self, state: SolverState, chosen: Sequence[int], delta: npt.NDArray[np.float32], units: int
    ) -> tuple[SolverState, int]:
        """A Gauss-Newton step of shadow-edge alignment (:mod:`lightest.solve.align`) for
        the aligning lights the ``units`` pay for, each from where its last step would carry
        it on; those whose steps stop moving them (or that took ``align.max_steps``) settle,
        and the joint fit is due. The units left."""
        if self.grid is None or self._interior is None or self.render is None:
            return state, units
        config = self.config
        cost = config.budget.align_cost
        changed: list[TrackedLight] = []
        joint_passes = state.joint_passes
        lights = [state.light(i) for i in chosen]
        casting = None
        for k, light in enumerate(lights):
            if not light.aligning or light.search is not None:
                continue
            if units < cost:
                break
            units -= cost
            start = light.fitted if light.velocity is None else light.fitted + light.velocity
            if casting is None:
                casting = self.casting(lights, delta)
            step = align_step(
                start,
                delta,
                self.render,
                self.grid,
                regions=self.regions(lights, k, casting),
                centre=self.centre,
                config=config.align,
            )
            still = light.still + 1 if step.step < config.align.tol else 0
            steps = light.steps + 1
            settled = still >= config.align.still_steps or steps >= config.align.max_steps
            if settled:
                joint_passes = config.joint.passes
            changed.append(
                dataclasses.replace(
                    light,
                    fitted=step.position,
                    visibility=step.visibility,
                    aligning=not settled,
                    still=still,
                    steps=0 if settled else steps,
                    velocity=None if settled else step.position - light.fitted,
                    # The shadows' direction, which the joint fit holds the light near.
                    anchor=step.position,
                    probes=None,
                    prior=self._carried(light, step.position),
                )
            )
        state = dataclasses.replace(state.with_lights(changed), joint_passes=joint_passes)
        return state, units

    def refine(
        self, state: SolverState, chosen: Sequence[int], delta: npt.NDArray[np.float32], units: int
    ) -> tuple[SolverState, list[int], int]:
        """The refinements in progress, a round on for each ``units``, a round for each
        light in turn, each on the partial correlation given the other chosen lights' maps.
        A light whose first refinement ends on another chosen light is dropped (its
        candidate joins the fringe); the others that moved get their maps on the working
        samples, and when one ends the joint fit is due. The units left."""
        level = self.search
        chosen = list(chosen)
        if level is None:
            return state, chosen, units
        searches = self._advance(level, state, chosen, level.pool(delta), units)
        units -= sum(
            search.renders - _rounds(state.light(i).search) for i, search in searches.items()
        )
        config = self.config
        joint_passes, fringe = state.joint_passes, set(state.fringe)
        lights, renders, dropped = [], [], set()
        for light_id, search in searches.items():
            light = state.light(light_id)
            done = search_done(search, config.refine)
            others = [state.light(i) for i in chosen if i != light_id]
            near = _near(others, config.select, self.centre)
            if done and light.candidate is not None and near(search.position):
                # Its shadow's fringe: the grid pick is passed over from now on.
                fringe.add(light.candidate)
                chosen.remove(light_id)
                dropped.add(light_id)
                continue
            if done:
                joint_passes = config.joint.passes
            if np.array_equal(search.position, light.fitted) and not done:
                lights.append(dataclasses.replace(light, search=search))
                continue
            light = dataclasses.replace(
                light,
                fitted=search.position,
                search=None if done else search,
                candidate=None if done else light.candidate,
                anchor=search.position if done else light.anchor,
                probes=None,
                prior=self._carried(light, search.position),
            )
            lights.append(light)
            renders.append(len(lights) - 1)
        if renders:
            maps = self._working_maps([searches[lights[k].id] for k in renders])
            for k, visibility in zip(renders, maps, strict=True):
                lights[k] = dataclasses.replace(lights[k], visibility=visibility)
        state = state.with_lights(lights)
        state = dataclasses.replace(
            state,
            lights=tuple(x for x in state.lights if x.id not in dropped),
            joint_passes=joint_passes,
            fringe=frozenset(fringe),
        )
        return state, chosen, units

    def _advance(
        self,
        level: SearchLevel,
        state: SolverState,
        chosen: Sequence[int],
        delta: npt.NDArray[np.floating],
        rounds: int,
    ) -> dict[int, Search]:
        """The chosen lights' searches after ``rounds`` rounds in turn, by id (those that
        ran)."""
        config = self.config
        started = {i: search for i in chosen if (search := state.light(i).search) is not None}
        searches: dict[int, Search] = {}
        objectives: dict[int, tuple[PartialCorrelation, Callable[[Array], bool] | None]] = {}
        while rounds > 0:
            active = [
                i for i in started if not search_done(searches.get(i, started[i]), config.refine)
            ]
            if not active:
                break
            for light_id in active[:rounds]:
                light = state.light(light_id)
                if light_id not in objectives:
                    others = [state.light(i) for i in chosen if i != light_id]
                    maps = [level.pool(o.visibility) for o in others]
                    near = _near(others, config.select, self.centre)
                    objectives[light_id] = (
                        PartialCorrelation(delta, maps),
                        near if light.candidate is not None else None,
                    )
                objective, abandon = objectives[light_id]
                search = searches.get(light_id, started[light_id])
                searches[light_id] = search_round(
                    search,
                    level.render,
                    objective,
                    config=config.refine,
                    abandon=abandon,
                    # Resumed on this frame's objective: the light's score is taken anew.
                    rescore=light_id not in searches and search.starts is None,
                )
                rounds -= 1
        return searches

    def _carried(self, light: TrackedLight, position: Array) -> Prior | None:
        """The prior of a settled ``light`` that its shadows moved across its ray to
        ``position``: what the shading said of its distance, which a fit of one frame's
        shading observes poorly, still holds there, but no better than to the length of
        the move (a lamp carried across the room changes its distance as it goes). None for
        a light in its first refinement, or one searched for along its ray as well."""
        prior = light.prior
        if prior is None or light.candidate is not None or not self.config.refine.lateral:
            return None
        assert self.centre is not None
        ray = (position - self.centre) / np.linalg.norm(position - self.centre)
        radial = float(ray @ prior.information @ ray)
        moved = float(np.sum((position - light.fitted) ** 2))
        radial /= 1.0 + radial * moved  # the variance along the ray grows by the move's
        return Prior(position, radial * np.outer(ray, ray))

    def _working_maps(self, searches: Sequence[Search]) -> list[npt.NDArray[np.float32]]:
        """The (N,) maps at the searches' positions on the working samples: their own when
        they search there, else rendered in one call."""
        render = _required(self.render, "renderer")
        if _required(self.search, "search level").render is render:
            return [np.asarray(search.visibility, dtype=np.float32) for search in searches]
        maps = render(np.stack([search.position for search in searches]))
        return list(maps.astype(np.float32))

    def fit_jointly(
        self, state: SolverState, chosen: Sequence[int], now: _Frame, units: int
    ) -> tuple[SolverState, int]:
        """While passes are due, the passes the ``units`` pay for of the joint fit of the
        chosen lights' positions to the falloff of the shading (:mod:`lightest.solve.joint`),
        on maps whose edge pixels the frame decides
        (:mod:`lightest.solve.observed`), rendered anew at the fitted positions; a light
        still searching goes on from its fitted position. The units left."""
        config = self.config
        lights = [state.light(i) for i in chosen]
        cost = config.budget.joint_cost
        if state.joint_passes <= 0:
            return state, units
        if self.render is None or self.falloff is None or not config.joint.enabled:
            return dataclasses.replace(state, joint_passes=0), units
        if not now.shaded or not 0 < len(lights) <= MAX_LIGHTS:
            return state, units
        passes = state.joint_passes
        priors = [_prior(light) if config.joint.priors else None for light in lights]
        fit: JointFit | None = None
        while passes > 0 and units >= cost:
            units -= cost
            positions = np.stack([light.fitted for light in lights])
            fit = self._joint_pass(self.falloff, lights, now.target, priors)
            fitted = fit.positions
            moved_far = np.abs(fitted - positions).max(axis=1) > config.joint.pass_tol
            if not moved_far.any():
                passes = 0
                break
            passes -= 1
            changed = np.flatnonzero(moved_far)
            maps = self.render(fitted[changed])
            for k, visibility in zip(changed, maps, strict=True):
                search = lights[k].search
                if search is not None and search.starts is None:
                    # Its search goes on from there: the joint fit has its distance.
                    search = search._replace(position=fitted[k], proposal=np.zeros((0, 3)))
                lights[k] = dataclasses.replace(
                    lights[k],
                    fitted=fitted[k],
                    visibility=visibility.astype(np.float32),
                    search=search,
                    probes=None,
                )
        # Once the fit converged, what this frame's shading says adds to each light's prior.
        if config.joint.priors and fit is not None and passes == 0:
            for j, earlier in enumerate(priors):
                known = fit.information[j] + (0.0 if earlier is None else earlier.information)
                lights[j] = dataclasses.replace(lights[j], prior=Prior(lights[j].fitted, known))
        return dataclasses.replace(state.with_lights(lights), joint_passes=passes), units

    def _joint_pass(
        self,
        falloff: Falloff,
        lights: Sequence[TrackedLight],
        target: npt.NDArray[np.floating],
        priors: Sequence[Prior | None],
    ) -> JointFit:
        """One fit of the positions (K, 3) of ``lights`` to the falloff of ``target``, each
        held by its ``priors``; with ``joint.decide_pixels``, all of it on that regular
        subsample of the pixels."""
        config = self.config
        joint = config.joint
        maps = np.stack([light.visibility for light in lights])
        if joint.decide_pixels is not None:
            pixels = fit_pixels(target, joint.decide_pixels)
            target, maps = target[pixels], maps[:, pixels]
            falloff = functools.partial(_on_pixels, falloff, pixels)
            joint = dataclasses.replace(joint, max_pixels=None)
        positions = np.stack([light.fitted for light in lights])
        seen = maps.astype(np.float64)
        gains = falloff(positions, None)
        if config.observed.enabled and self.grid is not None:
            band = config.observed.band
            unsure = np.stack(
                [self.grid.edge_band(light.visibility < SHADOW_LEVEL, band) for light in lights]
            )
            if config.joint.decide_pixels is not None:
                unsure = unsure[:, pixels]
            seen, excluded = observed_maps(
                seen,
                gains,
                target,
                unsure,
                outlier_sigmas=config.observed.outlier_sigmas,
                intensity=config.intensity,
            )
            target = np.where(excluded, np.nan, target)
        shares = solve_intensities(list(gains * seen), target, config=config.intensity)
        # Where the shadows put them: their directions, for the fit's prior.
        anchors = np.stack(
            [p if (p := light.anchor) is not None else light.fitted for light in lights]
        )
        return fit_positions(
            falloff,
            positions,
            seen,
            target,
            shares.values[1:] >= config.joint.min_share,
            anchors=anchors,
            centre=self.centre,
            priors=priors,
            config=joint,
        )

    def probe(
        self, state: SolverState, chosen: Sequence[int], delta: npt.NDArray[np.float32], units: int
    ) -> tuple[SolverState, int]:
        """The settled lights without probes that the ``units`` pay for get them, once no
        joint pass is due (it would move them). The units left."""
        if self.render is None or state.joint_passes > 0:
            return state, units
        cost = self.config.budget.probe_cost
        changed = []
        for k, light_id in enumerate(chosen):
            light = state.light(light_id)
            if light.probes is not None or not light.settled:
                continue
            if units < cost:
                break
            units -= cost
            probes = make_probes(
                light.fitted,
                light.visibility,
                delta,
                self.render,
                others_lit=self._lit_by_others(state, chosen, k),
                centre=self.centre,
                config=self.config.drift,
            )
            changed.append(dataclasses.replace(light, probes=probes, suspect=None))
        return state.with_lights(changed), units

    def separated(self, state: SolverState, chosen: Sequence[int]) -> list[int]:
        """The chosen lights not too near an earlier (better) one
        (:func:`~lightest.solve.select.too_near`).

        Selection keeps new lights apart, but refinement moves them, and a tracked light is
        not checked again: two lights this close are one whose shadow the occluder mesh does
        not quite reproduce, split in two to fill the difference.
        """
        kept: list[int] = []
        for light_id in chosen:
            position = state.light(light_id).fitted
            earlier = [state.light(i).fitted for i in kept]
            if not near_any(earlier, self.config.select, self.centre, position):
                kept.append(light_id)
        return kept

    def report(self, state: SolverState, chosen: Sequence[int]) -> SolverState:
        """The frame's end: chosen lights' reported positions follow their fits, the others
        miss a frame. A light unseen for longer than ``track.max_missed`` frames is retired,
        and one not chosen before its first refinement ended at once: nothing confirmed it."""
        config = self.config.track
        kept = []
        for light in state.lights:
            if light.id in chosen:
                previous = light.fitted if light.missed < 0 else light.position
                position = smoothed(previous, light.fitted, config)
                kept.append(dataclasses.replace(light, position=position, missed=0))
            elif light.candidate is None and 0 <= light.missed < config.max_missed:
                kept.append(dataclasses.replace(light, missed=light.missed + 1))
        return dataclasses.replace(state, lights=tuple(kept), chosen=tuple(chosen))

    # -- helpers --------------------------------------------------------------------------

    def _design(
        self, lights: Sequence[TrackedLight], pixels: npt.NDArray[np.intp], *, shaded: bool
    ) -> list[npt.NDArray[np.floating]]:
        """The intensity fit's columns: each light's visibility on ``pixels``, times its
        falloff there with the shading model (the last one's again while the lights and
        pixels are the same, as in every held frame)."""
        maps = [light.visibility[pixels] for light in lights]
        if not shaded or not lights:
            return maps
        falloff = _required(self.falloff, "falloff")
        positions = np.stack([light.fitted for light in lights])
        key = positions.tobytes() + pixels.tobytes()
        if self._gains is None or self._gains[0] != key:
            self._gains = (key, falloff(positions, pixels))
        return list(self._gains[1] * np.stack(maps))

    def _lit_by_others(
        self, state: SolverState, chosen: Sequence[int], k: int
    ) -> npt.NDArray[np.bool_] | None:
        """(N,) pixels that no chosen light but the ``k``-th shadows (see :meth:`lit_by`)."""
        return self.lit_by([state.light(i) for j, i in enumerate(chosen) if j != k])

    def lit_by(self, others: Sequence[TrackedLight]) -> npt.NDArray[np.bool_] | None:
        """(N,) pixels that none of the ``others`` shadows, more than
        ``config.drift.clearance`` samples from the edges of those shadows (the real shadow
        of a moving light overruns its map there, and would read as a move); None without
        other lights."""
        return None if not others else self._shadowed_by(others)[0] == 0

    def _shadowed_by(
        self, others: Sequence[TrackedLight]
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
        """(N,) which of the ``others`` shadow each pixel, a bit each, -1 within
        ``config.drift.clearance`` samples of the edge of any of their shadows; and that,
        -1 off the plane's interior too."""

        def shadowed() -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
            shadows = [o.visibility < SHADOW_LEVEL for o in others]
            which = np.zeros(len(shadows[0]), dtype=np.int64)
            for bit, shadow in enumerate(shadows):
                which |= shadow.astype(np.int64) << bit
            clearance = self.config.drift.clearance
            if self.grid is not None and clearance > 0:
                near = np.logical_or.reduce([self.grid.edge_band(x, clearance) for x in shadows])
                which[near] = -1
            inside = which if self._interior is None else np.where(self._interior, which, -1)
            return which, inside

        return _remembered(self._shadowed, _positions(others), shadowed)

    def _own_shadows(self, lights: Sequence[TrackedLight]) -> list[npt.NDArray[np.intp]]:
        """Each light's own shadow: the pixels its map shadows and no other's does."""

        def own() -> list[npt.NDArray[np.intp]]:
            shadows = np.stack([light.visibility < SHADOW_LEVEL for light in lights])
            only = shadows.sum(axis=0) == 1
            return [np.flatnonzero(shadow & only) for shadow in shadows]

        return _remembered(self._own, _positions(lights), own)

    def casting(
        self,
        lights: Sequence[TrackedLight],
        delta: npt.NDArray[np.float32],
        shares: Mapping[int, float] | None = None,
    ) -> npt.NDArray[np.bool_]:
        """(K,) whether each of ``lights`` casts a shadow on the ratio map ``delta``: not
        one whose own shadow is lit there (a faint light the selection keeps, one gone
        out), whose map, often large, would hide the others' edges in :meth:`regions`, nor
        one whose share (``shares`` by id: the last frame's, where known) was under the
        reported minimum (its own shadow may be another's now, one that moved there)."""
        if not lights:
            return np.zeros(0, dtype=bool)
        level = 1.0 - self.config.intensity.min_reported
        every = np.ones(len(lights), dtype=bool)
        lit = _own_shadow_medians(self._own_shadows(lights), every, delta) >= level
        if shares is not None:
            faint = [shares.get(x.id, 1.0) < self.config.intensity.min_reported for x in lights]
            lit |= np.array(faint)
        return ~lit

    def regions(
        self,
        lights: Sequence[TrackedLight],
        k: int,
        casting: npt.NDArray[np.bool_] | None = None,
    ) -> npt.NDArray[np.int64] | None:
        """(N,) for the edges of the ``k``-th of ``lights``: which of the others
        ``casting`` a shadow (:meth:`casting`; all if None) shadow each sample inside the
        plane, a bit each (0: none; the depth of the light's own shadow is the same in
        each region, its lit level not); -1 off the plane's rim and near the others'
        shadow edges, where their maps may be off (:meth:`lit_by`). None without a grid."""
        if self._alone is None:
            return None
        others = [x for j, x in enumerate(lights) if j != k and (casting is None or casting[j])]
        return self._shadowed_by(others)[1] if others else self._alone


def _positions(lights: Sequence[TrackedLight]) -> bytes:
    """A memo's key for a set of lights' maps: where they were rendered."""
    return b"".join(light.fitted.tobytes() for light in lights)


def _remembered(memo: dict[bytes, T], key: bytes, compute: Callable[[], T]) -> T:
    """``memo[key]``, computed first if missing (the oldest of ``REMEMBERED_SHADOWS``
    forgotten)."""
    if key not in memo:
        if len(memo) >= REMEMBERED_SHADOWS:
            memo.pop(next(iter(memo)))
        memo[key] = compute()
    return memo[key]


#: Fewest samples of a light's own shadow that tell whether a frame shows it.
MIN_OWN_SHADOW = 16


def _own_shadow_medians(
    own: Sequence[npt.NDArray[np.intp]],
    which: npt.NDArray[np.bool_],
    delta: npt.NDArray[np.float32],
) -> Array:
    """(K,) the median ratio ``delta`` over each of the ``which`` lights' ``own`` shadow
    (its pixels no other light's map shadows); NaN for the others, and where fewer than
    ``MIN_OWN_SHADOW`` samples tell. Not :meth:`LightSolver.regions`: its clearance from
    the others' shadow edges leaves nothing of a shadow that lies mostly inside another's,
    which is the one this asks about."""
    medians = np.full(len(own), np.nan)
    for k in np.flatnonzero(which).tolist():
        values = delta[own[k]]
        values = values[np.isfinite(values)]
        if len(values) >= MIN_OWN_SHADOW:
            medians[k] = float(np.median(values))
    return medians


def _prior(light: TrackedLight) -> Prior | None:
    """What the joint fits know of a settled light where they left it, or where its
    shadows moved it across its ray since; None for one still searching or aligning."""
    prior = light.prior
    if prior is None or not light.settled:
        return None
    return prior


def _required(collaborator: T | None, name: str) -> T:
    """``collaborator``, an optional constructor argument that the caller's path needs (a
    shaded frame needs the falloff, a refinement the renderer)."""
    if collaborator is None:
        msg = f"the solver was built without a {name}"
        raise RuntimeError(msg)
    return collaborator


def _unobserved(state: SolverState, chosen: Sequence[int]) -> SolverState:
    """``state`` with no prior for the lights not chosen both in it and now: the shading
    one explained may be another's. A light chosen in both keeps what the fits observed of
    it, which one frame's shading hardly does of a far light's distance: dropped whenever
    another light came or went, held-out 201-2's still lamps (2.7-2.9 m away) were 0.3-1.3 m
    off in ``serve`` from its jump on, and its precision at ``--lag 3`` 0.67 (kept: 1.00;
    docs/tuning.md)."""
    kept = set(chosen) & set(state.chosen)
    lights = [x if x.id in kept else dataclasses.replace(x, prior=None) for x in state.lights]
    return dataclasses.replace(state, lights=tuple(lights))


def _progress(state: SolverState) -> tuple[object, ...]:
    """What refinement work changes in ``state``: equal before and after a frame's
    refinement stages exactly when they did nothing."""
    return state.joint_passes, tuple(
        (
            x.id,
            x.fitted.tobytes(),
            x.search and x.search.renders,
            x.aligning,
            x.still,
            x.probes is None,
        )
        for x in state.lights
    )


def _on_pixels(
    falloff: Falloff,
    pixels: npt.NDArray[np.intp],
    positions: Array,
    index: npt.NDArray[np.intp] | None,
) -> Array:
    """``falloff`` on a subset of the pixels: ``index`` counts within ``pixels``."""
    return falloff(positions, pixels if index is None else pixels[index])


def _rounds(search: Search | None) -> int:
    """Rounds ``search`` has run (0 for none)."""
    return 0 if search is None else search.renders


def _limit(count: int | None) -> int:
    """A budget's count, a very large one for no limit."""
    return 1 << 30 if count is None else count


def _near(
    others: Sequence[TrackedLight], config: SelectConfig, centre: Array | None
) -> Callable[[Array], bool]:
    """Whether a position is too near one of ``others`` to be another light."""
    positions = [light.fitted for light in others]

    def near(position: Array) -> bool:
        return near_any(positions, config, centre, position)

    return near
