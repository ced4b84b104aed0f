import numpy as np
import pytest
from pyproj import Transformer

from msight_shared.geodesy import BasemapGeoref, EnuFrame, ecef_to_geodetic, geodetic_to_ecef

ORIGIN = (42.22941, -83.73897, 250.0)


def _pyproj_enu(lat, lon, h):
    """Independent ENU: pyproj's geodetic->geocentric, then the textbook rotation."""
    tr = Transformer.from_crs("EPSG:4979", "EPSG:4978", always_xy=True)
    x, y, z = tr.transform(lon, lat, h)
    x0, y0, z0 = tr.transform(ORIGIN[1], ORIGIN[0], ORIGIN[2])
    la, lo = np.radians(ORIGIN[0]), np.radians(ORIGIN[1])
    d = np.stack([x - x0, y - y0, z - z0], -1)
    e = -np.sin(lo) * d[..., 0] + np.cos(lo) * d[..., 1]
    n = -np.sin(la) * np.cos(lo) * d[..., 0] - np.sin(la) * np.sin(lo) * d[..., 1] + np.cos(la) * d[..., 2]
    u = np.cos(la) * np.cos(lo) * d[..., 0] + np.cos(la) * np.sin(lo) * d[..., 1] + np.sin(la) * d[..., 2]
    return np.stack([e, n, u], -1)


def test_enu_matches_pyproj_to_a_millimetre_within_2km():
    rng = np.random.default_rng(0)
    frame = EnuFrame(*ORIGIN)
    enu = np.column_stack([rng.uniform(-2000, 2000, 500), rng.uniform(-2000, 2000, 500), rng.uniform(-20, 20, 500)])
    lat, lon, h = frame.to_wgs84(enu)
    np.testing.assert_allclose(_pyproj_enu(lat, lon, h), enu, atol=1e-3)
    back = frame.to_enu(lat, lon, h)
    np.testing.assert_allclose(back, enu, atol=1e-6)


def test_ecef_round_trip_and_known_point():
    # Equator / prime meridian on the ellipsoid is (a, 0, 0).
    np.testing.assert_allclose(geodetic_to_ecef(0.0, 0.0, 0.0), [6378137.0, 0.0, 0.0])
    lat, lon, h = ecef_to_geodetic(geodetic_to_ecef(ORIGIN[0], ORIGIN[1], ORIGIN[2]))
    assert abs(lat - ORIGIN[0]) < 1e-11 and abs(lon - ORIGIN[1]) < 1e-11 and abs(h - ORIGIN[2]) < 1e-6


def test_geodetic_from_ecef_is_exact_enough_without_iterating():
    """Bowring's closed form against pyproj's inverse, which converges: nanometres near the ground."""
    tr = Transformer.from_crs("EPSG:4978", "EPSG:4979", always_xy=True)
    rng = np.random.default_rng(1)
    lat = rng.uniform(-89.9, 89.9, 20000)
    lon = rng.uniform(-180, 180, 20000)
    for h_lo, h_hi, tol_deg, tol_h in ((-100, 3000, 1e-12, 1e-6), (3000, 9000, 1e-11, 1e-5)):
        h = rng.uniform(h_lo, h_hi, lat.size)
        ecef = geodetic_to_ecef(lat, lon, h)
        got = ecef_to_geodetic(ecef)
        ref_lon, ref_lat, ref_h = tr.transform(ecef[:, 0], ecef[:, 1], ecef[:, 2])
        assert np.abs(got[0] - ref_lat).max() < tol_deg and np.abs(got[0] - lat).max() < tol_deg
        assert np.abs(got[1] - ref_lon).max() < 1e-9 and np.abs(got[2] - ref_h).max() < tol_h


def test_enu_axes_point_east_and_north():
    frame = EnuFrame(*ORIGIN[:2])
    e1, n1, _ = frame.to_enu(ORIGIN[0], ORIGIN[1] + 1e-4)  # 1e-4 deg east: ~8.2 m
    e2, n2, _ = frame.to_enu(ORIGIN[0] + 1e-4, ORIGIN[1])  # 1e-4 deg north: ~11.1 m
    assert 8.0 < e1 < 8.5 and abs(n1) < 0.01
    assert 11.0 < n2 < 11.2 and abs(e2) < 1e-6


def test_basemap_corners_and_inverse():
    corners = {"tl": [42.0, -84.0], "tr": [42.0, -83.0], "bl": [41.0, -84.0], "br": [41.0, -83.0]}
    g = BasemapGeoref.from_corners(corners, 100, 50)
    lat, lon = g.pixel_to_wgs84([[-0.5, -0.5], [99.5, 49.5], [49.5, 24.5]])
    np.testing.assert_allclose(lat, [42.0, 41.0, 41.5])
    np.testing.assert_allclose(lon, [-84.0, -83.0, -83.5])
    px = np.array([[10.2, 3.7], [88.0, 40.1]])
    np.testing.assert_allclose(g.wgs84_to_pixel(*g.pixel_to_wgs84(px)), px, atol=1e-6)


def test_basemap_missing_corner_is_an_error():
    with pytest.raises(ValueError, match="br"):
        BasemapGeoref.from_corners({"tl": [0, 0], "tr": [0, 1], "bl": [1, 0]}, 10, 10)
