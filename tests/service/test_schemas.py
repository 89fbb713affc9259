"""The shipped JSON Schemas: valid draft 2020-12, one per message kind, damage refused."""

from __future__ import annotations

import jsonschema
import pytest

from lightest.service.schemas import (
    SCHEMA_FILES,
    load_schema,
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
