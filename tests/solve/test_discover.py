"""The jump test of the frame path on a bank of disc shadows: a light that jumped is found
where it went, one that comes on is a new shadow of no light; one that dims or stays is no
jump."""

from __future__ import annotations

import numpy as np
import pytest

from lightest.pooling import BlockPooling
from lightest.solve.discover import DirectionBank, DiscoverConfig, Discovery, shading_distance

#: Blocks on a side of the plane, and the radius (blocks) of each direction's shadow.
SIDE, RADIUS = 40, 3.5


def _sky(elevation: np.ndarray | float, azimuth: np.ndarray | float) -> np.ndarray:
    """Unit directions (..., 3) at elevations and azimuths in degrees."""
    e, a = np.radians(elevation), np.radians(azimuth)
    return np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=-1)


def _directions() -> np.ndarray:
    """(D, 3) unit directions over the sky: elevations 20-80 degrees by 3, azimuths by 3."""
    elevation, azimuth = np.meshgrid(np.arange(20, 81, 3), np.arange(0, 360, 3))
    return _sky(elevation.ravel(), azimuth.ravel())


def _distances(direction: np.ndarray) -> np.ndarray:
    """(B,) each block's distance (blocks) from the centre of the light's shadow, opposite
    the light and farther out the lower the light."""
    rows, columns = np.mgrid[:SIDE, :SIDE]
    centre = SIDE / 2 - 0.4 * SIDE * direction[:2]
    return np.hypot(columns - centre[0], rows - centre[1]).ravel()


def _shadow(direction: np.ndarray) -> np.ndarray:
    """(B,) a disc shadow of the light."""
    return (_distances(direction) <= RADIUS).astype(np.float32)


@pytest.fixture(scope="module")
def discovery() -> Discovery:
    directions = _directions()
    visibility = 1.0 - np.stack([_shadow(d) for d in directions])
    bank = DirectionBank.of_visibility(2.0 * directions, visibility, lambda maps: maps, np.zeros(3))
    pooling = BlockPooling(np.ones((SIDE, SIDE), bool), np.arange(SIDE * SIDE)[:, None])
    return Discovery(bank, pooling, DiscoverConfig())


def _frame(lights: list[tuple[np.ndarray, float]], rng: np.random.Generator) -> np.ndarray:
    """Block ratios of lights (direction, share of the light) with sensor noise."""
    shadows = sum(share * _shadow(d) for d, share in lights)
    return (1.0 - shadows + rng.normal(0, 0.003, SIDE * SIDE)).astype(np.float32)


def _lit(discovery: Discovery, directions: list[np.ndarray]) -> np.ndarray:
    return discovery.lit([1.0 - _shadow(d) for d in directions])


A, B, ELSEWHERE = _sky(50, 30), _sky(40, 200), _sky(35, 110)
#: The lights' shares in the frame before, as the frame path reported them.
SHARES = np.array([0.4, 0.3])


def test_a_light_that_jumped_is_found_where_it_went(discovery: Discovery) -> None:
    rng = np.random.default_rng(1)
    before = _frame([(A, 0.4), (B, 0.3)], rng)
    after = _frame([(ELSEWHERE, 0.4), (B, 0.3)], rng)
    found = discovery.jumped(after, before, _lit(discovery, [A, B]), np.stack([A, B]), SHARES)
    assert found is not None
    assert found.light == 0
    # The bank is 3 degrees apart in elevation and azimuth: its nearest, or a neighbour.
    assert np.degrees(np.arccos(min(1.0, found.direction @ ELSEWHERE))) < 3.5
    assert discovery.aimed(found.direction, 1.5 * A, after, before) == pytest.approx(
        1.5 * found.direction
    )


def test_a_light_that_jumped_a_few_degrees_is_found_where_it_went(discovery: Discovery) -> None:
    # 10 degrees in azimuth: the new shadow overlaps the old, and what darkened is a
    # crescent beside the old shadow's lit one, which no shadow alone correlates with.
    rng = np.random.default_rng(5)
    near = _sky(50, 45)
    before = _frame([(A, 0.4), (B, 0.3)], rng)
    after = _frame([(near, 0.4), (B, 0.3)], rng)
    found = discovery.jumped(after, before, _lit(discovery, [A, B]), np.stack([A, B]), SHARES)
    assert found is not None
    assert found.light == 0
    assert np.degrees(np.arccos(min(1.0, found.direction @ near))) < 3.5
    # Where the frame path has the light there already (the follow took it), no jump.
    lit = _lit(discovery, [A, B])
    assert discovery.jumped(after, before, lit, np.stack([near, B]), SHARES) is None


def test_a_soft_shadowed_light_that_jumped_a_few_degrees_is_found(discovery: Discovery) -> None:
    # Penumbrae the bank's hard maps lack: the fit of the frame with the light's new map
    # alone leaves 1.17 times the residual of the fit that keeps its old map beside it
    # (which explains some of the new penumbra), a move all the same.
    rng = np.random.default_rng(5)
    near = _sky(50, 40)

    def soft(lights: list[tuple[np.ndarray, float]]) -> np.ndarray:
        """Block ratios of discs dark to 3 blocks out, lit from 5."""
        shadows = sum(share * np.clip((5.0 - _distances(d)) / 2.0, 0.0, 1.0) for d, share in lights)
        return (1.0 - shadows + rng.normal(0, 0.003, SIDE * SIDE)).astype(np.float32)

    before, after = soft([(A, 0.4), (B, 0.3)]), soft([(near, 0.4), (B, 0.3)])
    lit, directions = _lit(discovery, [A, B]), np.stack([A, B])
    found = discovery.jumped(after, before, lit, directions, SHARES)
    assert found is not None
    assert found.light == 0
    assert np.degrees(np.arccos(min(1.0, found.direction @ near))) < 3.5
    strict = Discovery(discovery.bank, discovery.pooling, DiscoverConfig(moved_worse=1.1))
    missed = strict.jumped(after, before, lit, directions, SHARES)
    assert missed is None or missed.light != 0


@pytest.mark.parametrize(
    "after",
    [
        pytest.param([(A, 0.2), (B, 0.45)], id="one dims, the other's shadow deepens"),
        pytest.param([(A, 0.4), (B, 0.3)], id="nothing changes"),
        pytest.param([(_sky(52, 33), 0.4), (B, 0.3)], id="one moves a little"),
        pytest.param([(B, 0.45)], id="one goes out, the other's shadow deepens"),
    ],
)
def test_what_is_no_jump(discovery: Discovery, after: list[tuple[np.ndarray, float]]) -> None:
    rng = np.random.default_rng(2)
    before = _frame([(A, 0.4), (B, 0.3)], rng)
    lit = _lit(discovery, [A, B])
    assert discovery.jumped(_frame(after, rng), before, lit, np.stack([A, B]), SHARES) is None


def test_a_light_that_moved_on_from_its_map_and_jumped_is_found(discovery: Discovery) -> None:
    # The frame path holds the map of the solver's answer, frames old: the light moved on
    # from it (the follow has its direction), so a fit of the frame before with that map
    # gives it a share below 0. The share it was reported at tells it was on.
    rng = np.random.default_rng(3)
    on = _sky(50, 90)
    before = _frame([(on, 0.4), (B, 0.3)], rng)
    after = _frame([(ELSEWHERE, 0.4), (B, 0.3)], rng)
    lit = _lit(discovery, [A, B])
    found = discovery.jumped(after, before, lit, np.stack([on, B]), SHARES)
    assert found is not None
    assert found.light == 0
    # Not reported in the frame before, nor on by a fit of it: out, and the shadow that
    # appears is of a light that came on.
    came_on = discovery.jumped(after, before, lit, np.stack([on, B]), np.array([0.0, 0.3]))
    assert came_on is not None
    assert came_on.light is None


def test_a_faint_light_near_where_one_jumped_hides_no_jump(discovery: Discovery) -> None:
    # The selection keeps a light of a share under the least reported, whose map lies
    # near where A goes (on tuning-side 115-1, 4 degrees off): it casts no shadow that
    # could be its own moving there, so the jump is A's.
    rng = np.random.default_rng(6)
    faint = _sky(37, 113)
    before = _frame([(A, 0.4), (B, 0.3), (faint, 0.01)], rng)
    after = _frame([(ELSEWHERE, 0.4), (B, 0.3), (faint, 0.01)], rng)
    lit = _lit(discovery, [A, B, faint])
    found = discovery.jumped(after, before, lit, np.stack([A, B, faint]), np.array([0.4, 0.3, 0]))
    assert found is not None
    assert found.light == 0
    assert np.degrees(np.arccos(min(1.0, found.direction @ ELSEWHERE))) < 3.5


def test_a_light_the_last_frame_did_not_report_is_not_taken_to_have_jumped(
    discovery: Discovery,
) -> None:
    # A map the fit of the frame before gives a share (its shadow is another's, or the
    # solver's answer just brought it), but which the frame path did not report (its own
    # shadow lit): not a light that can jump. One the last frame did not have at all (NaN)
    # is on by that fit.
    rng = np.random.default_rng(7)
    before = _frame([(A, 0.4), (B, 0.3)], rng)
    after = _frame([(ELSEWHERE, 0.4), (B, 0.3)], rng)
    lit = _lit(discovery, [A, B])
    unreported = discovery.jumped(after, before, lit, np.stack([A, B]), np.array([0.0, 0.3]))
    assert unreported is not None
    assert unreported.light is None
    brought = discovery.jumped(after, before, lit, np.stack([A, B]), np.array([np.nan, 0.3]))
    assert brought is not None
    assert brought.light == 0


def test_a_light_that_comes_on_is_a_new_shadow_of_no_light(discovery: Discovery) -> None:
    rng = np.random.default_rng(2)
    before = _frame([(A, 0.4), (B, 0.3)], rng)
    after = _frame([(A, 0.4), (B, 0.3), (ELSEWHERE, 0.3)], rng)
    found = discovery.jumped(after, before, _lit(discovery, [A, B]), np.stack([A, B]), SHARES)
    assert found is not None
    assert found.light is None
    assert np.degrees(np.arccos(min(1.0, found.direction @ ELSEWHERE))) < 3.5
    # With no light at all before, too.
    alone = discovery.jumped(
        _frame([(ELSEWHERE, 0.3)], rng),
        _frame([], rng),
        _lit(discovery, []),
        np.zeros((0, 3)),
        SHARES[:0],
    )
    assert alone is not None and alone.light is None


def test_which_light_that_was_out_came_back_on(discovery: Discovery) -> None:
    rng = np.random.default_rng(4)
    gone = _lit(discovery, [A, ELSEWHERE])
    before = _frame([(B, 0.3)], rng)
    back = _frame([(B, 0.3), (ELSEWHERE, 0.3)], rng)
    assert discovery.came_on(back, before, gone) == 1
    assert discovery.came_on(_frame([(B, 0.3)], rng), before, gone) is None
    # A shadow none of them casts is none of them back.
    assert discovery.came_on(_frame([(B, 0.3), (_sky(60, 300), 0.3)], rng), before, gone) is None


def test_a_jumped_lights_distance_is_where_the_shading_puts_it(scene, truth) -> None:
    # A lamp carried nearer or farther, then home: found in its new direction at the
    # distance it had. Its shadow hardly depends on the distance; with the maps held, the
    # profile of its falloff over the plane gives it.
    rng = np.random.default_rng(3)
    still, home = truth.light_at(1.8, 50, 200), truth.light_at(2.2, 60, 30)
    positions = np.stack([still, home])
    maps = scene.maps(positions)
    shares = np.array([0.3, 0.4])
    falloff = truth.falloff(scene.points)
    shading = 1 - shares.sum() + shares @ (falloff(positions) * maps)
    shading *= 1 + rng.normal(0.0, 0.01, shading.shape)
    config, centre = DiscoverConfig(), np.zeros(3)
    unit = home / np.linalg.norm(home)
    for kept in (1.6, 2.9):
        at = np.stack([still, kept * unit])
        distance = shading_distance(falloff, centre, at, maps, 1, shading, config)
        assert distance == pytest.approx(2.2, abs=0.1), kept
    # Where it is, no other distance fits the shading better: it stays.
    assert shading_distance(falloff, centre, positions, maps, 1, shading, config) is None
    # A light whose map is shadow on every pixel adds a column of zeros: the fits still hold.
    dark = np.vstack([maps, np.zeros_like(maps[:1])])
    at = np.stack([still, 1.6 * unit, truth.light_at(2.0, 70, 120)])
    distance = shading_distance(falloff, centre, at, dark, 1, shading, config)
    assert distance == pytest.approx(2.2, abs=0.1)


#: A ball (centre, radius, m) over a plane of SIDE x SIDE blocks of BLOCK m about the
#: origin, off the scene centre, where the bank's directions are from.
BALL, BALL_RADIUS, BLOCK = np.array([0.15, 0.1, 0.2]), 0.1, 0.05


def _ball_shadow(positions: np.ndarray) -> np.ndarray:
    """(B, n) share of each block in the ball's shadow from lights at (n, 3) positions:
    a disc about where the ray from each light through the ball's centre meets the plane,
    its edge a block wide."""
    rows, columns = np.mgrid[:SIDE, :SIDE]
    blocks = BLOCK * (np.stack([columns.ravel(), rows.ravel()], axis=1) - (SIDE - 1) / 2)
    rise = positions[:, 2] - BALL[2]
    centres = BALL[:2] + (BALL[:2] - positions[:, :2]) * (BALL[2] / rise)[:, None]
    radii = BALL_RADIUS * positions[:, 2] / rise
    off = np.linalg.norm(blocks[:, None] - centres[None], axis=2)
    return np.clip((radii[None] - off) / BLOCK + 0.5, 0.0, 1.0).astype(np.float32)


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(min(1.0, a @ b / np.linalg.norm(a) / np.linalg.norm(b)))))


def test_a_jumped_light_is_aimed_at_the_distance_it_keeps() -> None:
    # The bank's shadows are cast from 2 m; a lamp 1 m from the centre casts the same
    # shadow from a direction degrees off, which the lamp is put in once aimed there.
    directions = _directions()
    visibility = 1.0 - _ball_shadow(2.0 * directions).T
    bank = DirectionBank.of_visibility(2.0 * directions, visibility, lambda maps: maps, np.zeros(3))
    pooling = BlockPooling(np.ones((SIDE, SIDE), bool), np.arange(SIDE * SIDE)[:, None])
    discovery = Discovery(bank, pooling, DiscoverConfig(aim_degrees=(8.0, 2.5)), _ball_shadow)
    rng = np.random.default_rng(8)
    was, went = 1.0 * _sky(55, 20), 1.0 * _sky(50, 160)

    def frame(light: np.ndarray) -> np.ndarray:
        ratio = 1.0 - 0.4 * _ball_shadow(light[None])[:, 0]
        return (ratio + rng.normal(0, 0.003, SIDE * SIDE)).astype(np.float32)

    before, after = frame(was), frame(went)
    shadow = _ball_shadow(was[None])[:, 0]
    found = discovery.jumped(after, before, 1.0 - shadow[:, None], was[None], np.array([0.4]))
    assert found is not None and found.light == 0
    assert _angle(found.direction, went) > 4.0  # the direction that casts it from 2 m
    aimed = discovery.aimed(found.direction, was, after, before, shadow)
    assert np.linalg.norm(aimed) == pytest.approx(1.0)
    # Twelve directions a cap: the first's lie 4 degrees apart, the second's 1.3.
    assert _angle(aimed, went) < 3.0
    # Without the shadows to aim with: in the bank's direction.
    plain = Discovery(bank, pooling, DiscoverConfig())
    assert plain.aimed(found.direction, was, after, before, shadow) == pytest.approx(
        found.direction
    )


@pytest.mark.parametrize(
    ("radius", "azimuth"),
    [
        pytest.param(7.5, 40.0, id="all of it inside"),
        pytest.param(5.0, 42.0, id="two blocks of its own"),
    ],
)
def test_a_light_whose_new_shadow_lies_within_its_old_one_is_found(
    discovery: Discovery, radius: float, azimuth: float
) -> None:
    # A lamp carried nearer and lower (held-out 201-1 and 201-3): its shadow before was
    # wider than the bank's (``radius`` blocks), the new one lies inside it, all of it or
    # but for a few blocks, far fewer than the old one left; nearer, the lamp's share of
    # the table grows, and the new shadow is the deeper. Its penumbra (dark to 3 blocks
    # out, lit from 5) darkens the blocks of its own by less than its core.
    rng = np.random.default_rng(6)
    near = _sky(50, azimuth)
    wide = (_distances(A) <= radius).astype(np.float32)
    b = _shadow(B)
    noise = rng.normal(0, 0.003, (2, SIDE * SIDE))
    before = (1.0 - 0.4 * wide - 0.3 * b + noise[0]).astype(np.float32)
    lit = discovery.lit([1.0 - wide, 1.0 - b])
    soft = np.clip((5.0 - _distances(near)) / 2.0, 0.0, 1.0)
    after = (1.0 - 0.5 * soft - 0.3 * b + noise[1]).astype(np.float32)
    found = discovery.jumped(after, before, lit, np.stack([A, B]), SHARES)
    assert found is not None
    assert found.light == 0
    # Its nearest on the bank's 3-degree grid, or a neighbour (3.6 degrees on a diagonal).
    assert np.degrees(np.arccos(min(1.0, found.direction @ near))) < 3.7
    # Gone out, it lights all of its shadow up, the part a new one would keep too.
    out = _frame([(B, 0.45)], rng)
    gone = discovery.jumped(out, before, lit, np.stack([A, B]), SHARES)
    assert gone is None or gone.light != 0
