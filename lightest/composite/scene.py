"""``scene.json``: the virtual objects the compositor places on the real plane.

Exactly this form (metres, plane frame, see :attr:`lightest.geometry.Plane.frame`)::

    {"objects": [{"shape": "sphere" | "box" | "capsule", "position": [x, y],
                  "size": [sx, sy, sz], "yaw_deg": 0.0, "albedo": [r, g, b]}]}

Each object stands on the plane: its lowest point touches it at ``position``. ``size`` is the
full extent along the object's x, y and z (up); a sphere's diameter is ``sx``, a capsule's
diameter is ``sx`` and its height ``sz``. ``yaw_deg`` turns it about the plane normal;
``albedo`` is linear RGB in [0, 1].
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lightest.recordings import RecordingError

#: Shapes a scene may use.
SHAPES = ("sphere", "box", "capsule")

_KEYS = {"shape", "position", "size", "yaw_deg", "albedo"}


@dataclass(frozen=True)
class VirtualObject:
    """One solid on the plane; ``position`` (x, y) and ``size`` (sx, sy, sz) in metres."""

    shape: str
    position: tuple[float, float]
    size: tuple[float, float, float]
    albedo: tuple[float, float, float]
    yaw_deg: float = 0.0


def load_scene(path: str | Path) -> tuple[VirtualObject, ...]:
    """The objects of a ``scene.json``; any problem raises :class:`RecordingError` (one line)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise RecordingError(path, f"cannot read the scene ({err})") from err
    try:
        return parse_scene(data)
    except ValueError as err:
        raise RecordingError(path, str(err)) from err


def parse_scene(data: Any) -> tuple[VirtualObject, ...]:
    """Validate decoded ``scene.json`` content; raises ValueError naming the bad field."""
    if not isinstance(data, dict) or set(data) != {"objects"}:
        msg = 'a scene is an object with exactly one key, "objects"'
        raise ValueError(msg)
    objects = data["objects"]
    if not isinstance(objects, list) or not objects:
        msg = '"objects" must be a non-empty list'
        raise ValueError(msg)
    return tuple(_object(item, f"objects[{i}]") for i, item in enumerate(objects))


def _object(item: Any, where: str) -> VirtualObject:
    if not isinstance(item, dict):
        msg = f"{where} must be an object"
        raise ValueError(msg)
    unknown = sorted(set(item) - _KEYS)
    missing = sorted(_KEYS - {"yaw_deg"} - set(item))
    if unknown or missing:
        problem = f"unknown key {unknown[0]!r}" if unknown else f"missing key {missing[0]!r}"
        msg = f"{where}: {problem}"
        raise ValueError(msg)
    shape = item["shape"]
    if shape not in SHAPES:
        msg = f"{where}.shape {shape!r} is not one of {', '.join(SHAPES)}"
        raise ValueError(msg)
    position = _numbers(item["position"], 2, f"{where}.position")
    size = _numbers(item["size"], 3, f"{where}.size")
    if min(size) <= 0:
        msg = f"{where}.size must be positive metres"
        raise ValueError(msg)
    if shape == "capsule" and size[2] < size[0]:
        msg = f"{where}.size: a capsule's height sz must be at least its diameter sx"
        raise ValueError(msg)
    albedo = _numbers(item["albedo"], 3, f"{where}.albedo")
    if not all(0.0 <= a <= 1.0 for a in albedo):
        msg = f"{where}.albedo must be linear RGB in [0, 1]"
        raise ValueError(msg)
    yaw = _numbers([item.get("yaw_deg", 0.0)], 1, f"{where}.yaw_deg")[0]
    return VirtualObject(shape, position, size, albedo, yaw)  # type: ignore[arg-type]


def _numbers(value: Any, count: int, where: str) -> tuple[float, ...]:
    ok = (
        isinstance(value, list)
        and len(value) == count
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
        and all(math.isfinite(v) for v in value)
    )
    if not ok:
        what = "a finite number" if count == 1 else f"a list of {count} finite numbers"
        msg = f"{where} must be {what}"
        raise ValueError(msg)
    return tuple(float(v) for v in value)
