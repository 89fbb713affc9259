"""Accuracy of light estimates against the ground truth of a synthetic recording (issue 4).

Estimates (:class:`~lightest.solve.LightEstimate` or the JSON objects of ``lightest
estimate``) are matched per frame to the lights that are on, by Hungarian assignment on
position distance with a gate. The estimator reports intensities as shares of the fully lit
irradiance (with the ambient summing to 1), so the truth's plane-centre irradiances are
normalized to shares per frame before they are compared. Positions are metres in the color
camera frame; intensities and ambient are shares; color temperatures kelvin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from scipy.optimize import linear_sum_assignment

if TYPE_CHECKING:
    from collections.abc import Iterable, Sequence

    import numpy.typing as npt

    from lightest.interfaces import LightEstimate
    from lightest.synth import FrameState, Truth

#: Largest distance (m) at which an estimate may be matched to a true light.
GATE_M = 0.5
#: Distance range (m) from the plane centre of the lights the position target applies to.
POSITION_RANGE_M = (1.2, 3.0)
#: Error (m) within which an estimate counts as following a light after a change.
FOLLOW_M = 0.1


class EstimatedLight(NamedTuple):
    position: npt.NDArray[np.float64]
    intensity: float
    cct_k: float


class FrameEstimate(NamedTuple):
    """One frame's estimate, whatever it was read from; ``total_ms`` NaN when untimed."""

    frame: int
    lights: tuple[EstimatedLight, ...]
    ambient: float
    total_ms: float


class FrameMatch(NamedTuple):
    """Hungarian matching of one frame: ``pairs`` (truth light index, estimate index) within
    the gate; ``on``: indices of the true lights that are on."""

    pairs: tuple[tuple[int, int], ...]
    on: tuple[int, ...]
    n_estimated: int


@dataclass(frozen=True)
class Evaluation:
    """Figures of one recording (NaN where nothing was there to measure).

    ``position_errors_m``: every matched light 1.2-3 m from the plane centre, all frames;
    of the same pairs, ``distance_errors_m`` (estimated less true distance from the plane
    centre, signed) and ``direction_errors_deg`` (angle between the two as seen from it):
    shadows pin a light's direction far better than its distance, and these tell which one
    a position error comes from.
    ``jitter_m``: per (static segment, light), the RMS distance of its matched positions to
    their mean; ``still_spread_m``: the same per (other segment, light that stays on and put
    through it) while other lights move, switch or dim, each change fitting every light's
    position anew. ``response_frames``: per change of a light (moved or switched), frames until
    the estimate followed it (within ``FOLLOW_M`` if on, no unmatched estimate near it if off);
    a change never followed before the recording ends counts its remaining frames plus one.
    """

    frames: int
    true_lights: int
    estimated_lights: int
    matched_lights: int
    position_errors_m: tuple[float, ...]
    distance_errors_m: tuple[float, ...]
    direction_errors_deg: tuple[float, ...]
    intensity_errors: tuple[float, ...]
    ambient_errors: tuple[float, ...]
    cct_errors_k: tuple[float, ...]
    jitter_m: tuple[float, ...]
    still_spread_m: tuple[float, ...]
    response_frames: tuple[int, ...]
    total_ms: tuple[float, ...]

    @property
    def precision(self) -> float:
        return _share(self.matched_lights, self.estimated_lights)

    @property
    def recall(self) -> float:
        return _share(self.matched_lights, self.true_lights)

    @property
    def median_position_error_m(self) -> float:
        return _median(self.position_errors_m)

    @property
    def median_distance_error_m(self) -> float:
        return _median([abs(e) for e in self.distance_errors_m])

    @property
    def distance_bias_m(self) -> float:
        """Median signed distance error: below 0, lights are placed too near the scene."""
        return _median(self.distance_errors_m)

    @property
    def median_direction_error_deg(self) -> float:
        return _median(self.direction_errors_deg)

    @property
    def intensity_mae(self) -> float:
        return _mean(self.intensity_errors)

    @property
    def ambient_mae(self) -> float:
        return _mean(self.ambient_errors)

    @property
    def median_cct_error_k(self) -> float:
        return _median(self.cct_errors_k)

    @property
    def max_jitter_m(self) -> float:
        return max(self.jitter_m, default=math.nan)

    @property
    def median_still_spread_m(self) -> float:
        return _median(self.still_spread_m)

    @property
    def max_still_spread_m(self) -> float:
        return max(self.still_spread_m, default=math.nan)

    @property
    def max_response_frames(self) -> float:
        return max(self.response_frames, default=math.nan)

    def summary(self) -> dict[str, float]:
        """The headline figures, as the issue states its targets."""
        return {
            "median_position_error_m": self.median_position_error_m,
            "precision": self.precision,
            "recall": self.recall,
            "intensity_mae": self.intensity_mae,
            "ambient_mae": self.ambient_mae,
            "max_jitter_m": self.max_jitter_m,
            "max_response_frames": self.max_response_frames,
            "median_cct_error_k": self.median_cct_error_k,
        }


def merge(evaluations: Iterable[Evaluation]) -> Evaluation:
    """The pooled figures of several recordings (counts summed, samples concatenated)."""
    parts = list(evaluations)
    counts = ("frames", "true_lights", "estimated_lights", "matched_lights")
    fields: dict[str, Any] = {name: sum(getattr(e, name) for e in parts) for name in counts}
    for name in Evaluation.__dataclass_fields__:
        if name not in counts:
            fields[name] = tuple(v for e in parts for v in getattr(e, name))
    return Evaluation(**fields)


def frame_estimate(estimate: LightEstimate | dict[str, Any]) -> FrameEstimate:
    """A :class:`FrameEstimate` of a ``LightEstimate`` or of one parsed JSON line."""
    data = estimate if isinstance(estimate, dict) else estimate.to_dict()
    lights = tuple(
        EstimatedLight(
            np.asarray(light["position"], dtype=np.float64).reshape(3),
            float(light["intensity"]),
            math.nan if light.get("cct_k") is None else float(light["cct_k"]),
        )
        for light in data["lights"]
    )
    total = data.get("timing_ms", {}).get("total")
    return FrameEstimate(
        int(data["frame"]),
        lights,
        float(data["ambient"]),
        math.nan if total is None else float(total),
    )


def true_shares(state: FrameState) -> tuple[float, npt.NDArray[np.float64]]:
    """Ambient share and (n_lights,) light shares of one frame (off lights 0)."""
    values = np.array([light.intensity if light.on else 0.0 for light in state.lights])
    total = state.ambient + values.sum()
    return state.ambient / total, values / total


def match_frame(state: FrameState, estimate: FrameEstimate, *, gate: float = GATE_M) -> FrameMatch:
    """Hungarian assignment of estimates to the lights on in ``state`` (distance <= gate)."""
    on = tuple(i for i, light in enumerate(state.lights) if light.on and light.intensity > 0)
    pairs: list[tuple[int, int]] = []
    if on and estimate.lights:
        truth = np.array([state.lights[i].position for i in on], dtype=np.float64)
        found = np.stack([light.position for light in estimate.lights])
        cost = np.linalg.norm(truth[:, None] - found[None], axis=2)
        rows, cols = linear_sum_assignment(cost)
        pairs = [(on[r], int(c)) for r, c in zip(rows, cols, strict=True) if cost[r, c] <= gate]
    return FrameMatch(tuple(pairs), on, len(estimate.lights))


def evaluate(
    estimates: Iterable[LightEstimate | dict[str, Any]],
    truth: Truth,
    *,
    gate: float = GATE_M,
    follow: float = FOLLOW_M,
) -> Evaluation:
    """The :class:`Evaluation` of one recording's estimates (reference frames are skipped)."""
    found = {
        e.frame: e for e in map(frame_estimate, estimates) if not truth.frames[e.frame].is_reference
    }
    order = sorted(found)
    centre = truth.plane.centre
    matches = {index: match_frame(truth.frames[index], found[index], gate=gate) for index in order}
    positions: list[float] = []
    distances: list[float] = []
    directions: list[float] = []
    intensities: list[float] = []
    ambients: list[float] = []
    cct: list[float] = []
    for index in order:
        state, estimate, match = truth.frames[index], found[index], matches[index]
        ambient, shares = true_shares(state)
        ambients.append(abs(estimate.ambient - ambient))
        for t, e in match.pairs:
            light, guess = state.lights[t], estimate.lights[e]
            true_position = np.asarray(light.position)
            distance = float(np.linalg.norm(true_position - centre))
            if POSITION_RANGE_M[0] <= distance <= POSITION_RANGE_M[1]:
                positions.append(float(np.linalg.norm(guess.position - true_position)))
                distances.append(float(np.linalg.norm(guess.position - centre)) - distance)
                directions.append(turn_deg(guess.position, true_position, centre))
            intensities.append(abs(guess.intensity - shares[t]))
            if light.cct_k is not None and math.isfinite(guess.cct_k):
                cct.append(abs(guess.cct_k - light.cct_k))
    return Evaluation(
        frames=len(order),
        true_lights=sum(len(matches[i].on) for i in order),
        estimated_lights=sum(matches[i].n_estimated for i in order),
        matched_lights=sum(len(matches[i].pairs) for i in order),
        position_errors_m=tuple(positions),
        distance_errors_m=tuple(distances),
        direction_errors_deg=tuple(directions),
        intensity_errors=tuple(intensities),
        ambient_errors=tuple(ambients),
        cct_errors_k=tuple(cct),
        jitter_m=tuple(static_jitter(truth, found, matches)),
        still_spread_m=tuple(still_spread(truth, found, matches)),
        response_frames=tuple(response_frames(truth, found, matches, follow=follow)),
        total_ms=tuple(found[i].total_ms for i in order if math.isfinite(found[i].total_ms)),
    )


def static_jitter(
    truth: Truth, found: dict[int, FrameEstimate], matches: dict[int, FrameMatch]
) -> list[float]:
    """RMS distance (m) to their mean of each light's matched positions per static segment."""
    out = []
    for segment in truth.segments:
        if segment.name != "static":
            continue
        for light in range(len(truth.lights)):
            out += _spread(found, matches, range(segment.start, segment.stop), light)
    return out


def still_spread(
    truth: Truth, found: dict[int, FrameEstimate], matches: dict[int, FrameMatch]
) -> list[float]:
    """RMS distance (m) to their mean of the matched positions of each light that stays on
    and put through a segment in which others change."""
    out = []
    for segment in truth.segments:
        frames = range(segment.start, segment.stop)
        if segment.name == "static" or not frames:  # a recording may leave a segment out
            continue
        for light in range(len(truth.lights)):
            states = [truth.frames[i].lights[light] for i in frames]
            first = np.asarray(states[0].position)
            if all(s.on and np.array_equal(np.asarray(s.position), first) for s in states):
                out += _spread(found, matches, frames, light)
    return out


def _spread(
    found: dict[int, FrameEstimate], matches: dict[int, FrameMatch], frames: range, light: int
) -> list[float]:
    """[RMS distance of the light's matched positions over ``frames`` to their mean], or []
    with fewer than two."""
    track = [
        found[i].lights[e].position
        for i in frames
        if i in matches
        for t, e in matches[i].pairs
        if t == light
    ]
    if len(track) < 2:
        return []
    points = np.stack(track)
    spread = np.linalg.norm(points - points.mean(axis=0), axis=1)
    return [float(np.sqrt(np.mean(spread**2)))]


def response_frames(
    truth: Truth,
    found: dict[int, FrameEstimate],
    matches: dict[int, FrameMatch],
    *,
    follow: float = FOLLOW_M,
) -> list[int]:
    """Frames from each change of a light's position or on state until it was followed."""
    order = sorted(found)
    out = []
    for k, index in enumerate(order[1:], start=1):
        before, now = truth.frames[order[k - 1]], truth.frames[index]
        for light, (old, new) in enumerate(zip(before.lights, now.lights, strict=True)):
            moved = np.linalg.norm(np.subtract(old.position, new.position)) > 1e-6
            if old.on == new.on and not (moved and new.on):
                continue
            lag = next(
                (
                    j - k
                    for j in range(k, len(order))
                    if _follows(
                        truth.frames[order[j]],
                        found[order[j]],
                        matches[order[j]],
                        light,
                        follow=follow,
                    )
                ),
                len(order) - k + 1,
            )
            out.append(lag)
    return out


def _follows(
    state: FrameState, estimate: FrameEstimate, match: FrameMatch, light: int, *, follow: float
) -> bool:
    true_position = np.asarray(state.lights[light].position)
    if state.lights[light].on:
        return any(
            t == light and np.linalg.norm(estimate.lights[e].position - true_position) <= follow
            for t, e in match.pairs
        )
    used = {e for _, e in match.pairs}
    return all(
        np.linalg.norm(guess.position - true_position) > GATE_M
        for e, guess in enumerate(estimate.lights)
        if e not in used
    )


def _share(part: int, whole: int) -> float:
    return part / whole if whole else math.nan


def _median(values: Sequence[float]) -> float:
    return float(np.median(values)) if len(values) else math.nan


def _mean(values: Sequence[float]) -> float:
    return float(np.mean(values)) if len(values) else math.nan


def turn_deg(before: npt.ArrayLike, after: npt.ArrayLike, centre: npt.ArrayLike) -> float:
    """Angle (degrees) between two positions seen from ``centre``."""
    origin = np.asarray(centre, dtype=np.float64)
    u = np.asarray(before, dtype=np.float64) - origin
    v = np.asarray(after, dtype=np.float64) - origin
    cosine = float(u @ v) / max(float(np.linalg.norm(u) * np.linalg.norm(v)), 1e-300)
    return float(np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0))))
