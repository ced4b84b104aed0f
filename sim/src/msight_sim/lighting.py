"""Sun position and the camera's exposure by time of day (no outside data: closed-form formulas).

The sun direction drives body shading and cast shadows; the exposure model imitates an
auto-exposure camera that does not fully compensate: darker, warmer light near sunrise and sunset,
flat light under overcast (seeded per clip), slightly blue winter light like the real December frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import datetime

import numpy as np


def sun_direction_enu(when_utc: datetime, lat_deg: float, lon_deg: float) -> np.ndarray:
    """Unit vector toward the sun in local ENU (NOAA's low-precision formulas, ~0.5 deg)."""
    doy = when_utc.timetuple().tm_yday
    hour = when_utc.hour + when_utc.minute / 60 + when_utc.second / 3600
    g = 2 * math.pi / 365 * (doy - 1 + (hour - 12) / 24)
    eqtime = 229.18 * (0.000075 + 0.001868 * math.cos(g) - 0.032077 * math.sin(g) - 0.014615 * math.cos(2 * g) - 0.040849 * math.sin(2 * g))
    decl = 0.006918 - 0.399912 * math.cos(g) + 0.070257 * math.sin(g) - 0.006758 * math.cos(2 * g) + 0.000907 * math.sin(2 * g)
    true_solar_min = hour * 60 + eqtime + 4 * lon_deg
    ha = math.radians(true_solar_min / 4 - 180)
    lat = math.radians(lat_deg)
    cos_zen = math.sin(lat) * math.sin(decl) + math.cos(lat) * math.cos(decl) * math.cos(ha)
    zen = math.acos(max(-1.0, min(1.0, cos_zen)))
    az = math.atan2(math.sin(ha), math.cos(ha) * math.sin(lat) - math.tan(decl) * math.cos(lat)) + math.pi  # from north, clockwise
    el = math.pi / 2 - zen
    return np.array([math.cos(el) * math.sin(az), math.cos(el) * math.cos(az), math.sin(el)])


@dataclass(frozen=True)
class Lighting:
    """Everything the renderer needs about light for one clip."""

    sun_enu: np.ndarray  # unit vector toward the sun
    ambient: float  # 0..1 share of light that is not direct sun
    shadow_strength: float  # 0 (overcast) .. ~0.55 (clear, high sun)
    gain_bgr: np.ndarray  # per-channel gain of the exposure (white balance included)
    gamma: float
    noise_sigma: float  # sensor noise, grey levels

    def lut(self) -> np.ndarray:
        """(256, 1, 3) uint8 look-up table applying gain and gamma per channel."""
        x = np.arange(256, dtype=np.float64) / 255.0
        chans = [np.clip(255.0 * np.power(np.clip(x * g, 0, 1), self.gamma), 0, 255) for g in self.gain_bgr]
        return np.stack(chans, -1).reshape(256, 1, 3).astype(np.uint8)


def lighting_for(when_utc: datetime, lat_deg: float, lon_deg: float, rng: np.random.Generator) -> Lighting:
    """Light for a clip at ``when_utc``: sun from the date, weather and camera response drawn from ``rng``."""
    sun = sun_direction_enu(when_utc, lat_deg, lon_deg)
    elev = max(sun[2], 0.0)
    overcast = float(rng.uniform(0.0, 1.0)) if rng.random() < 0.4 else 0.0
    direct = min(1.0, elev * 2.5) * (1 - 0.8 * overcast)
    ambient = 0.45 + 0.25 * overcast
    # Exposure: a little under-exposed at low sun, warm at dusk, slightly blue in general (real frames).
    level = 0.78 + 0.28 * min(1.0, elev * 2.0) + float(rng.normal(0, 0.05))
    warmth = max(0.0, 0.25 - elev) * 0.6
    gain = level * np.array([1.04 - warmth, 1.0, 0.96 + warmth]) * (1 + rng.normal(0, 0.02, 3))
    return Lighting(sun_enu=sun if sun[2] > 0.02 else np.array([0.0, 0.0, 1.0]), ambient=ambient,
                    shadow_strength=0.55 * direct, gain_bgr=gain, gamma=float(rng.uniform(0.85, 1.1)),
                    noise_sigma=float(rng.uniform(1.5, 4.0) + (1 - min(1.0, elev * 2)) * 3.0))  # fmt: skip
