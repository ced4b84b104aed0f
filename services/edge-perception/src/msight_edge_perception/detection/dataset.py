"""Read a COCO detection data set (the twin's output) into per-image boxes of the three classes.

Used by the evaluation here and by training (msight_train imports it), so both read labels the
same way. Box convention: COCO ``bbox`` is ``[x, y, w, h]`` in pixels; we keep ``xyxy``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from msight_edge_perception.detection.classes import class_id_for_name
from msight_edge_perception.detection.coco_eval import GroundTruth


class DatasetError(ValueError):
    """The data set is missing, malformed or uses categories we cannot map."""


@dataclass(frozen=True)
class CocoImage:
    image_id: int
    path: Path
    width: int
    height: int
    xyxy: np.ndarray  # (n, 4) float32
    class_id: np.ndarray  # (n,) int64
    iscrowd: np.ndarray  # (n,) bool

    def ground_truth(self) -> GroundTruth:
        return GroundTruth(self.xyxy, self.class_id, self.iscrowd)


def find_annotation_file(data: Path) -> Path:
    """``data`` is the JSON itself, or a folder holding exactly one annotation JSON (also in annotations/)."""
    if data.is_file():
        return data
    if not data.is_dir():
        raise DatasetError(f"data set not found: {data}")
    for pattern in ("annotations.json", "instances*.json", "annotations/*.json", "*.json"):
        found = sorted(data.glob(pattern))
        if len(found) == 1:
            return found[0]
        if len(found) > 1:
            raise DatasetError(f"{data}: several annotation files match {pattern}: {[p.name for p in found]}; pass one")
    raise DatasetError(f"{data}: no COCO annotation JSON found")


def _resolve_image(root: Path, file_name: str) -> Path:
    for base in (root, root / "images", root.parent, root.parent / "images"):
        p = base / file_name
        if p.is_file():
            return p
    return root / file_name  # reported missing by whoever opens it


def _category_map(categories: list[dict]) -> dict[int, int]:
    try:
        return {int(c["id"]): class_id_for_name(str(c["name"])) for c in categories}
    except (KeyError, TypeError) as exc:
        raise DatasetError(f"bad categories entry: {exc}") from exc
    except ValueError as exc:
        raise DatasetError(str(exc)) from exc


def load_coco(data: Path, *, require_files: bool = True) -> list[CocoImage]:
    """All images of a COCO file with their boxes mapped to our class ids (images without boxes kept)."""
    ann_path = find_annotation_file(Path(data))
    try:
        doc = json.loads(ann_path.read_text())
        images, annotations, categories = doc["images"], doc.get("annotations", []), doc["categories"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise DatasetError(f"{ann_path}: not a COCO detection file: {exc}") from exc
    cat_map = _category_map(categories)
    per_image: dict[int, list[tuple[list[float], int, bool]]] = {}
    for a in annotations:
        try:
            x, y, w, h = (float(v) for v in a["bbox"])
            cat = cat_map[int(a["category_id"])]
            entry = ([x, y, x + w, y + h], cat, bool(a.get("iscrowd", 0)))
            per_image.setdefault(int(a["image_id"]), []).append(entry)
        except (KeyError, TypeError, ValueError) as exc:
            raise DatasetError(f"{ann_path}: bad annotation {a!r}: {exc}") from exc
    root = ann_path.parent if ann_path.parent.name != "annotations" else ann_path.parent.parent
    out = []
    for im in images:
        try:
            image_id, file_name = int(im["id"]), str(im["file_name"])
            width, height = int(im["width"]), int(im["height"])
        except (KeyError, TypeError, ValueError) as exc:
            raise DatasetError(f"{ann_path}: bad image entry {im!r}: {exc}") from exc
        path = _resolve_image(root, file_name)
        if require_files and not path.is_file():
            raise DatasetError(f"{ann_path}: image file not found: {path}")
        rows = [r for r in per_image.get(image_id, []) if r[0][2] > r[0][0] and r[0][3] > r[0][1]]
        out.append(CocoImage(
            image_id, path, width, height,
            np.asarray([r[0] for r in rows], np.float32).reshape(-1, 4),
            np.asarray([r[1] for r in rows], np.int64), np.asarray([r[2] for r in rows], bool),
        ))  # fmt: skip
    return out
