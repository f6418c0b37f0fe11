"""Fixed facts of Michel's Khepera Simulator 2.0 (spec §2.2) and the world compiled to arrays.

These tables are read off the simulator's source [SRC: S2 `robot.h`, `robot.c`]; they are the
simulator's definition, not tunables, so they live here as constants with their source.
Everything tunable is a field of `sim.spec.WorldSpec`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.raster import label4, obstacle_distance
from sim.spec import WorldSpec

N_SENSORS = 8

# [SRC robot.h CreateRobot] IR sensor pose in the robot frame: x forward, y left (mm), heading.
SENSOR_POSES = np.array(
    [
        (9.5, 23.0, math.pi / 2),  # 0 left 90°
        (18.0, 17.5, math.pi / 4),  # 1 left 45°
        (24.5, 5.5, 0.0),  # 2 front-left
        (24.5, -5.5, 0.0),  # 3 front-right
        (18.0, -17.5, -math.pi / 4),  # 4 right 45°
        (9.5, -23.0, -math.pi / 2),  # 5 right 90°
        (-23.0, -9.5, math.pi),  # 6 back-right
        (-23.0, 9.5, math.pi),  # 7 back-left
    ],
    dtype=np.float64,
)

# [SRC robot.c IRSensorDistanceValue] three rays × five probe points, in pixels relative to the
# sensor (sx lateral, negative = left; sy forward), and each ray's value at its first hit.
PROBE_SX = np.array([[-2, -4, -5, -7, -9], [0, 0, 0, 0, 0], [2, 4, 5, 7, 9]], dtype=np.float64)
PROBE_SY = np.array([[2, 4, 8, 13, 20], [6, 10, 16, 22, 29], [2, 4, 8, 13, 20]], dtype=np.float64)
PROBE_VALUE = np.array(
    [[1023, 800, 600, 400, 60], [900, 750, 650, 160, 40], [1023, 800, 600, 400, 60]], dtype=np.int64
)

SENSOR_COS = np.cos(SENSOR_POSES[:, 2])
SENSOR_SIN = np.sin(SENSOR_POSES[:, 2])


PROBE_DIST = np.hypot(PROBE_SX, PROBE_SY)
"""Each probe point's distance from its sensor, in pixels."""


def probe_clearance(pixel_mm: float) -> float:
    """A sensor whose pixel centre is farther than this from every obstacle pixel centre sees
    none: no probe point (≤ the longest probe offset away) can fall into an obstacle pixel.

    The same bound holds probe by probe (`PROBE_DIST`·pixel_mm + the margin), which lets the
    sensor kernel skip the probes nearer than a sensor's clearance."""
    longest = float(PROBE_DIST.max()) * pixel_mm
    return longest + PROBE_MARGIN * pixel_mm


PROBE_MARGIN = 2.0 * math.sqrt(2.0)
"""Pixels of slack in `probe_clearance`: the sensor and the probe point may each lie up to half a
pixel diagonal from their pixel centres (√2), doubled against rounding at pixel boundaries."""


def _probe_disc() -> tuple[float, float]:
    """(ahead, radius), pixels: a disc centred `ahead` in front of a sensor that holds all its
    probe points (the smallest such disc on the sensor's axis, on a 0.1-pixel grid; any centre
    is sound, its radius is measured exactly)."""
    best = (0.0, math.inf)
    for ahead in np.arange(0.0, float(PROBE_SY.max()), 0.1):
        radius = float(np.hypot(PROBE_SX, PROBE_SY - ahead).max())
        if radius < best[1]:
            best = (float(ahead), radius)
    return best


PROBE_DISC_AHEAD, PROBE_DISC_RADIUS = _probe_disc()
"""A sensor sees no obstacle if the pixel `PROBE_DISC_AHEAD` pixels in front of it is farther than
`PROBE_DISC_RADIUS` + `PROBE_MARGIN` from every obstacle pixel: a test that, unlike
`probe_clearance` around the sensor itself, lets the sensors that face away from a near wall skip
their walk."""


SENSOR_RADIUS = float(np.hypot(SENSOR_POSES[:, 0], SENSOR_POSES[:, 1]).max())
"""Farthest a sensor sits from the robot centre, mm."""


@dataclass(frozen=True)
class CompiledWorld:
    """A `WorldSpec` turned into the arrays the kernels read. Built once per batch."""

    spec: WorldSpec
    rects: np.ndarray
    """(M, 4) obstacles x0, y0, x1, y1 in mm, outer walls included."""
    bitmap: np.ndarray
    """(H, W) uint8 obstacle bitmap at `pixel_mm` resolution (Michel's 2 mm pixels)."""
    clear_q: np.ndarray
    """(H, W) uint8 distance from each pixel centre to the nearest obstacle pixel centre, in
    quarter pixels rounded down and capped at 255 (lets the sensor kernel skip probe walks that
    cannot hit anything; a byte a pixel keeps the grid in cache, and rounding down only ever
    makes the kernel look at a probe it could have skipped)."""
    probe_skip_q: np.ndarray
    """(3, 5) int64: a probe of a sensor whose `clear_q` exceeds this cannot be in an obstacle
    pixel (`PROBE_DIST` + `PROBE_MARGIN`, in quarter pixels rounded down)."""
    probe_reach_q: int
    """A sensor whose `clear_q` exceeds this sees no obstacle at all (`probe_clearance`)."""
    probe_disc_q: int
    """A sensor whose `clear_q` `PROBE_DISC_AHEAD` in front of it exceeds this sees no obstacle."""
    origin: np.ndarray
    """(2,) mm coordinates of the bitmap's pixel (0, 0) corner."""
    lamps: np.ndarray
    """(L, 2) lamp positions in mm."""
    pockets: np.ndarray
    """(H, W) uint8, 1 where the robot's centre would be in a free region cut off from the largest
    one (a lamp's closed guard): a random start there would trap the robot for the whole trial."""
    params: np.ndarray
    """Packed scalar parameters, see `PARAM_NAMES`."""


PARAM_NAMES = (
    "radius",
    "wheel_base",
    "mm_per_unit",
    "amp_noise_steps",
    "dir_noise_steps",
    "max_speed",
    "pixel_mm",
    "light_dark",
    "light_floor",
    "light_gain",
    "light_range",
    "light_aperture",
    "light_noise_div",
    "prox_noise_steps",
    "prox_floor",
    "base_use",
    "motor_use",
    "release_radius",
    "release_window",
    "gain",
    "rear_threshold",
    "releases",
    "recovery_steps",
    "availability_radius",
    "substeps",
    "bump_margin",
    "contact_margin",
    "frontal_cos",
    "clean_gap",
    "new_hit",
    "facing_cos",
    "side_push",
)
(
    P_RADIUS,
    P_WHEEL_BASE,
    P_MM_PER_UNIT,
    P_AMP_NOISE_STEPS,
    P_DIR_NOISE_STEPS,
    P_MAX_SPEED,
    P_PIXEL_MM,
    P_LIGHT_DARK,
    P_LIGHT_FLOOR,
    P_LIGHT_GAIN,
    P_LIGHT_RANGE,
    P_LIGHT_APERTURE,
    P_LIGHT_NOISE_DIV,
    P_PROX_NOISE_STEPS,
    P_PROX_FLOOR,
    P_BASE_USE,
    P_MOTOR_USE,
    P_RELEASE_RADIUS,
    P_RELEASE_WINDOW,
    P_GAIN,
    P_REAR_THRESHOLD,
    P_RELEASES,
    P_RECOVERY_STEPS,
    P_AVAILABILITY_RADIUS,
    P_SUBSTEPS,
    P_BUMP_MARGIN,
    P_CONTACT_MARGIN,
    P_FRONTAL_COS,
    P_CLEAN_GAP,
    P_NEW_HIT,
    P_FACING_COS,
    P_SIDE_PUSH,
) = range(len(PARAM_NAMES))
"""Index of each packed parameter (plain ints: numba reads them as compile-time constants)."""


def _noise_steps(fraction: float, scale: int) -> float:
    """Michel draws noise as Rnd(2·fraction·scale)/scale, e.g. 0.9 + Rnd(200)/1000."""
    return float(round(2 * fraction * scale))


def pack_params(w: WorldSpec) -> np.ndarray:
    s, e, r, ph = w.sensors, w.energy, w.robot, w.physics
    values = {
        "radius": r.radius_mm,
        "wheel_base": r.wheel_base_mm,
        "mm_per_unit": r.mm_per_unit_step,
        "amp_noise_steps": _noise_steps(r.amplitude_noise, 1000),
        "dir_noise_steps": _noise_steps(r.direction_noise, 1000),
        "max_speed": float(r.max_speed),
        "pixel_mm": s.pixel_mm,
        "light_dark": s.light_dark,
        "light_floor": s.light_floor,
        "light_gain": s.light_gain,
        "light_range": s.light_range_mm,
        "light_aperture": s.light_aperture_rad,
        # [SRC] value −= value·(Rnd(200) − 100)/2000: ±5 % is a divisor of 100/0.05.
        "light_noise_div": 100.0 / s.light_noise if s.light_noise > 0 else 0.0,
        "prox_noise_steps": _noise_steps(s.proximity_noise, 10000),
        "prox_floor": float(s.proximity_floor_noise),
        "base_use": e.base_use,
        "motor_use": e.motor_use,
        "release_radius": e.release_radius_mm,
        "release_window": float(e.release_window),
        "gain": e.gain,
        "rear_threshold": e.rear_threshold,
        "releases": float(e.releases),
        "recovery_steps": float(e.recovery_steps),
        "availability_radius": e.availability_radius_mm,
        "substeps": float(ph.substeps),
        "bump_margin": ph.bump_margin_mm,
        "contact_margin": ph.contact_margin_mm,
        "frontal_cos": math.cos(ph.frontal_octant_rad),
        # A contact step ending with the edge this far from every wall leaves no pymunk
        # arbiter: its circle is skin_mm larger and a contact needs an overlap.
        "clean_gap": ph.skin_mm + ph.collision_slop_mm + 0.5,
        "new_hit": 1.0 if e.release_needs_new_hit else 0.0,
        "facing_cos": math.cos(e.release_facing_rad),
        "side_push": ph.side_push_mm,
    }
    return np.array([values[n] for n in PARAM_NAMES], dtype=np.float64)


def rasterise(w: WorldSpec) -> tuple[np.ndarray, np.ndarray]:
    """The obstacle bitmap (Michel's 'scan' of the drawn objects) and its origin in mm.

    A pixel is an obstacle when its centre lies inside any rectangle."""
    pix = w.sensors.pixel_mm
    t = w.wall_mm
    ox, oy = -t, -t
    nx = math.ceil((w.width_mm + 2 * t) / pix)
    ny = math.ceil((w.height_mm + 2 * t) / pix)
    cx = ox + (np.arange(nx) + 0.5) * pix
    cy = oy + (np.arange(ny) + 0.5) * pix
    bitmap = np.zeros((ny, nx), dtype=np.uint8)
    for r in w.all_rects():
        xs = (cx >= r.x0) & (cx <= r.x1)
        ys = (cy >= r.y0) & (cy <= r.y1)
        bitmap[np.ix_(ys, xs)] = 1
    return bitmap, np.array([ox, oy], dtype=np.float64)


CLEAR_Q = 4
"""`CompiledWorld.clear_q` counts quarter pixels: 0.5 mm at Michel's 2 mm pixels, finer than the
probe bounds need and a power of two, so that pixel distances scale exactly."""


def compile_world(w: WorldSpec) -> CompiledWorld:
    rects = np.array([(r.x0, r.y0, r.x1, r.y1) for r in w.all_rects()], dtype=np.float64)
    bitmap, origin = rasterise(w)
    clear_px = obstacle_distance(bitmap)
    clear_q = np.minimum(np.floor(clear_px * CLEAR_Q), 255).astype(np.uint8)
    skip_q = np.floor((PROBE_DIST + PROBE_MARGIN) * CLEAR_Q).astype(np.int64)
    reach_q = int(math.floor(probe_clearance(1.0) * CLEAR_Q))
    disc_q = int(math.floor((PROBE_DISC_RADIUS + PROBE_MARGIN) * CLEAR_Q))
    lamps = np.array([(s.x, s.y) for s in w.sources], dtype=np.float64).reshape(-1, 2)
    pockets = enclosed_pockets(clear_px * w.sensors.pixel_mm, w.robot.diameter_mm / 2)
    params = pack_params(w)
    return CompiledWorld(
        w, rects, bitmap, clear_q, skip_q, reach_q, disc_q, origin, lamps, pockets, params
    )


def enclosed_pockets(clear: np.ndarray, radius: float) -> np.ndarray:
    """Pixels where the robot's body fits but which the largest such region does not connect to.

    [PAPER §5.1] the lamps are "surrounded by bricks", and our guards close them off entirely, so
    the space inside a guard is free yet unreachable. Michel's ChooseRandomPosition only checks for
    obstacles; in `gadanho2003` it put 1 in 20 robots inside a guard, where they spent the whole
    trial. Regions are 4-connected, so a diagonal gap between two pixels does not count as a way
    through."""
    labels, n = label4(clear > radius)
    if n <= 1:
        return np.zeros(clear.shape, dtype=np.uint8)
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0  # label 0 is where the body does not fit
    return ((labels != 0) & (labels != int(np.argmax(sizes)))).astype(np.uint8)
