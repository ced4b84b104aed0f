"""Road-user classes of the twin: shares, sizes, SUMO parameters, body style and detector category.

The paper's detector has three categories: cars, trucks/trailers/buses, and other road users
(motorcyclists, cyclists, pedestrians). Fine classes keep sizes and body shapes realistic. Shares
are for a busy weekday afternoon on two suburban arterials (State St carries AATA buses; trucks
serve the commercial strip); sizes are typical US fleet values (length, width, height in metres:
mean, standard deviation, then hard limits).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CATEGORIES: tuple[str, ...] = ("car", "truck", "other")  # COCO category ids 1, 2, 3


@dataclass(frozen=True)
class RoadUserClass:
    name: str
    category: str
    vclass: str  # SUMO vClass ("pedestrian" ones are walked by the twin itself)
    share: float  # share of vehicles entering (pedestrians: per hour, see PEDESTRIANS_PER_HOUR)
    length_m: tuple[float, float, float, float]
    width_m: tuple[float, float, float, float]
    height_m: tuple[float, float, float, float]
    max_speed_mps: float
    accel_mps2: float
    decel_mps2: float

    @property
    def category_id(self) -> int:
        return CATEGORIES.index(self.category) + 1


CLASSES: tuple[RoadUserClass, ...] = (
    RoadUserClass("sedan", "car", "passenger", 0.44, (4.75, 0.25, 4.1, 5.3), (1.83, 0.05, 1.70, 1.95), (1.45, 0.04, 1.35, 1.55), 16.0, 2.6, 4.5),
    RoadUserClass("suv", "car", "passenger", 0.27, (4.80, 0.25, 4.3, 5.3), (1.93, 0.05, 1.80, 2.05), (1.75, 0.07, 1.60, 1.95), 16.0, 2.4, 4.5),
    RoadUserClass("pickup", "car", "passenger", 0.10, (5.70, 0.30, 5.2, 6.3), (2.02, 0.05, 1.90, 2.10), (1.92, 0.06, 1.80, 2.05), 16.0, 2.3, 4.5),
    RoadUserClass("van", "car", "delivery", 0.06, (5.20, 0.35, 4.8, 6.0), (2.00, 0.05, 1.90, 2.10), (1.95, 0.25, 1.70, 2.70), 15.0, 2.0, 4.5),
    RoadUserClass("box_truck", "truck", "truck", 0.035, (8.0, 1.0, 6.5, 10.0), (2.45, 0.03, 2.35, 2.55), (3.4, 0.25, 3.0, 3.9), 13.0, 1.3, 4.0),
    RoadUserClass("semi", "truck", "trailer", 0.025, (16.5, 1.0, 14.0, 19.0), (2.55, 0.02, 2.50, 2.60), (4.0, 0.1, 3.8, 4.1), 13.0, 1.0, 3.5),
    RoadUserClass("bus", "truck", "bus", 0.015, (12.2, 0.2, 11.5, 12.5), (2.55, 0.02, 2.50, 2.60), (3.2, 0.05, 3.1, 3.3), 12.0, 1.2, 4.0),
    RoadUserClass("motorcycle", "other", "motorcycle", 0.015, (2.15, 0.1, 1.9, 2.4), (0.80, 0.05, 0.70, 0.95), (1.40, 0.05, 1.30, 1.50), 16.0, 3.5, 6.0),
    RoadUserClass("bicycle", "other", "bicycle", 0.015, (1.80, 0.05, 1.65, 1.95), (0.60, 0.04, 0.50, 0.70), (1.70, 0.06, 1.55, 1.85), 5.5, 1.0, 3.0),
    RoadUserClass("pedestrian", "other", "pedestrian", 0.0, (0.55, 0.05, 0.45, 0.65), (0.60, 0.05, 0.50, 0.70), (1.70, 0.09, 1.50, 1.95), 1.6, 1.0, 1.0),
    RoadUserClass("probe", "car", "passenger", 0.0, (4.93, 0.0, 4.93, 4.93), (1.86, 0.0, 1.86, 1.86), (1.48, 0.0, 1.48, 1.48), 15.0, 2.5, 4.5),
)
BY_NAME: dict[str, RoadUserClass] = {c.name: c for c in CLASSES}
CLASS_NAMES: tuple[str, ...] = tuple(c.name for c in CLASSES)
PEDESTRIANS_PER_HOUR = 90  # crossing the four legs' crosswalks in total

# Typical US car colours (RGB) and how common they are.
CAR_COLOURS_RGB = np.array([[235, 235, 235], [25, 25, 28], [128, 130, 134], [190, 192, 196], [30, 50, 110],
                            [150, 20, 25], [70, 75, 80], [120, 95, 70], [40, 90, 50], [200, 170, 40]], np.uint8)  # fmt: skip
CAR_COLOUR_P = np.array([0.24, 0.22, 0.17, 0.14, 0.09, 0.08, 0.03, 0.01, 0.01, 0.01])


def sample_size(cls: RoadUserClass, rng: np.random.Generator) -> tuple[float, float, float]:
    """Length, width, height (m) drawn from the class's clipped normal distributions."""
    out = []
    for mean, sd, lo, hi in (cls.length_m, cls.width_m, cls.height_m):
        out.append(float(np.clip(rng.normal(mean, sd), lo, hi)) if sd > 0 else float(mean))
    return out[0], out[1], out[2]


def sample_colour(cls: RoadUserClass, rng: np.random.Generator) -> tuple[int, int, int]:
    """Body colour (RGB): the car palette for cars, fleet colours for trucks and buses."""
    if cls.name == "bus":
        return tuple(int(x) for x in rng.choice([[30, 70, 150], [235, 235, 235], [40, 120, 60]]))  # type: ignore[return-value]
    if cls.name in ("box_truck", "semi"):
        return tuple(int(x) for x in rng.choice([[240, 240, 240], [220, 220, 220], [200, 40, 30], [30, 60, 130], [250, 250, 250]]))  # type: ignore[return-value]
    if cls.name == "pedestrian":
        return tuple(int(x) for x in rng.integers(20, 230, 3))  # type: ignore[return-value]
    return tuple(int(x) for x in CAR_COLOURS_RGB[rng.choice(len(CAR_COLOUR_P), p=CAR_COLOUR_P)])  # type: ignore[return-value]
