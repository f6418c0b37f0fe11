"""The three behaviours of spec §4.2, vectorised over the batch, with a scalar twin for tests.

Each maps one robot's normalised proximity p (8) and light ℓ (8) to wheel speeds (v_L, v_R).
They are unreliable on purpose (paper §5.2): seek light ignores obstacles and ends against the
lamp guards (that bump starts an energy release) or stuck behind a wall; wall following's high
front threshold lets it hit walls head-on and stay there.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from agent.spec import BehaviourSpec

AVOID, SEEK_LIGHT, WALL_FOLLOW = 0, 1, 2

_FIELDS = (
    "forward",
    "spin",
    "avoid_threshold",
    "avoid_still",
    "avoid_still_below",
    "light_seen",
    "seek_commit_light",
    "light_turn_inner",
    "wall_front",
    "wall_lost",
    "wall_far",
    "wall_near",
    "wall_search_inner",
    "wall_veer_inner",
)
"""BehaviourSpec fields in the order of the packed array (indices B_* below)."""
(
    B_FORWARD,
    B_SPIN,
    B_AVOID,
    B_AVOID_STILL,
    B_AVOID_STILL_BELOW,
    B_LIGHT_SEEN,
    B_SEEK_COMMIT,
    B_LIGHT_INNER,
    B_WALL_FRONT,
    B_WALL_LOST,
    B_WALL_FAR,
    B_WALL_NEAR,
    B_WALL_SEARCH,
    B_WALL_VEER,
) = range(len(_FIELDS))


def pack_behaviours(b: BehaviourSpec) -> np.ndarray:
    """BehaviourSpec as the float64 array the kernel reads (indices B_*)."""
    packed = {f: getattr(b, f) for f in _FIELDS if f != "avoid_still"}
    packed["avoid_still"] = 1.0 if b.avoid_clear == "still" else 0.0
    return np.array([packed[f] for f in _FIELDS], dtype=np.float64)


@njit(cache=True)
def _avoid(p: np.ndarray, q: np.ndarray) -> tuple[float, float]:
    left = max(p[0], p[1], p[2])
    right = max(p[3], p[4], p[5])
    if max(left, right) > q[B_AVOID]:
        if left >= right:
            return q[B_SPIN], -q[B_SPIN]  # obstacle on the left: spin right
        return -q[B_SPIN], q[B_SPIN]
    if q[B_AVOID_STILL] != 0.0 and max(left, right, p[6], p[7]) <= q[B_AVOID_STILL_BELOW]:
        return 0.0, 0.0  # clear all round: nothing left to avoid
    return q[B_FORWARD], q[B_FORWARD]


@njit(cache=True)
def _seek_light(p: np.ndarray, light: np.ndarray, q: np.ndarray) -> tuple[float, float]:
    k = 0
    for s in range(1, 8):
        if light[s] > light[k]:
            k = s
    if light[k] < q[B_SEEK_COMMIT] and max(p[0], p[1], p[2], p[3], p[4], p[5]) > q[B_AVOID]:
        return _avoid(p, q)  # far from any lamp: steer around obstacles
    f, spin, inner = q[B_FORWARD], q[B_SPIN], q[B_LIGHT_INNER]
    if light[k] < q[B_LIGHT_SEEN] or k == 2 or k == 3:
        return f, f  # straight at the light, or blind wander
    if k <= 1:
        return inner, f  # light on the left: turn left
    if k <= 5:
        return f, inner
    if k == 7:
        return -spin, spin  # back-left: spin left
    return spin, -spin


@njit(cache=True)
def _wall_follow(p: np.ndarray, q: np.ndarray) -> tuple[float, float]:
    front = max(p[2], p[3])
    side = max(p[4], p[5])
    f = q[B_FORWARD]
    if front > q[B_WALL_FRONT]:
        return -q[B_SPIN], q[B_SPIN]
    if side < q[B_WALL_LOST]:
        return f, q[B_WALL_SEARCH]
    if side < q[B_WALL_FAR]:
        return f, q[B_WALL_VEER]
    if side > q[B_WALL_NEAR]:
        return q[B_WALL_VEER], f
    return f, f


@njit(cache=True)
def behaviour_command(
    b: int, p: np.ndarray, light: np.ndarray, q: np.ndarray
) -> tuple[float, float]:
    """(v_L, v_R) of behaviour b for one robot."""
    if b == AVOID:
        return _avoid(p, q)
    if b == SEEK_LIGHT:
        return _seek_light(p, light, q)
    return _wall_follow(p, q)


@njit(cache=True)
def behaviours_kernel(
    behaviour: np.ndarray, prox: np.ndarray, light: np.ndarray, q: np.ndarray, cmd: np.ndarray
) -> None:
    """Wheel speeds of every robot of the batch from its current behaviour."""
    for i in range(behaviour.shape[0]):
        cmd[i, 0], cmd[i, 1] = behaviour_command(behaviour[i], prox[i], light[i], q)


def behaviour_reference(
    b: int, p: list[float], light: list[float], spec: BehaviourSpec
) -> tuple[float, float]:
    """Plain-Python statement of spec §4.2, the reference the kernel is tested against."""
    f, spin = float(spec.forward), float(spec.spin)
    if b == AVOID:
        left, right = max(p[0:3]), max(p[3:6])
        if max(left, right) > spec.avoid_threshold:
            return (spin, -spin) if left >= right else (-spin, spin)
        if spec.avoid_clear == "still" and max(p[0:8]) <= spec.avoid_still_below:
            return 0.0, 0.0
        return f, f
    if b == SEEK_LIGHT:
        k = max(range(8), key=lambda s: (light[s], -s))
        if light[k] < spec.seek_commit_light and max(p[0:6]) > spec.avoid_threshold:
            return behaviour_reference(AVOID, p, light, spec)
        if light[k] < spec.light_seen or k in (2, 3):
            return f, f
        inner = float(spec.light_turn_inner)
        return {
            0: (inner, f),
            1: (inner, f),
            4: (f, inner),
            5: (f, inner),
            6: (spin, -spin),
            7: (-spin, spin),
        }[k]
    front, side = max(p[2], p[3]), max(p[4], p[5])
    if front > spec.wall_front:
        return -spin, spin
    if side < spec.wall_lost:
        return f, float(spec.wall_search_inner)
    if side < spec.wall_far:
        return f, float(spec.wall_veer_inner)
    if side > spec.wall_near:
        return float(spec.wall_veer_inner), f
    return f, f
