"""The paper's per-period indicators (§5.3, spec §9; defined in `lab.indicators`), accumulated
in place for the batch.

Reinforcement: mean φ over the steps of the period. Energy: mean energy. Collisions: % of steps
with BUMP. Distance: every `window` steps the diagonal of the axis-aligned bounding box of the
positions visited in those steps; the indicator is the mean diagonal over the period, in mm and in
the paper's unit (spec §3.2-3, D2).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# Accumulator columns.
A_PHI, A_ENERGY, A_BUMPS, A_DIAG, A_WINDOWS, A_X0, A_X1, A_Y0, A_Y1, A_STEPS = range(10)
N_ACC = 10


@njit(cache=True)
def record_step(
    acc: np.ndarray,
    phi: np.ndarray,
    energy: np.ndarray,
    bump: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    window_end: bool,
) -> None:
    """Add one step of every trial to its accumulators."""
    for i in range(acc.shape[0]):
        a = acc[i]
        a[A_PHI] += phi[i]
        a[A_ENERGY] += energy[i]
        if bump[i]:
            a[A_BUMPS] += 1.0
        a[A_STEPS] += 1.0
        a[A_X0] = min(a[A_X0], x[i])
        a[A_X1] = max(a[A_X1], x[i])
        a[A_Y0] = min(a[A_Y0], y[i])
        a[A_Y1] = max(a[A_Y1], y[i])
        if window_end:
            a[A_DIAG] += math.hypot(a[A_X1] - a[A_X0], a[A_Y1] - a[A_Y0])
            a[A_WINDOWS] += 1.0
            a[A_X0], a[A_X1], a[A_Y0], a[A_Y1] = 1e300, -1e300, 1e300, -1e300


def new_accumulators(n: int) -> np.ndarray:
    acc = np.zeros((n, N_ACC))
    reset(acc)
    return acc


def reset(acc: np.ndarray) -> None:
    acc[:] = 0.0
    acc[:, A_X0] = acc[:, A_Y0] = 1e300
    acc[:, A_X1] = acc[:, A_Y1] = -1e300


def period_values(acc: np.ndarray, i: int, distance_unit_mm: float) -> dict[str, float]:
    """Trial i's indicators for the period just accumulated."""
    a = acc[i]
    steps = a[A_STEPS]
    diag = a[A_DIAG] / a[A_WINDOWS] if a[A_WINDOWS] else 0.0
    return {
        "reinforcement": float(a[A_PHI] / steps),
        "energy": float(a[A_ENERGY] / steps),
        "distance": float(diag / distance_unit_mm),
        "distance_mm": float(diag),
        "collisions": float(100.0 * a[A_BUMPS] / steps),
    }
