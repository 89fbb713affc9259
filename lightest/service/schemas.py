"""The JSON Schemas (draft 2020-12) shipped in ``lightest/schemas/``, and reading messages by them.

Every message a subscriber of ours receives goes through :func:`read_message` (or
:func:`read_frame_attachment`) before it touches any state: a bounded parse (size, nesting,
finite numbers only), then its schema, whose bounds (positive focal lengths, shares in
[0, 1], positions within a kilometre, at most :data:`MAX_LIGHTS` lights) make whatever passes
safe to render.
"""

from __future__ import annotations

import json
import re
from functools import cache
from importlib import resources
from typing import Any

import jsonschema
import numpy as np

#: Schema file of each message's ``schema`` field.
SCHEMA_FILES = {
    "lightest/lights/1": "lights.json",
    "lightest/camera/1": "camera.json",
    "lightest/plane/1": "plane.json",
}
#: Largest JSON message or attachment read (bytes); the longest valid one is a few kB.
MAX_JSON_BYTES = 256 * 1024
#: Deepest nesting of arrays and objects read (lights and plane messages nest 4 deep).
MAX_DEPTH = 8

#: A JSON string (escapes included); its brackets are not structure.
_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"')
_OPEN = np.frombuffer(b"[{", dtype=np.uint8)
_CLOSE = np.frombuffer(b"]}", dtype=np.uint8)


class MessageError(ValueError):
    """A message that does not follow its schema (the text says why, briefly)."""


@cache
def load_schema(name: str) -> dict[str, Any]:
    """The parsed schema file ``name`` (e.g. ``"lights.json"``)."""
    text = resources.files("lightest").joinpath("schemas", name).read_text(encoding="utf-8")
    return json.loads(text)


#: Most lights in one lights message: named once, in its schema.
MAX_LIGHTS: int = load_schema("lights.json")["properties"]["lights"]["maxItems"]


@cache
def _validator(name: str) -> jsonschema.Draft202012Validator:
    return jsonschema.Draft202012Validator(load_schema(name))


def validate_frame_attachment(attachment: dict[str, Any]) -> None:
    """Raise ``jsonschema.ValidationError`` unless ``attachment`` (of a JPEG frame or
    composite) follows ``frame_attachment.json``."""
    _validator("frame_attachment.json").validate(attachment)


def validate_message(message: dict[str, Any]) -> None:
    """Raise ``jsonschema.ValidationError`` unless ``message`` follows the schema it names."""
    name = SCHEMA_FILES.get(message.get("schema"))  # type: ignore[arg-type]
    if name is None:
        msg = f"unknown message schema {message.get('schema')!r}"
        raise jsonschema.ValidationError(msg)
    _validator(name).validate(message)


def parse_json(payload: bytes) -> Any:
    """``payload`` parsed, or MessageError if it is longer than :data:`MAX_JSON_BYTES`,
    nests deeper than :data:`MAX_DEPTH`, is not JSON or holds a number that is not finite
    (Python's json takes ``NaN``, ``Infinity`` and ``1e999``; JSON has no such numbers)."""
    if len(payload) > MAX_JSON_BYTES:
        msg = f"{len(payload)} bytes (more than {MAX_JSON_BYTES})"
        raise MessageError(msg)
    depth = _depth(payload)
    if depth > MAX_DEPTH:
        msg = f"nested {depth} deep (more than {MAX_DEPTH})"
        raise MessageError(msg)
    try:
        return json.loads(payload, parse_constant=_not_finite, parse_float=_finite)
    except ValueError as err:  # UnicodeDecodeError and JSONDecodeError included
        msg = f"not JSON ({_brief(str(err))})"
        raise MessageError(msg) from err


def read_message(payload: bytes, schema: str) -> dict[str, Any]:
    """The ``schema`` message (e.g. ``"lightest/lights/1"``) in ``payload``; MessageError
    unless it parses (:func:`parse_json`) and follows that schema."""
    data = parse_json(payload)
    if not isinstance(data, dict) or data.get("schema") != schema:
        named = data.get("schema") if isinstance(data, dict) else None
        msg = f"not a {schema} message (schema {_brief(repr(named))})"
        raise MessageError(msg)
    _check(SCHEMA_FILES[schema], data)
    return data


def read_frame_attachment(attachment: bytes | None) -> dict[str, Any]:
    """The attachment of a JPEG frame or composite; MessageError unless it parses and follows
    ``frame_attachment.json``."""
    data = parse_json(attachment or b"")
    _check("frame_attachment.json", data)
    return data


def _check(name: str, data: Any) -> None:
    # The first error only: the schemas test maxItems before items, so a long array stops early.
    error = next(_validator(name).iter_errors(data), None)
    if error is not None:
        msg = f"{error.json_path}: {_brief(error.message)}"
        raise MessageError(msg)


def _depth(payload: bytes) -> int:
    """Deepest bracket nesting of ``payload``, strings left out (vectorised: a flood of
    ``[[[[`` costs what its length does)."""
    skeleton = np.frombuffer(_STRING.sub(b"", payload), dtype=np.uint8)
    steps = np.isin(skeleton, _OPEN).astype(np.int64) - np.isin(skeleton, _CLOSE)
    return int(np.cumsum(steps).max(initial=0))


def _not_finite(token: str) -> float:
    msg = f"{token} is not a JSON number"
    raise ValueError(msg)


def _finite(token: str) -> float:
    value = float(token)
    if not np.isfinite(value):
        msg = f"{_brief(token)} is out of range"
        raise ValueError(msg)
    return value


def _brief(text: str, limit: int = 120) -> str:
    """``text`` cut to ``limit`` characters in the middle (jsonschema ends with the reason):
    a warning never repeats a whole hostile payload."""
    if len(text) <= limit:
        return text
    half = (limit - 3) // 2
    return f"{text[:half]}...{text[-half:]}"
