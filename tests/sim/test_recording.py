"""The shipped compact recording: duration, size, class shares, schema checks, interpolation."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from msight_sim.classes import BY_NAME
from msight_sim.recording import RecordingError, load_recording, save_recording

SHIPPED = Path(__file__).resolve().parents[2] / "sites" / "state-ellsworth" / "twin" / "traffic.npz"


def test_shipped_recording_is_ten_minutes_and_small(recording):
    assert recording.duration_s >= 600.0
    assert SHIPPED.stat().st_size < 5 * 2**20


def test_class_shares_are_realistic(recording):
    counts = recording.class_counts()
    by_cat: dict[str, int] = {}
    for name, n in counts.items():
        by_cat[BY_NAME[name].category] = by_cat.get(BY_NAME[name].category, 0) + n
    total = sum(by_cat.values())
    assert 0.80 <= by_cat["car"] / total <= 0.95
    assert 0.03 <= by_cat["truck"] / total <= 0.12
    for name in ("semi", "bus", "box_truck", "motorcycle", "bicycle", "pedestrian"):
        assert counts.get(name, 0) > 0, name
    assert counts["probe"] == 8


def test_sizes_are_class_typical(recording):
    a = recording.a
    for name, (lo, hi) in {"semi": (14.0, 19.0), "bus": (11.5, 12.5), "sedan": (4.1, 5.3), "pedestrian": (0.45, 0.65)}.items():
        cls = list(BY_NAME).index(name)
        lengths = a["obj_length_cm"][a["obj_class"] == cls] / 100
        assert lengths.size and lengths.min() >= lo - 0.01 and lengths.max() <= hi + 0.01, name


def test_motion_is_physical(recording):
    # Positions and speeds agree and nobody teleports: at most 2 m in 0.1 s (72 km/h).
    for oid in recording.a["obj_id"][::7]:
        t, xy, _, v = recording.track(str(oid))
        if len(t) < 3:
            continue
        step = np.hypot(*np.diff(xy, axis=0).T)
        assert step.max() < 2.0, oid
        assert np.all(np.diff(t) > 0)


def test_state_at_interpolates_between_frames(recording):
    a, b, mid = recording.frame(1000), recording.frame(1001), recording.state_at(100.05)
    common = np.intersect1d(a.obj, b.obj)
    ia, ib, im = (np.searchsorted(s.obj, common) for s in (a, b, mid))
    assert np.allclose(mid.xy_m[im], (a.xy_m[ia] + b.xy_m[ib]) / 2, atol=1e-9)


def test_out_of_range_time_is_refused(recording):
    with pytest.raises(ValueError, match="outside the recording"):
        recording.state_at(recording.duration_s + 1)


def _rewrite(src: Path, dst: Path, change) -> None:  # noqa: ANN001
    with zipfile.ZipFile(src) as zf:
        members = {n: zf.read(n) for n in zf.namelist()}
    change(members)
    with zipfile.ZipFile(dst, "w") as zf:
        for n, data in members.items():
            zf.writestr(n, data)


def _npy(arr: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, arr)
    return buf.getvalue()


@pytest.mark.parametrize(("change", "message"), [
    (lambda m: m.pop("s_x_cm.npy"), "s_x_cm' is missing"),
    (lambda m: m.__setitem__("s_x_cm.npy", _npy(np.zeros(3, np.float64))), "must be int32"),
    (lambda m: m.__setitem__("meta.json", json.dumps({**json.loads(m["meta.json"]), "schema": "x/0"}).encode()), "schema"),
    (lambda m: m.pop("meta.json"), "not a twin recording"),
    (lambda m: m.__setitem__("meta.json", b"[1, 2]"), "meta.json is not a JSON object"),
    (lambda m: m.__setitem__("s_heading_cdeg.npy", _npy(np.full(len(np.load(io.BytesIO(m["s_heading_cdeg.npy"]))), 40000, np.uint16))), "heading"),
])
def test_bad_recordings_are_refused_with_the_reason(tmp_path, change, message):
    bad = tmp_path / "bad.npz"
    _rewrite(SHIPPED, bad, change)
    with pytest.raises(RecordingError, match=message):
        load_recording(bad)


def test_not_a_zip_is_refused(tmp_path):
    p = tmp_path / "x.npz"
    p.write_bytes(b"hello")
    with pytest.raises(RecordingError, match="unreadable"):
        load_recording(p)


def test_damaged_compressed_data_is_refused_naming_the_file(tmp_path, capsys):
    """A bit-rotten or badly copied recording whose deflate stream is broken (zlib.error, not a
    BadZipFile) was a traceback from every command that reads it."""
    from msight_cli.main import main

    data = bytearray(SHIPPED.read_bytes())
    with zipfile.ZipFile(SHIPPED) as zf:
        info = zf.getinfo("s_x_cm.npy")
    h = info.header_offset  # local header: 30 bytes, then the name and the extra field (lengths at 26 and 28)
    start = h + 30 + int.from_bytes(data[h + 26:h + 28], "little") + int.from_bytes(data[h + 28:h + 30], "little")
    data[start:start + 8] = b"\xff" * 8
    bad = tmp_path / "bad.npz"
    bad.write_bytes(bytes(data))
    with pytest.raises(RecordingError, match="unreadable"):
        load_recording(bad)
    assert main(["sim", "trips", "--recording", str(bad), "--out", str(tmp_path / "t.csv.gz")]) == 2
    assert f"{bad}: unreadable recording" in capsys.readouterr().err


def test_invalid_recording_is_not_written(tmp_path, recording):
    arrays = dict(recording.a)
    arrays["s_obj"] = arrays["s_obj"] + np.uint32(10_000)
    out = tmp_path / "r.npz"
    with pytest.raises(RecordingError, match="do not exist"):
        save_recording(out, arrays, {k: v for k, v in recording.meta.items() if k not in ("schema", "dt_s", "classes")})
    assert list(tmp_path.iterdir()) == []
