"""WGS84 <-> UTM with pyproj, and the grid bearing of true north (meridian convergence)."""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike
from pyproj import Transformer


def utm_zone(lon_deg: float) -> int:
    """Standard 6-degree UTM zone number (1-60) of a longitude."""
    return int(min(max((float(lon_deg) + 180.0) // 6.0 + 1, 1), 60))


@lru_cache(maxsize=16)
def _transformers(epsg: int) -> tuple[Transformer, Transformer]:
    fwd = Transformer.from_crs("EPSG:4326", f"EPSG:{epsg}", always_xy=True)
    inv = Transformer.from_crs(f"EPSG:{epsg}", "EPSG:4326", always_xy=True)
    return fwd, inv


@dataclass(frozen=True)
class UtmFrame:
    """One UTM zone; a whole survey is projected in the zone of its first fix."""

    zone: int
    north: bool = True

    @classmethod
    def for_position(cls, lat_deg: float, lon_deg: float) -> "UtmFrame":
        return cls(zone=utm_zone(lon_deg), north=float(lat_deg) >= 0.0)

    @property
    def epsg(self) -> int:
        return (32600 if self.north else 32700) + self.zone

    def forward(self, lat_deg: ArrayLike, lon_deg: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """(lat, lon) degrees -> (east, north) metres."""
        e, n = _transformers(self.epsg)[0].transform(np.asarray(lon_deg, float), np.asarray(lat_deg, float))
        return np.asarray(e, float), np.asarray(n, float)

    def inverse(self, east_m: ArrayLike, north_m: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """(east, north) metres -> (lat, lon) degrees."""
        lon, lat = _transformers(self.epsg)[1].transform(np.asarray(east_m, float), np.asarray(north_m, float))
        return np.asarray(lat, float), np.asarray(lon, float)

    def true_north_grid_bearing_deg(self, lat_deg: ArrayLike, lon_deg: ArrayLike) -> np.ndarray:
        """Grid bearing of true north at a point: grid bearing = true bearing + this."""
        lat = np.asarray(lat_deg, float)
        lon = np.asarray(lon_deg, float)
        dlat = 1e-5  # about 1 m: small enough to be local, large enough for float precision
        e0, n0 = self.forward(lat, lon)
        e1, n1 = self.forward(lat + dlat, lon)
        return np.degrees(np.arctan2(e1 - e0, n1 - n0))
