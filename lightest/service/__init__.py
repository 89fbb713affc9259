"""Messages of the live light service (``lightest serve``): lights, camera and plane as JSON.

Building them is pure (:mod:`lightest.service.messages`); the zenoh side lives in
``app/estimator.py``. Every message names its JSON Schema, shipped in ``lightest/schemas``.
"""

from __future__ import annotations

from lightest.service.messages import (
    CAMERA_SCHEMA,
    LIGHTS_SCHEMA,
    PLANE_SCHEMA,
    StreamKeys,
    ambient_harmonics,
    camera_message,
    frame_attachment,
    lights_message,
    plane_message,
    primary_light,
    sh_basis,
    stream_keys,
)
from lightest.service.schemas import load_schema, validate_frame_attachment, validate_message

__all__ = [
    "CAMERA_SCHEMA",
    "LIGHTS_SCHEMA",
    "PLANE_SCHEMA",
    "StreamKeys",
    "ambient_harmonics",
    "camera_message",
    "frame_attachment",
    "lights_message",
    "load_schema",
    "plane_message",
    "primary_light",
    "sh_basis",
    "stream_keys",
    "validate_frame_attachment",
    "validate_message",
]
