"""Detection-to-track assignment: Hungarian algorithm on a cost matrix, then a gate.

Both functions return ``(matches (M, 2) [det, trk], unmatched_dets, unmatched_trks)`` as integer
arrays, the shape SORT uses, so the orchestrator never deals with scipy's conventions.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

IntArray = NDArray[np.int64]
Assignment = tuple[IntArray, IntArray, IntArray]


def _split(n_det: int, n_trk: int, rows: IntArray, cols: IntArray, keep: NDArray[np.bool_]) -> Assignment:
    matches = np.column_stack([rows[keep], cols[keep]]).astype(np.int64).reshape(-1, 2)
    return matches, _unmatched(n_det, matches[:, 0]), _unmatched(n_trk, matches[:, 1])


def _unmatched(n: int, matched: IntArray) -> IntArray:
    """0..n-1 without ``matched``, ascending (a mask: np.setdiff1d sorts, and costs 3x more here)."""
    free = np.ones(n, dtype=bool)
    free[matched] = False
    return np.flatnonzero(free).astype(np.int64)


def associate_iou(iou: NDArray[np.float64], iou_min: float) -> Assignment:
    """Maximise total IoU; a pair below ``iou_min`` is not a match (SORT's rule).

    Raising ``iou_min`` rejects more wrong pairs in dense traffic but drops true pairs when the
    localisation or the predicted position is off by a large part of a vehicle.
    """
    n_det, n_trk = iou.shape
    if n_det == 0 or n_trk == 0:
        return _split(n_det, n_trk, np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, bool))
    rows, cols = linear_sum_assignment(-iou)
    return _split(n_det, n_trk, rows, cols, iou[rows, cols] >= iou_min)


def associate_distance(dist_m: NDArray[np.float64], gate_m: float) -> Assignment:
    """Minimise total centre distance; pairs at or beyond ``gate_m`` are not matches."""
    n_det, n_trk = dist_m.shape
    if n_det == 0 or n_trk == 0:
        return _split(n_det, n_trk, np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, bool))
    cost = np.where(dist_m < gate_m, dist_m, gate_m * 1e3)
    rows, cols = linear_sum_assignment(cost)
    return _split(n_det, n_trk, rows, cols, dist_m[rows, cols] < gate_m)
