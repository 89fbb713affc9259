"""Surface textures: the colour pictures, how they are sampled, and printed patches."""

from __future__ import annotations

import numpy as np
import pytest

from lightest.synth.textures import PICTURES, TEXTURES, Patch, PlaneMaterial, sample, texture


def _power_slope(image: np.ndarray) -> float:
    """Slope of log power against log frequency of the gray image, 4/256-0.1 cycles/pixel
    (below the pixel's blur): about -2 for photographs of the world."""
    gray = image.mean(axis=-1)
    power = np.abs(np.fft.fft2(gray - gray.mean())) ** 2
    f = np.hypot(*np.meshgrid(np.fft.fftfreq(gray.shape[0]), np.fft.fftfreq(gray.shape[1])))
    band = (f > 4 / 256) & (f < 0.1)
    return float(np.polyfit(np.log(f[band]), np.log(power[band]), 1)[0])


@pytest.mark.parametrize("name", PICTURES)
def test_pictures_are_colourful_dark_and_bright_with_a_photographs_spectrum(name: str) -> None:
    image = texture(name)
    assert image.shape == (256, 256, 3) and image.dtype == np.float32
    assert image.min() >= 0 and image.max() <= 1
    brightest = image.max(axis=-1)
    chroma = (brightest - image.min(axis=-1)) / np.maximum(brightest, 1e-6)
    assert (chroma > 0.5).mean() > 0.25  # saturated colours over a quarter of it
    assert (brightest < 0.05).mean() > 0.02  # near black
    assert (brightest > 0.8).mean() > 0.02  # near white
    assert -2.5 < _power_slope(image) < -1.3


def test_pictures_are_drawn_from_their_number_alone() -> None:
    images = [texture(name) for name in PICTURES]
    for k, image in enumerate(images):
        # A new draw, past the cache, is the same picture; the others differ from it.
        assert np.array_equal(texture.__wrapped__(PICTURES[k]), image)
        assert all(np.abs(other - image).mean() > 0.1 for other in images[k + 1 :])


def test_a_picture_samples_to_its_pixels_and_a_photograph_to_its_gray() -> None:
    tile = 0.5
    pixels = np.array([[0, 0], [17, 200], [255, 31], [128, 128]])
    uv = pixels * tile / 256  # pixel x, y at the image's coordinates x, y
    picture = sample(PICTURES[2], uv, tile)
    assert picture.shape == (4, 3)
    np.testing.assert_allclose(picture, texture(PICTURES[2])[pixels[:, 1], pixels[:, 0]], atol=1e-6)
    gray = sample(TEXTURES[0], uv + tile, tile)  # one tile on: the same pixels
    np.testing.assert_allclose(gray, texture(TEXTURES[0])[pixels[:, 1], pixels[:, 0]], atol=1e-6)


def test_a_print_is_its_picture_on_paper_at_full_contrast() -> None:
    """The print's own contrast (1) holds inside it, the table's (0.4) around it."""
    paper = (0.8, 0.8, 0.8)
    printed = Patch((0.0, 0.0), (0.2, 0.2), 0.0, paper, PICTURES[0], 0.2, contrast=1.0)
    table = PlaneMaterial(TEXTURES[1], (0.5, 0.4, 0.3), 0.3, 0.4, (printed,))
    uv = np.array([[0.05, -0.03], [0.5, 0.5]])
    albedo = table(uv)
    np.testing.assert_allclose(albedo[0], 0.8 * sample(PICTURES[0], uv[:1], 0.2)[0], atol=1e-6)
    shade = sample(TEXTURES[1], uv[1:], 0.3)[0]
    np.testing.assert_allclose(
        albedo[1], (0.6 + 0.4 * shade) * np.array([0.5, 0.4, 0.3]), atol=1e-6
    )
    assert printed.to_dict()["contrast"] == 1.0
    assert "contrast" not in Patch((0.0, 0.0), (0.1, 0.1), 0.0, paper).to_dict()


def test_unknown_texture_names_every_choice() -> None:
    with pytest.raises(ValueError, match="leaves7"):
        texture("marble")
