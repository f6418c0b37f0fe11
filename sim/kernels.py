"""The per-robot arithmetic of the world, compiled with numba and run for the whole batch.

Each kernel loops over the trials of a batch and touches only trial i's slice of every array, so a
trial's numbers never depend on the other trials (batch invariance). `sim/reference.py` holds a
plain-Python twin of the sensor model for tests.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sim.khepera import (
    P_AMP_NOISE_STEPS,
    P_AVAILABILITY_RADIUS,
    P_BASE_USE,
    P_BUMP_MARGIN,
    P_CLEAN_GAP,
    P_CONTACT_MARGIN,
    P_DIR_NOISE_STEPS,
    P_FACING_COS,
    P_FRONTAL_COS,
    P_GAIN,
    P_LIGHT_APERTURE,
    P_LIGHT_DARK,
    P_LIGHT_FLOOR,
    P_LIGHT_GAIN,
    P_LIGHT_NOISE_DIV,
    P_LIGHT_RANGE,
    P_MAX_SPEED,
    P_MM_PER_UNIT,
    P_MOTOR_USE,
    P_NEW_HIT,
    P_PIXEL_MM,
    P_PROX_FLOOR,
    P_PROX_NOISE_STEPS,
    P_RADIUS,
    P_REAR_THRESHOLD,
    P_RECOVERY_STEPS,
    P_RELEASE_RADIUS,
    P_RELEASE_WINDOW,
    P_RELEASES,
    P_SIDE_PUSH,
    P_WHEEL_BASE,
    PROBE_DISC_AHEAD,
    PROBE_SX,
    PROBE_SY,
    PROBE_VALUE,
    SENSOR_COS,
    SENSOR_POSES,
    SENSOR_RADIUS,
    SENSOR_SIN,
)
from sim.rng import STREAM_SIM, rnd, rnd_local

# Source state columns (per trial × source), see `sources_step`.
SRC_ON, SRC_WINDOW, SRC_RELEASES, SRC_RECOVER = 0, 1, 2, 3


@njit(cache=True, inline="always")
def wrap_angle(a: float) -> float:
    """a in (−π, π]."""
    return a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))


@njit(cache=True)
def nearest_obstacle(
    x: float, y: float, rects: np.ndarray, radius: float
) -> tuple[float, float, float]:
    """(edge gap, dx, dy): the distance from the body edge (centre (x, y), radius) to the nearest
    obstacle, mm, negative when the body overlaps one; and the vector from the centre to the
    nearest obstacle point ((0, 0) when the centre is inside an obstacle)."""
    best, bx, by = 1e300, 0.0, 0.0
    for m in range(rects.shape[0]):
        qx = min(max(x, rects[m, 0]), rects[m, 2])  # the rectangle's point nearest the centre
        qy = min(max(y, rects[m, 1]), rects[m, 3])
        d = math.sqrt((qx - x) * (qx - x) + (qy - y) * (qy - y))
        if d == 0.0:  # centre inside the rectangle: depth to its nearest side, negated
            d = -min(x - rects[m, 0], rects[m, 2] - x, y - rects[m, 1], rects[m, 3] - y)
        if d < best:
            best, bx, by = d, qx - x, qy - y
    return best - radius, bx, by


@njit(cache=True)
def nearest_gap(x: float, y: float, rects: np.ndarray, radius: float) -> float:
    """The edge gap of `nearest_obstacle` alone."""
    return nearest_obstacle(x, y, rects, radius)[0]


@njit(cache=True, inline="always")
def occupied(bitmap: np.ndarray, origin: np.ndarray, inv_pix: float, px: float, py: float) -> bool:
    """Is the bitmap pixel under (px, py) an obstacle? Outside the bitmap counts as one."""
    ix = int(math.floor((px - origin[0]) * inv_pix))
    iy = int(math.floor((py - origin[1]) * inv_pix))
    if ix < 0 or iy < 0 or iy >= bitmap.shape[0] or ix >= bitmap.shape[1]:
        return True
    return bitmap[iy, ix] != 0


@njit(cache=True, inline="always")
def proximity_value(
    sx: float,
    sy: float,
    hx: float,
    hy: float,
    here_q: int,
    skip_q: np.ndarray,
    bitmap: np.ndarray,
    origin: np.ndarray,
    pix: float,
    floor_noise: int,
    steps: int,
    z: np.uint64,
) -> tuple[np.uint64, int]:
    """Michel's IRSensorDistanceValue at a sensor pose: 3 rays × 5 probes, value table, noise.

    (hx, hy) is the sensor's heading vector (cos θ, −sin θ) in Michel's Y-down frame. `here_q`
    is `clear_q` at the sensor's pixel (−1 outside the bitmap): a probe whose bound `skip_q` it
    exceeds cannot be in an obstacle pixel and is not looked at (with every probe skipped only
    the noise is drawn). `z` is the trial's STREAM_SIM state; returns (its next state, value)."""
    inv_pix = 1.0 / pix
    rx, ry = -hy, hx  # the sensor's right-hand side
    value = 0
    for ray in range(3):
        for k in range(5):
            if here_q > skip_q[ray, k]:
                continue  # free for sure, as a walk would find it
            fwd, lat = PROBE_SY[ray, k] * pix, PROBE_SX[ray, k] * pix
            if occupied(
                bitmap, origin, inv_pix, sx + fwd * hx + lat * rx, sy + fwd * hy + lat * ry
            ):
                value += PROBE_VALUE[ray, k]
                break
    return proximity_noise(value, floor_noise, steps, z)


@njit(cache=True, inline="always")
def proximity_noise(
    value: int, floor_noise: int, steps: int, z: np.uint64
) -> tuple[np.uint64, int]:
    """Michel's noise on a proximity value: a floor of Rnd(floor_noise) under it, else ±10 %
    multiplicative. `z` is the trial's STREAM_SIM state; returns (its next state, value)."""
    if value < floor_noise:
        return rnd_local(z, floor_noise)
    if value > 1022:
        return z, 1023
    # [SRC] value·(0.90 + Rnd(2000)/10000): ±10 % multiplicative noise, truncated.
    z, r = rnd_local(z, steps)
    noisy = int(value * ((10000 - steps // 2) + r) / 10000.0)
    return z, min(noisy, 1023)


@njit(cache=True, inline="always")
def lamp_contribution(
    sx: float,
    sy: float,
    hx: float,
    hy: float,
    lx: float,
    ly: float,
    reach: float,
    cos_aperture: float,
    gain: float,
) -> float:
    """One lit lamp's drop of the ambient-light value at a sensor with heading vector (hx, hy)
    ([SRC] IRSensorLightValue: ⌊cos(1.5 θ)·d·450⌋ within ±60° and 250 mm: `reach`, the cosine
    of the aperture and `gain`, hoisted out of the sensor loop by the caller).

    cos θ comes from a dot product; cos(1.5 θ) = c·(4c² − 3) with c = cos(θ/2) =
    sqrt((1 + cos θ)/2) (half- and triple-angle identities), so no atan2 is needed."""
    dx, dy = lx - sx, ly - sy
    D = math.sqrt(dx * dx + dy * dy)
    d = (reach - D) / reach
    if d <= 0.0:
        return 0.0
    cos_t = (dx * hx + dy * hy) / D
    if cos_t <= cos_aperture:
        return 0.0
    c = math.sqrt(0.5 * (1.0 + cos_t))
    return math.floor(c * (4.0 * c * c - 3.0) * d * gain)


@njit(cache=True, inline="always")
def _clear_ahead(
    px: float,
    py: float,
    hx: float,
    hy: float,
    clear_q: np.ndarray,
    origin: np.ndarray,
    inv_pix: float,
    disc_q: int,
) -> bool:
    """Is the disc holding every probe of the sensor at (px, py), heading (hx, hy), free of
    obstacle pixels? (`PROBE_DISC_AHEAD`; outside the bitmap it is not known to be.)"""
    ix = int(math.floor((px - origin[0]) * inv_pix + PROBE_DISC_AHEAD * hx))
    iy = int(math.floor((py - origin[1]) * inv_pix + PROBE_DISC_AHEAD * hy))
    inside = 0 <= iy < clear_q.shape[0] and 0 <= ix < clear_q.shape[1]
    return inside and int(clear_q[iy, ix]) > disc_q


@njit(cache=True)
def sense_kernel(
    x: np.ndarray,
    y: np.ndarray,
    a: np.ndarray,
    bump: np.ndarray,
    cmd: np.ndarray,
    bitmap: np.ndarray,
    clear_q: np.ndarray,
    skip_q: np.ndarray,
    reach_q: int,
    disc_q: int,
    origin: np.ndarray,
    lamps: np.ndarray,
    src: np.ndarray,
    params: np.ndarray,
    rng: np.ndarray,
    prox: np.ndarray,
    light: np.ndarray,
    rear_lamp: np.ndarray,
    light_max: np.ndarray,
    prox_max: np.ndarray,
    visible: np.ndarray,
    energy: np.ndarray,
    avail: np.ndarray,
) -> None:
    """A step's sensing (spec §9.1 steps 1–2) in one compiled call: the sources react to last
    step's bump (`sources_step`), every robot reads all 16 sensor values at its current pose
    (Michel's InitSensors), and energy is used and gained (`energy_step`).

    prox (N, 8) and light (N, 8) are normalised to [0, 1] as spec §3.4: p = value/1023 and
    ℓ = clip((500 − value)/450, 0, 1). rear_lamp (N, L) is the noiseless normalised light each
    lamp alone gives the rear sensors (6, 7), which drives the energy gain (spec §3.5).
    `visible` (L,) is scratch space, preallocated by the caller (nothing is allocated per step).
    The draws of a robot are the ones Michel makes, in his order: per sensor the proximity
    noise, then the light noise."""
    dark, floor_, gain = params[P_LIGHT_DARK], params[P_LIGHT_FLOOR], params[P_LIGHT_GAIN]
    noise_div = params[P_LIGHT_NOISE_DIV]
    reach, cos_aperture = params[P_LIGHT_RANGE], math.cos(params[P_LIGHT_APERTURE])
    seen2 = (reach + SENSOR_RADIUS) ** 2
    pix = params[P_PIXEL_MM]
    inv_pix = 1.0 / pix
    floor_noise, steps = int(params[P_PROX_FLOOR]), int(params[P_PROX_NOISE_STEPS])
    L = lamps.shape[0]
    sources_step(x, y, a, bump, lamps, src, params)
    for i in range(x.shape[0]):
        z = rng[i, STREAM_SIM]  # the stream lives in a register for the robot's 16 draws
        ca, sa = math.cos(a[i]), math.sin(a[i])
        # Work that cannot change a value is skipped: lamps out of range of every sensor,
        # and the probe walk when every obstacle is beyond the probes' reach.
        for j in range(L):
            rear_lamp[i, j] = 0.0
            dx, dy = lamps[j, 0] - x[i], lamps[j, 1] - y[i]
            visible[j] = src[i, j, SRC_ON] != 0 and dx * dx + dy * dy < seen2
        for k in range(8):
            xs, ys = SENSOR_POSES[k, 0], SENSOR_POSES[k, 1]
            px = x[i] - ys * sa + xs * ca  # [SRC] x_c = X − y_s·sin α + x_s·cos α
            py = y[i] - ys * ca - xs * sa  # [SRC] y_c = Y − y_s·cos α − x_s·sin α
            hx = ca * SENSOR_COS[k] - sa * SENSOR_SIN[k]  # cos(α + α_s)
            hy = -(sa * SENSOR_COS[k] + ca * SENSOR_SIN[k])  # −sin(α + α_s)
            ix = int(math.floor((px - origin[0]) * inv_pix))
            iy = int(math.floor((py - origin[1]) * inv_pix))
            inside = 0 <= iy < clear_q.shape[0] and 0 <= ix < clear_q.shape[1]
            here = int(clear_q[iy, ix]) if inside else -1
            if here > reach_q or _clear_ahead(px, py, hx, hy, clear_q, origin, inv_pix, disc_q):
                # no probe can reach an obstacle: only the noise is drawn
                z, v = proximity_noise(0, floor_noise, steps, z)
            else:
                z, v = proximity_value(
                    px, py, hx, hy, here, skip_q, bitmap, origin, pix, floor_noise, steps, z
                )
            prox[i, k] = v / 1023.0
            value = dark
            for j in range(L):
                if not visible[j]:
                    continue
                c = lamp_contribution(
                    px, py, hx, hy, lamps[j, 0], lamps[j, 1], reach, cos_aperture, gain
                )
                value -= c
                if k >= 6:
                    rear_lamp[i, j] = max(rear_lamp[i, j], min(c / gain, 1.0))
            value = max(value, floor_)
            z, r = rnd_local(z, 200)
            if noise_div > 0.0:  # [SRC] value −= value·(Rnd(200) − 100)/2000, C truncation
                value -= float(int(value * (r - 100) / noise_div))
            light[i, k] = min(max((dark - value) / gain, 0.0), 1.0)
        rng[i, STREAM_SIM] = z
        light_max[i] = light[i].max()  # I_l (spec §3.4, D4)
        prox_max[i] = prox[i].max()  # I_o
    energy_step(x, y, cmd, rear_lamp, lamps, src, params, energy, avail)


@njit(cache=True)
def sources_step(
    x: np.ndarray,
    y: np.ndarray,
    a: np.ndarray,
    bump: np.ndarray,
    lamps: np.ndarray,
    src: np.ndarray,
    params: np.ndarray,
) -> None:
    """Start release windows on bumps near idle lit lamps; recover exhausted sources.

    src (N, L, 4) holds per source: lamp on, window steps left, releases left, recovery left.
    A window left at −1 (`release_needs_new_hit`) waits for a step without BUMP before the
    source takes a new hit."""
    radius2 = params[P_RELEASE_RADIUS] ** 2
    window = int(params[P_RELEASE_WINDOW])
    facing = params[P_FACING_COS]
    for i in range(x.shape[0]):
        for j in range(lamps.shape[0]):
            s = src[i, j]
            if s[SRC_ON] == 0:
                s[SRC_RECOVER] -= 1
                if s[SRC_RECOVER] <= 0:
                    s[SRC_ON] = 1
                    s[SRC_RELEASES] = int(params[P_RELEASES])
                    s[SRC_WINDOW] = 0
            elif s[SRC_WINDOW] < 0:
                if not bump[i]:
                    s[SRC_WINDOW] = 0  # the robot left the obstacle: the next hit counts
            elif s[SRC_WINDOW] == 0 and bump[i]:
                dx, dy = lamps[j, 0] - x[i], lamps[j, 1] - y[i]
                d2 = dx * dx + dy * dy
                # cos of the lamp's bearing off the heading (cos α, −sin α), Y down
                ahead = (dx * math.cos(a[i]) - dy * math.sin(a[i])) / max(math.sqrt(d2), 1e-12)
                if d2 <= radius2 and (facing <= -1.0 or ahead >= facing):
                    s[SRC_WINDOW] = window


@njit(cache=True)
def energy_step(
    x: np.ndarray,
    y: np.ndarray,
    cmd: np.ndarray,
    rear_lamp: np.ndarray,
    lamps: np.ndarray,
    src: np.ndarray,
    params: np.ndarray,
    energy: np.ndarray,
    avail: np.ndarray,
) -> None:
    """Consume energy for last step's motor command, gain it from releasing lamps seen by the
    rear sensors, then tick the release windows (spec §3.5: subtract, add, clip)."""
    base, motor = params[P_BASE_USE], params[P_MOTOR_USE]
    full = 2.0 * params[P_MAX_SPEED]
    g, thr = params[P_GAIN], params[P_REAR_THRESHOLD]
    avail_r2 = params[P_AVAILABILITY_RADIUS] ** 2
    recovery = int(params[P_RECOVERY_STEPS])
    rearm = -1 if params[P_NEW_HIT] != 0.0 else 0
    for i in range(x.shape[0]):
        e = energy[i] - (base + motor * (abs(cmd[i, 0]) + abs(cmd[i, 1])) / full)
        avail[i] = 0.0
        for j in range(lamps.shape[0]):
            s = src[i, j]
            if s[SRC_WINDOW] <= 0:
                continue
            e += g * max(0.0, rear_lamp[i, j] - thr) / (1.0 - thr)
            dx, dy = x[i] - lamps[j, 0], y[i] - lamps[j, 1]
            if dx * dx + dy * dy <= avail_r2:
                avail[i] = 1.0
            s[SRC_WINDOW] -= 1
            if s[SRC_WINDOW] == 0:
                s[SRC_WINDOW] = rearm
                s[SRC_RELEASES] -= 1
                if s[SRC_RELEASES] <= 0:  # exhausted: the lamp goes dark, a plain obstacle
                    s[SRC_ON] = 0
                    s[SRC_RECOVER] = recovery
        energy[i] = min(max(e, 0.0), 1.0)


@njit(cache=True)
def motion_kernel(
    x: np.ndarray,
    y: np.ndarray,
    a: np.ndarray,
    px: np.ndarray,
    py: np.ndarray,
    cmd: np.ndarray,
    params: np.ndarray,
    rng: np.ndarray,
    rects: np.ndarray,
    target: np.ndarray,
    contact: np.ndarray,
    near: np.ndarray,
) -> int:
    """Michel's SolveEffectors for every robot in free space; returns how many robots are left
    to pymunk.

    Per robot: the noisy step from the wheel speeds cmd (N, 2) = (v_L, v_R) — translation
    (v_R + v_L)·k along the mid-step heading with amplitude noise n1 (x), n2 (y) and rotation
    2k(v_R − v_L)·n3/wheel_base ([SRC]: α += δ; X += …cos α; Y −= …sin α; α += δ, so speed 10 is
    5 mm/step and a full spin 0.2 rad/step). The step is stored in `target` (per step). Robots
    whose travel could bring their edge within contact_margin of an obstacle are only flagged in
    `contact` and left to pymunk (`sim/physics.py`); the others move here. `near` (N, 5) holds
    `nearest_obstacle` at the pose (x, y) in its last two columns, as `after_move_kernel` left
    it; a pose changed since (a start, a restored checkpoint, a test) is looked up afresh."""
    k, base = params[P_MM_PER_UNIT], params[P_WHEEL_BASE]
    amp, drn = int(params[P_AMP_NOISE_STEPS]), int(params[P_DIR_NOISE_STEPS])
    margin = params[P_CONTACT_MARGIN]
    bump_margin, frontal = params[P_BUMP_MARGIN], params[P_FRONTAL_COS]
    n_contact = 0
    for i in range(x.shape[0]):
        px[i], py[i] = x[i], y[i]
        n1 = (1000 - amp // 2 + rnd(rng, i, STREAM_SIM, max(amp, 1))) / 1000.0
        n2 = (1000 - amp // 2 + rnd(rng, i, STREAM_SIM, max(amp, 1))) / 1000.0
        n3 = (1000 - drn // 2 + rnd(rng, i, STREAM_SIM, max(drn, 1))) / 1000.0
        vl, vr = cmd[i, 0], cmd[i, 1]
        w_t = 2.0 * k * (vr - vl) * n3 / base
        speed = k * (vr + vl)
        mid = a[i] + 0.5 * w_t
        dx, dy = speed * n1 * math.cos(mid), -speed * n2 * math.sin(mid)
        target[i, 0], target[i, 1], target[i, 2] = dx, dy, w_t
        if near[i, 3] == x[i] and near[i, 4] == y[i]:
            gap, ox, oy = near[i, 0], near[i, 1], near[i, 2]
        else:  # the pose was set from outside since the last move
            gap, ox, oy = nearest_obstacle(x[i], y[i], rects, params[P_RADIUS])
        travel = math.hypot(dx, dy)
        contact[i] = False
        if gap < bump_margin and travel > 0.0 and dx * ox + dy * oy > 0.0:
            # [SRC TestCollision] a frontal or rear hit reverts the whole step: no slide, no turn
            c = (ox * math.cos(a[i]) - oy * math.sin(a[i])) / max(math.hypot(ox, oy), 1e-12)
            if abs(c) >= frontal:
                continue
        # A spin on the spot cannot make a circle touch anything.
        contact[i] = travel > 0.0 and gap - travel <= margin
        n_contact += contact[i]
        if not contact[i]:
            x[i] += dx
            y[i] += dy
            a[i] += w_t
    return n_contact


@njit(cache=True)
def after_move_kernel(
    x: np.ndarray,
    y: np.ndarray,
    a: np.ndarray,
    px: np.ndarray,
    py: np.ndarray,
    rects: np.ndarray,
    params: np.ndarray,
    contact: np.ndarray,
    bump: np.ndarray,
    disp: np.ndarray,
    near: np.ndarray,
    dirty: np.ndarray,
) -> None:
    """BUMP (Michel's collision probes at 30 mm: the edge within bump_margin of an obstacle),
    Michel's push away from an obstacle beside the robot (`PhysicsSpec.side_push_mm`),
    displacement of the step and `near` (`nearest_obstacle` at the final pose, which the next
    step's motion reads), after every robot has moved; a pymunk step that ended clear of every
    wall leaves its space clean (no cached arbiter)."""
    radius, margin, clean = params[P_RADIUS], params[P_BUMP_MARGIN], params[P_CLEAN_GAP]
    push, frontal = params[P_SIDE_PUSH], params[P_FRONTAL_COS]
    for i in range(x.shape[0]):
        a[i] = wrap_angle(a[i])
        g, ox, oy = nearest_obstacle(x[i], y[i], rects, radius)
        bump[i] = g < margin
        norm = math.hypot(ox, oy)
        if bump[i] and push > 0.0 and norm > 0.0:
            c = (ox * math.cos(a[i]) - oy * math.sin(a[i])) / norm
            if abs(c) < frontal:  # beside the robot: [SRC TestCollision] shifted away, turned
                x[i] -= push * ox / norm
                y[i] -= push * oy / norm
                g, ox, oy = nearest_obstacle(x[i], y[i], rects, radius)
        near[i, 0], near[i, 1], near[i, 2], near[i, 3], near[i, 4] = g, ox, oy, x[i], y[i]
        disp[i] = math.hypot(x[i] - px[i], y[i] - py[i])
        if contact[i] and g > clean:
            dirty[i] = False


@njit(cache=True)
def start_pose(
    rects: np.ndarray,
    bitmap: np.ndarray,
    pockets: np.ndarray,
    origin: np.ndarray,
    width: float,
    height: float,
    clearance: float,
    params: np.ndarray,
    rng: np.ndarray,
    i: int,
    s: int,
) -> tuple[float, float, float]:
    """Michel's ChooseRandomPosition: uniform position, rejected while the centre or any of 8
    points at `clearance` is an obstacle pixel or the body touches an obstacle; uniform α.

    Also rejected: a centre in one of the `pockets` (compile_world), the free space the robot
    could never leave. The test comes last, so every start it does not reject is drawn exactly
    as before."""
    pix, radius = params[P_PIXEL_MM], params[P_RADIUS]
    while True:
        x = radius + (width - 2 * radius) * (rnd(rng, i, s, 1 << 15) / 32768.0)
        y = radius + (height - 2 * radius) * (rnd(rng, i, s, 1 << 15) / 32768.0)
        ok = nearest_gap(x, y, rects, radius) > params[P_CONTACT_MARGIN]
        for q in range(9):
            if not ok:
                break
            ang = q * math.pi / 4
            r = 0.0 if q == 8 else clearance
            ok = not occupied(
                bitmap, origin, 1.0 / pix, x + r * math.cos(ang), y + r * math.sin(ang)
            )
        if ok and not occupied(pockets, origin, 1.0 / pix, x, y):
            a = 2.0 * math.pi * rnd(rng, i, s, 1 << 15) / 32768.0
            return x, y, a


def wrap_angle_array(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to (−π, π] (numpy, for tests and analysis)."""
    return a - 2.0 * np.pi * np.floor((a + np.pi) / (2.0 * np.pi))
