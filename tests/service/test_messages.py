"""Messages of ``lightest serve`` against hand-computed truth, and the schema files."""

from __future__ import annotations

import copy
import json
import math

import jsonschema
import numpy as np
import pytest

from lightest.geometry import Plane
from lightest.interfaces import Intrinsics, Light, LightEstimate
from lightest.service import stream_keys
from lightest.service.messages import (
    ambient_harmonics,
    camera_message,
    frame_attachment,
    lights_message,
    plane_message,
    sh_basis,
)
from lightest.service.schemas import validate_frame_attachment, validate_message

#: A plane tilted toward the camera, 1 m away, as the R200 sees a table.
NORMAL = np.array([0.0, -0.8, -0.6])
CENTROID = np.array([0.1, 0.2, 1.0])
PLANE = Plane(NORMAL, -float(NORMAL @ CENTROID), np.ones((2, 2), bool), CENTROID)
#: Convolution weights of the cosine lobe per SH band (Ramamoorthi and Hanrahan 2001).
BAND_WEIGHTS = np.array([math.pi] + [2 * math.pi / 3] * 3 + [math.pi / 4] * 5)


def _estimate(*lights: Light, ambient: float = 0.3) -> LightEstimate:
    return LightEstimate(7, 0.25, lights, ambient, np.array([1.0, 0.9, 0.8]))


def _light(light_id: int, offset_plane: list[float], share: float) -> Light:
    """A light at ``offset_plane`` (plane frame, m) with ``share`` of the irradiance."""
    position = PLANE.frame.apply(np.array(offset_plane))
    return Light(light_id, position, share, np.array([1.0, 0.5, 0.25]), 3000.0, 0.9)


def test_stream_keys_are_one_chunk() -> None:
    keys = stream_keys("cam-1")
    assert keys.lights == "lightest/cam-1/lights"
    assert keys.composite == "lightest/cam-1/composite"
    assert stream_keys("s" * 256).lights == f"lightest/{'s' * 256}/lights"
    for bad in ("", "a/b", "*", "a b", "x$", "s" * 257):  # the schemas' maxLength
        with pytest.raises(ValueError, match="stream name"):
            stream_keys(bad)


def test_lights_message_frames_and_primary_light() -> None:
    strong = _light(0, [0.3, 0.0, 0.4], 0.5)
    weak = _light(1, [0.0, 0.0, 1.0], 0.2)
    message = lights_message("s", _estimate(weak, strong), PLANE, published_at=12.5)
    validate_message(message)
    assert (message["frame"], message["timestamp"], message["published_at"]) == (7, 0.25, 12.5)
    by_id = {light["id"]: light for light in message["lights"]}
    np.testing.assert_allclose(by_id[0]["position_plane"], [0.3, 0.0, 0.4], atol=1e-12)
    np.testing.assert_allclose(by_id[1]["position_plane"], [0.0, 0.0, 1.0], atol=1e-12)
    primary = message["primary_light"]
    np.testing.assert_allclose(primary["direction_plane"], [0.6, 0.0, 0.8], atol=1e-12)
    direction = np.array(primary["direction"])
    np.testing.assert_allclose(direction, PLANE.frame.rotation @ [0.6, 0.0, 0.8], atol=1e-12)
    # Rendered as a directional light, it gives back its share on the plane (cos = 0.8).
    np.testing.assert_allclose(
        np.array(primary["intensity"]) * (direction @ NORMAL), 0.5 * strong.color
    )


def test_no_lights_no_primary() -> None:
    message = lights_message("s", _estimate(ambient=1.0), PLANE, published_at=0.0)
    validate_message(message)
    assert message["primary_light"] is None
    assert message["lights"] == []


def test_ambient_harmonics_give_back_the_ambient_irradiance() -> None:
    estimate = _estimate(ambient=0.3)
    coefficients = ambient_harmonics(estimate, PLANE)
    assert coefficients.shape == (9, 3)
    # Irradiance for the plane normal, Y up in the SH frame: the ambient share, per channel.
    irradiance = (BAND_WEIGHTS * sh_basis(np.array([0.0, 1.0, 0.0]))) @ coefficients
    np.testing.assert_allclose(irradiance, 0.3 * estimate.ambient_color, rtol=1e-5)
    # Facing down (under the plane) almost nothing arrives.
    below = (BAND_WEIGHTS * sh_basis(np.array([0.0, -1.0, 0.0]))) @ coefficients
    assert np.all(below < 0.05 * irradiance)


def test_secondary_lights_join_the_harmonics_in_the_sh_frame() -> None:
    strong = _light(0, [0.3, 0.0, 0.4], 0.5)
    # In the plane's x-z half-plane, so in the SH frame's X-Y plane: no Z in any term.
    side = _light(1, [1.0, 0.0, 0.5], 0.1)
    both = ambient_harmonics(_estimate(strong, side), PLANE)
    alone = ambient_harmonics(_estimate(strong), PLANE)
    cosine = 0.5 / math.hypot(1.0, 0.5)
    direction = np.array([1.0, 0.0, 0.5]) / math.hypot(1.0, 0.5)  # SH frame: (x, z_p, -y_p)
    expected = np.outer(sh_basis(direction[[0, 2, 1]] * [1, 1, -1]), 0.1 * side.color / cosine)
    np.testing.assert_allclose(both - alone, expected, atol=1e-12)
    np.testing.assert_allclose((both - alone)[[2, 5, 7]], 0.0, atol=1e-12)
    assert np.all((both - alone)[[0, 1, 3, 4]] > 0)


def test_camera_and_plane_messages_follow_their_schemas() -> None:
    intrinsics = Intrinsics(320, 240, 300.0, 301.0, 159.5, 119.5, "brown_conrady", (0.1,) * 5)
    camera = camera_message("s", intrinsics)
    validate_message(camera)
    assert (camera["width"], camera["fx"], camera["distortion"]["model"]) == (
        320,
        300.0,
        "brown_conrady",
    )
    plane = plane_message("s", PLANE)
    validate_message(plane)
    rotation = np.array(plane["plane_to_camera"]["rotation"])
    np.testing.assert_allclose(rotation[:, 2], NORMAL)
    np.testing.assert_allclose(plane["plane_to_camera"]["translation"], CENTROID)
    json.dumps(plane, allow_nan=False)


@pytest.mark.parametrize(
    "damage",
    [
        lambda m: m.pop("published_at"),
        lambda m: m.update(ambient_spherical_harmonics=[0.0] * 26),
        lambda m: m["lights"][0].update(position=[0.0, 1.0]),
        lambda m: m.update(stream="a/b"),
        lambda m: m.update(schema="lightest/lights/2"),
        lambda m: m.update(extra=1),
    ],
)
def test_schema_rejects_damaged_messages(damage) -> None:
    message = lights_message("s", _estimate(_light(0, [0, 0, 1], 0.5)), PLANE, published_at=1.0)
    broken = copy.deepcopy(message)
    damage(broken)
    with pytest.raises(jsonschema.ValidationError):
        validate_message(broken)


def test_frame_attachment_follows_its_schema() -> None:
    attachment = json.loads(frame_attachment(12, 0.4))
    assert attachment == {"frame": 12, "timestamp": 0.4}
    validate_frame_attachment(attachment)
