"""The columnar SDSM path gives exactly what the per-object path gives: octets, clamps, objects."""

from __future__ import annotations

import json
import random
from pathlib import Path

import pytest

from msight_rsu_bridge import codec, fastuper, sdsm_columns
from msight_rsu_bridge.listener import decode_objects
from msight_rsu_bridge.quantize import CHI2_2DOF_95_SCALE, POSITION_CONFIDENCE_M, ClampCounter, position_confidence
from msight_rsu_bridge.sdsm import decode_sdsm
from msight_shared.geodesy import EnuFrame

from .conftest import ORIGIN, make_list, make_object, random_objects
from .test_sdsm import encoder

VECTORS = Path(__file__).resolve().parents[3] / "shared" / "v2x" / "test-vectors-decoded.json"


def per_object(monkeypatch: pytest.MonkeyPatch):
    """Turn the columnar encoder off for the duration of a ``with`` block."""

    def refuse(*args, **kwargs):
        raise fastuper.Unsupported("columnar path off for this comparison")

    ctx = monkeypatch.context()
    m = ctx.__enter__()
    m.setattr(sdsm_columns, "pack_objects", refuse)
    return ctx


def both_ways(monkeypatch: pytest.MonkeyPatch, vehicles, **kw):
    columnar = encoder(**kw)
    frames = columnar.encode(vehicles)
    ctx = per_object(monkeypatch)
    try:
        reference = encoder(**kw)
        reference_frames = reference.encode(vehicles)
    finally:
        ctx.__exit__(None, None, None)
    return frames, reference_frames, columnar, reference


def extreme_objects(frame: EnuFrame, seed: int) -> list:
    """Values that clamp or are unavailable: far offsets, huge covariances, missing sizes and motion."""
    rng = random.Random(seed)
    out = []
    for _ in range(40):
        var = rng.choice([0.0, 1e-6, 0.25, 1e5, 1e8])
        out.append(make_object(
            frame, rng.randrange(0, 2**32), rng.uniform(-4000, 4000), rng.uniform(-4000, 4000),
            object_class=rng.choice(["car", "truck_bus_trailer", "motorcyclist_cyclist_pedestrian"]),
            class_confidence=rng.choice([0.0, 0.004, 0.005, 0.995, 1.0, rng.random()]),
            heading_deg=rng.choice([None, 0.0, 359.9999, rng.uniform(0.0, 359.99)]),
            speed_mps=rng.choice([None, 0.0, 163.8, 0.01, rng.uniform(0.0, 60.0)]),
            length_m=rng.choice([None, 40.0, 0.001, rng.uniform(1.0, 20.0)]),
            width_m=rng.choice([None, 10.0, 0.004, rng.uniform(0.5, 3.0)]),
            cov_enu_m2=(var, 0.0, var * rng.random()),
        ))  # fmt: skip
    return out


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("max_bytes", [1200, 200, 5000])
def test_columnar_encoder_writes_the_per_object_octets(frame, monkeypatch, seed: int, max_bytes: int) -> None:
    rng = random.Random(seed)
    objects = random_objects(frame, rng.randrange(1, 180), seed, spread_m=rng.choice([150.0, 4000.0]))
    frames, reference_frames, columnar, reference = both_ways(monkeypatch, make_list(objects), max_bytes=max_bytes)
    assert frames == reference_frames
    assert columnar.clamps.snapshot() == reference.clamps.snapshot()
    assert columnar.oversize_objects == reference.oversize_objects


@pytest.mark.parametrize("seed", range(4))
def test_columnar_encoder_counts_the_same_clamps(frame, monkeypatch, seed: int) -> None:
    frames, reference_frames, columnar, reference = both_ways(monkeypatch, make_list(extreme_objects(frame, seed)))
    assert frames == reference_frames
    clamps = columnar.clamps.snapshot()
    assert clamps == reference.clamps.snapshot()
    assert clamps.get("offsetX", 0) + clamps.get("offsetY", 0) > 0 and clamps.get("posConfidence", 0) > 0


def test_uniform_lists_of_each_shape(frame, monkeypatch) -> None:
    for kw in ({}, {"object_class": "motorcyclist_cyclist_pedestrian"}, {"length_m": None}):
        objects = [make_object(frame, i, i * 1.5, -i * 0.5, **kw) for i in range(30)]
        frames, reference_frames, _, _ = both_ways(monkeypatch, make_list(objects))
        assert frames == reference_frames
        mid, type_name, inner = codec.decode_frame(frames[0])
        assert sdsm_columns.decode_objects(inner) == decode_sdsm(codec.decode_message(frames[0]).value)


def test_a_known_size_is_never_sent_as_zero(frame, monkeypatch) -> None:
    """VehicleWidth / VehicleLength 0 means "unavailable": a 4 mm width (or 1 mm length) rounded to
    0 cm told the vehicle the size is unknown although it was sent. It saturates at 1 cm, as in
    the Proxy-BSM, on both encoding paths."""
    objects = [make_object(frame, 1, 0, 0, width_m=0.004), make_object(frame, 2, 1, 1, length_m=0.001)]
    frames, reference_frames, columnar, reference = both_ways(monkeypatch, make_list(objects))
    assert frames == reference_frames
    sizes = [o["detObjOptData"][1]["size"] for o in codec.decode_message(frames[0]).value["objects"]]
    assert sizes == [{"width": 1, "length": 461}, {"width": 187, "length": 1}]
    assert columnar.clamps.snapshot() == reference.clamps.snapshot() == {"width": 1, "length": 1}
    assert [(o.width_m, o.length_m) for o in decode_objects(frames[0])[1]] == [(0.01, 4.61), (1.87, 0.01)]


def test_position_confidence_on_the_class_bounds() -> None:
    """The bounds are where np.hypot and math.hypot could disagree: those go the scalar way."""
    covs = []
    for _, bound in POSITION_CONFIDENCE_M:
        sigma = bound / CHI2_2DOF_95_SCALE
        for f in (1.0 - 1e-12, 1.0, 1.0 + 1e-12):
            covs.append((sigma * sigma * f, 0.0, sigma * sigma * f))
            covs.append((sigma * sigma * f, 0.0, 0.0))
    import numpy as np

    got = sdsm_columns._position_confidence(np.array(covs), ClampCounter())
    names = sdsm_columns.layout().enum_names["PositionConfidence"]
    assert [names[i] for i in got] == [position_confidence(c, ClampCounter()) for c in covs]


@pytest.mark.parametrize("seed", range(6))
def test_columnar_decoder_gives_the_per_object_objects(frame, seed: int) -> None:
    rng = random.Random(seed)
    objects = random_objects(frame, rng.randrange(1, 120), seed) + extreme_objects(frame, seed)[: rng.randrange(0, 20)]
    other = EnuFrame(ORIGIN[0] + 0.002, ORIGIN[1] - 0.001, 5.0)
    for f in encoder(max_bytes=rng.choice([300, 1200])).encode(make_list(objects)):
        mid, type_name, inner = codec.decode_frame(f)
        reference = codec.decode_message(f).value
        assert sdsm_columns.decode_objects(inner) == decode_sdsm(reference)
        assert sdsm_columns.decode_objects(inner, other) == decode_sdsm(reference, other)
        decoded, objs = decode_objects(f, frame=other)
        assert objs == decode_sdsm(reference, other)
        assert decoded.value == reference  # decoded on demand, the same dict


def test_other_senders_shapes_take_the_per_object_path() -> None:
    vectors = json.loads(VECTORS.read_text(encoding="utf-8"))
    sdsms = [v for v in vectors.values() if v["messageId"] == codec.SDSM_ID]
    assert sdsms, "the public vectors include SDSMs"
    for vector in sdsms:
        raw = bytes.fromhex(vector["uper_hex"])
        reference = codec.decode_message(raw).value
        _, objs = decode_objects(raw)
        assert objs == decode_sdsm(reference)


@pytest.mark.parametrize("seed", range(3))
def test_corrupted_msight_sdsms_agree_with_the_per_object_path(frame, seed: int) -> None:
    """Flipped bits and cut octets: both paths raise the codec error, or both give the same objects."""
    rng = random.Random(seed)
    objects = random_objects(frame, 25, seed)
    good = encoder().encode(make_list(objects))[0]
    for _ in range(300):
        data = bytearray(good)
        if rng.random() < 0.3:
            data = data[: rng.randrange(1, len(data))]
        else:
            for _ in range(rng.randrange(1, 4)):
                i = rng.randrange(len(data))
                data[i] ^= 1 << rng.randrange(8)
        payload = bytes(data)
        try:
            reference = codec.decode_message(payload)
            expected = decode_sdsm(reference.value) if reference.message_id == codec.SDSM_ID else None
        except codec.V2XCodecError:
            expected = "error"
        except (KeyError, TypeError, ValueError, IndexError):
            expected = "error"  # schema-valid but unusable: decode_objects turns it into the codec error
        try:
            decoded, got = decode_objects(payload)
            if decoded.message_id != codec.SDSM_ID:
                continue
        except codec.V2XCodecError:
            got = "error"
        assert got == expected
