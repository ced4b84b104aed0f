"""The probe trips' 50 Hz RTK-like ground truth, from the 10 Hz recording.

The probes are recorded like every other road user (10 Hz geometric centre, heading, speed); the
RTK unit of the paper logged at 50 Hz, so the truth is resampled with a cubic Hermite spline through
the 10 Hz positions with their velocities (speed along heading) as tangents: it passes exactly
through every recorded sample and has continuous velocity, as a real drive does.
"""

from __future__ import annotations

import csv
import gzip
import io
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np

from msight_shared.geodesy import EnuFrame
from msight_sim.recording import DT_S, Recording

RTK_HZ = 50
EVAL_RADIUS_M = 50.0
COLUMNS = ("trip", "manoeuvre", "t_s", "utc", "x_m", "y_m", "lat_deg", "lon_deg", "heading_deg", "speed_mps", "in_eval_area")


@dataclass(frozen=True)
class TripTruth:
    name: str
    manoeuvre: str
    t_s: np.ndarray  # seconds from the recording start, 50 Hz
    xy_m: np.ndarray
    heading_rad: np.ndarray
    speed_mps: np.ndarray
    in_eval_area: np.ndarray  # within EVAL_RADIUS_M of the roundabout centre


def hermite_resample(t: np.ndarray, xy: np.ndarray, heading: np.ndarray, speed: np.ndarray, hz: int,
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """Positions at ``hz`` through 10 Hz samples, velocity tangents; returns (t, xy, heading, speed)."""
    vel = speed[:, None] * np.column_stack([np.cos(heading), np.sin(heading)])
    n_sub = int(round(hz * DT_S))
    tt = np.round(np.arange(int(round(t[0] * hz)), int(round(t[-1] * hz)) + 1) / hz, 6)
    k = np.clip(np.floor((tt - t[0]) / DT_S + 1e-9).astype(int), 0, len(t) - 2)
    u = ((tt - t[k]) / DT_S)[:, None]
    h00, h10, h01, h11 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u, -2 * u**3 + 3 * u**2, u**3 - u**2
    p = h00 * xy[k] + h10 * DT_S * vel[k] + h01 * xy[k + 1] + h11 * DT_S * vel[k + 1]
    d00, d10, d01, d11 = 6 * u**2 - 6 * u, 3 * u**2 - 4 * u + 1, -6 * u**2 + 6 * u, 3 * u**2 - 2 * u
    v = (d00 * xy[k] + d01 * xy[k + 1]) / DT_S + d10 * vel[k] + d11 * vel[k + 1]
    spd = np.hypot(v[:, 0], v[:, 1])
    # Where the car stands still the tangent vanishes: keep the recorded heading there.
    hd = np.where(spd > 0.05, np.arctan2(v[:, 1], v[:, 0]), heading[k] if n_sub else heading[k])
    return tt, p, hd, spd


def probe_truths(rec: Recording, centre_m: np.ndarray) -> list[TripTruth]:
    """Every probe of the recording, resampled to 50 Hz."""
    out = []
    for p in rec.meta.get("probes", []):
        t, xy, hd, sp = rec.track(p["name"])
        if len(t) < 2:
            continue
        tt, pxy, phd, psp = hermite_resample(t, xy, hd, sp, RTK_HZ)
        inside = np.hypot(pxy[:, 0] - centre_m[0], pxy[:, 1] - centre_m[1]) <= EVAL_RADIUS_M
        out.append(TripTruth(p["name"], p["manoeuvre"], tt, pxy, phd, psp, inside))
    return out


def write_trips_csv(trips: list[TripTruth], rec: Recording, enu: EnuFrame, out: Path) -> None:
    """One gzip CSV (deterministic: mtime 0), rows per trip and 50 Hz instant; written atomically."""
    start = datetime.strptime(rec.start_utc, "%Y-%m-%dT%H:%M:%SZ").replace(tzinfo=UTC)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for tr in trips:
        lat, lon, _ = enu.to_wgs84(tr.xy_m)
        for i in range(len(tr.t_s)):
            utc = (start + timedelta(seconds=float(tr.t_s[i]))).strftime("%Y-%m-%dT%H:%M:%S.%fZ")
            w.writerow([tr.name, tr.manoeuvre, f"{tr.t_s[i]:.2f}", utc, f"{tr.xy_m[i, 0]:.4f}", f"{tr.xy_m[i, 1]:.4f}",
                        f"{lat[i]:.9f}", f"{lon[i]:.9f}", f"{np.degrees(tr.heading_rad[i]) % 360:.3f}",
                        f"{tr.speed_mps[i]:.3f}", int(tr.in_eval_area[i])])  # fmt: skip
    raw = io.BytesIO()
    with gzip.GzipFile(fileobj=raw, mode="wb", mtime=0, compresslevel=9) as gz:
        gz.write(buf.getvalue().encode())
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    try:
        tmp.write_bytes(raw.getvalue())
        tmp.replace(out)
    finally:
        tmp.unlink(missing_ok=True)


def read_trips_csv(path: Path) -> dict[str, dict[str, np.ndarray]]:
    """Trip name -> column arrays (numbers as floats)."""
    with gzip.open(path, "rt") as f:
        rows = list(csv.DictReader(f))
    if not rows or tuple(rows[0].keys()) != COLUMNS:
        raise ValueError(f"{path}: not a probe-trip file (expected columns {COLUMNS})")
    out: dict[str, dict[str, list]] = {}
    for r in rows:
        d = out.setdefault(r["trip"], {c: [] for c in COLUMNS})
        for c in COLUMNS:
            d[c].append(r[c])
    num = ("t_s", "x_m", "y_m", "lat_deg", "lon_deg", "heading_deg", "speed_mps", "in_eval_area")
    return {k: {c: (np.array(v[c], float) if c in num else np.array(v[c])) for c in COLUMNS} for k, v in out.items()}
