"""Tiny framebuffers with analytic answers: where a sphere's shadow falls, how dark it is."""

from __future__ import annotations

import numpy as np
import pytest

from lightest.composite import Compositor, Lighting, PointLight, VirtualObject
from lightest.geometry import Plane
from lightest.interfaces import Intrinsics

CAMERA = Intrinsics(160, 120, 150.0, 150.0, 79.5, 59.5)
#: The plane z = 1 m, facing the camera; its frame's origin straight ahead.
PLANE = Plane(np.array([0.0, 0.0, -1.0]), 1.0, np.zeros((1, 1), dtype=bool), [0.0, 0.0, 1.0])
SPHERE = VirtualObject("sphere", (0.0, 0.0), (0.2, 0.2, 0.2), (0.8, 0.2, 0.2))
LIGHT = np.array([0.3, 0.0, 0.2])


def _rays() -> np.ndarray:
    u, v = np.meshgrid(np.arange(CAMERA.width), np.arange(CAMERA.height))
    x, y = (u - CAMERA.cx) / CAMERA.fx, (v - CAMERA.cy) / CAMERA.fy
    return np.stack([x, y, np.ones_like(x)], axis=-1)


def _hits_sphere(origin: np.ndarray, direction: np.ndarray, *, segment: bool) -> np.ndarray:
    """Rays (or open segments origin..origin+direction) that meet the sphere."""
    centre, radius = PLANE.frame.apply(np.array([0.0, 0.0, 0.1])), 0.1
    oc = origin - centre
    a = (direction * direction).sum(-1)
    b = 2 * (oc * direction).sum(-1)
    c = (oc * oc).sum(-1) - radius**2
    disc = b * b - 4 * a * c
    t = (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a)
    return (disc > 0) & (t > 0) & ((t < 1) if segment else True)


@pytest.fixture(scope="module")
def compositor():
    with Compositor(CAMERA, PLANE.frame, [SPHERE], shadow_size=256) as compositor:
        yield compositor


def test_sphere_and_its_shadow_where_geometry_puts_them(compositor) -> None:
    frame = np.full((CAMERA.height, CAMERA.width, 3), 128, dtype=np.uint8)
    out = compositor.render(frame, Lighting((PointLight(LIGHT, 0.7),), 0.3))
    with compositor.ctx:
        assert compositor.ctx.error == "GL_NO_ERROR"
    rays = _rays()
    sphere = _hits_sphere(np.zeros(3), rays, segment=False)
    shadow = _hits_sphere(rays, LIGHT - rays, segment=True) & ~sphere  # plane points = rays
    assert (out.objects == sphere).mean() > 0.995
    dark = (out.image[..., 0] < 120) & ~out.objects
    iou = (dark & shadow).sum() / (dark | shadow).sum()
    assert shadow.sum() > 200
    assert iou > 0.9
    # Umbra: sRGB 128 -> linear 0.216, times ambient / (ambient + light g) at that point.
    p = rays[shadow]
    to_light = LIGHT - p
    r = np.linalg.norm(to_light, axis=1)
    g = (
        (to_light @ PLANE.normal / r**3)
        * (np.sum((LIGHT - PLANE.centroid) ** 2) ** 1.5)
        / ((LIGHT - PLANE.centroid) @ PLANE.normal)
    )
    expected = 0.3 / (0.3 + 0.7 * g)
    linear = 0.2158605 * expected
    encoded = np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * linear ** (1 / 2.4) - 0.055)
    inner = dark[shadow]
    assert np.abs(out.image[shadow][inner, 0] - 255 * encoded[inner]).mean() < 2.0
    # Everything else is the frame, untouched but for the PCF penumbra's one-pixel rim; the
    # lit side of the sphere is the brighter one.
    rest = out.image[~dark & ~out.objects]
    assert rest.min() >= 120
    assert (rest == 128).all(axis=1).mean() > 0.99
    columns = np.flatnonzero(sphere[CAMERA.height // 2])
    row = out.image[CAMERA.height // 2, columns, 0].astype(int)
    assert row[-3:].mean() > row[:3].mean() + 40


def test_frame_passes_through_exactly_without_lights(compositor) -> None:
    rng = np.random.default_rng(0)
    frame = rng.integers(0, 256, (CAMERA.height, CAMERA.width, 3), dtype=np.uint8)
    out = compositor.render(frame, Lighting((), 1.0))
    assert np.array_equal(out.image[~out.objects], frame[~out.objects])
    # Ambient only: the sphere shows its albedo, encoded as sRGB.
    assert out.image[out.objects][:, 0].max() == pytest.approx(255 * 0.906, abs=2)


def test_light_below_the_plane_casts_nothing(compositor) -> None:
    frame = np.full((CAMERA.height, CAMERA.width, 3), 90, dtype=np.uint8)
    below = PLANE.frame.apply(np.array([0.2, 0.0, -0.5]))
    out = compositor.render(frame, Lighting((PointLight(below, 0.6),), 0.4))
    assert (out.image[~out.objects] == 90).all()


def test_wrong_frame_size_is_refused(compositor) -> None:
    with pytest.raises(ValueError, match="the camera is 160x120"):
        compositor.render(np.zeros((10, 10, 3), np.uint8), Lighting((), 1.0))
