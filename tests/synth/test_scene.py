"""Scenes drawn from a configuration and a seed."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pytest

from lightest.synth import PRESETS, SceneConfig, generate_scene
from lightest.synth.layout import PRINT_M, TALL_M, THIN_M
from lightest.synth.textures import PICTURES

if TYPE_CHECKING:
    from lightest.synth.scene import Scene


def test_fixed_exposure_and_white_lights(tiny: SceneConfig) -> None:
    scene = generate_scene(tiny.replace(exposure_jitter=0.0, tint=False), 3)
    assert {f.exposure for f in scene.frames} == {tiny.exposure}
    assert all(light.color == (1.0, 1.0, 1.0) and light.cct_k is None for light in scene.lights)


VARIED = PRESETS["varied"].replace(scale=0.25)


def _shares(scene: Scene) -> np.ndarray:
    intensities = np.array([light.intensity for light in scene.lights])
    return intensities / intensities.sum()


@pytest.mark.parametrize("occluders", [1, 3, 5])
def test_varied_scenes_place_their_occluders_thin_and_tall_among_them(occluders: int) -> None:
    config = VARIED.replace(occluders=occluders)
    thin = 0
    for seed in range(12):
        scene = generate_scene(config, seed)
        assert len(scene.occluders) == occluders
        for occluder in scene.occluders:
            # Standing on the table: its centre half its height above the plane.
            height = occluder.size[2]
            assert scene.plane.normal @ occluder.position + scene.plane.offset == pytest.approx(
                height / 2
            )
            if min(occluder.size[:2]) <= THIN_M[1] and height >= TALL_M[0]:
                assert occluder.kind in ("box", "cylinder")
                assert THIN_M[0] <= min(occluder.size[:2]) and height <= TALL_M[1]
                thin += 1
    # About 0.4 of the boxes and cylinders, two thirds of the occluders.
    assert 0.1 < thin / (12 * occluders) < 0.5
    plain = [generate_scene(PRESETS["default"], seed) for seed in range(12)]
    assert all(min(o.size[:2]) >= 0.05 for scene in plain for o in scene.occluders)


@pytest.mark.parametrize("lights", [2, 3])
def test_a_weak_light_takes_its_share_and_the_others_keep_their_proportions(lights: int) -> None:
    for seed in range(10):
        exact = generate_scene(VARIED.replace(lights=lights, weak_light=(0.2, 0.2)), seed)
        shares = _shares(exact)
        weak = int(np.argmin(np.abs(shares - 0.2)))
        assert shares[weak] == pytest.approx(0.2, abs=1e-12)
        # The others drew their weights in [1, 2]: their shares of the rest within 1:2.
        rest = np.delete(shares, weak)
        assert rest.max() <= 2 * rest.min() + 1e-12
        drawn = _shares(generate_scene(VARIED.replace(lights=lights), seed))
        assert 0.15 <= drawn.min() <= 0.3
    # Without the option the weakest of three is at least a fifth (weights in [1, 2]).
    assert (
        min(
            _shares(generate_scene(PRESETS["default"].replace(lights=3), s)).min()
            for s in range(10)
        )
        >= 0.2
    )
    assert _shares(generate_scene(VARIED.replace(lights=1), 0)).tolist() == [1.0]


def test_varied_tables_are_dark_saturated_photographic_and_printed_on() -> None:
    scenes = [generate_scene(VARIED, seed) for seed in range(40)]
    tints = np.array([scene.material.albedo for scene in scenes])
    assert (tints.max(axis=1) < 0.15).any() and (tints.max(axis=1) > 0.55).any()
    assert (tints.min(axis=1) < 0.2 * tints.max(axis=1)).any()  # strongly saturated
    assert any(scene.material.texture in PICTURES for scene in scenes)
    for scene in scenes:
        prints = [p for p in scene.material.patches if p.contrast is not None]
        assert 1 <= len(prints) <= 3
        for patch in prints:
            assert patch.texture in PICTURES and patch.contrast == 1.0
            assert PRINT_M[0] <= min(patch.size) <= max(patch.size) <= PRINT_M[1]
            assert len(set(patch.albedo)) == 1 and 0.75 <= patch.albedo[0] <= 0.9
    # The default table stays moderate: mid bright, hues within 0.55 of the brightest.
    plain = np.array([generate_scene(PRESETS["default"], s).material.albedo for s in range(40)])
    assert plain.max(axis=1).min() >= 0.35 and (plain.min(axis=1) >= 0.55 * plain.max(axis=1)).all()


def test_the_varied_preset_is_drawn_from_the_seed_and_written_to_the_truth() -> None:
    first, again = generate_scene(VARIED, 9), generate_scene(VARIED, 9)
    assert first.material.to_dict() == again.material.to_dict()
    assert [o.to_dict() for o in first.occluders] == [o.to_dict() for o in again.occluders]
    assert [f.to_dict() for f in first.frames] == [f.to_dict() for f in again.frames]
    varied = VARIED.to_dict()
    assert varied["weak_light"] == (0.15, 0.3)
    assert {"prints", "thin_occluders", "textures", "hue_floor"} <= set(varied)
    # A config without them writes the truth it wrote before they were.
    assert not {"prints", "weak_light", "textures"} & set(PRESETS["default"].to_dict())
