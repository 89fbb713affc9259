"""Scene configurations: presets and the values they refuse."""

from __future__ import annotations

import pytest

from lightest.synth import PRESETS, SceneConfig


def test_soft_preset_and_bad_radii() -> None:
    assert PRESETS["soft"] == PRESETS["default"].replace(light_radius_m=(0.0, 0.03))
    assert not PRESETS["default"].area_lights and PRESETS["soft"].area_lights
    for radii in [(-0.01, 0.02), (0.03, 0.01)]:
        with pytest.raises(ValueError, match="light_radius_m"):
            SceneConfig(light_radius_m=radii)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("table_albedo", (0.5, 0.2)),
        ("table_albedo", (0.2, 1.5)),
        ("table_contrast", (-0.1, 0.5)),
        ("hue_floor", 1.2),
        ("prints", (3, 1)),
        ("thin_occluders", 1.5),
        ("weak_light", (0.3, 0.2)),
        ("weak_light", (0.0, 0.2)),
        ("textures", ("marble",)),
        ("textures", ()),
    ],
)
def test_variety_options_out_of_range_are_refused_by_name(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=f"^{field} must"):
        SceneConfig(**{field: value})


def test_varied_preset_is_the_soft_recording_with_every_variety() -> None:
    varied = PRESETS["varied"]
    plain = PRESETS["soft"]
    assert varied.light_radius_m == plain.light_radius_m
    assert varied.frame_count == plain.frame_count
    assert (varied.occluders, varied.lights, varied.prints) == (5, 3, (1, 3))
    assert varied.weak_light == (0.15, 0.3) and varied.thin_occluders > 0
    assert varied.hue_floor < plain.hue_floor and varied.table_albedo[0] < 0.1
    assert set(varied.textures) > set(plain.textures)
