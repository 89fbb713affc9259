"""The estimated lights as values: frozen vectors, and the dicts the JSON output is made of."""

from __future__ import annotations

import numpy as np
import pytest

from lightest.interfaces import Light, LightEstimate


def _light(**changes) -> Light:
    values = dict(
        id=2,
        position=[0.1, 0.2, 1.5],
        intensity=0.4,
        color=[1.0, 0.9, 0.8],
        cct_k=4000.0,
        correlation=0.7,
    )
    return Light(**(values | changes))


def test_a_light_holds_its_own_read_only_vectors() -> None:
    position = np.array([0.1, 0.2, 1.5])
    light = _light(position=position, intensity=np.float32(0.5))
    position[0] = 9.0
    assert light.position.tolist() == [0.1, 0.2, 1.5]
    with pytest.raises(ValueError, match="read-only"):
        light.color[0] = 0.0
    assert type(light.intensity) is float and light.intensity == 0.5


def test_to_dict_writes_an_unknown_temperature_as_null() -> None:
    assert _light().to_dict() == {
        "id": 2,
        "position": [0.1, 0.2, 1.5],
        "intensity": 0.4,
        "color": [1.0, 0.9, 0.8],
        "cct_k": 4000.0,
        "correlation": 0.7,
    }
    assert _light(cct_k=np.nan).to_dict()["cct_k"] is None


def test_an_estimate_lists_its_lights_as_dicts() -> None:
    estimate = LightEstimate(3, 0.1, [_light()], np.float64(0.6), [1.0, 1.0, 1.0], {"select": 2.5})
    assert estimate.to_dict() == {
        "frame": 3,
        "timestamp": 0.1,
        "lights": [_light().to_dict()],
        "ambient": 0.6,
        "ambient_color": [1.0, 1.0, 1.0],
        "timing_ms": {"select": 2.5},
        "held": False,
    }
    assert isinstance(estimate.lights, tuple)
