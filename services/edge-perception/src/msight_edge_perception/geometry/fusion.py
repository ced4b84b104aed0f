"""Multi-camera fusion: each camera keeps its region of interest, duplicates near borders merge.

The paper keeps each camera's detections inside its quarter and concatenates them. Near a border
that rule doubles a vehicle (each camera's estimate lands on its own side) or drops it (each lands
on the other side), so a crossing vehicle flickers. Here:

1. each camera keeps its valid detections inside its region grown by ``margin_m`` (a band across
   the border, where both cameras may see the vehicle);
2. detections of different cameras closer than ``gate_m`` (ground metres; same class when
   ``same_class``) are merged greedily, nearest pairs first, never two of one camera in a group,
   every two members of a group within ``gate_m`` of each other;
3. a group is kept if one of its members is inside its own camera's region; a group made only of
   band detections is kept unless a kept group lies within ``2 * gate_m`` (the owner camera saw
   it, just not close enough to gate): it covers the owner camera missing the vehicle;
4. a merged position is the information-weighted mean (covariances from ``localize.py``); a band
   detection's information is tapered linearly from full at its region's border to zero at the
   band's outer edge, so the hand-over between cameras is continuous, not a jump of the two
   cameras' disagreement when a second camera starts to count.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from msight_shared.camera import BoolArray, FloatArray

Polygon = FloatArray  # (K, 2) ENU metres


@dataclass(frozen=True)
class CameraDetections:
    """One camera's localized detections in one frame: positions, covariances, class, confidence."""

    enu_m: FloatArray  # (N, 2)
    cov_enu_m2: FloatArray  # (N, 3) var_e, cov_en, var_n
    class_id: np.ndarray  # (N,) int
    confidence: FloatArray  # (N,)
    valid: BoolArray | None = None  # (N,); None: all valid

    def __post_init__(self) -> None:
        n = self.enu_m.shape[0] if self.enu_m.ndim == 2 else -1
        checks = {
            "enu_m": (self.enu_m.shape, (n, 2)),
            "cov_enu_m2": (self.cov_enu_m2.shape, (n, 3)),
            "class_id": (np.shape(self.class_id), (n,)),
            "confidence": (np.shape(self.confidence), (n,)),
        }
        if self.valid is not None:
            checks["valid"] = (np.shape(self.valid), (n,))
        bad = {k: v for k, v in checks.items() if v[0] != v[1]}
        if bad:
            raise ValueError("CameraDetections shapes: " + ", ".join(f"{k} got {g}, expected {e}" for k, (g, e) in bad.items()))

    def __len__(self) -> int:
        return int(self.enu_m.shape[0])

    @classmethod
    def empty(cls) -> CameraDetections:
        return cls(np.zeros((0, 2)), np.zeros((0, 3)), np.zeros(0, dtype=int), np.zeros(0))

    def valid_mask(self) -> BoolArray:
        ok = np.isfinite(self.enu_m).all(axis=1) & np.isfinite(self.cov_enu_m2).all(axis=1)
        return ok if self.valid is None else ok & np.asarray(self.valid, dtype=bool)

    def take(self, idx: np.ndarray) -> CameraDetections:
        """The rows ``idx`` (indices or a boolean mask)."""
        return CameraDetections(self.enu_m[idx], self.cov_enu_m2[idx], np.asarray(self.class_id)[idx], self.confidence[idx],
                                None if self.valid is None else np.asarray(self.valid)[idx])  # fmt: skip


@dataclass(frozen=True)
class FusedDetections:
    """Merged objects: positions, covariances, class, confidence, and where each came from.

    ``sources[i]`` lists the (camera_id, detection index) pairs merged into object i.
    """

    enu_m: FloatArray
    cov_enu_m2: FloatArray
    class_id: np.ndarray
    confidence: FloatArray
    sources: list[list[tuple[str, int]]] = field(default_factory=list)

    def __post_init__(self) -> None:
        n = self.enu_m.shape[0]
        if self.cov_enu_m2.shape != (n, 3) or np.shape(self.class_id) != (n,) or np.shape(self.confidence) != (n,) or len(self.sources) != n:
            raise ValueError("FusedDetections arrays and sources must all have one row per object")

    def __len__(self) -> int:
        return int(self.enu_m.shape[0])

    @classmethod
    def empty(cls) -> FusedDetections:
        return cls(np.zeros((0, 2)), np.zeros((0, 3)), np.zeros(0, dtype=int), np.zeros(0), [])

    @classmethod
    def from_sources(cls, per_camera: Mapping[str, CameraDetections], picks: Sequence[tuple[str, int]]) -> FusedDetections:
        """One object per (camera, index) detection, as it is."""
        if not picks:
            return cls.empty()
        rows = [per_camera[c] for c, _ in picks]
        return cls(np.array([d.enu_m[i] for d, (_, i) in zip(rows, picks, strict=True)]).reshape(-1, 2),
                   np.array([d.cov_enu_m2[i] for d, (_, i) in zip(rows, picks, strict=True)]).reshape(-1, 3),
                   np.array([int(d.class_id[i]) for d, (_, i) in zip(rows, picks, strict=True)], dtype=int),
                   np.array([float(d.confidence[i]) for d, (_, i) in zip(rows, picks, strict=True)], dtype=float),
                   [[(c, int(i))] for c, i in picks])  # fmt: skip

    def take(self, idx: np.ndarray) -> FusedDetections:
        return FusedDetections(self.enu_m[idx], self.cov_enu_m2[idx], np.asarray(self.class_id)[idx],
                               np.asarray(self.confidence)[idx], [self.sources[i] for i in idx])  # fmt: skip

    def concat(self, other: FusedDetections) -> FusedDetections:
        if len(other) == 0:
            return self
        return FusedDetections(np.vstack([self.enu_m.reshape(-1, 2), other.enu_m]),
                               np.vstack([self.cov_enu_m2.reshape(-1, 3), other.cov_enu_m2]),
                               np.concatenate([np.asarray(self.class_id, dtype=int), np.asarray(other.class_id, dtype=int)]),
                               np.concatenate([np.asarray(self.confidence, dtype=float), np.asarray(other.confidence, dtype=float)]),
                               [*self.sources, *other.sources])  # fmt: skip


@dataclass(frozen=True)
class FusionSettings:
    """``margin_m``: how far past its border a camera still contributes (wider: more overlap to
    merge, but more far, poorly localized detections). ``gate_m``: largest distance between two
    cameras' estimates of one vehicle (wider: fewer doubles, but close vehicles may merge)."""

    margin_m: float = 4.0
    gate_m: float = 2.5
    same_class: bool = True


def _next_vertices(poly: Polygon) -> FloatArray:
    return np.concatenate((poly[1:], poly[:1]))


def points_in_polygon(pts: FloatArray, poly: Polygon) -> BoolArray:
    """Even-odd rule, vectorised over points (N, 2) and edges."""
    x, y = pts[:, 0:1], pts[:, 1:2]
    x0, y0 = poly[:, 0], poly[:, 1]
    nxt = _next_vertices(poly)  # np.roll, at a fraction of its per-call cost
    x1, y1 = nxt[:, 0], nxt[:, 1]
    crosses = (y0 > y) != (y1 > y)
    with np.errstate(invalid="ignore", divide="ignore"):
        xi = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return (np.count_nonzero(crosses & (x < xi), axis=1) % 2) == 1


def distance_to_polygon(pts: FloatArray, poly: Polygon) -> FloatArray:
    """Distance (m) from each point to the polygon's boundary."""
    a = poly[None, :, :]
    b = _next_vertices(poly)[None, :, :]
    p = pts[:, None, :]
    ab = b - a
    t = np.clip(((p - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-12), 0.0, 1.0)
    closest = a + t[..., None] * ab
    return np.sqrt(((p - closest) ** 2).sum(-1)).min(axis=1)


def _merge(members: list[tuple[int, int, float]], enu: list[FloatArray], cov: list[FloatArray]) -> tuple[FloatArray, FloatArray]:
    """Information-weighted mean of (camera, index, taper) members and its covariance.

    2x2 inverses in closed form: ``np.linalg.inv`` per member was most of ``fuse`` (a few
    microseconds of call overhead each, for a real frame's dozens of weak boxes)."""
    top = max(t for _, _, t in members)  # the best-placed member counts fully
    ia = ib = ic = ve_sum = vn_sum = 0.0  # information [[ia, ib], [ib, ic]] and information @ x
    for c, i, taper in members:
        ve, cen, vn = cov[c][i]
        ve, vn = ve + 1e-9, vn + 1e-9
        k = (taper / top) / (ve * vn - cen * cen)
        a, b, d = vn * k, -cen * k, ve * k  # inverse of [[ve, cen], [cen, vn]], weighted
        x, y = enu[c][i]
        ia, ib, ic = ia + a, ib + b, ic + d
        ve_sum += a * x + b * y
        vn_sum += b * x + d * y
    det = ia * ic - ib * ib
    pe, pen, pn = ic / det, -ib / det, ia / det
    return np.array([pe * ve_sum + pen * vn_sum, pen * ve_sum + pn * vn_sum]), np.array([pe, pen, pn])


def fuse(per_camera: dict[str, CameraDetections], rois: dict[str, Polygon], settings: FusionSettings | None = None) -> FusedDetections:
    """Merge the cameras' detections (see the module docstring for the rules)."""
    s = settings or FusionSettings()
    cams = sorted(per_camera)
    missing = [c for c in cams if c not in rois]
    if missing:
        raise KeyError(f"no region of interest for cameras {missing}")
    # Candidates: (camera index, detection index, core?, taper in (0, 1])
    cand: list[tuple[int, int, bool, float]] = []
    enu = [per_camera[c].enu_m for c in cams]
    cov = [per_camera[c].cov_enu_m2 for c in cams]
    for ci, c in enumerate(cams):
        det = per_camera[c]
        ok = det.valid_mask()
        if not ok.any():
            continue
        poly = np.asarray(rois[c], dtype=float)
        idx = np.nonzero(ok)[0]
        inside = points_in_polygon(det.enu_m[idx], poly)
        dist = distance_to_polygon(det.enu_m[idx], poly)
        near = inside | (dist <= s.margin_m)
        taper = np.where(inside, 1.0, np.clip(1.0 - dist / max(s.margin_m, 1e-6), 1e-3, 1.0))
        cand += [(ci, int(i), bool(c), float(t)) for i, c, k, t in zip(idx, inside, near, taper, strict=True) if k]
    if not cand:
        return FusedDetections.empty()
    pos = np.array([enu[c][i] for c, i, _, _ in cand])
    cls = np.array([per_camera[cams[c]].class_id[i] for c, i, _, _ in cand])
    camidx = np.array([c for c, _, _, _ in cand])
    d = np.sqrt(((pos[:, None, :] - pos[None, :, :]) ** 2).sum(-1))
    allowed = (camidx[:, None] != camidx[None, :]) & (d <= s.gate_m)
    if s.same_class:
        allowed &= cls[:, None] == cls[None, :]
    group = list(range(len(cand)))
    members: dict[int, set[int]] = {i: {i} for i in range(len(cand))}
    ii, jj = np.nonzero(np.triu(allowed, 1))
    for k in np.argsort(d[ii, jj], kind="stable"):
        a, b = group[ii[k]], group[jj[k]]
        if a == b:
            continue
        cams_a = {camidx[m] for m in members[a]}
        if any(camidx[m] in cams_a for m in members[b]):
            continue
        # Every pair within the gate, not just this one: a chain through a third camera's
        # estimate merged two queued vehicles up to 3 gates apart into one.
        if not allowed[np.ix_(sorted(members[a]), sorted(members[b]))].all():
            continue
        members[a] |= members.pop(b)
        for m in members[a]:
            group[m] = a
    groups = list(members.values())
    merged = [_merge([(cand[m][0], cand[m][1], cand[m][3]) for m in sorted(g)], enu, cov) for g in groups]
    core = np.array([any(cand[m][2] for m in g) for g in groups])
    centres = np.array([m[0] for m in merged])
    gcls = np.array([cls[min(g)] for g in groups])
    dist = np.sqrt(((centres[:, None, :] - centres[None, :, :]) ** 2).sum(-1))
    rival = core[None, :] & (dist <= 2.0 * s.gate_m)
    if s.same_class:
        rival &= gcls[:, None] == gcls[None, :]
    keep = core | ~rival.any(axis=1)
    out_groups = [sorted(g) for g, k in zip(groups, keep, strict=True) if k]
    out_merged = [m for m, k in zip(merged, keep, strict=True) if k]
    conf = [per_camera[cams[cand[m][0]]].confidence[cand[m][1]] for m in range(len(cand))]
    best = [max(g, key=lambda m: conf[m]) for g in out_groups]
    return FusedDetections(
        np.array([m[0] for m in out_merged]).reshape(-1, 2),
        np.array([m[1] for m in out_merged]).reshape(-1, 3),
        np.array([cls[b] for b in best], dtype=int),
        np.array([conf[b] for b in best], dtype=float),
        [[(cams[cand[m][0]], cand[m][1]) for m in g] for g in out_groups],
    )


def fuse_strict(per_camera: dict[str, CameraDetections], rois: dict[str, Polygon]) -> FusedDetections:
    """The paper's rule, for comparison: each camera's detections inside its region, concatenated."""
    pos, cov, cls, conf, src = [], [], [], [], []
    for c in sorted(per_camera):
        det = per_camera[c]
        ok = det.valid_mask()
        idx = np.nonzero(ok)[0]
        inside = points_in_polygon(det.enu_m[idx], np.asarray(rois[c], dtype=float)) if idx.size else np.zeros(0, bool)
        for i in idx[inside]:
            pos.append(det.enu_m[i])
            cov.append(det.cov_enu_m2[i])
            cls.append(det.class_id[i])
            conf.append(det.confidence[i])
            src.append([(c, int(i))])
    return FusedDetections(np.array(pos).reshape(-1, 2), np.array(cov).reshape(-1, 3), np.array(cls, dtype=int), np.array(conf, dtype=float), src)
