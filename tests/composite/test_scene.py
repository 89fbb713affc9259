"""scene.json validation: good scenes parse, bad ones fail with one line naming the problem."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from lightest.composite import VirtualObject, load_scene
from lightest.recordings import RecordingError

DEFAULT_SCENE = Path(__file__).resolve().parents[2] / "recordings" / "default" / "scene.json"
GOOD = {"shape": "box", "position": [0.1, -0.2], "size": [0.1, 0.2, 0.3], "albedo": [1, 0, 0.5]}


def test_example_scene_loads() -> None:
    objects = load_scene(DEFAULT_SCENE)
    assert [o.shape for o in objects] == ["capsule", "box"]
    assert objects[1].yaw_deg == 30.0


def test_fields_are_read(tmp_path: Path) -> None:
    path = tmp_path / "scene.json"
    path.write_text(json.dumps({"objects": [GOOD]}))
    assert load_scene(path) == (VirtualObject("box", (0.1, -0.2), (0.1, 0.2, 0.3), (1, 0, 0.5)),)


@pytest.mark.parametrize(
    ("data", "problem"),
    [
        ({"objects": []}, '"objects" must be a non-empty list'),
        ({"objects": [GOOD], "extra": 1}, 'exactly one key, "objects"'),
        ({"objects": [{**GOOD, "shape": "cone"}]}, "objects[0].shape 'cone' is not one of"),
        ({"objects": [{**GOOD, "colour": 1}]}, "objects[0]: unknown key 'colour'"),
        (
            {"objects": [GOOD, {k: v for k, v in GOOD.items() if k != "size"}]},
            "objects[1]: missing",
        ),
        ({"objects": [{**GOOD, "position": [0, 0, 0]}]}, "objects[0].position must be a list of 2"),
        ({"objects": [{**GOOD, "size": [0.1, 0, 0.1]}]}, "objects[0].size must be positive"),
        ({"objects": [{**GOOD, "albedo": [1.5, 0, 0]}]}, "objects[0].albedo must be linear RGB"),
        ({"objects": [{**GOOD, "yaw_deg": "north"}]}, "objects[0].yaw_deg must be a finite"),
        (
            {"objects": [{**GOOD, "shape": "capsule", "size": [0.2, 0.2, 0.1]}]},
            "capsule's height sz must be at least its diameter",
        ),
    ],
)
def test_bad_scenes_fail_in_one_line(tmp_path: Path, data: dict, problem: str) -> None:
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(data))
    with pytest.raises(RecordingError) as info:
        load_scene(path)
    message = str(info.value)
    assert message.startswith(str(path))
    assert problem in message
    assert "\n" not in message


def test_unreadable_scene(tmp_path: Path) -> None:
    path = tmp_path / "scene.json"
    path.write_text("{not json")
    with pytest.raises(RecordingError, match="cannot read the scene"):
        load_scene(path)
