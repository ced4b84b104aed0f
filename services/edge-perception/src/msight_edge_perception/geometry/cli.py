"""``msight calibrate`` and ``msight eval geometry`` (entry points in this package's pyproject).

Register functions only add arguments; the handlers import OpenCV, scipy and the fitting code.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from msight_shared.cli_args import output_file, positive

log = logging.getLogger(__name__)

DEFAULT_SITE = "state-ellsworth"


def _common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--site", default=DEFAULT_SITE, help="site id (sites/<id>/site.yaml) or a path to a site.yaml")
    parser.add_argument("--data-root", type=Path, default=None, help="the real-site folder the landmark files' image paths are relative to (default: <repo>/../shared/real-site)")


def register_calibrate(parser: argparse.ArgumentParser) -> None:
    """Calibrate fisheye cameras from landmarks; report residuals; draw an overlay."""
    _common(parser)
    parser.add_argument("--camera", action="append", default=None, help="camera id (repeat for several; default: every camera with a landmark file)")
    parser.add_argument("--report", action="store_true", help="print rmse / leave-one-out rmse / max per camera (from the calibration files; refits in memory if a landmark file changed)")
    parser.add_argument("--json", action="store_true", help="machine-readable output")
    parser.add_argument("--overlay", type=lambda t: output_file(t, (".png", ".jpg", ".jpeg")), default=None, help="write a PNG: basemap through the calibration over the reference image, with landmark residuals (needs one --camera)")
    parser.add_argument("--residual-scale", type=positive, default=5.0, help="lengthen residual vectors in the overlay by this factor")
    parser.add_argument("--no-write", action="store_true", help="fit but do not write the calibration file")
    parser.set_defaults(handler=run_calibrate)


def register_eval_geometry(parser: argparse.ArgumentParser) -> None:
    """Evaluate the geometry on real data: calibration, alignment on later views, cross-camera consistency."""
    _common(parser)
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.add_argument("--markdown", type=output_file, default=None, help="also write the tables as Markdown to this file")
    parser.add_argument("--motions", type=_motions, default="homography,affine,rotation,rotation+centre", help="alignment models to measure, comma separated")
    parser.set_defaults(handler=run_eval_geometry)


def _motions(text: str) -> tuple[str, ...]:
    from typing import get_args

    from msight_edge_perception.geometry.align import Motion

    known = get_args(Motion)
    motions = tuple(m.strip() for m in text.split(",") if m.strip())
    unknown = [m for m in motions if m not in known]
    if unknown or not motions:
        raise argparse.ArgumentTypeError(f"unknown {unknown or text!r}; use a comma-separated subset of {', '.join(known)}")
    return motions


def _setup(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    from msight_edge_perception.geometry.paths import default_real_site_root, resolve_site

    site = resolve_site(args.site)
    data_root = (args.data_root or default_real_site_root()).resolve()
    return site, data_root


def _cameras(site, args: argparse.Namespace, data_root: Path) -> list[str]:  # type: ignore[no-untyped-def]
    from msight_edge_perception.geometry.workflow import CameraFiles

    if args.camera:
        return list(dict.fromkeys(args.camera))  # a repeated --camera is fitted (and reported) once
    return [c.id for c in site.cameras if CameraFiles.of(site, c.id, data_root).landmarks.exists()]


def run_calibrate(args: argparse.Namespace) -> int:
    from msight_edge_perception.geometry.workflow import (
        CameraFiles,
        calibrate_camera,
        current_calibration,
        report_row,
        write_calibration,
    )

    site, data_root = _setup(args)
    cams = _cameras(site, args, data_root)
    known = [c.id for c in site.cameras]
    if unknown := [c for c in cams if c not in known]:
        sys.stderr.write(f"msight calibrate: error: unknown camera {', '.join(unknown)}; site {site.id} has {', '.join(known)}\n")
        return 2
    if not cams:
        sys.stderr.write("msight calibrate: no camera has a landmark file yet\n")
        return 1
    if args.overlay is not None and len(cams) != 1:
        sys.stderr.write("msight calibrate: --overlay needs exactly one --camera\n")
        return 2
    rows = []
    for cam_id in cams:
        files = CameraFiles.of(site, cam_id, data_root)
        if args.report or args.overlay is not None:
            model = current_calibration(site, files)
        else:
            model = calibrate_camera(site, files)
            if not args.no_write:
                write_calibration(model, files.calibration)
                log.info("wrote %s", files.calibration)
        rows.append(report_row(model))
        if args.overlay is not None:
            _write_overlay(site, files, model, args.overlay, args.residual_scale)
    if args.json:
        sys.stdout.write(json.dumps({"site": site.id, "cameras": rows}, indent=1) + "\n")
    else:
        for r in rows:
            sys.stdout.write(
                f"{r['camera']}: {r.get('landmarks')} landmarks, rmse {r.get('rmse_m')} m, leave-one-out {r.get('loo_rmse_m')} m, "
                f"max {r.get('max_m')} m, model {r.get('variant')}, outliers {r.get('outliers') or 'none'}\n"
            )
    return 0


def _write_overlay(site, files, model, out: Path, residual_scale: float) -> None:  # type: ignore[no-untyped-def]
    import cv2
    import numpy as np

    from msight_edge_perception.geometry.landmarks import LandmarkFile, load_basemap_georef, load_yaml_model
    from msight_edge_perception.geometry.overlay import basemap_in_fisheye, draw_landmarks
    from msight_edge_perception.geometry.workflow import read_image
    from msight_shared.config_errors import ConfigError

    cam = model.camera()
    ref_path = files.data_root / model.reference_image
    lf = load_yaml_model(files.landmarks, LandmarkFile) if files.landmarks.exists() else None
    basemap_path = files.data_root / (lf.basemap if lf else "basemap/roundabout_large.jpg")
    # The overlay is drawn from these images: writing it over one would destroy the real footage.
    if out.resolve() in {ref_path.resolve(), basemap_path.resolve()}:
        raise ConfigError(out, "--overlay", "is an input of the overlay (the reference image or the basemap)", "write the overlay to another file")
    ref = read_image(ref_path)
    georef = load_basemap_georef(basemap_path)
    img = basemap_in_fisheye(cam, ref, read_image(basemap_path), georef, site.enu)
    if model.residuals:
        ids = tuple(r.id for r in model.residuals)
        px = np.array([r.pixel for r in model.residuals])
        enu = np.array([r.enu_m for r in model.residuals])
        res = np.array([r.residual_m if r.residual_m is not None else np.nan for r in model.residuals])
        img = draw_landmarks(img, cam, ids, px, enu, res, set(model.fit.outliers if model.fit else []), residual_scale)
    fit = model.fit
    title = f"{model.camera_id}: rmse {fit.rmse_m:.2f} m, LOO {fit.loo_rmse_m or float('nan'):.2f} m, residuals x{residual_scale:g}" if fit else model.camera_id
    cv2.putText(img, title, (10, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (0, 0, 0), 4, cv2.LINE_AA)
    cv2.putText(img, title, (10, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (255, 255, 255), 1, cv2.LINE_AA)
    out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(out), img):
        raise OSError(f"could not write {out}")
    log.info("wrote overlay %s", out)


def run_eval_geometry(args: argparse.Namespace) -> int:
    from msight_edge_perception.geometry.evaluate import evaluate_site, to_markdown

    site, data_root = _setup(args)
    result = evaluate_site(site, data_root, motions=args.motions)
    md = to_markdown(result)
    if args.markdown is not None:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text(md, encoding="utf-8")
    sys.stdout.write(json.dumps(result, indent=1) + "\n" if args.json else md)
    return 0
