"""``msight eval geometry``: the geometry judged on the real site's data.

1. Calibration, per camera (the paper's calibration table): landmarks, RMSE, leave-one-out RMSE, max.
2. Alignment (the paper's alignment table): landmarks re-located in later views (``later_pixels``:
   October 2022 standard images, December 2023 frames) are localized with the June calibration,
   without alignment and with ECC alignment of that view to the June standard image (each motion
   model); the reference is the same landmarks' error in June.
3. Cross-camera consistency: (a) landmarks picked by two cameras' pickers at the same ground spot
   (within ``SAME_SPOT_M``): distance between the two cameras' positions for them (leave-one-out,
   so neither calibration has seen the point); (b) bird's-eye tiles: both cameras' images
   resampled onto the ground (0.1 m grid) in their overlap; the shift between the two images of
   each tile with lane paint (top-hat, ECC translation both ways) is the distance at which the two
   cameras place the same paint; once on the June standard images, once on the December 2023
   traffic-free medians through each camera's alignment.
"""

from __future__ import annotations

import logging
import math
import time
from itertools import combinations
from pathlib import Path
from typing import Any

import numpy as np

from msight_edge_perception.geometry.align import load_alignment_config, make_aligner, temporal_median, to_gray
from msight_edge_perception.geometry.landmarks import LandmarkSet
from msight_edge_perception.geometry.localize import CameraLocalizer
from msight_edge_perception.geometry.overlay import birdseye
from msight_edge_perception.geometry.workflow import (
    CameraFiles,
    current_calibration,
    load_camera_landmarks,
    read_image,
    report_row,
)
from msight_shared.camera import CalibrationModel, FisheyeCamera
from msight_shared.site import SiteConfig

log = logging.getLogger(__name__)

SAME_SPOT_M = 1.0
TILE_M = 8.0
GRID_RES_M = 0.1
TILE_MAX_RANGE_M = 45.0
TILE_MIN_GRADIENT = 8.0
TILE_MIN_ISOTROPY = 0.15
TILE_MAX_SHIFT_M = 3.0


def _rmse(err: np.ndarray) -> float | None:
    e = err[np.isfinite(err)]
    return None if e.size == 0 else round(float(np.sqrt(np.mean(e**2))), 3)


def _median(err: np.ndarray) -> float | None:
    e = err[np.isfinite(err)]
    return None if e.size == 0 else round(float(np.median(e)), 3)


def later_view_image(data_root: Path, rel: str, median_frames: int, sample_every: int) -> tuple[np.ndarray, np.ndarray]:
    """A later view as (colour image, grayscale for ECC): frames from a folder are median-stacked."""
    path = data_root / rel
    colour = read_image(path)
    if path.parent.parent.name != "frames":
        return colour, to_gray(colour)
    frames = sorted(path.parent.glob("*.jpg"))
    i = frames.index(path) if path in frames else 0
    pick = frames[i : i + median_frames * sample_every : sample_every]
    if len(pick) < median_frames:
        pick = frames[max(0, i - median_frames * sample_every) : i + 1 : sample_every][-median_frames:]
    return colour, temporal_median([read_image(p) for p in pick])


def fit_ray_model(cam: FisheyeCamera, px: np.ndarray, enu: np.ndarray, with_centre: bool) -> dict[str, Any]:
    """The run-time ray model (turn, optionally + principal-point shift) fitted straight to a later
    view's landmarks: what a perfect image alignment of that model could reach, in-sample and
    leave-one-out (few landmarks over-fit 5 parameters). Local least squares from no turn: the
    turns of these cameras are a few degrees to ~13, well inside its basin."""
    from scipy.optimize import least_squares

    from msight_edge_perception.geometry.align import Alignment

    n = 5 if with_centre else 3

    def residuals(p: np.ndarray, rows: np.ndarray) -> np.ndarray:
        a = Alignment(np.eye(3), "rotation+centre" if with_centre else "rotation", None, True, None,
                      tuple(float(v) for v in p[:3]), (float(p[3]), float(p[4])) if with_centre else (0.0, 0.0))  # fmt: skip
        pos, _, _ = CameraLocalizer(a.aligned_camera(cam)).pixels_to_enu(px[rows])
        return np.nan_to_num(pos - enu[rows], nan=50.0).ravel()  # off the ground: a large, finite miss

    everyone = np.arange(len(px))
    fit = least_squares(residuals, np.zeros(n), args=(everyone,))
    loo = []
    for k in everyone:
        rest = least_squares(residuals, fit.x, args=(everyone[everyone != k],))
        loo.append(float(np.hypot(*residuals(rest.x, np.array([k])))))
    return {"rmse_m": _rmse(np.hypot(*fit.fun.reshape(-1, 2).T)), "loo_rmse_m": _rmse(np.array(loo)),
            "turn_deg": round(math.degrees(float(np.linalg.norm(fit.x[:3]))), 2),
            "principal_shift_px": [round(float(v), 1) for v in fit.x[3:]]}  # fmt: skip


def evaluate_alignment(
    model: CalibrationModel, lms: LandmarkSet, files: CameraFiles, motions: tuple[str, ...]
) -> list[dict[str, Any]]:
    """One row per later view of this camera."""
    rows: list[dict[str, Any]] = []
    cam = model.camera()
    loc = CameraLocalizer(cam)
    res_by_id = {r.id: r for r in model.residuals}
    base_cfg = load_alignment_config(files.alignment)
    std = read_image(files.data_root / model.reference_image)
    circle = cam.circle
    for view, rel in sorted(lms.file.later_views.items()):
        ids, px, enu = lms.later(view)
        if not ids:
            continue
        june = np.array([res_by_id[i].residual_m if res_by_id[i].residual_m is not None else np.nan for i in ids])
        june_loo = np.array([res_by_id[i].loo_residual_m if res_by_id[i].loo_residual_m is not None else np.nan for i in ids])
        without, _, _ = loc.pixels_to_enu(px)
        row: dict[str, Any] = {
            "camera": model.camera_id,
            "view": view,
            "image": rel,
            "landmarks": len(ids),
            "june_rmse_m": _rmse(june),
            "june_loo_rmse_m": _rmse(june_loo),
            "without_rmse_m": _rmse(np.hypot(*(without - enu).T)),
            "with": {},
            "landmark_fit": {m: fit_ray_model(cam, px, enu, m == "rotation+centre") for m in ("rotation", "rotation+centre")},
        }
        _, gray = later_view_image(files.data_root, rel, base_cfg.median_frames, base_cfg.sample_every)
        for motion in motions:
            cfg = base_cfg.model_copy(update={"motion": motion})
            aligner = make_aligner(std, cfg, circle, cam)
            cold = aligner.align(gray, None)
            entry: dict[str, Any] = {"message": cold.message, "correlation": None if cold.correlation is None else round(cold.correlation, 3), "cold_ms": round(cold.elapsed_ms, 1)}
            if cold.alignment is not None:
                t0 = time.perf_counter()
                warm = aligner.align(gray, cold.alignment)
                entry["update_ms"] = round((time.perf_counter() - t0) * 1e3, 1)
                a = warm.alignment or cold.alignment
                with_pos, _, _ = loc.pixels_to_enu(px, a)
                err = np.hypot(*(with_pos - enu).T)
                entry.update({"rmse_m": _rmse(err), "median_m": _median(err), "shift_px": round(a.shift_px((circle.cx_px, circle.cy_px), cam), 1)})
                if a.rotation_rvec is not None:
                    entry["turn_deg"] = round(math.degrees(float(np.linalg.norm(a.rotation_rvec))), 3)
                    entry["principal_shift_px"] = [round(v, 2) for v in a.principal_shift_px]
                entry["per_landmark_m"] = {i: (None if not math.isfinite(e) else round(float(e), 3)) for i, e in zip(ids, err, strict=True)}
            row["with"][motion] = entry
        rows.append(row)
    return rows


def _common_landmarks(sets: dict[str, tuple[CalibrationModel, LandmarkSet]]) -> list[dict[str, Any]]:
    out = []
    for a, b in combinations(sorted(sets), 2):
        ma, la = sets[a]
        mb, lb = sets[b]
        ra = {r.id: r for r in ma.residuals}
        rb = {r.id: r for r in mb.residuals}
        d = np.hypot(*(la.enu_m[:, None, :] - lb.enu_m[None, :, :]).transpose(2, 0, 1))
        for i, j in zip(*np.nonzero(d < SAME_SPOT_M), strict=True):
            pa, pb = ra[la.ids[i]], rb[lb.ids[j]]
            row = {"cameras": [a, b], "landmarks": [la.ids[i], lb.ids[j]], "basemap_gap_m": round(float(d[i, j]), 3)}
            if pa.predicted_enu_m and pb.predicted_enu_m:
                row["fit_distance_m"] = round(float(np.hypot(*np.subtract(pa.predicted_enu_m, pb.predicted_enu_m))), 3)
            if pa.loo_predicted_enu_m and pb.loo_predicted_enu_m:
                row["loo_distance_m"] = round(float(np.hypot(*np.subtract(pa.loo_predicted_enu_m, pb.loo_predicted_enu_m))), 3)
            out.append(row)
    return out


def _paint(img_bgr: np.ndarray) -> np.ndarray:
    """Thin bright structures (lane paint) of a ground image: a white top-hat, lightly blurred.

    Why not edges: curbs, kerbed islands and vehicles stand above the ground, so two cameras see
    them displaced by parallax (a 15 cm curb 35 m from a 10 m pole: ~0.5 m); paint lies on it.
    """
    import cv2

    g = cv2.cvtColor(img_bgr, cv2.COLOR_BGR2GRAY)
    th = cv2.morphologyEx(g, cv2.MORPH_TOPHAT, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (9, 9)))
    return cv2.GaussianBlur(th.astype(np.float32), (0, 0), 1.0) * 4.0


def tile_shifts(
    cam_a: FisheyeCamera, img_a: np.ndarray, cam_b: FisheyeCamera, img_b: np.ndarray,
    align_a: object | None = None, align_b: object | None = None, extent_m: float = 70.0,
) -> list[dict[str, float]]:
    """Shift (metres) between two cameras' ground images, per textured tile seen well by both.

    Both images are resampled onto one ENU grid (``GRID_RES_M``) through their calibrations (and
    alignments, for frames that are not the standard image). Per ``TILE_M`` tile: the lane paint
    (white top-hat: not brightness, the cameras see different exposure; not edges, curbs stand
    above the ground), ECC translation both ways; a tile counts when its paint is two-dimensional
    (no aperture problem along a single line), both directions agree within 0.2 m and the
    correlation is at least 0.5.
    """
    import cv2

    box = (-extent_m, extent_m)
    ta = None if align_a is None else getattr(align_a, "frame_to_standard", align_a)
    tb = None if align_b is None else getattr(align_b, "frame_to_standard", align_b)
    ba, va = birdseye(cam_a, img_a, box, box, GRID_RES_M, ta)
    bb, vb = birdseye(cam_b, img_b, box, box, GRID_RES_M, tb)
    ee, nn = np.meshgrid(np.arange(box[0], box[1], GRID_RES_M), np.arange(box[1], box[0], -GRID_RES_M))
    close = (np.hypot(ee - cam_a.centre_enu_m[0], nn - cam_a.centre_enu_m[1]) < TILE_MAX_RANGE_M) & (
        np.hypot(ee - cam_b.centre_enu_m[0], nn - cam_b.centre_enu_m[1]) < TILE_MAX_RANGE_M
    )
    ok = va & vb & close
    ga, gb = _paint(ba), _paint(bb)
    t = int(round(TILE_M / GRID_RES_M))
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-5)
    out = []
    for r in range(0, ga.shape[0] - t + 1, t // 2):
        for c in range(0, ga.shape[1] - t + 1, t // 2):
            if ok[r : r + t, c : c + t].mean() < 0.95:
                continue
            pa, pb = ga[r : r + t, c : c + t], gb[r : r + t, c : c + t]
            if min(pa.mean(), pb.mean()) < TILE_MIN_GRADIENT:
                continue
            gx, gy = cv2.Sobel(pa, cv2.CV_32F, 1, 0), cv2.Sobel(pa, cv2.CV_32F, 0, 1)
            w = np.linalg.eigvalsh(np.array([[np.sum(gx * gx), np.sum(gx * gy)], [np.sum(gx * gy), np.sum(gy * gy)]]))
            if w[0] < TILE_MIN_ISOTROPY * w[1]:
                continue
            try:
                cc, fwd = cv2.findTransformECC(pa, pb, np.eye(2, 3, dtype=np.float32), cv2.MOTION_TRANSLATION, crit, None, 5)
                _, bwd = cv2.findTransformECC(pb, pa, np.eye(2, 3, dtype=np.float32), cv2.MOTION_TRANSLATION, crit, None, 5)
            except cv2.error:
                continue
            d = fwd[:, 2].astype(float)
            shift = math.hypot(*d) * GRID_RES_M
            if cc < 0.5 or math.hypot(*(d + bwd[:, 2])) * GRID_RES_M > 0.2 or shift > TILE_MAX_SHIFT_M:
                continue
            out.append({
                "east_m": round(float(ee[r + t // 2, c + t // 2]), 1),
                "north_m": round(float(nn[r + t // 2, c + t // 2]), 1),
                "shift_m": round(shift, 3),
                # where camera b puts the paint camera a puts at (east_m, north_m): + (de, dn)
                "de_m": round(float(d[0]) * GRID_RES_M, 3),
                "dn_m": round(-float(d[1]) * GRID_RES_M, 3),
                "correlation": round(float(cc), 3),
            })
    return out


def december_view(model: CalibrationModel, lms: LandmarkSet, files: CameraFiles, n_frames: int = 15) -> tuple[np.ndarray, object | None]:
    """The camera's December 2023 view without traffic (colour median of frames spread over the
    sequence) and its alignment to the standard image (None: no frames, or alignment failed)."""
    folder = lms.file.frames_folder
    if not folder or not (files.data_root / folder).is_dir():
        raise FileNotFoundError(f"no frames folder for camera {model.camera_id}")
    frames = sorted((files.data_root / folder).glob("*.jpg"))
    pick = frames[:: max(1, len(frames) // n_frames)][:n_frames]
    colour = np.median(np.stack([read_image(p) for p in pick]), axis=0).astype(np.uint8)
    cam = model.camera()
    cfg = load_alignment_config(files.alignment)
    res = make_aligner(read_image(files.data_root / model.reference_image), cfg, cam.circle, cam).align(to_gray(colour))
    return colour, res.alignment


def _pair_rows(images: dict[str, tuple[CalibrationModel, np.ndarray, object | None]]) -> list[dict[str, Any]]:
    rows = []
    for a, b in combinations(sorted(images), 2):
        (ma, ia, ta), (mb, ib, tb) = images[a], images[b]
        shifts = tile_shifts(ma.camera(), ia, mb.camera(), ib, ta, tb)
        s = np.array([x["shift_m"] for x in shifts])
        rows.append({
            "cameras": [a, b],
            "tiles": len(shifts),
            "median_m": _median(s),
            "p90_m": None if s.size == 0 else round(float(np.percentile(s, 90)), 3),
            "max_m": None if s.size == 0 else round(float(s.max()), 3),
            "detail": shifts,
        })
    return rows


def evaluate_site(site: SiteConfig, data_root: Path, motions: tuple[str, ...] = ("homography", "affine", "rotation", "rotation+centre")) -> dict[str, Any]:
    """All three parts for every camera that has a landmark file."""
    sets: dict[str, tuple[CalibrationModel, LandmarkSet]] = {}
    calib_rows, align_rows = [], []
    june: dict[str, tuple[CalibrationModel, np.ndarray, object | None]] = {}
    dec: dict[str, tuple[CalibrationModel, np.ndarray, object | None]] = {}
    for cam_cfg in site.cameras:
        files = CameraFiles.of(site, cam_cfg.id, data_root)
        if not files.landmarks.exists():
            continue
        model = current_calibration(site, files)
        lms, _, ref = load_camera_landmarks(site, files)
        sets[cam_cfg.id] = (model, lms)
        calib_rows.append(report_row(model))
        align_rows += evaluate_alignment(model, lms, files, motions)
        june[cam_cfg.id] = (model, ref, None)
        try:
            colour, alignment = december_view(model, lms, files)
            if alignment is not None:
                dec[cam_cfg.id] = (model, colour, alignment)
        except FileNotFoundError as exc:
            log.warning("%s", exc)
    common = _common_landmarks(sets)
    loo_common = np.array([c["loo_distance_m"] for c in common if "loo_distance_m" in c])
    fit_common = np.array([c["fit_distance_m"] for c in common if "fit_distance_m" in c])
    cross: dict[str, Any] = {
        "common_landmarks": common,
        "common_landmarks_fit_median_m": _median(fit_common) if fit_common.size else None,
        "common_landmarks_loo_median_m": _median(loo_common) if loo_common.size else None,
    }
    for name, images in (("june_standard", june), ("dec_2023_aligned", dec)):
        pairs = _pair_rows(images)
        allt = np.array([x["shift_m"] for t in pairs for x in t["detail"]])
        cross[name] = {"pairs": pairs, "tiles": int(allt.size), "median_m": _median(allt) if allt.size else None,
                       "p90_m": None if allt.size == 0 else round(float(np.percentile(allt, 90)), 3)}
    return {"site": site.id, "calibration": calib_rows, "alignment": align_rows, "cross_camera": cross}


def to_markdown(result: dict[str, Any]) -> str:
    """The three tables, for docs/geometry.md and the report."""
    lines = [f"# Geometry evaluation: {result['site']}", "", "## Calibration (landmarks in the June 2022 standard images)", ""]
    lines += ["| Camera | Landmarks | RMSE (m) | LOO RMSE (m) | Max (m) | Model | Outliers |", "|---|---|---|---|---|---|---|"]
    for r in result["calibration"]:
        lines.append(f"| {r['camera']} | {r.get('landmarks')} | {r.get('rmse_m')} | {r.get('loo_rmse_m')} | {r.get('max_m')} | {r.get('variant')} | {', '.join(r.get('outliers') or []) or '-'} |")
    lines += ["", "## Alignment (June calibration applied to later views)", ""]
    motions = sorted({m for r in result["alignment"] for m in r["with"]})
    fits = ("rotation", "rotation+centre")
    head = ("| Camera | View | n | June RMSE (m) | June LOO (m) | w/o align (m) | " + " | ".join(f"w/ {m} (m)" for m in motions)
            + " | " + " | ".join(f"{m} fitted to the landmarks, fit / LOO (m)" for m in fits) + " |")  # fmt: skip
    lines += [head, "|" + "---|" * (6 + len(motions) + len(fits))]
    for r in result["alignment"]:
        cells = []
        for m in motions:
            e = r["with"].get(m, {})
            cells.append(str(e.get("rmse_m")) if "rmse_m" in e else f"failed ({e.get('message', '')[:40]})")
        for m in fits:
            f = r.get("landmark_fit", {}).get(m, {})
            cells.append(f"{f.get('rmse_m')} / {f.get('loo_rmse_m')}")
        lines.append(f"| {r['camera']} | {r['view']} | {r['landmarks']} | {r['june_rmse_m']} | {r['june_loo_rmse_m']} | {r['without_rmse_m']} | " + " | ".join(cells) + " |")
    cc = result["cross_camera"]
    lines += ["", "## Cross-camera consistency", "", "Ground-image tiles (8 m, lane paint by white top-hat, ECC translation both ways) seen by two cameras: how far apart the two cameras put the same paint.", ""]
    lines += ["| Images | Cameras | Tiles | Median (m) | P90 (m) | Max (m) |", "|---|---|---|---|---|---|"]
    for name in ("june_standard", "dec_2023_aligned"):
        for t in cc.get(name, {}).get("pairs", []):
            if t["tiles"]:
                lines.append(f"| {name} | {'-'.join(t['cameras'])} | {t['tiles']} | {t['median_m']} | {t['p90_m']} | {t['max_m']} |")
        agg = cc.get(name, {})
        lines.append(f"| {name} | all | {agg.get('tiles')} | {agg.get('median_m')} | {agg.get('p90_m')} | |")
    if cc["common_landmarks"]:
        lines += ["", "Landmarks picked at the same basemap spot in two cameras:", "", "| Cameras | Landmarks | Basemap gap (m) | Fit distance (m) | LOO distance (m) |", "|---|---|---|---|---|"]
        for c in cc["common_landmarks"]:
            lines.append(f"| {'-'.join(c['cameras'])} | {' / '.join(c['landmarks'])} | {c['basemap_gap_m']} | {c.get('fit_distance_m')} | {c.get('loo_distance_m')} |")
        lines.append(f"\nCommon landmarks: median {cc['common_landmarks_fit_median_m']} m (fit), {cc['common_landmarks_loo_median_m']} m (leave-one-out).")
    return "\n".join(lines) + "\n"
