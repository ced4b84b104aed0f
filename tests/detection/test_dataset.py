"""Reading COCO sets: the twin's categories map onto the three classes; bad sets fail clearly."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from msight_edge_perception.detection.classes import class_id_for_name, to_object_class
from msight_edge_perception.detection.dataset import DatasetError, find_annotation_file, load_coco
from msight_shared.contracts import ObjectClass
from tests.detection.helpers import gray_image, write_coco


@pytest.mark.parametrize(("name", "cid"), [("car", 0), ("Truck", 1), ("bus", 1), ("other", 2), ("pedestrian", 2),
                                            ("truck_bus_trailer", 1), ("motorcyclist_cyclist_pedestrian", 2)])  # fmt: skip
def test_category_names(name: str, cid: int) -> None:
    assert class_id_for_name(name) == cid


def test_class_ids_follow_the_wire_enum() -> None:
    assert to_object_class(0) is ObjectClass.CAR and to_object_class(2) is ObjectClass.MOTORCYCLIST_CYCLIST_PEDESTRIAN
    with pytest.raises(ValueError, match="unknown category 'tree'"):
        class_id_for_name("tree")


def test_load_maps_boxes_and_classes(tmp_path: Path) -> None:
    root = write_coco(tmp_path / "set", [(gray_image(), [([1, 2, 11, 22], 1), ([5, 5, 9, 9], 3)]), (gray_image(), []),
                                         (gray_image(), [([0, 0, 0, 5], 2)])])  # fmt: skip
    images = load_coco(root)
    assert len(images) == 3 and images[0].path.is_file()
    np.testing.assert_allclose(images[0].xyxy, [[1, 2, 11, 22], [5, 5, 9, 9]])
    assert list(images[0].class_id) == [0, 2]
    assert len(images[1].xyxy) == 0
    assert len(images[2].xyxy) == 0  # zero-width box dropped
    assert images[0].ground_truth().xyxy.shape == (2, 4)


def test_annotation_file_in_annotations_folder(tmp_path: Path) -> None:
    root = write_coco(tmp_path / "set", [(gray_image(), [([1, 2, 11, 22], 1)])])
    (root / "annotations").mkdir()
    (root / "annotations.json").rename(root / "annotations" / "instances_val.json")
    assert find_annotation_file(root).name == "instances_val.json"
    assert load_coco(root)[0].path == root / "images" / "00000.png"


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda d: d["categories"].append({"id": 9, "name": "tree"}), "unknown category"),
        (lambda d: d["images"][0].update(file_name="missing.png"), "image file not found"),
        (lambda d: d["annotations"][0].pop("bbox"), "bad annotation"),
        (lambda d: d.pop("images"), "not a COCO detection file"),
    ],
)
def test_bad_sets_raise_dataset_error(tmp_path: Path, mutate, message: str) -> None:  # noqa: ANN001
    root = write_coco(tmp_path / "set", [(gray_image(), [([1, 2, 11, 22], 1)])])
    doc = json.loads((root / "annotations.json").read_text())
    mutate(doc)
    (root / "annotations.json").write_text(json.dumps(doc))
    with pytest.raises(DatasetError, match=message):
        load_coco(root)


def test_missing_and_ambiguous(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="not found"):
        load_coco(tmp_path / "nothing")
    (tmp_path / "a.json").write_text("{}")
    (tmp_path / "b.json").write_text("{}")
    with pytest.raises(DatasetError, match="several annotation files"):
        find_annotation_file(tmp_path)
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "annotations.json").write_text("not json")
    with pytest.raises(DatasetError, match="not a COCO detection file"):
        load_coco(tmp_path / "c")
