"""Where the simulated flights happen: the home field and its atmosphere and magnetic field.

ENAC's field at Toulouse-Francazal (paper 000's lab); the flights start above it.
"""

from __future__ import annotations

import math

HOME_LAT_DEG = 43.4453
HOME_LON_DEG = 1.2671
HOME_ALT_M = 166.0
"""Field elevation above mean sea level."""

EARTH_RADIUS_M = 6_378_137.0
MAG_NED_GAUSS = (0.2364, 0.0066, 0.3937)
"""Earth field at Toulouse (WMM 2025: 46 uT, inclination 59 deg, declination 1.6 deg), NED."""

SEA_LEVEL_PRESSURE_HPA = 1013.25
SEA_LEVEL_TEMPERATURE_K = 288.15
LAPSE_RATE_KPM = 0.0065

WGS84_A_M = 6_378_137.0
WGS84_E2 = 6.69437999014e-3
"""WGS84 semi-major axis and first eccentricity squared (JSBSim's latitude is geodetic WGS84)."""


def _local_radii_m(lat_deg: float) -> tuple[float, float]:
    """(meridian, prime-vertical) radii of curvature at ``lat_deg``."""
    s = math.sin(math.radians(lat_deg))
    w = 1.0 - WGS84_E2 * s * s
    return WGS84_A_M * (1.0 - WGS84_E2) / (w * math.sqrt(w)), WGS84_A_M / math.sqrt(w)


_HOME_RADII_M = _local_radii_m(HOME_LAT_DEG)
_HOME_COS_LAT = math.cos(math.radians(HOME_LAT_DEG))


def local_ned_m(lat_deg: float, lon_deg: float, height_m: float) -> tuple[float, float, float]:
    """(north, east, down) in metres from the home point on the ground (the field's local NED
    frame, flat: within 1e-5 relative over a kilometre), ``height_m`` above the field."""
    meridian, normal = _HOME_RADII_M
    return (math.radians(lat_deg - HOME_LAT_DEG) * meridian,
            math.radians(lon_deg - HOME_LON_DEG) * normal * _HOME_COS_LAT, -height_m)
