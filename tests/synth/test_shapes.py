"""Ray intervals and normals of the analytic solids against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest

from lightest.synth import Occluder
from lightest.synth.shapes import ScenePlane, nearest_hit, segment_blocked


def _solid(kind: str, size: tuple[float, float, float]) -> Occluder:
    return Occluder(kind, [0.0, 0.0, 0.0], np.eye(3), size, [0.5, 0.5, 0.5])


@pytest.mark.parametrize(
    ("kind", "size", "expected"),
    [
        ("sphere", (2.0, 2.0, 2.0), (4.0, 6.0)),
        ("box", (1.0, 3.0, 2.0), (4.0, 6.0)),
        ("cylinder", (2.0, 2.0, 2.0), (4.0, 6.0)),
    ],
)
def test_ray_along_z_through_the_centre(kind: str, size: tuple, expected: tuple) -> None:
    origins = np.array([[0.0, 0.0, -5.0]])
    dirs = np.array([[0.0, 0.0, 1.0]])
    t_in, t_out = _solid(kind, size).interval(origins, dirs)
    np.testing.assert_allclose([t_in[0], t_out[0]], expected)


def test_cylinder_side_hit_and_miss() -> None:
    cylinder = _solid("cylinder", (1.0, 1.0, 2.0))
    origins = np.array([[-3.0, 0.0, 0.0], [-3.0, 0.4, 0.9], [-3.0, 0.0, 1.5], [-3.0, 0.6, 0.0]])
    dirs = np.tile([1.0, 0.0, 0.0], (4, 1))
    t = cylinder.hit(origins, dirs)
    np.testing.assert_allclose(t[:2], [2.5, 3.0 - np.sqrt(0.25 - 0.16)])
    assert np.isinf(t[2:]).all()
    normals = cylinder.normals(origins[:2] + t[:2, None] * dirs[:2])
    np.testing.assert_allclose(normals[0], [-1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(normals[1], [-0.3, 0.4, 0.0] / np.float64(0.5), atol=1e-12)


def test_rotated_box_normals_and_blocking() -> None:
    a = np.radians(30)
    rotation = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    box = Occluder("box", [1.0, 2.0, 0.0], rotation, [0.4, 0.2, 0.6], [0.3, 0.3, 0.3])
    # The centre of the +x face, in world coordinates, sees along +x_local but not through.
    face = np.array([1.0, 2.0, 0.0]) + 0.2 * rotation[:, 0]
    np.testing.assert_allclose(box.normals(face[None])[0], rotation[:, 0], atol=1e-12)
    outwards, inwards = face + rotation[:, 0], face - rotation[:, 0]
    assert not box.blocks(face[None], (outwards - face)[None])[0]
    assert box.blocks(face[None], (inwards - face)[None])[0]
    assert segment_blocked([box], np.array([[1.0, 0.0, 0.0]]), np.array([1.0, 4.0, 0.0]))[0]
    assert not segment_blocked([box], np.array([[1.0, 0.0, 0.0]]), np.array([1.0, 1.5, 0.0]))[0]


def test_nearest_hit_prefers_the_closer_surface() -> None:
    plane = ScenePlane([0.0, 0.0, -1.0], 3.0, [0.0, 0.0, 3.0], [[1, 0, 0], [0, -1, 0]], (4.0, 4.0))
    sphere = Occluder("sphere", [0.0, 0.0, 2.5], np.eye(3), [0.4] * 3, [0.5] * 3)
    dirs = np.array([[0.0, 0.0, 1.0], [0.5, 0.0, 1.0], [2.0, 0.0, 1.0]])
    t, labels = nearest_hit(plane, [sphere], np.zeros(3), dirs)
    np.testing.assert_allclose(t[:2], [2.3, 3.0])
    assert labels.tolist() == [1, 0, -1]
