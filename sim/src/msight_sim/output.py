"""Writing results safely: a staging folder renamed into place, COCO and JSON-lines truth, previews.

"Nothing half-written left behind": every command writes into ``<out>.partial-<pid>`` and renames
it to ``<out>`` only when everything succeeded; on any error the staging folder is removed.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
from collections.abc import Iterator
from datetime import datetime
from pathlib import Path

import cv2
import numpy as np

from msight_sim.classes import CATEGORIES
from msight_sim.render import ObjectTruth

FRAME_NAME_FORMAT = "%Y-%m-%d_%H-%M-%S-%f"  # like the real footage: 2023-12-19_11-00-00-034395.jpg
MIN_VISIBLE_FOR_TRAINING = 0.15  # below this an annotation is marked iscrowd (ignored by trainers)


class OutputExists(FileExistsError):
    pass


@contextlib.contextmanager
def staged_dir(out: Path, overwrite: bool = False) -> Iterator[Path]:
    """Yield a staging folder that becomes ``out`` on success and vanishes on failure."""
    out = Path(out)
    if out.exists() and any(out.iterdir()) and not overwrite:
        raise OutputExists(f"{out} exists and is not empty (use --overwrite to replace it)")
    stage = out.with_name(f"{out.name}.partial-{os.getpid()}")
    if stage.exists():
        shutil.rmtree(stage)
    stage.mkdir(parents=True)
    try:
        yield stage
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    if out.exists():
        shutil.rmtree(out)
    stage.rename(out)


def frame_file_name(when_utc: datetime) -> str:
    return when_utc.strftime(FRAME_NAME_FORMAT) + ".jpg"


def encode_jpeg(img: np.ndarray, quality: int) -> bytes:
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    return buf.tobytes()


class CocoWriter:
    """Accumulates images and annotations; ``write`` saves one COCO json (categories car/truck/other)."""

    def __init__(self, description: str) -> None:
        self.description = description
        self.images: list[dict] = []
        self.annotations: list[dict] = []
        self.track_ids: dict[str, int] = {}

    def add(self, file_name: str, width: int, height: int, extra: dict, objects: list[ObjectTruth]) -> int:
        image_id = len(self.images) + 1
        self.images.append({"id": image_id, "file_name": file_name, "width": width, "height": height, **extra})
        for o in objects:
            x0, y0, x1, y1 = o.bbox_xyxy
            tid = self.track_ids.setdefault(o.obj_id, len(self.track_ids) + 1)
            self.annotations.append({
                "id": len(self.annotations) + 1, "image_id": image_id, "category_id": o.category_id,
                "bbox": [round(x0, 2), round(y0, 2), round(x1 - x0, 2), round(y1 - y0, 2)],
                "area": round((x1 - x0) * (y1 - y0), 2),
                "iscrowd": int(o.visible_fraction < MIN_VISIBLE_FOR_TRAINING),
                "track_id": tid, "object_id": o.obj_id, "class_name": o.cls,
                "visible_fraction": round(o.visible_fraction, 4),
                "bottom_centre_px": [round(v, 2) for v in o.bottom_centre_px],
                "world_xy_m": [round(v, 3) for v in o.world_xy_m],
            })  # fmt: skip
        return image_id

    def write(self, path: Path) -> None:
        doc = {
            "info": {"description": self.description, "version": "1"},
            "licenses": [{"id": 1, "name": "basemap imagery: see shared/real-site/LICENSE"}],
            "categories": [{"id": i + 1, "name": n, "supercategory": "road_user"} for i, n in enumerate(CATEGORIES)],
            "images": self.images,
            "annotations": self.annotations,
        }
        path.write_text(json.dumps(doc, separators=(",", ":")) + "\n", encoding="utf-8")


def draw_truth(img: np.ndarray, objects: list[ObjectTruth], label: str = "") -> np.ndarray:
    """A copy of ``img`` with the boxes (green: visible, orange: mostly occluded) and bottom centres."""
    out = img.copy()
    for o in objects:
        x0, y0, x1, y1 = (int(round(v)) for v in o.bbox_xyxy)
        colour = (60, 220, 60) if o.visible_fraction >= 0.5 else (0, 160, 255)
        cv2.rectangle(out, (x0, y0), (x1, y1), colour, 2)
        cv2.circle(out, (int(round(o.bottom_centre_px[0])), int(round(o.bottom_centre_px[1]))), 3, (0, 0, 255), -1)
        cv2.putText(out, f"{o.cls} {o.visible_fraction:.2f}", (x0, max(y0 - 4, 10)), cv2.FONT_HERSHEY_SIMPLEX, 0.4, colour, 1, cv2.LINE_AA)
    if label:
        cv2.putText(out, label, (12, 30), cv2.FONT_HERSHEY_SIMPLEX, 0.9, (255, 255, 255), 2, cv2.LINE_AA)
    return out


def tile(images: list[np.ndarray], scale: float = 0.5) -> np.ndarray:
    """Two by two (or one row if fewer) tiling, downscaled."""
    small = [cv2.resize(i, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA) for i in images]
    while len(small) % 2 and len(small) > 1:
        small.append(np.zeros_like(small[0]))
    if len(small) == 1:
        return small[0]
    rows = [np.hstack(small[i:i + 2]) for i in range(0, len(small), 2)]
    return np.vstack(rows)
