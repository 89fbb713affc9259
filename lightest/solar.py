"""Sun position by NOAA's solar calculator equations (after Meeus, *Astronomical Algorithms*).

Accurate to about 0.01 degree for years 1800-2100, which is far below what shadows resolve,
so no ephemeris dependency is needed. Everything is vectorized over Julian days. Angles in
degrees; azimuth clockwise from true north; directions in east-north-up (ENU) coordinates.
"""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

if TYPE_CHECKING:
    import numpy.typing as npt

    Array = npt.NDArray[np.float64]

#: Julian day of the Unix epoch, 1970-01-01 00:00 UTC.
UNIX_EPOCH_JD = 2440587.5
#: Julian day of J2000.0, 2000-01-01 12:00 TT (NOAA ignores TT - UTC).
J2000_JD = 2451545.0


class SolarPosition(NamedTuple):
    """Arrays of one shape: ``elevation`` (refraction-corrected when asked), ``azimuth``
    (from north, clockwise), ``declination`` (degrees) and ``equation_of_time`` (minutes)."""

    elevation: Array
    azimuth: Array
    declination: Array
    equation_of_time: Array


def julian_day(when: datetime | npt.ArrayLike) -> Array:
    """Julian day of an aware ``datetime`` or of Unix seconds (array-like, UTC)."""
    if isinstance(when, datetime):
        if when.tzinfo is None:
            msg = "datetime must be timezone-aware (UTC is assumed nowhere)"
            raise ValueError(msg)
        when = when.timestamp()
    return np.asarray(when, dtype=np.float64) / 86400.0 + UNIX_EPOCH_JD


def unix_time(jd: npt.ArrayLike) -> Array:
    """Unix seconds of Julian days (inverse of :func:`julian_day`)."""
    return (np.asarray(jd, dtype=np.float64) - UNIX_EPOCH_JD) * 86400.0


def solar_position(
    jd: npt.ArrayLike, latitude: float, longitude: float, *, refraction: bool = True
) -> SolarPosition:
    """Sun position at Julian days ``jd`` (UTC) seen from ``latitude``, ``longitude`` (degrees,
    east positive). ``refraction`` adds NOAA's atmospheric refraction model to the elevation,
    giving the apparent sun, which is what casts the shadows."""
    jd = np.asarray(jd, dtype=np.float64)
    t = (jd - J2000_JD) / 36525.0  # Julian centuries
    mean_long = np.mod(280.46646 + t * (36000.76983 + t * 0.0003032), 360.0)
    anomaly = np.radians(357.52911 + t * (35999.05029 - 0.0001537 * t))
    eccentricity = 0.016708634 - t * (0.000042037 + 0.0000001267 * t)
    centre = (
        np.sin(anomaly) * (1.914602 - t * (0.004817 + 0.000014 * t))
        + np.sin(2 * anomaly) * (0.019993 - 0.000101 * t)
        + np.sin(3 * anomaly) * 0.000289
    )
    omega = np.radians(125.04 - 1934.136 * t)
    apparent_long = np.radians(mean_long + centre - 0.00569 - 0.00478 * np.sin(omega))
    mean_obliquity = (
        23.0 + (26.0 + (21.448 - t * (46.815 + t * (0.00059 - t * 0.001813))) / 60) / 60
    )
    obliquity = np.radians(mean_obliquity + 0.00256 * np.cos(omega))
    declination = np.arcsin(np.sin(obliquity) * np.sin(apparent_long))
    y = np.tan(obliquity / 2) ** 2
    l0 = np.radians(mean_long)
    eq_time = 4.0 * np.degrees(
        y * np.sin(2 * l0)
        - 2 * eccentricity * np.sin(anomaly)
        + 4 * eccentricity * y * np.sin(anomaly) * np.cos(2 * l0)
        - 0.5 * y * y * np.sin(4 * l0)
        - 1.25 * eccentricity**2 * np.sin(2 * anomaly)
    )
    minutes_utc = np.mod(jd - 0.5, 1.0) * 1440.0
    true_solar_time = np.mod(minutes_utc + eq_time + 4.0 * longitude, 1440.0)
    hour_angle = np.radians(true_solar_time / 4.0 - 180.0)
    lat = np.radians(latitude)
    cos_zenith = np.sin(lat) * np.sin(declination) + np.cos(lat) * np.cos(declination) * np.cos(
        hour_angle
    )
    zenith = np.arccos(np.clip(cos_zenith, -1.0, 1.0))
    # Azimuth from north, clockwise, by atan2: no special cases at the poles or at noon.
    azimuth = np.mod(
        np.degrees(
            np.arctan2(
                -np.sin(hour_angle) * np.cos(declination),
                np.sin(declination) * np.cos(lat)
                - np.cos(declination) * np.sin(lat) * np.cos(hour_angle),
            )
        ),
        360.0,
    )
    elevation = 90.0 - np.degrees(zenith)
    if refraction:
        elevation = elevation + _refraction(elevation)
    return SolarPosition(elevation, azimuth, np.degrees(declination), eq_time)


def _refraction(elevation: Array) -> Array:
    """NOAA's approximate atmospheric refraction (degrees) at true ``elevation`` (degrees)."""
    e = np.asarray(elevation, dtype=np.float64)
    tan_e = np.tan(np.radians(np.clip(e, -89.0, 89.0)))
    with np.errstate(divide="ignore", invalid="ignore"):
        arcsec = np.select(
            [e > 85.0, e > 5.0, e > -0.575],
            [
                0.0,
                58.1 / tan_e - 0.07 / tan_e**3 + 0.000086 / tan_e**5,
                1735.0 + e * (-518.2 + e * (103.4 + e * (-12.79 + e * 0.711))),
            ],
            -20.772 / tan_e,
        )
    return arcsec / 3600.0


def sun_vector(elevation: npt.ArrayLike, azimuth: npt.ArrayLike) -> Array:
    """Unit vectors (..., 3) towards the sun in east-north-up coordinates."""
    el = np.radians(np.asarray(elevation, dtype=np.float64))
    az = np.radians(np.asarray(azimuth, dtype=np.float64))
    return np.stack([np.sin(az) * np.cos(el), np.cos(az) * np.cos(el), np.sin(el)], axis=-1)


def enu_basis(north: npt.ArrayLike, up: npt.ArrayLike) -> Array:
    """(3, 3) matrix whose columns are east, north, up in another frame (e.g. a camera's),
    given that frame's ``north`` and ``up`` vectors; ``north`` is made orthogonal to ``up``."""
    u = np.asarray(up, dtype=np.float64)
    u = u / np.linalg.norm(u)
    n = np.asarray(north, dtype=np.float64)
    n = n - (n @ u) * u
    norm = np.linalg.norm(n)
    if norm < 1e-9:
        msg = "north must not be parallel to up"
        raise ValueError(msg)
    n /= norm
    return np.stack([np.cross(n, u), n, u], axis=1)


def day_samples(day: datetime, longitude: float, *, step_s: float = 60.0) -> Array:
    """Julian days every ``step_s`` over the local solar day of calendar date ``day``.

    The day runs from local mean solar midnight (UTC minus longitude / 15 hours), so its
    daylight is never split across two UTC dates, whatever the time zone.
    """
    midnight = datetime(day.year, day.month, day.day, tzinfo=UTC) - timedelta(
        hours=longitude / 15.0
    )
    seconds = midnight.timestamp() + np.arange(0.0, 86400.0, step_s)
    return julian_day(seconds)
