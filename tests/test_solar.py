from __future__ import annotations

from datetime import UTC, datetime

import numpy as np
import pytest

from lightest.solar import enu_basis, julian_day, solar_position, sun_vector


def test_meeus_example_25a_and_28b() -> None:
    # Meeus, Astronomical Algorithms: 1992 Oct 13.0: declination -7.78507, E = 13.71 min.
    position = solar_position(2448908.5, 0.0, 0.0)
    assert position.declination == pytest.approx(-7.78507, abs=2e-3)
    assert position.equation_of_time == pytest.approx(13.71, abs=0.05)


def test_noaa_spreadsheet_example() -> None:
    # NOAA_Solar_Calculations_day.xls defaults: 2010-06-21 00:06 at UTC-6, 40 N 105 W.
    jd = julian_day(datetime(2010, 6, 21, 6, 6, tzinfo=UTC))
    assert jd == pytest.approx(2455368.7542, abs=1e-4)
    position = solar_position(jd, 40.0, -105.0)
    assert position.declination == pytest.approx(23.438, abs=5e-3)
    assert position.equation_of_time == pytest.approx(-1.70, abs=0.05)


def test_solstice_noon_elevation_and_south() -> None:
    # Solar noon at 40 N on the June solstice: elevation 90 - 40 + 23.44, azimuth south.
    jd = julian_day(datetime(2021, 6, 21, 12, 2, tzinfo=UTC))  # EoT ~ -1.7 min at lon 0
    position = solar_position(jd, 40.0, 0.0, refraction=False)
    assert position.elevation == pytest.approx(73.44, abs=0.05)
    assert position.azimuth == pytest.approx(180.0, abs=1.0)


def test_enu_basis_maps_sun_vector() -> None:
    basis = enu_basis([0.0, 0.0, 1.0], [0.0, -1.0, 0.0])
    v = sun_vector(30.0, 90.0) @ basis.T  # due east, 30 degrees up
    assert np.allclose(v, [np.cos(np.radians(30)), -0.5, 0.0], atol=1e-12)
