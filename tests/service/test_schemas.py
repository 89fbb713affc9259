"""The shipped JSON Schemas: valid draft 2020-12, one per message kind, damage refused."""

from __future__ import annotations

import json

import jsonschema
import pytest

from lightest.interfaces import Intrinsics
from lightest.recordings.codecs import MAX_SIDE
from lightest.service.schemas import (
    MAX_JSON_BYTES,
    MAX_LIGHTS,
    SCHEMA_FILES,
    MessageError,
    load_schema,
    parse_json,
    read_frame_attachment,
    read_message,
    validate_frame_attachment,
    validate_message,
)


@pytest.mark.parametrize("name", [*SCHEMA_FILES.values(), "frame_attachment.json"])
def test_schemas_are_valid_draft_2020_12(name: str) -> None:
    schema = load_schema(name)
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    jsonschema.Draft202012Validator.check_schema(schema)


def test_each_message_schema_names_its_kind() -> None:
    for kind, name in SCHEMA_FILES.items():
        assert load_schema(name)["properties"]["schema"] == {"const": kind}


@pytest.mark.parametrize("schema", [None, "lightest/lights/2", "lightest/sun/1"])
def test_unknown_message_schema_is_refused(schema: str | None) -> None:
    with pytest.raises(jsonschema.ValidationError, match="unknown message schema"):
        validate_message({"schema": schema})


@pytest.mark.parametrize(
    "damaged",
    [{"frame": -1, "timestamp": 0.0}, {"frame": 1}, {"frame": 1, "timestamp": 0.0, "x": 1}],
)
def test_damaged_frame_attachments_are_refused(damaged: dict) -> None:
    with pytest.raises(jsonschema.ValidationError):
        validate_frame_attachment(damaged)


def test_camera_size_bound_is_the_decoders() -> None:
    properties = load_schema("camera.json")["properties"]
    assert properties["width"]["maximum"] == properties["height"]["maximum"] == MAX_SIDE


@pytest.mark.parametrize(
    ("payload", "reason"),
    [
        (b"[" * 100000, "nested 100000 deep"),
        (b'{"a": ' * 9 + b"1" + b"}" * 9, "nested 9 deep"),
        (b" " * (MAX_JSON_BYTES + 1), "more than"),
        (b'{"a": NaN}', "NaN is not a JSON number"),
        (b"[Infinity]", "Infinity is not a JSON number"),
        (b"[-Infinity]", "-Infinity is not a JSON number"),
        (b"[1e999]", "1e999 is out of range"),
        (b"{not json", "not JSON"),
        (b"\xff\xfe\xff", "not JSON"),
        (b"", "not JSON"),
    ],
)
def test_parse_refuses_what_is_not_bounded_json(payload: bytes, reason: str) -> None:
    with pytest.raises(MessageError, match=reason):
        parse_json(payload)


def test_parse_leaves_brackets_in_strings_alone() -> None:
    text = '{"a": "[[[[[[[[[[\\\\\\"{{{{{{{{{{", "b": [[[[[[[1]]]]]]]}'
    assert parse_json(text.encode()) == json.loads(text)
    assert parse_json(b"1e308") == 1e308


def test_read_message_checks_kind_and_bounds() -> None:
    camera = {
        "schema": "lightest/camera/1",
        "stream": "s",
        **Intrinsics(160, 120, 150.0, 150.0, 79.5, 59.5).to_dict(),
    }
    assert read_message(json.dumps(camera).encode(), "lightest/camera/1") == camera
    with pytest.raises(MessageError, match="not a lightest/lights/1 message"):
        read_message(json.dumps(camera).encode(), "lightest/lights/1")
    for damage, where in [
        ({"fx": 0}, r"\$\.fx"),
        ({"width": 8193}, r"\$\.width"),
        ({"distortion": "x"}, r"\$\.distortion"),
        ({"cx": True}, r"\$\.cx"),
    ]:
        with pytest.raises(MessageError, match=where):
            read_message(json.dumps(camera | damage).encode(), "lightest/camera/1")


def test_a_long_light_list_is_refused_briefly() -> None:
    light = {
        "id": 0,
        "position": [0.3, 0.0, 0.2],
        "position_plane": [0.3, 0.0, 0.8],
        "intensity": 0.01,
        "color": [1, 1, 1],
        "cct_k": None,
        "correlation": 0.9,
    }
    message = {
        "schema": "lightest/lights/1",
        "stream": "s",
        "frame": 3,
        "timestamp": 0.1,
        "published_at": 1.0,
        "lights": [light] * MAX_LIGHTS,
        "ambient": 0.36,
        "ambient_color": [1, 1, 1],
        "primary_light": None,
        "ambient_spherical_harmonics": [0.0] * 27,
    }
    read_message(json.dumps(message).encode(), "lightest/lights/1")
    message["lights"].append(light)
    with pytest.raises(MessageError, match=r"^\$\.lights: .* is too long$") as info:
        read_message(json.dumps(message).encode(), "lightest/lights/1")
    assert len(str(info.value)) < 200


@pytest.mark.parametrize(
    ("attachment", "reason"),
    [
        (None, "not JSON"),
        (b'{"frame": 10000000000000000000, "timestamp": 0}', r"\$\.frame"),
        (b'{"frame": true, "timestamp": 0}', r"\$\.frame"),
        (b'{"frame": 1, "timestamp": NaN}', "NaN"),
        (b"[" * 100000, "nested"),
    ],
)
def test_damaged_frame_attachment_bytes_are_refused(attachment: bytes | None, reason: str) -> None:
    with pytest.raises(MessageError, match=reason):
        read_frame_attachment(attachment)
    good = {"frame": 3, "timestamp": 0.5}
    assert read_frame_attachment(json.dumps(good).encode()) == good
