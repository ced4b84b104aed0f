import math

import pytest
from pydantic import ValidationError

from msight_cli.bench_contracts import sample_list
from msight_shared.contracts import DetectedObject, ObjectClass, Prediction, VehicleList


def _obj(**over):
    base = dict(track_id=7, object_class="car", lat_deg=42.2294, lon_deg=-83.739, x_m=1.0, y_m=2.0,
                cov_enu_m2=(0.1, 0.0, 0.1))  # fmt: skip
    base.update(over)
    return DetectedObject(**base)


def test_round_trip_is_lossless():
    vl = sample_list(50)
    back = VehicleList.from_wire(vl.to_wire())
    assert back == vl
    assert back.objects[3].prediction is not None and len(back.objects[3].prediction.mean_enu_m) == 5


def test_optional_fields_are_omitted_on_the_wire():
    wire = VehicleList(site_id="s1", seq=0, capture_time_ns=1, perception_done_ns=1, publish_time_ns=1,
                       objects=[_obj()]).to_wire()  # fmt: skip
    assert b"heading_deg" not in wire and b"prediction" not in wire
    assert VehicleList.from_wire(wire).objects[0].heading_deg is None


@pytest.mark.parametrize(
    "override, fragment",
    [
        ({"x_m": math.nan}, "x_m"),
        ({"y_m": math.inf}, "y_m"),
        ({"heading_deg": 360.0}, "heading_deg"),
        ({"speed_mps": -1.0}, "speed_mps"),
        ({"object_class": "bicycle"}, "object_class"),
        ({"cov_enu_m2": (0.1, 0.5, 0.1)}, "positive semi-definite"),
        ({"lat_deg": 91.0}, "lat_deg"),
        ({"track_id": -1}, "track_id"),
        # Finite, but past what consumers can scale or store (float32 columns, V2X units).
        ({"x_m": 1e308}, "x_m"),
        ({"cov_enu_m2": (1e300, 0.0, 1e300)}, "cov_enu_m2"),
    ],
)
def test_bad_objects_are_rejected(override, fragment):
    with pytest.raises(ValidationError, match=fragment):
        _obj(**override)


@pytest.mark.parametrize(
    "payload",
    [
        b"",
        b"not json",
        b'{"schema_version":2,"site_id":"s","seq":0,"capture_time_ns":0,"perception_done_ns":0,"publish_time_ns":0}',
        b'{"schema_version":1,"site_id":"s","seq":0,"capture_time_ns":0,"perception_done_ns":0}',
        b'{"schema_version":1,"site_id":"s/x","seq":0,"capture_time_ns":0,"perception_done_ns":0,"publish_time_ns":0}',
        b'{"schema_version":1,"site_id":"s","seq":0,"capture_time_ns":5,"perception_done_ns":4,"publish_time_ns":6}',
        b'{"schema_version":1,"site_id":"s","seq":0,"capture_time_ns":0,"perception_done_ns":0,"publish_time_ns":0,"extra":1}',
        b'{"schema_version":1,"site_id":"s","seq":0,"capture_time_ns":0,"perception_done_ns":0,"publish_time_ns":0,'
        b'"objects":[{"track_id":1,"object_class":"car","lat_deg":42,"lon_deg":-83,"x_m":NaN,"y_m":0,"cov_enu_m2":[0,0,0]}]}',
        # Strict JSON: numbers are numbers, integers integers (lax parsing took these).
        b'{"schema_version":1,"site_id":"s","seq":"7","capture_time_ns":0,"perception_done_ns":0,"publish_time_ns":0}',
        b'{"schema_version":1,"site_id":"s","seq":7.0,"capture_time_ns":0,"perception_done_ns":0,"publish_time_ns":0}',
    ],
)
def test_bad_wire_payloads_raise_validation_error(payload):
    with pytest.raises(ValidationError):
        VehicleList.from_wire(payload)


def test_an_integer_is_taken_for_a_float_on_the_wire():
    wire = b'{"schema_version":1,"site_id":"s","seq":7,"capture_time_ns":0,"perception_done_ns":0,"publish_time_ns":0,' \
        b'"objects":[{"track_id":1,"object_class":"car","lat_deg":42,"lon_deg":-83,"x_m":3,"y_m":0,"cov_enu_m2":[1,0,1]}]}'
    obj = VehicleList.from_wire(wire).objects[0]
    assert obj.x_m == 3.0 and isinstance(obj.x_m, float)


def test_prediction_needs_five_steps():
    with pytest.raises(ValidationError):
        Prediction(mean_enu_m=[(0, 0)] * 4, var_enu_m2=[(1, 1)] * 4)


def test_models_are_immutable():
    o = _obj()
    with pytest.raises(ValidationError):
        o.x_m = 3.0  # type: ignore[misc]
    assert o.object_class is ObjectClass.CAR
