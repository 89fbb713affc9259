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
