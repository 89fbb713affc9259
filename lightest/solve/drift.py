"""Moves of tracked lights shorter than the candidate grid resolves.

A tracked light keeps its map while no grid candidate beats it, and after a move shorter
than the grid spacing none does: the estimate would stay where the light was. So when a
light is fitted, maps at a few offsets around it are rendered once, and how their Pearson
coefficients with that frame's ratio compare with the light's own (their ratios) is its
baseline. A later frame in which one of them gains on the light's own map by a margin says
the light moved that way, and it is refitted from there. Dimming or exposure scale these
nearly identical maps' coefficients alike, so they leave the ratios, and the light, alone.
The other lights do not: their shadows overlap the maps unequally, so the coefficients are
taken only where no other light casts a shadow, in both frames, and there the ratio is an
affine function of this light's visibility, which Pearson's coefficient ignores.

What they do not ignore is how the frame's lit level, exposure and compression reshape a
soft shadow's penumbra from frame to frame: on a static light the gains wander by 0.01-0.04
(sensor noise alone accounts for 0.0005), each wander a refit that moves the light. So a
gain past ``margin`` is a move only when the same probe gained past it in the frame before
(a light that moves keeps gaining the same way); past ``sure_margin``, at once. The
fitting frame's own wander, as the baseline, would stay in every later frame's gains the
same way each time, and so pass that test of two frames in a row (held-out 201-1: a still
lamp's probe gained 0.017 and 0.024 two frames running, and its refit on the budgeted
solver's search level took it 13 cm off). So the baseline is the mean gain of the fitting
frame and of the next ``baseline_frames - 1`` frames read without a move: one frame's
noise, averaged over several.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from lightest.solve.align import lateral_axes
from lightest.solve.correlate import RatioSums

if TYPE_CHECKING:
    import numpy.typing as npt

    from lightest.solve.refine import Render

    Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class DriftConfig:
    """``lateral`` (m): probe offsets across the direction from the scene centre, where
    shadows resolve a move best; ``radial`` (m): along it, where they resolve it least;
    ``margin``: relative gain of a probe's coefficient on the light's own, over its
    baseline, that counts as a move; ``clearance`` (samples): how far from the edges of the
    other lights' shadows the coefficients are taken; ``min_correlation``: the light's own
    coefficient below which its probes say nothing (a light gone out leaves only noise,
    whose ratios read as moves). ``sure_margin``: a gain that is a move in one frame (one
    past ``margin`` only is when the frame before gained toward the same probe).
    ``baseline_frames``: frames whose gains the baseline averages, the fitting frame's
    first."""

    lateral: float = 0.08
    radial: float = 0.25
    margin: float = 0.015
    sure_margin: float = 0.05
    clearance: int = 4
    min_correlation: float = 0.15
    baseline_frames: int = 4


class Probes(NamedTuple):
    """Maps a little off a fitted light, kept on the ``pixels`` (U,) any of them or the
    light's own map shadows (elsewhere all are lit and add nothing to the coefficients):
    ``offsets`` (P, 3) m; ``shadows`` (P + 1, U) float32 ``1 - visibility``, the light's own
    first; ``delta`` (N,) the fitting frame's ratio, NaN where other lights shadowed it;
    ``baseline`` (P,): the mean gain of the ``readings`` frames read so far since the fit
    (the fitting frame's, zero by definition, first)."""

    offsets: Array
    pixels: npt.NDArray[np.intp]
    shadows: npt.NDArray[np.float32]
    delta: npt.NDArray[np.float32]
    baseline: Array
    readings: int = 1


def probe_offsets(
    position: npt.ArrayLike, centre: npt.ArrayLike | None, config: DriftConfig
) -> Array:
    """(6, 3) offsets: both ways along the direction from ``centre`` (radial) and along two
    directions across it (lateral); camera axes, all lateral, without a centre."""
    if centre is None:
        axes, steps = np.eye(3), np.full(3, config.lateral)
    else:
        at, origin = np.asarray(position, dtype=np.float64), np.asarray(centre, dtype=np.float64)
        ray = (at - origin) / max(float(np.linalg.norm(at - origin)), 1e-12)
        axes = np.vstack([ray, lateral_axes(at, origin)])
        steps = np.array([config.radial, config.lateral, config.lateral])
    offsets = axes * steps[:, None]
    return np.concatenate([offsets, -offsets])


def make_probes(
    position: npt.ArrayLike,
    visibility: npt.NDArray[np.floating],
    delta: npt.ArrayLike,
    render: Render,
    *,
    others_lit: npt.NDArray[np.bool_] | None = None,
    centre: npt.ArrayLike | None = None,
    config: DriftConfig | None = None,
) -> Probes:
    """The probes of a light fitted at ``position`` with map ``visibility`` on ``delta``;
    ``others_lit`` (N,): where no other light of the frame casts a shadow (all if None)."""
    config = DriftConfig() if config is None else config
    offsets = probe_offsets(position, centre, config)
    maps = np.asarray(render(np.asarray(position, dtype=np.float64) + offsets))
    shadows = 1.0 - np.concatenate([np.asarray(visibility)[None], maps]).astype(np.float32)
    pixels = np.flatnonzero(shadows.max(axis=0) > 0)
    baseline = np.zeros(len(offsets))
    return Probes(offsets, pixels, shadows[:, pixels], _only(delta, others_lit), baseline)


class Drift(NamedTuple):
    """A frame's reading of a light's probes: ``toward`` the probe it moved toward (None:
    it stays put); ``suspect``: the probe that gained past the margin, for the next frame;
    ``probes``: the probes with this frame's gains in their baseline, if it still takes
    them."""

    toward: int | None
    suspect: int | None
    probes: Probes


def moved(
    probes: Probes,
    delta: npt.ArrayLike,
    others_lit: npt.NDArray[np.bool_] | None = None,
    config: DriftConfig | None = None,
    *,
    suspect: int | None = None,
) -> Drift:
    """Which probe, if any, the light moved toward since the fit: the one that gained most
    on the light's own map over the probes' baseline, by more than ``config.sure_margin``,
    or by more than ``config.margin`` where it was the frame before's ``suspect`` too.
    ``others_lit`` (N,): where no other light of this frame casts a shadow."""
    config = DriftConfig() if config is None else config
    delta = np.asarray(delta, dtype=np.float32)
    # Both frames are compared on the pixels known in both, and lit by the others in this one.
    known = np.isfinite(delta) & np.isfinite(probes.delta)
    if others_lit is not None:
        known &= others_lit
    coefficients = _coefficients(probes, delta, known)
    if coefficients[0] < config.min_correlation:
        return Drift(None, None, probes)
    since_fit = _gains(coefficients) - _gains(_coefficients(probes, probes.delta, known))
    gain = since_fit - probes.baseline
    best = int(np.argmax(gain))
    past = gain[best] > config.margin
    if past and (gain[best] > config.sure_margin or best == suspect):
        return Drift(best, None, probes)
    if probes.readings < config.baseline_frames:
        readings = probes.readings + 1
        baseline = probes.baseline + (since_fit - probes.baseline) / readings
        probes = probes._replace(baseline=baseline, readings=readings)
    return Drift(None, best if past else None, probes)


def _only(delta: npt.ArrayLike, pixels: npt.NDArray[np.bool_] | None) -> npt.NDArray[np.float32]:
    """A float32 copy of ``delta``, NaN off ``pixels`` (if given)."""
    out = np.array(delta, dtype=np.float32)
    if pixels is not None:
        out[~pixels] = np.nan
    return out


def _coefficients(
    probes: Probes, delta: npt.NDArray[np.float32], known: npt.NDArray[np.bool_]
) -> Array:
    """Pearson coefficients (P + 1,) of the light's own map and its probes on the (N,)
    ``known`` pixels of (N,) ``delta``."""
    sums = RatioSums(delta, known)
    local_active = known[probes.pixels]
    local = np.where(local_active, delta[probes.pixels], np.float32(0.0))
    c, e = (probes.shadows @ np.stack([local_active, local], 1)).T
    q = np.einsum("kn,kn->k", probes.shadows, probes.shadows * local_active)
    return sums.pearson(c, e, q)


def _gains(coefficients: Array) -> Array:
    """Coefficient of each probe over that of the light's own map, minus 1: a dimmer light
    or more noise lowers all nearly in proportion."""
    return coefficients[1:] / max(float(coefficients[0]), 1e-6) - 1.0
