"""The JSON Schemas (draft 2020-12) shipped in ``lightest/schemas/``, and checking against them.

Validation needs ``jsonschema`` (a development extra); the service itself never validates.
"""

from __future__ import annotations

import json
from functools import cache
from importlib import resources
from typing import Any

#: Schema file of each message's ``schema`` field.
SCHEMA_FILES = {
    "lightest/lights/1": "lights.json",
    "lightest/camera/1": "camera.json",
    "lightest/plane/1": "plane.json",
}


@cache
def load_schema(name: str) -> dict[str, Any]:
    """The parsed schema file ``name`` (e.g. ``"lights.json"``)."""
    text = resources.files("lightest").joinpath("schemas", name).read_text(encoding="utf-8")
    return json.loads(text)


def validate_frame_attachment(attachment: dict[str, Any]) -> None:
    """Raise ``jsonschema.ValidationError`` unless ``attachment`` (of a JPEG frame or
    composite) follows ``frame_attachment.json``."""
    import jsonschema

    jsonschema.Draft202012Validator(load_schema("frame_attachment.json")).validate(attachment)


def validate_message(message: dict[str, Any]) -> None:
    """Raise ``jsonschema.ValidationError`` unless ``message`` follows the schema it names."""
    import jsonschema

    name = SCHEMA_FILES.get(message.get("schema"))  # type: ignore[arg-type]
    if name is None:
        msg = f"unknown message schema {message.get('schema')!r}"
        raise jsonschema.ValidationError(msg)
    jsonschema.Draft202012Validator(load_schema(name)).validate(message)
