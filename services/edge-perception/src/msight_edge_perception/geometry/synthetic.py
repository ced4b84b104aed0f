"""Synthetic cameras and landmarks with known ground truth, for tests and benchmarks.

Shaped like the real site's: a Kannala-Brandt fisheye ~10 m up a pole at a corner of the
roundabout, looking nearly straight down, 1280x960 image with a ~540 px image circle.
"""

from __future__ import annotations

import math

import numpy as np

from msight_shared.camera import FisheyeCamera, FloatArray, ImageCircle, KannalaBrandt, nadir_rotation, rodrigues


def synthetic_camera(
    centre_enu_m: tuple[float, float, float] = (28.0, 24.0, 10.5),
    yaw_deg: float = 35.0,
    tilt_rvec: tuple[float, float, float] = (0.06, -0.04, 0.0),
    f_px: float = 338.0,
    k: tuple[float, float, float, float] = (0.02, -0.012, 0.0, 0.0),
    principal_px: tuple[float, float] = (634.0, 478.0),
    circle: ImageCircle | None = None,
) -> FisheyeCamera:
    """A camera whose image circle and lens resemble the real GridSmart fisheyes."""
    circle = circle or ImageCircle(630.0, 480.0, 540.0)
    rot = rodrigues(tilt_rvec) @ nadir_rotation(math.radians(yaw_deg))
    intr = KannalaBrandt(f_px, f_px, principal_px[0], principal_px[1], k, math.radians(98.0))
    return FisheyeCamera(intr, rot, np.asarray(centre_enu_m, float), (1280, 960), circle)


def synthetic_landmarks(
    cam: FisheyeCamera,
    n: int = 24,
    max_dist_m: float = 45.0,
    pixel_noise_px: float = 0.7,
    map_noise_m: float = 0.2,
    seed: int = 0,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Ground points within ``max_dist_m`` of the camera's footprint that it sees.

    Returns (noisy pixels (n, 2), noisy ENU (n, 2), true ENU (n, 2)).
    """
    rng = np.random.default_rng(seed)
    pts: list[FloatArray] = []
    while sum(len(p) for p in pts) < n:
        r = max_dist_m * np.sqrt(rng.uniform(0.02, 1.0, 4 * n))
        a = rng.uniform(0, 2 * math.pi, 4 * n)
        g = cam.centre_enu_m[:2] + np.column_stack([r * np.cos(a), r * np.sin(a)])
        _, ok = cam.project_enu(g)
        pts.append(g[ok])
    truth = np.concatenate(pts)[:n]
    uv, _ = cam.project_enu(truth)
    return uv + rng.normal(0, pixel_noise_px, uv.shape), truth + rng.normal(0, map_noise_m, truth.shape), truth


def synthetic_texture(size_px: int = 800, seed: int = 0) -> np.ndarray:
    """A road-like BGR texture: grey asphalt with noise, white dashes and stripes, dark patches."""
    import cv2

    rng = np.random.default_rng(seed)
    img = np.full((size_px, size_px, 3), 110, np.uint8)
    noise = cv2.GaussianBlur(rng.normal(0, 25, (size_px, size_px)).astype(np.float32), (0, 0), 3)
    img = np.clip(img + noise[..., None], 0, 255).astype(np.uint8)
    n = size_px * size_px // 2000
    for _ in range(n):
        p = rng.integers(0, size_px, 2)
        q = p + rng.integers(-40, 40, 2)
        cv2.line(img, tuple(int(v) for v in p), tuple(int(v) for v in q), (235, 235, 235), int(rng.integers(1, 4)))
    for _ in range(n):
        c = rng.integers(0, size_px, 2)
        cv2.circle(img, tuple(int(v) for v in c), int(rng.integers(2, 12)), tuple(int(v) for v in rng.integers(30, 200, 3)), -1)
    return img


def render_fisheye(cam: FisheyeCamera, basemap_bgr: np.ndarray, georef, enu) -> np.ndarray:  # type: ignore[no-untyped-def]
    """What ``cam`` would see of a flat world painted with the basemap (black outside the circle)."""
    import cv2

    from msight_edge_perception.geometry.overlay import fisheye_ground_lookup

    w, h = cam.image_size_px
    mx, my, inside = fisheye_ground_lookup(cam, enu, georef, (w, h))
    img = cv2.remap(basemap_bgr, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    yy, xx = np.mgrid[0:h, 0:w]
    lit = np.hypot(xx - cam.circle.cx_px, yy - cam.circle.cy_px) <= cam.circle.radius_px
    img[~inside & lit] = (60, 60, 60)
    img[~lit] = 0
    return img


SYN_ORIGIN = (42.2294, -83.7390)
SYN_CAMERAS = {
    "NE": {"centre_enu_m": (22.0, 20.0, 10.5), "yaw_deg": 35.0, "tilt_rvec": (0.06, -0.04, 0.0)},
    "NW": {"centre_enu_m": (-21.0, 19.0, 9.8), "yaw_deg": 140.0, "tilt_rvec": (-0.05, 0.03, 0.01)},
}


def synthetic_georef(half_extent_m: float = 80.0, size_px: int = 800):  # type: ignore[no-untyped-def]
    """A north-up basemap centred on ``SYN_ORIGIN``, ``2 * half_extent_m`` across."""
    from msight_shared.geodesy import BasemapGeoref

    lat0, lon0 = SYN_ORIGIN
    dlat = half_extent_m / 111132.0
    dlon = half_extent_m / (111320.0 * math.cos(math.radians(lat0)))
    return BasemapGeoref(size_px, size_px, (lat0 + dlat, lon0 - dlon), (lat0 + dlat, lon0 + dlon), (lat0 - dlat, lon0 - dlon), (lat0 - dlat, lon0 + dlon))


def perturbed(cam: FisheyeCamera, rvec: tuple[float, float, float]) -> FisheyeCamera:
    """The same camera turned by a small rotation (a pole that bent): what a later view sees."""
    return FisheyeCamera(cam.intrinsics, rodrigues(rvec) @ cam.rotation, cam.centre_enu_m, cam.image_size_px, cam.circle)


def build_synthetic_site(root, cameras: tuple[str, ...] = ("NE", "NW"), n_landmarks: int = 20, later_rvec=(0.004, -0.006, 0.012), seed: int = 0):  # type: ignore[no-untyped-def]
    """A whole synthetic site on disk: data folder (basemap, standard and later images) and site folder.

    Layout: ``root/data/{basemap,standard}/...``, ``root/sites/syn/site.yaml``, landmark files with
    ``later_pixels`` for view "later". Returns (site.yaml path, data root, {camera: true camera}).
    """
    import json
    from pathlib import Path

    import cv2
    import yaml

    from msight_shared.geodesy import EnuFrame

    root = Path(root)
    data = root / "data"
    (data / "basemap").mkdir(parents=True, exist_ok=True)
    (data / "standard").mkdir(parents=True, exist_ok=True)
    site_dir = root / "sites" / "syn"
    (site_dir / "landmarks").mkdir(parents=True, exist_ok=True)
    georef = synthetic_georef()
    enu = EnuFrame(*SYN_ORIGIN)
    tex = synthetic_texture(georef.width, seed)
    cv2.imwrite(str(data / "basemap" / "base.jpg"), tex, [cv2.IMWRITE_JPEG_QUALITY, 95])
    (data / "basemap" / "base.json").write_text(json.dumps({"tl": georef.tl, "tr": georef.tr, "bl": georef.bl, "br": georef.br}))
    rng = np.random.default_rng(seed)
    truth = {}
    for cid in cameras:
        cam = synthetic_camera(**SYN_CAMERAS[cid])  # type: ignore[arg-type]
        truth[cid] = cam
        later = perturbed(cam, later_rvec)
        std_name, later_name = f"standard/{cid.lower()}_std.png", f"standard/{cid.lower()}_later.png"
        cv2.imwrite(str(data / std_name), render_fisheye(cam, tex, georef, enu))
        cv2.imwrite(str(data / later_name), render_fisheye(later, tex, georef, enu))
        entries = []
        while len(entries) < n_landmarks:
            bm = rng.uniform(5, georef.width - 5, 2)
            lat, lon = georef.pixel_to_wgs84(bm)
            g = enu.to_enu(lat, lon, 0.0)[:2]
            if np.hypot(*(g - cam.centre_enu_m[:2])) > 40.0:
                continue
            uv, ok = cam.project_enu(g[None])
            uv_l, ok_l = later.project_enu(g[None])
            if not (ok[0] and ok_l[0]):
                continue
            e = {"id": f"{cid}{len(entries) + 1:02d}", "kind": "other", "pixel": [round(float(v), 1) for v in uv[0] + rng.normal(0, 0.5, 2)],
                 "basemap_px": [round(float(v), 1) for v in bm], "lat": float(lat), "lon": float(lon)}
            if len(entries) % 2 == 0:
                e["later_pixels"] = {"later": [round(float(v), 1) for v in uv_l[0]]}
            entries.append(e)
        # lat/lon must match the rounded basemap pixel
        for e in entries:
            la, lo = georef.pixel_to_wgs84(np.array(e["basemap_px"]))
            e["lat"], e["lon"] = float(la), float(lo)
        lf = {"schema_version": 1, "camera": cid, "standard_image": std_name, "later_views": {"later": later_name}, "basemap": "basemap/base.jpg", "landmarks": entries}
        (site_dir / "landmarks" / f"{cid}.yaml").write_text(yaml.safe_dump(lf, sort_keys=False))
    quarters = {"NE": [[0, 0], [90, 0], [90, 90], [0, 90]], "NW": [[0, 0], [0, 90], [-90, 90], [-90, 0]], "SE": [[0, 0], [0, -90], [90, -90], [90, 0]], "SW": [[0, 0], [-90, 0], [-90, -90], [0, -90]]}
    site = {"schema_version": 1, "id": "syn", "origin": {"lat_deg": SYN_ORIGIN[0], "lon_deg": SYN_ORIGIN[1], "h_m": 0.0},
            "cameras": [{"id": c, "roi_enu_m": quarters[c]} for c in cameras]}
    (site_dir / "site.yaml").write_text(yaml.safe_dump(site, sort_keys=False))
    return site_dir / "site.yaml", data, truth
