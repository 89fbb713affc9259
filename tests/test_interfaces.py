"""Value types: frozen vectors, and the dicts the JSON output is made of and read back from."""

from __future__ import annotations

import numpy as np
import pytest

from lightest.interfaces import Intrinsics, Light, LightEstimate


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


CAMERA = Intrinsics(160, 120, 150.0, 151.0, 79.5, 59.5, "brown_conrady", (0.1, 0, 0, 0, 0.2))


def test_intrinsics_round_trip_their_dict() -> None:
    assert Intrinsics.from_dict(CAMERA.to_dict()) == CAMERA
    assert Intrinsics.from_dict(CAMERA.to_dict() | {"distortion": None}).model == "none"


@pytest.mark.parametrize(
    "damage",
    [
        {"distortion": "x"},
        {"distortion": ["brown_conrady"]},
        {"distortion": {"model": ["none"], "coeffs": [0] * 5}},
        {"distortion": {"model": "none", "coeffs": 3}},
        {"distortion": {"model": "none", "coeffs": [0, 0, 0]}},
        {"distortion": {"model": "none", "coeffs": "abcde"}},
        {"width": "x"},
        {"width": None},
        {"width": float("inf")},
        {"fx": 10**400},
        {"fy": [1.0]},
        {"cx": {}},
    ],
)
def test_malformed_intrinsics_dicts_raise_value_errors(damage: dict) -> None:
    with pytest.raises((KeyError, TypeError, ValueError)):
        Intrinsics.from_dict(CAMERA.to_dict() | damage)


@pytest.mark.parametrize("data", [[], "camera", None, {"width": 1}])
def test_intrinsics_from_what_is_not_a_camera_dict(data: object) -> None:
    with pytest.raises((KeyError, TypeError)):
        Intrinsics.from_dict(data)  # type: ignore[arg-type]
