"""Scenes drawn from a configuration and a seed."""

from __future__ import annotations

from lightest.synth import SceneConfig, generate_scene


def test_fixed_exposure_and_white_lights(tiny: SceneConfig) -> None:
    scene = generate_scene(tiny.replace(exposure_jitter=0.0, tint=False), 3)
    assert {f.exposure for f in scene.frames} == {tiny.exposure}
    assert all(light.color == (1.0, 1.0, 1.0) and light.cct_k is None for light in scene.lights)
