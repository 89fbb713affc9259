"""Stable light ids across frames, with position smoothing that does not lag on moves.

A light chosen through its tracked map keeps its track. The others are matched to the tracks
not chosen this frame by the Hungarian method on distance, within a gate; the rest start new
tracks. A matched light that moved farther than ``snap_distance`` jumps there at once; a
smaller change (re-estimation noise) is blended in exponentially, which keeps a static light
still while following a real move within a few frames. A track unseen for more than
``max_missed`` frames is retired; until then its map stays in the selection pool, so a light
switched back on keeps its id.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from scipy.optimize import linear_sum_assignment

if TYPE_CHECKING:
    from collections.abc import Sequence

    import numpy.typing as npt

    from lightest.solve.select import Pick

    Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class TrackConfig:
    """``gate`` (m): farthest match; ``snap_distance`` (m): a larger change is taken as a
    move; ``smoothing``: share of a smaller change applied per frame; ``max_missed``: frames a
    track survives unseen."""

    gate: float = 0.5
    snap_distance: float = 0.05
    smoothing: float = 0.5
    max_missed: int = 30


@dataclass(frozen=True)
class Track:
    """A tracked light: reported (smoothed) ``position``, the ``fitted`` position its (N,)
    ``visibility`` was rendered at, and frames since it was last ``seen``."""

    id: int
    position: Array
    fitted: Array
    visibility: npt.NDArray[np.float32]
    missed: int = 0


class Tracker:
    """Track state carried from frame to frame."""

    def __init__(self, config: TrackConfig | None = None) -> None:
        self.config = TrackConfig() if config is None else config
        self.tracks: list[Track] = []
        self._next_id = 0

    def pool(self) -> tuple[Array, npt.NDArray[np.float32]]:
        """Fitted positions (K, 3) and maps (K, N) of the live tracks, in track order."""
        if not self.tracks:
            return np.zeros((0, 3)), np.zeros((0, 0), np.float32)
        return (
            np.stack([t.fitted for t in self.tracks]),
            np.stack([t.visibility for t in self.tracks]),
        )

    def update(self, picks: Sequence[Pick]) -> list[Track]:
        """Tracks (aligned with ``picks``) after this frame's lights; advances the state."""
        config = self.config
        assigned: dict[int, int] = {p.track: i for i, p in enumerate(picks) if p.track is not None}
        loose = [i for i, p in enumerate(picks) if p.track is None]
        spare = [t for t in range(len(self.tracks)) if t not in assigned]
        if loose and spare:
            cost = np.linalg.norm(
                np.stack([picks[i].position for i in loose])[:, None]
                - np.stack([self.tracks[t].position for t in spare])[None],
                axis=2,
            )
            for row, col in zip(*linear_sum_assignment(cost), strict=True):
                if cost[row, col] <= config.gate:
                    assigned[spare[col]] = loose[row]
        result: list[Track | None] = [None] * len(picks)
        kept: list[Track] = []
        for index, track in enumerate(self.tracks):
            if index in assigned:
                pick = picks[assigned[index]]
                change = pick.position - track.position
                if np.linalg.norm(change) > config.snap_distance:
                    position = np.array(pick.position, dtype=np.float64)
                else:
                    position = track.position + config.smoothing * change
                track = replace(
                    track,
                    position=position,
                    fitted=pick.position,
                    visibility=pick.visibility,
                    missed=0,
                )
                result[assigned[index]] = track
            elif track.missed < config.max_missed:
                track = replace(track, missed=track.missed + 1)
            else:
                continue
            kept.append(track)
        for i, pick in enumerate(picks):
            if result[i] is None:
                track = Track(self._next_id, pick.position, pick.position, pick.visibility)
                self._next_id += 1
                result[i] = track
                kept.append(track)
        self.tracks = kept
        return [t for t in result if t is not None]
