"""The paper's per-period indicators (§5.3, spec §9), accumulated in place for the batch.

Reinforcement: mean φ over the steps of the period. Energy: mean energy. Collisions: % of steps
with BUMP. Distance: every `window` steps the diagonal of the axis-aligned bounding box of the
positions visited in those steps; the indicator is the mean diagonal over the period, in mm and in
the paper's unit (spec §3.2-3, D2).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from agent.spec import ControllerSpec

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


RANGE_TOLERANCE = 1e-9
"""Slack on the bounds below for the rounding of a period mean."""


def reinforcement_bound(controller: ControllerSpec | None) -> float:
    """The largest |φ| of Eq. 1 under a controller's goal system, so the largest |mean φ| of a
    period: |r_s| ≤ 1, each variable of H adds at most max|c_t|·w_h and c_p·|r_p|·w_h with
    |r_p| ≤ 1; EB's φ is ± the dominant emotion's intensity, in [−1, 1]. Without a controller,
    the bound the spec's field limits allow."""
    if controller is None:
        return 10.0 + 3 * (10.0 + 10.0)  # c_s ≤ 10, |c_t| ≤ 10, c_p ≤ 10, three w_h ≤ 1
    g = controller.goal
    if g.model == "eb":
        return 1.0
    c_t = max(
        abs(g.c_t_to_target),
        abs(g.c_t_to_danger),
        abs(g.c_t_target_to_recovery),
        abs(g.c_t_danger_to_recovery),
    )
    return g.c_s + (c_t + g.c_p) * sum(g.weights())


def indicator_ranges(controller: ControllerSpec | None) -> dict[str, tuple[float, float]]:
    """The closed range of each stored indicator: what import, `alec report` and `alec compare`
    accept (energy is a fraction, collisions a percentage of steps, distances are lengths)."""
    phi = reinforcement_bound(controller) + RANGE_TOLERANCE
    return {
        "reinforcement": (-phi, phi),
        "energy": (0.0, 1.0 + RANGE_TOLERANCE),
        "distance": (0.0, math.inf),
        "distance_mm": (0.0, math.inf),
        "collisions": (0.0, 100.0 + RANGE_TOLERANCE),
    }


def out_of_range(name: str, value: float, ranges: dict[str, tuple[float, float]]) -> str | None:
    """Why `value` cannot be indicator `name`, or None (unknown indicators are not checked)."""
    lo, hi = ranges.get(name, (-math.inf, math.inf))
    if lo <= value <= hi:
        return None
    low = lo + RANGE_TOLERANCE if lo < 0 else lo
    upper = "" if math.isinf(hi) else f" to {hi - RANGE_TOLERANCE:g}"
    return f"{value:g} is outside the range of {name} ({low:g}{upper or ' or more'})"
