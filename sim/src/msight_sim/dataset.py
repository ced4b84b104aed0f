"""``msight sim dataset``: a COCO detection dataset balanced over cameras, times of day and drift.

Images come in groups of ``GROUP`` that share one renderer (the expensive ground remap). Group
``g`` takes camera ``g mod 4``, time-of-day stratum ``(g + g // 4) mod 4`` (morning, midday,
afternoon, evening) and drift stratum ``(3 g + g // 4 + g // 16) mod 4`` (calibration day, same day
other hour, one month, two months of creep): every 4 consecutive groups cover each camera, each time
stratum and each drift stratum once, every 16 give each camera every time and every drift, and 64
cover all combinations. Within a group, the traffic instants, the date (sun over the seasons), the
light and weather and the appearance of every road user are drawn from the seed.
"""

from __future__ import annotations

import json
import logging
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np

from msight_sim.output import CocoWriter, OutputExists, encode_jpeg, staged_dir
from msight_sim.scene import Scene
from msight_sim.traffic import MAX_SEED

log = logging.getLogger(__name__)

TIME_STRATA_LOCAL_H = ((7.5, 10.0), (10.0, 14.0), (14.0, 17.0), (17.0, 19.5))
DRIFT_STRATA_DAYS = ((0.0, 0.0), (0.0, 0.0), (25.0, 35.0), (55.0, 65.0))
MAX_IMAGES = 200_000
GROUP = 4


PROBE_MARGIN_S = 5.0  # beyond each probe's track: covers the evaluation's 4 s pre-roll and 1.2 s post-roll


def probe_spans(recording, margin_s: float = PROBE_MARGIN_S) -> list[tuple[float, float]]:  # noqa: ANN001
    """The recording's probe trips as (start, end) seconds, widened by ``margin_s``."""
    spans = []
    for probe in recording.meta.get("probes", []):
        t = recording.track(probe["name"])[0]
        if len(t):
            spans.append((float(t.min()) - margin_s, float(t.max()) + margin_s))
    return spans


def _instant(rng: np.random.Generator, duration_s: float, excluded: list[tuple[float, float]]) -> float:
    for _ in range(10_000):
        t = round(float(rng.uniform(0, duration_s)), 1)
        if not any(a <= t <= b for a, b in excluded):
            return t
    raise ValueError("no instant of the recording lies outside the excluded probe trips")


def plan(n_images: int, seed: int, cams: list[str], duration_s: float,
         excluded: list[tuple[float, float]] | None = None) -> list[dict]:  # fmt: skip
    """The (camera, time, drift, instant) of every image; deterministic in ``seed``.

    ``excluded``: (start, end) seconds of the recording no instant is drawn from (the probe trips,
    so that the twin's tracking evaluation runs on traffic moments the detector never saw).
    """
    rng = np.random.default_rng([seed, 5])
    excluded = excluded or []
    out = []
    n_groups = (n_images + GROUP - 1) // GROUP
    for g in range(n_groups):
        # One renderer per group: camera, local hour, date and drift are shared inside the group.
        i0 = g * GROUP
        cam = cams[g % len(cams)]
        ts = (g + g // 4) % len(TIME_STRATA_LOCAL_H)
        ds = (3 * g + g // 4 + g // 16) % len(DRIFT_STRATA_DAYS)
        hour = float(rng.uniform(*TIME_STRATA_LOCAL_H[ts]))
        day_of_year = int(rng.integers(60, 320))  # March to mid November: no snow in the basemap
        local = datetime(2022, 1, 1, tzinfo=UTC) + timedelta(days=day_of_year - 1, hours=hour)
        when = local + timedelta(hours=4)  # EDT -> UTC
        drift_days = float(rng.uniform(*DRIFT_STRATA_DAYS[ds]))
        for j in range(GROUP):
            if i0 + j >= n_images:
                break
            out.append({"index": i0 + j, "camera": cam, "time_stratum": ts, "drift_stratum": ds, "group": g,
                        "when_utc": when, "drift_days": drift_days,
                        "t_s": _instant(rng, duration_s, excluded)})  # fmt: skip
    return out


def make_dataset(site_yaml: Path, n_images: int, seed: int, out: Path, recording: Path | None = None,
                 calibration: str = "auto", jpeg_quality: tuple[int, int] = (75, 95), overwrite: bool = False,
                 exclude_probe_trips: bool = False) -> dict:  # fmt: skip
    if not 1 <= n_images <= MAX_IMAGES:
        raise ValueError(f"images must be in 1..{MAX_IMAGES}, got {n_images}")
    if not 0 <= seed <= MAX_SEED:
        raise ValueError(f"seed must be in 0..{MAX_SEED}, got {seed}")
    if out.exists() and any(out.iterdir()) and not overwrite:
        raise OutputExists(f"{out} exists and is not empty (use --overwrite to replace it)")
    scene = Scene.open(site_yaml, seed, recording, None, calibration)
    cams = list(scene.rig)
    excluded = probe_spans(scene.recording) if exclude_probe_trips else []
    items = plan(n_images, seed, cams, scene.recording.duration_s, excluded)
    with staged_dir(out, overwrite) as stage:
        (stage / "images").mkdir()
        coco = CocoWriter(f"MSight twin detection dataset, seed {seed}, {n_images} images")
        with open(stage / "truth.jsonl", "w", encoding="utf-8") as tl:
            renderer, key = None, None
            for it in items:
                k = (it["camera"], it["group"])
                if k != key:
                    scene._renderers.clear()
                    renderer = scene.renderer(it["camera"], it["when_utc"], variant=it["group"], drift_days_override=it["drift_days"])
                    key = k
                rng = np.random.default_rng([seed, 6, it["index"]])
                st = scene.recording.state_at(it["t_s"])
                img, objs = renderer.render(st, rng, truth=True)
                name = f"{it['camera']}_{it['index']:06d}.jpg"
                q = int(rng.integers(jpeg_quality[0], jpeg_quality[1] + 1))
                (stage / "images" / name).write_bytes(encode_jpeg(img, q))
                extra = {"camera": it["camera"], "time_stratum": it["time_stratum"], "drift_stratum": it["drift_stratum"],
                         "drift_days": round(it["drift_days"], 2), "capture_utc": it["when_utc"].strftime("%Y-%m-%dT%H:%M:%SZ"),
                         "recording_t_s": it["t_s"]}  # fmt: skip
                coco.add(f"images/{name}", img.shape[1], img.shape[0], extra, objs)
                tl.write(json.dumps({"file": f"images/{name}", **extra, "objects": [o.to_json() for o in objs]},
                                    separators=(",", ":")) + "\n")  # fmt: skip
        coco.write(stage / "annotations.json")
        manifest = {"kind": "msight-twin-dataset", "seed": seed, "images": n_images, "cameras": {c: scene.rig[c].source for c in cams},
                    "annotations": len(coco.annotations), "site": scene.site_id,
                    "excluded_recording_s": [[round(a, 1), round(b, 1)] for a, b in excluded]}  # fmt: skip
        (stage / "manifest.json").write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    return manifest
