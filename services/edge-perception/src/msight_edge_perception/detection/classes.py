"""The paper's three detection classes and how dataset category names map onto them.

Class ids are the index in :data:`CLASS_NAMES`, which follows ``msight_shared.contracts.ObjectClass``
so that a detection's class id converts to the wire enum without a table.
"""

from __future__ import annotations

from msight_shared.contracts import ObjectClass

CLASS_NAMES: tuple[str, ...] = tuple(c.value for c in ObjectClass)
NUM_CLASSES = len(CLASS_NAMES)

# Dataset category names (lower case) accepted for each class id: the twin writes the enum values,
# other tools may write the paper's wording or the fine-grained name.
_ALIASES: dict[str, int] = {
    "car": 0,
    "truck_bus_trailer": 1, "truck/bus/trailer": 1, "truck": 1, "bus": 1, "trailer": 1,
    "motorcyclist_cyclist_pedestrian": 2, "motorcyclist/cyclist/pedestrian": 2, "motorcyclist": 2,
    "cyclist": 2, "pedestrian": 2, "person": 2, "vru": 2, "other": 2,
}  # fmt: skip


def class_id_for_name(name: str) -> int:
    """Class id of a dataset category name; ValueError names the accepted ones when unknown."""
    key = name.strip().lower()
    if key not in _ALIASES:
        raise ValueError(f"unknown category {name!r}: expected one of {sorted(_ALIASES)}")
    return _ALIASES[key]


def to_object_class(class_id: int) -> ObjectClass:
    """The wire enum of a class id (IndexError when out of range)."""
    return list(ObjectClass)[class_id]
