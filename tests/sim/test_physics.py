"""The world against Michel's Khepera Simulator (spec §2.2) and the energy task (spec §3.5)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from agent.behaviours import (
    AVOID,
    SEEK_LIGHT,
    WALL_FOLLOW,
    behaviour_reference,
    behaviours_kernel,
    pack_behaviours,
)
from agent.spec import BehaviourSpec
from sim import kernels as kn
from sim.chipmunk import abi_supported
from sim.khepera import SENSOR_POSES, CompiledWorld, compile_world
from sim.physics import ContactSolver, native_calls_ok
from sim.reference import read_sensors
from sim.rng import STREAM_START, seed_streams
from sim.spec import (
    EnergySpec,
    Rect,
    SensorSpec,
    SourceSpec,
    WorldSpec,
    default_world,
    gadanho2003_world,
    gadanho2003v3_world,
    michel_world,
)
from sim.world import BatchWorld

OPEN = WorldSpec(name="open", width_mm=1000, height_mm=1000)
"""An empty arena: free-space kinematics."""


def drive(world: BatchWorld, cmd: tuple[float, float], steps: int) -> np.ndarray:
    """Apply one command to every robot for `steps` steps; returns per-step displacement."""
    c = np.tile(np.array(cmd, dtype=np.float64), (world.n, 1))
    disp = np.zeros((steps, world.n))
    for t in range(steps):
        world.sense()
        world.move(c)
        disp[t] = world.disp
    return disp


def test_speed_10_moves_5_mm_per_step_on_average() -> None:
    spec = OPEN.model_copy(update={"start_pose": (500.0, 500.0, 0.3)})
    w = BatchWorld(spec, np.arange(200))
    disp = drive(w, (10, 10), 20)
    assert disp.mean() == pytest.approx(5.0, abs=0.02)  # [SRC manual] 5 mm per step at speed 10
    assert disp.min() > 4.4 and disp.max() < 5.6  # ±10 % amplitude noise


def test_full_spin_turns_0_2_rad_per_step() -> None:
    spec = OPEN.model_copy(update={"start_pose": (500.0, 500.0, 0.0)})
    w = BatchWorld(spec, np.arange(200))
    c = np.tile([-10.0, 10.0], (w.n, 1))
    turns = []
    for _ in range(5):
        before = w.a.copy()
        w.sense()
        w.move(c)
        turns.append(kn.wrap_angle_array(w.a - before))
    assert np.mean(turns) == pytest.approx(0.2, abs=0.002)  # [SRC] 180° in ≈ 16 steps
    assert np.abs(w.disp).max() == 0.0  # a spin on the spot does not translate


def test_random_behaviours_never_penetrate_or_leave_the_arena() -> None:
    spec = default_world()
    w = BatchWorld(spec, np.arange(20))
    q = pack_behaviours(BehaviourSpec())
    rng = np.random.default_rng(1)
    beh = np.zeros(w.n, dtype=np.int64)
    cmd = np.zeros((w.n, 2))
    min_gap, energy_ok = np.inf, True
    for t in range(5000):  # 20 robots × 5000 = 100,000 robot-steps
        if t % 35 == 0:
            beh[:] = rng.integers(0, 3, w.n)
        obs = w.sense()
        energy_ok &= bool(((obs.energy >= 0) & (obs.energy <= 1)).all())
        behaviours_kernel(beh, obs.prox, obs.light, q, cmd)
        w.move(cmd)
        min_gap = min(min_gap, float(w.near[:, 0].min()))
        assert (w.x > 0).all() and (w.x < spec.width_mm).all()
        assert (w.y > 0).all() and (w.y < spec.height_mm).all()
    assert min_gap > -2.0, f"a robot sank {-min_gap:.2f} mm into a wall"
    assert energy_ok
    assert w.contact_steps > 0  # the run did exercise pymunk contacts


QUIET = SensorSpec(proximity_noise=0.0, proximity_floor_noise=1, light_noise=0.0)


@pytest.mark.parametrize(
    "heading", [0.0, math.pi / 2, math.pi, -math.pi / 2], ids=["E", "N", "W", "S"]
)
def test_proximity_is_monotone_in_distance_zero_beyond_reach_and_1023_at_contact(
    heading: float,
) -> None:
    spec = WorldSpec(name="brick", sensors=QUIET)  # a bare 600 × 600 box
    w = BatchWorld(spec, np.arange(1))
    values = []
    hx, hy = math.cos(heading), -math.sin(heading)
    for gap in np.arange(0.0, 90.0, 1.0):
        d = 300.0 - 27.5 - gap  # centre offset from the arena centre toward the wall ahead
        w.x[0], w.y[0], w.a[0] = 300.0 + hx * d, 300.0 + hy * d, heading
        values.append(w.sense().prox[0, 2] * 1023)  # front-left sensor
    v = np.array(values)
    assert (np.diff(v) <= 0).all(), "proximity must not grow with distance"
    assert v[0] >= 1000  # touching
    assert v[-1] == 0  # beyond the 29-pixel reach
    assert (v == 0).sum() > 10


def robot_for_sensor(sx: float, sy: float, a: float, k: int = 2) -> tuple[float, float]:
    """The robot centre that puts sensor k at (sx, sy) with heading a (inverse of [SRC])."""
    xs, ys = SENSOR_POSES[k, 0], SENSOR_POSES[k, 1]
    return sx + ys * math.sin(a) - xs * math.cos(a), sy + ys * math.cos(a) + xs * math.sin(a)


def test_light_falls_from_500_toward_50_with_distance_and_bearing() -> None:
    spec = WorldSpec(name="lamp", sensors=QUIET, sources=(SourceSpec(x=300, y=300),))
    cw = compile_world(spec)
    rng = seed_streams(np.array([0]))
    # Sensor 2 facing the lamp (θ = 0) at distance D: value = 500 − ⌊d·450⌋, d = (250 − D)/250.
    for D in (300.0, 200.0, 100.0, 50.0, 5.0):
        x, y = robot_for_sensor(300.0 - D, 300.0, 0.0)
        _, light = read_sensors(cw, x, y, 0.0, [True], rng, 0)
        value = max(500 - math.floor(max(0.0, (250 - D) / 250) * 450), 50)
        assert light[2] == pytest.approx((500 - value) / 450, abs=1e-12)
    # Bearing: the drop scales with cos(1.5 θ) and vanishes beyond ±60° ([SRC]).
    drops = []
    for theta in (0.0, 0.4, 0.8, 1.2):
        w = BatchWorld(spec, np.arange(1))
        w.a[0] = -theta  # the lamp lies at bearing +θ from the sensor axis
        w.x[0], w.y[0] = robot_for_sensor(200.0, 300.0, -theta)
        drops.append(w.sense().light[0, 2])
        assert drops[-1] == pytest.approx(
            math.floor(math.cos(1.5 * theta) * 0.6 * 450) / 450 if theta < math.pi / 3 else 0.0
        )
    assert drops[0] > drops[1] > drops[2] > 0.0 == drops[3]


def test_sensor_kernel_equals_the_scalar_reference() -> None:
    spec = default_world()
    w = BatchWorld(spec, np.arange(30))
    ref_rng = w.rng.copy()
    obs = w.sense()
    cw = w.cw
    for i in range(w.n):
        prox, light = read_sensors(cw, w.x[i], w.y[i], w.a[i], [True, True], ref_rng, i)
        assert list(obs.prox[i]) == prox
        assert list(obs.light[i]) == light


@pytest.mark.parametrize("world", [default_world, gadanho2003v3_world, michel_world])
def test_sensor_kernel_equals_the_reference_beside_walls_and_in_corners(world: object) -> None:
    """The kernel skips the probes that cannot reach an obstacle; the reference walks every
    probe. Uniform poses (beside walls, in corners, inside the guards, overlapping bricks)
    exercise every skip bound: a skip that missed an obstacle pixel would change a value."""
    spec = world()  # type: ignore[operator]
    rng = np.random.default_rng(5)
    n = 1500
    w = BatchWorld(spec, np.arange(n))
    w.x[:] = rng.uniform(0.0, spec.width_mm, n)
    w.y[:] = rng.uniform(0.0, spec.height_mm, n)
    w.a[:] = rng.uniform(-math.pi, math.pi, n)
    ref_rng = w.rng.copy()
    obs = w.sense()
    near = 0
    for i in range(n):
        prox, light = read_sensors(w.cw, w.x[i], w.y[i], w.a[i], [True, True], ref_rng, i)
        assert list(obs.prox[i]) == prox, f"robot {i} at ({w.x[i]:.2f}, {w.y[i]:.2f})"
        assert list(obs.light[i]) == light
        near += max(prox) > 0.1
    assert np.array_equal(ref_rng, w.rng)  # the same draws, in the same order
    assert near > n // 10  # many of the robots do see an obstacle


def test_contact_steps_through_numba_equal_the_cffi_calls() -> None:
    """Contacts call Chipmunk from a numba kernel where the ABI allows (`sim.chipmunk`); its
    poses equal the cffi loop's bit for bit over a run full of contacts and fresh spaces."""
    if abi_supported():
        assert native_calls_ok()  # on this platform the fast path must be the one in use
    spec = gadanho2003v3_world()
    q = pack_behaviours(BehaviourSpec())
    runs = []
    for native in (False, True):
        w = BatchWorld(spec, np.arange(24))
        w.contacts = ContactSolver(spec, w.n, native=native)
        rng = np.random.default_rng(3)
        beh, cmd = np.zeros(w.n, dtype=np.int64), np.zeros((w.n, 2))
        for t in range(3000):
            if t % 25 == 0:
                beh[:] = rng.integers(0, 3, w.n)
            if t % 1000 == 0:
                w.begin_period()
            obs = w.sense()
            behaviours_kernel(beh, obs.prox, obs.light, q, cmd)
            w.move(cmd)
        assert w.contact_steps > 500
        runs.append(np.concatenate([w.x, w.y, w.a, w.energy]))
    assert np.array_equal(runs[0].view(np.uint64), runs[1].view(np.uint64))


def test_a_source_releases_at_most_n_times_then_goes_dark_until_it_recovers() -> None:
    energy = EnergySpec(releases=2, release_window=5, recovery_steps=30)
    spec = default_world().model_copy(update={"energy": energy})
    w = BatchWorld(spec, np.arange(1))
    w.x[0], w.y[0] = 187.5, 70.0  # against source A's guard, 117.5 mm from its lamp
    windows, lamp = [], []
    for _ in range(45):  # 2 windows of 5, 30 dark steps, then a new window
        w.bump[0] = True  # keep bumping the guard
        w.sense()
        windows.append(int(w.src[0, 0, kn.SRC_WINDOW]))
        lamp.append(int(w.src[0, 0, kn.SRC_ON]))
    starts = sum(1 for a, b in zip([0, *windows], windows, strict=False) if b > a)
    assert starts == 2 + 1, "two releases, then one more after recovery"
    off = [k for k, on in enumerate(lamp) if not on]
    assert off and len(off) == 30  # dark for exactly the recovery time
    assert all(windows[k] == 0 for k in off)  # no release while exhausted


def test_energy_gain_needs_the_back_to_the_releasing_lamp() -> None:
    spec = default_world().model_copy(update={"energy": EnergySpec(base_use=0.0, motor_use=0.0)})
    facing, back = BatchWorld(spec, np.arange(1)), BatchWorld(spec, np.arange(1))
    for w, a in ((facing, math.pi), (back, 0.0)):
        w.energy[0] = 0.5
        w.x[0], w.y[0], w.a[0] = 187.5, 70.0, a
        w.bump[0] = True
        for _ in range(10):
            w.sense()
    assert facing.energy[0] == pytest.approx(0.5)
    assert back.energy[0] > 0.55


def run_behaviour(b: int, trials: int, steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One behaviour for every robot: (BUMP, x, y) per step."""
    q = pack_behaviours(BehaviourSpec())
    w = BatchWorld(default_world(), np.arange(trials))
    beh, cmd = np.full(w.n, b, dtype=np.int64), np.zeros((w.n, 2))
    bump, xs, ys = (
        np.zeros((steps, w.n), dtype=bool),
        np.zeros((steps, w.n)),
        np.zeros((steps, w.n)),
    )
    for t in range(steps):
        obs = w.sense()
        behaviours_kernel(beh, obs.prox, obs.light, q, cmd)
        w.move(cmd)
        bump[t], xs[t], ys[t] = w.bump, w.x, w.y
    return bump, xs, ys


def test_wall_following_sometimes_crashes_into_a_wall_and_stays_there() -> None:
    bump, xs, ys = run_behaviour(WALL_FOLLOW, 30, 6000)
    still = bump[1:] & (np.hypot(np.diff(xs, axis=0), np.diff(ys, axis=0)) < 0.5)
    run, longest = np.zeros(30, dtype=np.int64), np.zeros(30, dtype=np.int64)
    for row in still:
        run = np.where(row, run + 1, 0)
        longest = np.maximum(longest, run)
    crashed = int((longest >= 500).sum())  # immobilised against a wall for 500+ steps
    assert 0 < crashed < 30


def test_seek_light_sometimes_gets_stuck() -> None:
    _, xs, ys = run_behaviour(SEEK_LIGHT, 30, 3000)
    span = np.hypot(np.ptp(xs[-1000:], axis=0), np.ptp(ys[-1000:], axis=0))
    stuck = int((span < 30).sum())  # hardly moved in the last 1000 steps
    assert 0 < stuck < 30


def test_presets_of_the_world_are_valid_and_distinct() -> None:
    assert default_world().width_mm == 600
    assert michel_world().width_mm == 1000
    assert len(default_world().all_rects()) == 10


@pytest.mark.parametrize(
    ("update", "field"),
    [
        ({"width_mm": -5}, "width_mm"),
        ({"start_pose": (140.0, 70.0, 0.0)}, "start_pose"),
        ({"colour": "red"}, "colour"),
        ({"obstacles": [{"x0": 10, "y0": 10, "x1": 5, "y1": 20}]}, "obstacles"),
        ({"energy": {"release_window": 0}}, "release_window"),
    ],
    ids=["negative-size", "start-in-wall", "unknown-field", "inverted-rect", "zero-window"],
)
def test_bad_world_specs_are_rejected_naming_the_field(
    update: dict[str, object], field: str
) -> None:
    data = default_world().model_dump() | update
    with pytest.raises(ValidationError) as e:
        WorldSpec.model_validate(data)
    assert field in str(e.value)


def test_rect_rejects_negative_size() -> None:
    with pytest.raises(ValidationError, match="positive size"):
        Rect(x0=0, y0=0, x1=0, y1=10)


def test_the_lamp_guards_are_pockets_and_an_open_arena_has_none() -> None:
    cw = compile_world(gadanho2003_world())
    for lamp in gadanho2003_world().sources:  # the space around each lamp, inside its guard
        assert kn.occupied(cw.pockets, cw.origin, 1 / cw.spec.sensors.pixel_mm, lamp.x, lamp.y)
    assert 0 < cw.pockets.mean() < 0.1
    assert not compile_world(OPEN).pockets.any()


def _draw_starts(cw: CompiledWorld, pockets: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    rng = seed_streams(seeds)
    w = cw.spec
    return np.array(
        [
            kn.start_pose(
                cw.rects,
                cw.bitmap,
                pockets,
                cw.origin,
                w.width_mm,
                w.height_mm,
                w.start_clearance_mm,
                cw.params,
                rng,
                i,
                STREAM_START,
            )
            for i in range(len(seeds))
        ]
    )


def test_random_starts_avoid_the_pockets_and_are_otherwise_unchanged() -> None:
    """ebii-no-state's trial 11 of the reproduction started inside a lamp guard and spun there for
    3,000,000 steps. Now no start is in a pocket, and every start the old rule put outside one is
    drawn exactly as before (the pocket test comes last), so only trapped trials change."""
    cw = compile_world(gadanho2003_world())
    seeds = np.arange(400, dtype=np.int64)
    new = _draw_starts(cw, cw.pockets, seeds)
    old = _draw_starts(cw, np.zeros_like(cw.pockets), seeds)
    inv = 1 / cw.spec.sensors.pixel_mm
    was_trapped = np.array([kn.occupied(cw.pockets, cw.origin, inv, x, y) for x, y, _ in old])
    assert 5 <= was_trapped.sum() <= 60  # about 1 in 20 of the free space is inside a guard
    assert not any(kn.occupied(cw.pockets, cw.origin, inv, x, y) for x, y, _ in new)
    np.testing.assert_array_equal(new[~was_trapped], old[~was_trapped])
    world = BatchWorld(gadanho2003_world(), seeds[:40])
    np.testing.assert_array_equal(np.c_[world.x, world.y, world.a], new[:40])


def _against_guard_a(energy: EnergySpec, heading: float) -> BatchWorld:
    """A robot touching source A's guard from the east, 117.5 mm from its lamp."""
    spec = default_world().model_copy(update={"energy": energy})
    w = BatchWorld(spec, np.arange(1))
    w.x[0], w.y[0], w.a[0] = 187.5, 70.0, heading
    return w


def _window_starts(w: BatchWorld, bumps: list[bool]) -> int:
    starts, before = 0, 0
    for b in bumps:
        w.bump[0] = b
        w.sense()
        now = int(w.src[0, 0, kn.SRC_WINDOW])
        starts += now > 0 and before <= 0
        before = now
    return starts


def test_a_release_needs_a_new_hit_when_the_world_says_so() -> None:
    """[PAPER §5.1] 'to receive further energy, the robot has to restart the whole process by
    hitting the light again': pinned against the guard it gets one window, not one per window."""
    pinned = [True] * 40
    chained = EnergySpec(releases=5, release_window=5)
    assert _window_starts(_against_guard_a(chained, math.pi), pinned) > 1
    new_hit = chained.model_copy(update={"release_needs_new_hit": True})
    assert _window_starts(_against_guard_a(new_hit, math.pi), pinned) == 1
    leave_and_return = [True] + [False] * 8 + [True] * 10
    assert _window_starts(_against_guard_a(new_hit, math.pi), leave_and_return) == 2


def test_a_release_needs_a_bump_into_the_source_when_the_world_says_so() -> None:
    """Facing west (α = π) the lamp at (70, 70) is straight ahead; facing east it is behind."""
    facing = EnergySpec(release_facing_rad=math.pi / 4)
    assert _window_starts(_against_guard_a(facing, math.pi), [True]) == 1
    assert _window_starts(_against_guard_a(facing, 0.0), [True]) == 0
    anyway = EnergySpec()  # the first calibration: any bump near the lamp counts
    assert _window_starts(_against_guard_a(anyway, 0.0), [True]) == 1


@pytest.mark.parametrize(
    ("prox", "expected"),
    [
        ([0.0] * 8, (0.0, 0.0)),  # nothing sensed: stand still
        ([0.0] * 6 + [0.5, 0.0], (10.0, 10.0)),  # an obstacle behind: drive away from it
        ([0.0, 0.0, 0.9, 0.9, 0.0, 0.0, 0.0, 0.0], (10.0, -10.0)),  # in front: spin away
    ],
    ids=["clear", "behind", "ahead"],
)
def test_avoid_obstacles_stands_still_once_clear(
    prox: list[float], expected: tuple[float, float]
) -> None:
    spec = BehaviourSpec(avoid_clear="still")
    cmd = np.zeros((1, 2))
    behaviours_kernel(
        np.array([AVOID]), np.array([prox]), np.zeros((1, 8)), pack_behaviours(spec), cmd
    )
    assert tuple(cmd[0]) == expected == behaviour_reference(AVOID, prox, [0.0] * 8, spec)
    forward = BehaviourSpec(avoid_clear="forward")
    assert behaviour_reference(AVOID, [0.0] * 8, [0.0] * 8, forward) == (10.0, 10.0)


@pytest.mark.parametrize(("push", "contact_steps"), [(0.0, 16), (2.0, 1)])
def test_a_robot_turning_beside_a_wall_is_pushed_off_it(push: float, contact_steps: int) -> None:
    """[SRC TestCollision] a hit outside the frontal octant puts the robot back shifted away
    from the obstacle, keeping its new heading (`PhysicsSpec.side_push_mm`, gadanho2003v3):
    a robot spinning with a wall on its left leaves the contact at once. Without the push (the
    first two worlds) it touches the wall for the whole half turn."""
    physics = gadanho2003_world().physics.model_copy(update={"side_push_mm": push})
    # Heading up the arena (α = π/2 in Michel's Y-down frame), the left wall 1 mm from the edge.
    r = OPEN.robot.radius_mm
    spec = OPEN.model_copy(update={"physics": physics, "start_pose": (r + 1.0, 500.0, math.pi / 2)})
    w = BatchWorld(spec, np.arange(1))
    bumps = []
    for _ in range(16):  # a half turn on the spot, clockwise
        w.sense()
        w.move(np.array([[10.0, -10.0]]))
        bumps.append(bool(w.bump[0]))
    assert sum(bumps) == contact_steps, bumps
    assert w.x[0] == pytest.approx(r + 1.0 + push * contact_steps)
