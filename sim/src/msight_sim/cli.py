"""``msight sim traffic|render|dataset|trips``: the twin's commands (light module: imports in handlers).

Every handler turns the twin's own errors (bad seed or duration, unknown camera, a recording that
does not match its schema, a SUMO network that fails to build, an existing output) into one line on
stderr and exit status 2; nothing half-written is left behind (outputs are staged, then renamed).
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable
from pathlib import Path

from msight_shared.cli_args import output_dir, output_file

log = logging.getLogger("msight.sim")


def _site_arg(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--site", default="state-ellsworth", help="site id (sites/<id>/site.yaml) or a path to a site.yaml")


def _resolve_site(name: str) -> Path:
    from msight_shared.site import find_site
    from msight_sim.paths import SITES_DIR

    return find_site(name, SITES_DIR).resolve()


def _guard(fn: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    """Clear one-line errors for every failure the twin knows about."""

    def run(args: argparse.Namespace) -> int:
        from msight_sim.basemap import BasemapError
        from msight_sim.cameras import UnknownCamera
        from msight_sim.network import NetworkBuildError, SumoUnavailable
        from msight_sim.output import OutputExists
        from msight_sim.recording import RecordingError
        from msight_sim.roadmap import MapError

        try:
            return fn(args)
        except (ValueError, RecordingError, MapError, UnknownCamera, NetworkBuildError, SumoUnavailable,
                BasemapError, OutputExists) as exc:  # fmt: skip
            sys.stderr.write(f"msight sim: error: {exc}\n")
            return 2

    run.__doc__ = fn.__doc__
    return run


def _cameras(text: str | None) -> list[str] | None:
    return [c.strip() for c in text.split(",") if c.strip()] if text else None


# -- traffic ---------------------------------------------------------------------------------
def register_traffic(parser: argparse.ArgumentParser) -> None:
    """Simulate traffic with SUMO and record it at 10 Hz (needs the sumo extra)."""
    _site_arg(parser)
    parser.add_argument("--seed", type=int, required=True)
    parser.add_argument("--minutes", type=float, required=True, help="recorded duration (after a 2 min warm-up)")
    parser.add_argument("--out", type=output_file, required=True, help="recording file (.npz)")
    parser.add_argument("--trips-out", type=output_file, default=None, help="also write the probe trips' 50 Hz truth here (.csv.gz)")
    parser.set_defaults(handler=_guard(_traffic))


def _traffic(args: argparse.Namespace) -> int:
    from msight_shared.site import load_site
    from msight_sim.paths import default_map
    from msight_sim.recording import load_recording
    from msight_sim.roadmap import load_map
    from msight_sim.traffic import check_ranges, simulate
    from msight_sim.trips import probe_truths, write_trips_csv

    check_ranges(args.seed, args.minutes)
    site_yaml = _resolve_site(args.site)
    site = load_site(site_yaml)
    rm = load_map(site.resolve(site.map) if site.map else default_map(site_yaml), site.enu)
    meta = simulate(rm, args.seed, args.minutes, args.out)
    rec = load_recording(args.out)
    log.info("recording %s: %d frames, %s, SUMO %s", args.out, rec.n_frames, rec.class_counts(), meta["sumo"])
    if args.trips_out:
        write_trips_csv(probe_truths(rec, rm.centre_m), rec, site.enu, args.trips_out)
    return 0


# -- trips -----------------------------------------------------------------------------------
def register_trips(parser: argparse.ArgumentParser) -> None:
    """Write the probe trips' 50 Hz RTK-like truth from a recording (default: the shipped one)."""
    _site_arg(parser)
    parser.add_argument("--recording", type=Path, default=None)
    parser.add_argument("--out", type=output_file, required=True, help="output .csv.gz")
    parser.set_defaults(handler=_guard(_trips))


def _trips(args: argparse.Namespace) -> int:
    from msight_shared.site import load_site
    from msight_sim.paths import default_map, twin_dir
    from msight_sim.recording import load_recording
    from msight_sim.roadmap import load_map
    from msight_sim.trips import probe_truths, write_trips_csv

    site_yaml = _resolve_site(args.site)
    site = load_site(site_yaml)
    rm = load_map(site.resolve(site.map) if site.map else default_map(site_yaml), site.enu)
    rec = load_recording(args.recording or twin_dir(site_yaml) / "traffic.npz")
    trips = probe_truths(rec, rm.centre_m)
    write_trips_csv(trips, rec, site.enu, args.out)
    for tr in trips:
        inside = tr.t_s[tr.in_eval_area]
        span = f"{inside[0]:.1f}-{inside[-1]:.1f} s" if inside.size else "never inside"
        sys.stdout.write(f"{tr.name} {tr.manoeuvre}: {len(tr.t_s)} samples at 50 Hz, within 50 m {span}\n")
    return 0


# -- render ----------------------------------------------------------------------------------
def register_render(parser: argparse.ArgumentParser) -> None:
    """Render per-camera frame folders (like recorded footage) with exact ground truth."""
    _site_arg(parser)
    parser.add_argument("--seed", type=int, required=True)
    parser.add_argument("--seconds", type=float, required=True)
    parser.add_argument("--out", type=output_dir, default=None, help="output folder (one sub-folder per camera)")
    parser.add_argument("--start", type=float, default=0.0, help="offset into the recording, seconds")
    parser.add_argument("--fps", type=float, default=5.0, help="frames per second per camera (<= 10)")
    parser.add_argument("--cameras", default=None, help="comma-separated camera ids (default: all)")
    parser.add_argument("--recording", type=Path, default=None, help="default: the shipped sites/<site>/twin/traffic.npz")
    parser.add_argument("--mp4", action="store_true", help="also write <CAM>.mp4")
    parser.add_argument("--preview", type=lambda t: output_file(t, (".png", ".jpg", ".jpeg")), default=None, help="tile the four views with the truth drawn into this PNG")
    parser.add_argument("--no-truth", action="store_true", help="frames only (faster)")
    parser.add_argument("--jpeg-quality", type=int, default=90)
    parser.add_argument("--calibration", choices=("auto", "plausible"), default="auto")
    parser.add_argument("--no-drift", action="store_true", help="render the cameras exactly as calibrated")
    parser.add_argument("--drift-days", type=float, default=0.0,
                        help="pole creep since calibration, days (60 ~ the paper's 3 m); the daily sway always applies")
    parser.add_argument("--overwrite", action="store_true")
    parser.set_defaults(handler=_guard(_render))


def _render(args: argparse.Namespace) -> int:
    from msight_sim.streams import RenderRequest, render_clip

    req = RenderRequest(_resolve_site(args.site), args.seed, args.seconds, args.out, args.start, args.fps,
                        _cameras(args.cameras), args.recording, not args.no_truth, args.mp4, args.preview,
                        args.jpeg_quality, args.calibration, 0.0 if args.no_drift else 1.0, args.overwrite,
                        args.drift_days)  # fmt: skip
    manifest = render_clip(req)
    log.info("rendered: %s", manifest)
    return 0


# -- dataset ---------------------------------------------------------------------------------
def register_dataset(parser: argparse.ArgumentParser) -> None:
    """Write a COCO dataset balanced over cameras, times of day and camera drift."""
    _site_arg(parser)
    parser.add_argument("--images", type=int, required=True)
    parser.add_argument("--seed", type=int, required=True)
    parser.add_argument("--out", type=output_dir, required=True)
    parser.add_argument("--recording", type=Path, default=None)
    parser.add_argument("--calibration", choices=("auto", "plausible"), default="auto")
    parser.add_argument("--overwrite", action="store_true")
    parser.add_argument("--exclude-probe-trips", action="store_true",
                        help="draw no instant during a probe trip (keeps the tracking evaluation's traffic unseen)")  # fmt: skip
    parser.set_defaults(handler=_guard(_dataset))


def _dataset(args: argparse.Namespace) -> int:
    from msight_sim.dataset import make_dataset

    manifest = make_dataset(_resolve_site(args.site), args.images, args.seed, args.out, args.recording,
                            args.calibration, overwrite=args.overwrite,
                            exclude_probe_trips=args.exclude_probe_trips)  # fmt: skip
    log.info("dataset: %s", manifest)
    return 0
