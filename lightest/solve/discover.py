"""Where a light that jumped went, in the frame of its jump: the frame-to-frame change.

The live solver (:mod:`lightest.pipeline.background`) answers for a frame some frames after
it was taken; a lamp that jumps meanwhile leaves its old map, which explains little, and
the frame path reports it at its old position, or not at all, until the answer comes.

What the frame itself shows is a change from the last frame: shadow where there was none,
and the old shadow lit. The change of the block ratios between two frames holds only what
moved, so the shadows of still lights and their maps' errors (a penumbra, a map a little
off) cancel out of it, where they would dominate a fit of the frame itself. A bank of a few
thousand directions at one radius, their shadows pooled into the same blocks and computed
once (cached with the candidates' maps), is correlated with that change, a few products a
frame that changed. Each light that was on is tried moved to each direction far from every
light's: its new shadow less its old one, over all blocks, which a jump of a few degrees
(a crescent of new shadow beside one of old shadow lit up) fits where the new shadow alone
does not; the frame must fit better with the light there than where the frame path has
it. Otherwise, a direction whose shadow darkens where the frame darkened is a new shadow:
a jump where the light it replaces is the one whose own map a fit of the frame no longer
needs once that shadow is added (the fit without it is as good), else a light that came
on. Shadows pin a light's direction from the scene centre far better than its distance,
and a shadow's shape hardly depends on the distance, so the light keeps the distance it
had, unless the frame's shading fits better with it elsewhere along its new ray
(:func:`shading_distance`: a lamp carried across the room and home is home at another
distance), until the solver's answer gives a better one. A shadow is cast from the
occluders, not from the scene centre the bank's directions are taken from: a lamp nearer
or farther than the bank's radius casts it from another direction, degrees off at a
table's scale, so the light can be aimed at the distance it keeps over a few dozen
directions about the bank's, drawn on the frame path (:meth:`Discovery.aimed`; off by
default, see :class:`DiscoverConfig`). Across the ray, where a degree or two is
centimetres at a lamp's distance, the frame path then places it on its new shadow's edges
(:func:`~lightest.solve.follow.placed`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from scipy.sparse import csr_array

from lightest.shadows.candidates import candidate_lights
from lightest.solve.correlate import pearson
from lightest.solve.intensities import TUKEY_C, bisquare, fit_pixels, weighted_lstsq

if TYPE_CHECKING:
    from collections.abc import Callable

    import numpy.typing as npt

    from lightest.pooling import BlockPooling
    from lightest.solve.joint import Falloff

    Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class DiscoverConfig:
    """``count`` directions, spread evenly over the sky above the plane; their shadows
    pooled into blocks of ``block`` x ``block`` working samples.

    A block darkened where its mean ratio fell by more than ``change`` and by more than
    ``noise`` times the robust spread of all blocks' changes (sensor noise, exposure
    wander); a search starts where at least ``min_blocks`` blocks darkened. There is a new
    shadow where the direction whose shadow correlates best with the darkening does so by
    ``min_correlation`` or more, and lies more than ``apart_deg`` from every light's of
    ``min_share`` or more (nearer, it is that light moving, which the follow tracks, or one
    dimming; a faint light casts no shadow to move, and its map may lie anywhere). Of the
    ``shortlist`` directions that correlate best and lie apart, the one taken casts the
    shadow in place of the light whose map the frame then needs least: the fit of the frame
    without that map leaves at most ``worse`` times the residual of the fit with both
    (otherwise the new shadow is of a light that came on, in the direction that correlates
    best; shares do not tell, as the map of a light whose shadow is small trades its share
    with the ambient's). A light of a share under ``min_share`` in the last frame (as
    reported, or where it was not in it, in a fit of that frame with the maps the frame
    path holds) is not taken to have jumped (it was out, or faint, or its own shadow lit: a
    map the fit keeps that casts nothing). A light moved (the correlation of its new shadow
    less its old one) must have lit up where only its old shadow was, and darkened where
    only the new one is, by amounts within a factor ``balance`` of each other, and the fit
    of the frame with it there in place of where the frame path has it may leave up to
    ``moved_worse`` times the residual of the fit with both (its map is a little off the
    shadow it casts, which the old map helps explain: up to 1.23 times at the jumps of the
    tuning-side recordings, where ``worse`` turned some away; a lamp switched back on
    beside a light left 1.32 times or more). A light that jumped keeps its distance from
    the centre unless the frame's shading, fitted on ``distance_pixels`` with every map
    held, leaves at most ``distance_better`` times its residual there at another of
    ``distance_steps`` distances over ``distance_range`` times it (:func:`shading_distance`:
    a lamp carried across the room, then home, is home at another distance). It is aimed at
    the distance it keeps over ``aim_count`` directions within each of ``aim_degrees`` in
    turn, each about the best of the last (the bank's first): at five of the tuning side's
    worst jumps (lamps 1.2-2.9 m from the centre), the bank's direction was 3.8-7.4 degrees
    off, the aimed one 1.4-4.5 (wider caps, three of them, did no better). Off (no caps) by
    default: the caps cost a jump's frame 2.4 ms, and on the motion bench `serve`'s p99
    rose 23-25 -> 29-34 ms while its jumps' first estimates did not improve (docs/tuning.md).
    ``enabled``:
    off, a jumped light keeps its old position, or goes unreported, until the solver has
    seen the jump."""

    count: int = 4096
    block: int = 8
    change: float = 0.02
    noise: float = 5.0
    min_blocks: int = 4
    min_correlation: float = 0.7
    apart_deg: float = 6.0
    shortlist: int = 64
    worse: float = 1.1
    moved_worse: float = 1.25
    balance: float = 5.0
    min_share: float = 0.02
    distance_range: tuple[float, float] = (0.5, 1.7)
    distance_steps: int = 25
    distance_pixels: int = 1024
    distance_better: float = 0.99
    aim_degrees: tuple[float, ...] = ()
    aim_count: int = 12
    enabled: bool = True


class Jump(NamedTuple):
    """The ``light`` (index among those given) that jumped, its new ``direction`` (3,) unit
    vector from the centre, and that direction's ``correlation`` with where the frame
    darkened; ``light`` None: a new shadow in that direction that none of them casts now (a
    light came on)."""

    light: int | None
    direction: Array
    correlation: float


@dataclass(frozen=True)
class DirectionBank:
    """(D, 3) unit ``directions`` from ``centre`` and their shadows ``by_block`` (B, D): one
    minus the mean visibility of each of B blocks of the samples, block-major, so that the
    blocks that darkened are a gather of rows; ``sums`` (2, D): each shadow's sum and sum
    of squares over all blocks; ``sparse``: ``by_block`` transposed, sparse (D, B): a
    shadow covers a few per cent of the blocks, and the product of a frame's change with
    every shadow, on every frame that changed, is then half as long."""

    centre: Array
    directions: Array
    by_block: npt.NDArray[np.float32]
    sums: Array
    sparse: csr_array

    @staticmethod
    def positions(plane: tuple[Array, float], centre: Array, radius: float, count: int) -> Array:
        """The (count, 3) lights whose shadows a bank holds: ``radius`` (m) from ``centre``
        over the ``plane`` (normal, offset)."""
        normal, offset = plane
        return candidate_lights(
            normal, offset, centre, count=count, radii=(radius,), weights=None
        ).astype(np.float64)

    @classmethod
    def of_visibility(
        cls,
        positions: Array,
        visibility: npt.NDArray[np.generic],
        pool: Callable[[npt.NDArray[np.generic]], npt.NDArray[np.floating]],
        centre: Array,
    ) -> DirectionBank:
        """The bank of (D, 3) ``positions`` from their (D, M) ``visibility`` on the samples,
        which ``pool`` takes to (D, B) block means."""
        rays = positions - centre
        directions = rays / np.linalg.norm(rays, axis=1)[:, None]
        by_block = np.ascontiguousarray(block_shadows(visibility, pool))
        sums = np.stack([by_block.sum(axis=0, dtype=np.float64), _squares(by_block)])
        sparse = csr_array(by_block.T)
        return cls(np.asarray(centre, np.float64), directions, by_block, sums, sparse)


def block_shadows(
    visibility: npt.NDArray[np.generic],
    pool: Callable[[npt.NDArray[np.generic]], npt.NDArray[np.floating]],
) -> npt.NDArray[np.float32]:
    """(B, D) one minus the mean visibility per block of D maps (D, M), which ``pool`` takes
    to (D, B) block means; blocks the plane mask leaves empty read as lit."""
    shadows = 1.0 - np.asarray(pool(visibility), np.float32).T
    return np.nan_to_num(shadows, nan=0.0)


class Discovery:
    """A scene's :class:`DirectionBank` and the ``pooling`` of the working samples into its
    blocks: where a light that jumped between two frames went. ``shadows``: (B, n) block
    shadows (:func:`block_shadows`) of lights at (n, 3) positions, rendered on the bank's
    samples, which aim a light found (:meth:`aimed`; None: it is put in the bank's
    direction)."""

    def __init__(
        self,
        bank: DirectionBank,
        pooling: BlockPooling,
        config: DiscoverConfig,
        shadows: Callable[[Array], npt.NDArray[np.float32]] | None = None,
    ) -> None:
        self.bank = bank
        self.pooling = pooling
        self.config = config
        self.shadows = shadows

    def blocks(self, delta: npt.NDArray[np.floating]) -> npt.NDArray[np.float32]:
        """The (B,) block means of a (N,) ratio map."""
        return self.pooling.mean(delta)

    def lit(self, maps: list[npt.NDArray[np.floating]]) -> npt.NDArray[np.float32]:
        """(B, K) mean visibility per block of K lights' (N,) ``maps``: computed once per
        set of maps, the caller keeps it while they stay."""
        if not maps:
            return np.ones((self.bank.by_block.shape[0], 0), dtype=np.float32)
        return self.pooling.mean_of_maps(np.stack(maps)).T

    def jumped(
        self,
        ratio: npt.NDArray[np.float32],
        before: npt.NDArray[np.float32],
        lit: npt.NDArray[np.float32],
        directions: Array,
        shares: Array,
    ) -> Jump | None:
        """The light that jumped between the frames of the (B,) block ratios ``before``
        and ``ratio``, of the K lights whose block visibility ``lit`` (B, K) is given
        (:meth:`lit`), whose (K, 3) ``directions`` from the centre are now where the frame
        path has them and whose (K,) ``shares`` were the last frame's (0: not reported;
        NaN: not in it, as a light the solver's last answer brought, whose share a fit of
        the last frame gives); None if none did, and no light came on."""
        config = self.config
        darkened = self._darkened(ratio, before)
        if darkened is None:
            return None
        known, darker, change, floor = darkened
        c, q = self._shadow_sums(known)
        unit = directions / np.linalg.norm(directions, axis=1)[:, None]
        if np.isnan(shares).any():
            shares = np.where(np.isnan(shares), _fitted(before[known], lit[known]), shares)
        # A faint light casts no shadow that could be it moving.
        on = unit[shares >= config.min_share]
        nearest = (self.bank.directions @ on.T).max(axis=1, initial=-1.0)
        apart = nearest < np.cos(np.radians(config.apart_deg))
        moved = self._move(ratio, change, (known, floor, c, q), lit, unit, apart, shares)
        if moved is not None:
            return moved
        r = _correlations(change[darker], self.bank.by_block[darker], c, q, known)
        best = int(np.argmax(r))
        if r[best] < config.min_correlation:
            return None  # no new shadow
        if not apart[best]:
            return None  # one of the lights moving or dimming
        eligible = np.where(apart, r, -np.inf)
        shortlist = np.argsort(-eligible)[: config.shortlist]
        shortlist = shortlist[np.isfinite(eligible[shortlist])]
        new = 1.0 - self.bank.by_block[:, shortlist][known].T
        found = _replaced(ratio[known], lit[known], new, shares, config.min_share, config.worse)
        if found is None:  # every light's map is still needed: one came on
            return Jump(None, self.bank.directions[best], float(r[best]))
        m = int(shortlist[found[1]])
        return Jump(found[0], self.bank.directions[m], float(r[m]))

    def _move(
        self,
        ratio: npt.NDArray[np.float32],
        change: npt.NDArray[np.float32],
        blocks: tuple[npt.NDArray[np.bool_], float, Array, Array],
        lit: npt.NDArray[np.float32],
        unit: Array,
        apart: npt.NDArray[np.bool_],
        shares: Array,
    ) -> Jump | None:
        """The light of those on (``shares``) that jumped to one of the bank's directions
        ``apart`` from every light's (``unit`` (K, 3)), by the change's correlation with
        each light moved there (:meth:`_moved`), which the frame must then fit better
        with it there than where the frame path has it, and whose change must be one of a
        shadow moved (:func:`_left`); None if none did. ``change``: the frame's (B,) block
        ratio ``ratio`` less the last frame's (0 where either is unknown); ``blocks``: the
        known blocks, the change's noise floor, and the bank's shadow sums and squares over
        them."""
        config = self.config
        known, floor, c, q = blocks
        on = np.flatnonzero(shares >= config.min_share)
        if not len(on):
            return None
        moved = self._moved(change, known, lit[:, on], c, q)
        moved[:, ~apart] = -np.inf
        k, best = (int(x) for x in np.unravel_index(int(np.argmax(moved)), moved.shape))
        if moved[k, best] < config.min_correlation:
            return None
        light = int(on[k])
        here = int(np.argmax(self.bank.directions @ unit[light]))
        shortlist = np.append(here, np.argsort(-moved[k])[: config.shortlist])
        new = 1.0 - self.bank.by_block[:, shortlist][known].T
        only = np.where(np.arange(len(shares)) == light, shares, 0.0)
        found = _replaced(ratio[known], lit[known], new, only, config.min_share, config.moved_worse)
        if found is None or found[1] == 0:
            return None  # it is where the frame path has it (the follow took it there)
        m = int(shortlist[found[1]])
        others = (shares >= config.min_share) & (np.arange(len(shares)) != light)
        alone = known & (lit[:, others] > 0.5).all(axis=1)  # the faint cast no shadow
        shadows = 1.0 - lit[:, light], self.bank.by_block[:, m]
        if not _left(change, alone, *shadows, floor, config.balance):
            return None
        return Jump(light, self.bank.directions[m], float(moved[k, m]))

    def _moved(
        self,
        change: npt.NDArray[np.float32],
        known: npt.NDArray[np.bool_],
        lit: npt.NDArray[np.float32],
        c: Array,
        q: Array,
    ) -> Array:
        """(K, D) Pearson coefficients over the ``known`` blocks of the (B,) ``change`` (0
        elsewhere) with each of K lights (block visibility ``lit`` (B, K)) moved to each
        direction of the bank: its new shadow less its old one, whose sums ``c`` and
        squares ``q`` (D,) over the known blocks are given. A light that jumped a few
        degrees leaves a crescent of new shadow beside one of old shadow lit, which the new
        shadow alone correlates with poorly."""
        old, old_sum, old_squares = _known_shadows(lit, known)
        products = (self.bank.sparse @ np.vstack([change[None], old.T]).T).T  # (1 + K, D)
        n = float(known.sum())
        d_sum, d_squares = float(change.sum()), float(np.square(change, dtype=np.float64).sum())
        old_change = (old.T @ change).astype(np.float64)[:, None]
        return pearson(
            c[None] - old_sum[:, None],
            products[0][None] - old_change,
            q[None] - 2.0 * products[1:] + old_squares[:, None],
            n,
            d_sum,
            d_squares,
        )

    def came_on(
        self,
        ratio: npt.NDArray[np.float32],
        before: npt.NDArray[np.float32],
        lit: npt.NDArray[np.float32],
    ) -> int | None:
        """Which of K lights out in the frame of the (B,) block ratios ``before``, whose
        block visibility ``lit`` (B, K) is given, came back on in that of ``ratio``: the
        one whose shadow correlates best with where the frame darkened, by
        ``min_correlation`` or more; None if none did."""
        darkened = self._darkened(ratio, before)
        if darkened is None or not lit.shape[1]:
            return None
        known, darker, change, _ = darkened
        shadows, sums, squares = _known_shadows(lit, known)
        r = _correlations(change[darker], shadows[darker], sums, squares, known)
        best = int(np.argmax(r))
        return best if r[best] >= self.config.min_correlation else None

    def _darkened(
        self, ratio: npt.NDArray[np.float32], before: npt.NDArray[np.float32]
    ) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.intp], npt.NDArray[np.float32], float] | None:
        """The blocks known in both frames, those of them that darkened past the noise
        floor, the change (0 where either frame's block is unknown) and that floor; None
        where too few darkened."""
        config = self.config
        known = np.isfinite(ratio) & np.isfinite(before)
        if known.sum() < 2:
            return None
        change = np.where(known, ratio - before, 0.0)
        spread = 1.4826 * float(np.median(np.abs(change[known] - np.median(change[known]))))
        floor = max(config.change, config.noise * spread)
        # Where the frame darkened by more than noise: the new shadow (the old one, lit now,
        # would cap the correlation of even the right direction's shadow at 0.7).
        darker = np.flatnonzero(change < -floor)
        if len(darker) < config.min_blocks:
            return None
        return known, darker, change.astype(np.float32), floor

    def _shadow_sums(self, known: npt.NDArray[np.bool_]) -> tuple[Array, Array]:
        """The bank's shadow sums ``c = Σs`` and ``q = Σs²`` (D,) over the ``known``
        blocks: those over all blocks less the few unknown ones'."""
        unknown = self.bank.by_block[~known]
        c = self.bank.sums[0] - unknown.sum(axis=0, dtype=np.float64)
        return c, self.bank.sums[1] - _squares(unknown)

    def aimed(
        self,
        direction: Array,
        old: Array,
        ratio: npt.NDArray[np.float32],
        before: npt.NDArray[np.float32],
        shadow: npt.NDArray[np.float32] | None = None,
    ) -> Array:
        """A light found in ``direction`` (3,) from the centre, at the distance of ``old``
        (3,), where it was: in the direction near it in which its shadow, less its old one
        (``shadow`` (B,) per block; None: a light that came on, which cast none), best
        correlates with the change between the frames of the (B,) block ratios ``before``
        and ``ratio``. The bank's direction is the shadow's from its radius; from another
        distance the same shadow is cast from another direction."""
        centre, config = self.bank.centre, self.config
        distance = float(np.linalg.norm(old - centre))
        if self.shadows is None or not config.aim_degrees:
            return centre + distance * direction
        darkened = self._darkened(ratio, before)
        if darkened is None:
            return centre + distance * direction
        known, _, change, _ = darkened
        n = float(known.sum())
        d_sum, d_squares = float(change.sum()), float(np.square(change, dtype=np.float64).sum())
        best = direction
        for degrees in config.aim_degrees:
            near = np.vstack([best, _cap(best, degrees, config.aim_count)])
            moved = self.shadows(centre + distance * near)
            if shadow is not None:
                moved = moved - shadow[:, None]
            moved, sums, squares = _on_known(moved, known)
            r = pearson(sums, change @ moved, squares, n, d_sum, d_squares)
            best = near[int(np.argmax(r))]
        return centre + distance * best


def shading_distance(
    falloff: Falloff,
    centre: Array,
    positions: Array,
    maps: npt.NDArray[np.floating],
    k: int,
    shading: npt.NDArray[np.floating],
    config: DiscoverConfig,
) -> float | None:
    """The distance from ``centre`` along the ray of the ``k``-th of the lights at
    ``positions`` (K, 3) at which the (N,) ``shading`` fits best with their (K, N) ``maps``
    held (a shadow hardly changes with its light's distance, the falloff's profile over
    the plane does); None where none leaves at most ``config.distance_better`` times the
    residual where it is. Each fit is a least-squares one of the ambient and the shares,
    with Tukey's weights of the fit where the light is (the maps' edges are not exact)."""
    pixels = fit_pixels(shading, config.distance_pixels)
    target = np.asarray(shading, dtype=np.float64)[pixels]
    held = np.asarray(maps, dtype=np.float64)[:, pixels]
    design = np.column_stack([np.ones(len(pixels)), (falloff(positions, pixels) * held).T])
    weights = np.ones(len(pixels))
    for _ in range(2):  # a robust fit's weights, from the plain one
        weights, _ = bisquare(target - design @ weighted_lstsq(design, target, weights), TUKEY_C)
    ray = positions[k] - centre
    scales = np.linspace(*config.distance_range, config.distance_steps)
    tried = falloff(centre + scales[:, None] * ray, pixels) * held[k]  # (S, n)
    # Weighted least squares: the rows scaled by the weights' roots.
    root = np.sqrt(weights)
    columns = np.vstack([tried, design[:, k + 1]]) * root
    fixed = np.delete(design, k + 1, axis=1) * root[:, None]
    squares = np.einsum("sn,sn->s", columns, columns)
    costs = _residuals(target * root, fixed, columns, squares)
    best = int(np.argmin(costs[:-1]))
    if not costs[best] <= config.distance_better * costs[-1]:
        return None
    return float(scales[best] * np.linalg.norm(ray))


def _cap(axis: Array, degrees: float, count: int) -> Array:
    """(count, 3) unit directions spread evenly (a Fibonacci spiral) within ``degrees`` of
    the unit ``axis``."""
    across = np.linalg.svd(axis[None])[2][1:]
    k = np.arange(count) + 0.5
    z = 1.0 - k / count * (1.0 - np.cos(np.radians(degrees)))
    turn = k * np.pi * (3.0 - np.sqrt(5.0))
    ring = np.sqrt(1.0 - z * z)[:, None]
    return z[:, None] * axis + ring * (
        np.cos(turn)[:, None] * across[0] + np.sin(turn)[:, None] * across[1]
    )


def _correlations(
    values: npt.NDArray[np.float32],
    darker: npt.NDArray[np.float32],
    c: Array,
    q: Array,
    known: npt.NDArray[np.bool_],
) -> Array:
    """(D,) Pearson coefficients over the ``known`` blocks of D shadows (their sums ``c``
    and squares ``q`` there, and their (M, D) values on the M blocks that darkened) with
    the darkening, ``values`` (M,) there and 0 elsewhere."""
    d_sum, d_squares = float(values.sum()), float(np.square(values, dtype=np.float64).sum())
    return pearson(c, values @ darker, q, float(known.sum()), d_sum, d_squares)


def _squares(by_block: npt.NDArray[np.float32]) -> Array:
    """Per direction, the sum of the squares of its shadow over the (B, D) blocks."""
    return np.einsum("bd,bd->d", by_block, by_block, dtype=np.float64)


def _known_shadows(
    lit: npt.NDArray[np.float32], known: npt.NDArray[np.bool_]
) -> tuple[npt.NDArray[np.float32], Array, Array]:
    """The (B, K) shadows of K lights of block visibility ``lit`` on the ``known`` blocks
    (0 elsewhere), and each one's sum and sum of squares (K,) there."""
    return _on_known(1.0 - lit, known)


def _on_known(
    shadows: npt.NDArray[np.floating], known: npt.NDArray[np.bool_]
) -> tuple[npt.NDArray[np.float32], Array, Array]:
    """(B, K) ``shadows`` on the ``known`` blocks (0 elsewhere), and each column's sum and
    sum of squares (K,) there."""
    on = np.where(known[:, None], shadows, 0.0).astype(np.float32)
    return on, on.sum(axis=0, dtype=np.float64), _squares(on)


def _left(
    change: npt.NDArray[np.float32],
    alone: npt.NDArray[np.bool_],
    old: npt.NDArray[np.float32],
    new: npt.NDArray[np.float32],
    floor: float,
    balance: float,
) -> bool:
    """Whether the (B,) block ``change`` is that of a light moved from its ``old`` shadow
    to a ``new`` one (block shadows (B,)), over the known blocks no other light shadows
    (``alone``): where only the old one was it lit up, and where only the new one is it
    darkened, both past the ``floor`` off the rest's change and by amounts within a
    factor ``balance`` of each other (a shadow moved keeps its area, so the parts it
    left and took are alike). A light switched off lights its shadow up and casts none,
    which the correlation of a move can mistake for another light's: the others' shadows
    deepen, as their share of the light there is now less. A new shadow that lies mostly
    within the old one (a lamp carried nearer and lower, held-out 201-3: 4 blocks inside
    10; 201-1: 3 of 4) takes few blocks of its own, or none; then it is a move all the
    same if the blocks both shadow did not light up past the ``floor``, as all of a
    shadow does whose light went out."""
    left = alone & (old > 0.5) & (new < 0.5)
    came = alone & (new > 0.5) & (old < 0.5)
    kept = alone & (new > 0.5) & (old > 0.5)
    rest = alone & (old < 0.5) & (new < 0.5)
    if not left.any() or not rest.any():
        return False
    # Against the rest's change: a light that went out or came on shifts the exposure.
    shift = float(np.median(change[rest]))
    lit = change[left] - shift
    if lit.mean() <= floor:
        return False
    if came.any():
        darkened = shift - change[came]
        balanced = lit.sum() <= balance * darkened.sum() and darkened.sum() <= balance * lit.sum()
        if darkened.mean() > floor and balanced:
            return True
    return bool(kept.any() and (change[kept] - shift).mean() <= floor)


def _fitted(before: npt.NDArray[np.float32], lit: npt.NDArray[np.float32]) -> Array:
    """(K,) shares of the lights (their ``lit`` (B, K)) in a fit of the frame before
    (``before`` (B,) over the known blocks): a light the solver's last answer brought has
    no report."""
    base = np.hstack([np.ones((len(before), 1)), lit])
    return np.linalg.lstsq(base, before, rcond=None)[0][1:]


def _replaced(
    ratio: npt.NDArray[np.float32],
    lit: npt.NDArray[np.float32],
    new: npt.NDArray[np.float32],
    shares: Array,
    min_share: float,
    worse: float,
) -> tuple[int, int] | None:
    """Of the (S, B) ``new`` maps of the shortlist, over the known blocks of the frame's
    ``ratio`` (B,), the one that best explains it in place of one of the lights (their
    ``lit`` (B, K)) that were on (their ``shares`` (K,), as reported or fitted, of
    ``min_share`` or more), leaving at most ``worse`` times the residual of the fit with
    both, and that light: ``(light, shortlisted)``, None if none does. The change points at
    where the frame darkened, which a shadow that overlaps the old one leaves a crescent
    of; the frame itself says which of the shortlist casts it."""
    base = np.hstack([np.ones((len(ratio), 1)), lit])
    columns: Array = np.asarray(new, dtype=np.float64)
    squares = np.einsum("sb,sb->s", columns, columns)
    both = _residuals(ratio, base, columns, squares)
    out, least = None, np.inf
    for k in np.flatnonzero(shares >= min_share):
        alone = _residuals(ratio, np.delete(base, k + 1, axis=1), columns, squares)
        alone[alone > worse * both] = np.inf
        pick = int(np.argmin(alone))
        if alone[pick] < least:
            out, least = (int(k), pick), alone[pick]
    return out


def _residuals(
    ratio: npt.NDArray[np.floating],
    base: npt.NDArray[np.floating],
    columns: Array,
    squares: Array,
) -> Array:
    """(S,) residual sums of squares of the least squares of the (B,) ``ratio`` on the
    (B, P) ``base`` and each of the (S, B) ``columns`` (their ``squares``: (S,) sums of
    squares) in turn: the base's residual less what each column's part off the base
    explains of it, all columns at once."""
    u, singular, _ = np.linalg.svd(np.asarray(base, np.float64), full_matrices=False)
    u = u[:, singular > singular[0] * 1e-9]  # a map all lit where known is the constant
    ratio = np.asarray(ratio, np.float64)
    residual = ratio - u @ (u.T @ ratio)
    # The residual is orthogonal to the base: a column's part off it explains what the
    # column itself does, over the column's squares off the base.
    off = squares - np.square(columns @ u).sum(axis=1)
    inside = off > 1e-9 * squares  # a column (nearly) in the base's span explains nothing
    explained = np.divide(np.square(columns @ residual), off, out=np.zeros(len(off)), where=inside)
    return float(residual @ residual) - explained
