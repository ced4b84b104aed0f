"""Site-level steps: find a camera's files, calibrate it, write and read its calibration file."""

from __future__ import annotations

import hashlib
import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from msight_edge_perception.geometry.calibrate import CalibrationResult, calibrate
from msight_edge_perception.geometry.circle import fit_image_circle
from msight_edge_perception.geometry.landmarks import LandmarkFile, LandmarkSet, load_landmarks
from msight_shared.camera import CalibrationModel, FitSummary, ImageCircle, LandmarkResidual, load_calibration
from msight_shared.config_errors import ConfigError, load_yaml_model
from msight_shared.site import SiteConfig

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CameraFiles:
    """Where one camera's geometry files are (defaults beside the site file when unset there)."""

    camera_id: str
    landmarks: Path
    calibration: Path
    alignment: Path
    data_root: Path

    @classmethod
    def of(cls, site: SiteConfig, camera_id: str, data_root: Path) -> CameraFiles:
        cam = site.camera(camera_id)
        lm = site.resolve(cam.landmarks) if cam.landmarks else site.root / "landmarks" / f"{camera_id}.yaml"
        cal = site.resolve(cam.calibration) if cam.calibration else site.root / "calibration" / f"{camera_id}.json"
        return cls(camera_id, lm, cal, site.root / "calibration" / f"{camera_id}.alignment.yaml", data_root)


def read_image(path: Path) -> np.ndarray:
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise ConfigError(path, "<file>", "image not found or unreadable", "check the path (relative to the real-site folder)")
    return img


def sha256_of(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def load_camera_landmarks(site: SiteConfig, files: CameraFiles) -> tuple[LandmarkSet, ImageCircle, np.ndarray]:
    """The camera's validated landmarks, its reference image's circle, and the reference image."""
    if not files.landmarks.exists():
        raise ConfigError(files.landmarks, "<file>", f"no landmark file for camera {files.camera_id}", "pick landmarks (docs/helpers/landmark-format.md)")
    head = load_yaml_model(files.landmarks, LandmarkFile)
    ref = read_image(files.data_root / head.standard_image)
    circle = fit_image_circle(ref)
    lms = load_landmarks(files.landmarks, files.data_root, site.enu, circle)
    if lms.camera != files.camera_id:
        raise ConfigError(files.landmarks, "camera", f"file says camera {lms.camera!r}, site camera is {files.camera_id!r}", "fix the camera field or the file name")
    return lms, circle, ref


def to_model(site: SiteConfig, files: CameraFiles, lms: LandmarkSet, res: CalibrationResult) -> CalibrationModel:
    ch = res.chosen
    pred, ok = res.camera.pixels_to_enu(lms.pixel)
    outlier_ids = {lms.ids[i] for i in res.outliers}
    residuals = []
    for i, lid in enumerate(lms.ids):
        loo = ch.loo_enu_m[i]
        residuals.append(
            LandmarkResidual(
                id=lid,
                pixel=tuple(lms.pixel[i]),
                enu_m=tuple(lms.enu_m[i]),
                predicted_enu_m=tuple(pred[i]) if ok[i] else None,
                residual_m=float(np.hypot(*(pred[i] - lms.enu_m[i]))) if ok[i] else None,
                loo_residual_m=float(ch.loo_m[i]) if np.isfinite(ch.loo_m[i]) else None,
                loo_predicted_enu_m=tuple(loo) if np.all(np.isfinite(loo)) else None,
                reprojection_px=float(res.reprojection_px[i]),
                weight=float(np.clip(ch.weight[i], 0.0, 1.0)),
                outlier=lid in outlier_ids,
            )
        )
    norms = np.array([r.residual_m if r.residual_m is not None else np.nan for r in residuals])
    fit = FitSummary(
        method="pose+Kannala-Brandt by robust nonlinear least squares on ground residuals (metres)",
        variant=ch.key,
        loss=f"soft_l1 per landmark, knee {1.0:.1f} m",
        landmarks=len(lms),
        rmse_m=float(np.sqrt(np.nanmean(norms**2))),
        loo_rmse_m=ch.loo_rmse_m if math.isfinite(ch.loo_rmse_m) else None,
        max_m=float(np.nanmax(norms)),
        median_m=float(np.nanmedian(norms)),
        reprojection_rmse_px=float(np.sqrt(np.mean(res.reprojection_px**2))),
        outliers=sorted(outlier_ids),
        variants_tried=res.variants_tried,
        landmarks_file=str(files.landmarks.relative_to(site.root)) if files.landmarks.is_relative_to(site.root) else str(files.landmarks),
        landmarks_sha256=sha256_of(files.landmarks),
    )
    return CalibrationModel.from_camera(
        res.camera,
        camera_id=files.camera_id,
        site_id=site.id,
        origin_lat_deg=site.origin.lat_deg,
        origin_lon_deg=site.origin.lon_deg,
        origin_h_m=site.origin.h_m,
        reference_image=lms.file.standard_image,
        fit=fit,
        residuals=residuals,
    )


def calibrate_camera(site: SiteConfig, files: CameraFiles) -> CalibrationModel:
    """Fit one camera from its landmark file (does not write)."""
    lms, circle, ref = load_camera_landmarks(site, files)
    res = calibrate(lms.pixel, lms.enu_m, circle, (ref.shape[1], ref.shape[0]), confidence=lms.confidence)
    return to_model(site, files, lms, res)


def write_calibration(model: CalibrationModel, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(model.to_json(), encoding="utf-8")
    tmp.replace(path)


def current_calibration(site: SiteConfig, files: CameraFiles, refit_stale: bool = True) -> CalibrationModel:
    """The camera's calibration file if it matches its landmark file, else a fresh fit (not written)."""
    if files.calibration.exists():
        model = load_calibration(files.calibration)
        fresh = model.fit is not None and files.landmarks.exists() and model.fit.landmarks_sha256 == sha256_of(files.landmarks)
        if fresh or not refit_stale or not files.landmarks.exists():
            return model
        log.info("calibration of %s is older than its landmarks: refitting in memory", files.camera_id)
    return calibrate_camera(site, files)


def report_row(model: CalibrationModel) -> dict[str, object]:
    fit = model.fit
    if fit is None:
        return {"camera": model.camera_id, "landmarks": 0}
    res = [r for r in model.residuals if r.residual_m is not None]
    loo_clean = [r.loo_residual_m for r in model.residuals if r.loo_residual_m is not None and not r.outlier]
    return {
        "camera": model.camera_id,
        "landmarks": fit.landmarks,
        "mean_m": round(float(np.mean([r.residual_m for r in res])), 3) if res else None,  # the paper's "average error"
        "rmse_m": round(fit.rmse_m, 3),
        "loo_rmse_m": None if fit.loo_rmse_m is None else round(fit.loo_rmse_m, 3),
        "max_m": round(fit.max_m, 3),
        "median_m": round(fit.median_m, 3),
        "variant": fit.variant,
        "outliers": fit.outliers,
        "loo_rmse_without_outliers_m": round(float(np.sqrt(np.mean(np.square(loo_clean)))), 3) if loo_clean else None,
        "camera_height_m": round(model.camera_centre_enu_m[2], 2),
        "camera_centre_en_m": [round(model.camera_centre_enu_m[0], 2), round(model.camera_centre_enu_m[1], 2)],
    }
