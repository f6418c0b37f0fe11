"""The world as data: arena geometry, robot, sensors, motors, energy sources.

Every constant is a field with a docstring and a provenance tag from the spec
(`shared/spec/alec-spec.md`): [SRC] Michel's Khepera Simulator 2.0, [PAPER] Gadanho 2003,
[DEFAULT] ours to calibrate (spec §12). Nothing in `sim/` uses a literal where a field exists.

Coordinates follow Michel's simulator: millimetres, X right, **Y down**, heading α in radians with
heading vector (cos α, −sin α), so α grows when the robot turns left (spec §2.2).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated, Any, Final, Self

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, model_validator

PositiveMM = Annotated[float, Field(gt=0)]

MAX_ARENA_MM: Final = 10_000.0
"""Largest arena side (and wall thickness bound below): 10 m, 140 Khepera lengths. Past this a
trial is not an experiment but an overflow waiting to happen (the coordinates go into pymunk)."""
MAX_OBSTACLES: Final = 256
"""Most interior obstacles of a world: each one costs every sensor of every robot every step."""
MAX_SOURCES: Final = 16
"""Most energy sources of a world."""
MAX_NAME: Final = 200
"""Longest name or label of any spec (the experiment name column's length)."""

SPEC_CONFIG: Final = ConfigDict(
    frozen=True,
    extra="forbid",
    validate_default=True,
    allow_inf_nan=False,
    use_attribute_docstrings=True,
)
"""Every spec: immutable, unknown fields rejected, defaults validated, and NaN/±Infinity refused
wherever a float is taken (one NaN in a stored spec used to break every list page); each field's
docstring is its description in the JSON schema (the API's OpenAPI and the dashboard form's
help)."""


def storable_text(text: str) -> str:
    """`text` if every database can store it: no NUL and no unpaired surrogate (JSON's "\\ud800"),
    neither of which PostgreSQL's UTF-8 text can hold; else a ValueError saying which."""
    if "\x00" in text:
        raise ValueError("must not contain NUL characters")
    if any("\ud800" <= c <= "\udfff" for c in text):
        raise ValueError("must not contain unpaired UTF-16 surrogates")
    return text


Name = Annotated[str, Field(max_length=MAX_NAME), AfterValidator(storable_text)]
"""A label: at most MAX_NAME characters, storable by SQLite and PostgreSQL alike."""


def reject_loose_ints(cls: type[BaseModel], data: Any) -> Any:
    """Integers are integers: pydantic's lax mode would take `true` for 1 and 2.0 for 2. Called
    by every spec's before-validator, before the field validators run."""
    if isinstance(data, dict):
        for name, info in cls.model_fields.items():
            value = data.get(name)
            if info.annotation is int and isinstance(value, bool | float | str):
                raise ValueError(f"{name}: expected an integer, got {type(value).__name__}")
    return data


class Frozen(BaseModel):
    """Base for every spec: immutable, unknown fields rejected, validated on assignment."""

    model_config = SPEC_CONFIG

    @model_validator(mode="before")
    @classmethod
    def _strict_ints(cls, data: Any) -> Any:
        return reject_loose_ints(cls, data)


class Rect(Frozen):
    """An axis-aligned obstacle (brick wall) in arena coordinates, mm."""

    x0: Annotated[float, Field(ge=-MAX_ARENA_MM, le=2 * MAX_ARENA_MM)]
    y0: Annotated[float, Field(ge=-MAX_ARENA_MM, le=2 * MAX_ARENA_MM)]
    x1: Annotated[float, Field(ge=-MAX_ARENA_MM, le=2 * MAX_ARENA_MM)]
    y1: Annotated[float, Field(ge=-MAX_ARENA_MM, le=2 * MAX_ARENA_MM)]

    @model_validator(mode="after")
    def _ordered(self) -> Self:
        if not (self.x1 > self.x0 and self.y1 > self.y0):
            raise ValueError("rectangle needs x1 > x0 and y1 > y0 (positive size)")
        return self


class SourceSpec(Frozen):
    """An energy source: a lamp boxed into a corner (spec §3.3, §3.5)."""

    x: Annotated[float, Field(ge=0, le=MAX_ARENA_MM)]
    """Lamp position, mm (arena coordinates)."""
    y: Annotated[float, Field(ge=0, le=MAX_ARENA_MM)]
    """Lamp position, mm (arena coordinates)."""


class RobotSpec(Frozen):
    """Khepera geometry and motor model (spec §2.2, `robot.h`)."""

    diameter_mm: PositiveMM = 55.0
    """[SRC robot.h ROBOT_DIAMETER] body diameter."""
    wheel_base_mm: PositiveMM = 50.0
    """[SRC robot.h ROBOT_WHEEL_BASE] distance between the wheels."""
    max_speed: Annotated[int, Field(gt=0, le=100)] = 10
    """[SRC manual] documented wheel speed range is −max_speed…+max_speed (motor units)."""
    mm_per_unit_step: PositiveMM = 0.25
    """[SRC SolveEffectors] X += (v_R + v_L)·cos α / 4: speed 10 on both wheels = 5 mm per step."""
    amplitude_noise: Annotated[float, Field(ge=0, lt=1)] = 0.10
    """[SRC manual] ±10 % noise on the amplitude of the motion (n1, n2 ~ U[0.9, 1.1))."""
    direction_noise: Annotated[float, Field(ge=0, lt=1)] = 0.05
    """[SRC manual] ±5 % noise on the direction (n3 ~ U[0.95, 1.05))."""

    @property
    def radius_mm(self) -> float:
        return self.diameter_mm / 2


class PhysicsSpec(Frozen):
    """How pymunk resolves contacts (the paper's simulator reverted the pose instead)."""

    substeps: Annotated[int, Field(ge=1, le=16)] = 2
    """[DEFAULT] pymunk substeps that move the body in one simulator step on contact steps
    (a first, motionless substep brings the body from rest to the commanded velocity)."""
    friction: Annotated[float, Field(ge=0, le=5)] = 0.414
    """[DEFAULT] robot–wall friction. tan(22.5°): hits within Michel's frontal octant stick
    (his 'no slide on frontal hits' rule), more oblique hits slide along the wall."""
    mass: PositiveMM = 1.0
    """[DEFAULT] robot mass (only ratios matter: the body is velocity-controlled)."""
    skin_mm: Annotated[float, Field(ge=0, le=10)] = 1.5
    """[DEFAULT] pymunk's circle is this much larger than the robot: a wall first met inside a
    substep is only resolved at the next one, so the skin keeps the true body from sinking more
    than substep travel − skin into it."""
    bump_margin_mm: Annotated[float, Field(ge=0, le=20)] = 2.5
    """[SRC TestCollision] BUMP is set when the body edge is within this gap of an obstacle:
    Michel's collision probes sit at 30 mm, 2.5 mm outside the 27.5 mm body."""
    contact_margin_mm: Annotated[float, Field(ge=0, le=50)] = 2.0
    """[DEFAULT] a robot whose travel this step could bring its edge within this gap of an
    obstacle is stepped by pymunk; farther ones move by the same kinematics in the kernel.
    Must exceed skin_mm, so that pymunk's (larger) circle cannot touch anything on a kernel
    step. (BUMP is judged geometrically after every step, whichever path moved the robot.)"""
    frontal_octant_rad: Annotated[float, Field(ge=0, le=math.pi / 2)] = math.pi / 4
    """[SRC TestCollision] a robot touching an obstacle within this angle of its heading (or of
    its back) that is driven toward it does not move at all: Michel's 'no slide, no turn' on
    frontal hits, which is what immobilises wall following against a wall (paper §5.2).
    Michel's 8 collision probes are fixed in the world frame, 45° apart, so 'the probe of the
    heading octant' catches contacts from ±22.5° up to ±45° off the heading; at ±22.5° our wall
    following never crashes, at ±45° it sometimes does, as the paper says."""
    collision_slop_mm: Annotated[float, Field(ge=0, le=2)] = 0.1
    """[DEFAULT] pymunk collision slop: allowed overlap before correction."""
    side_push_mm: Annotated[float, Field(ge=0, le=5)] = 0.0
    """[SRC TestCollision] after a step that ends with BUMP from an obstacle outside the frontal
    octant (of the heading or of the back), the robot is pushed this far straight away from it:
    Michel puts the robot back 'shifted by −offset/11', about one pixel away from what its
    probe hit, and keeps the new heading. So a robot turning beside a wall leaves its contact
    in a step or two; 0 (the first two calibrations) leaves it touching while it spins."""
    renew_each_period: bool = False
    """Every period starts with fresh pymunk spaces (`ContactSolver.renew`), so a run resumed
    from a checkpoint (taken at a period's end) is bit-identical to the uninterrupted one. False
    (the first calibration, whose results were made so): a space's shape ids grow with every
    contact step that re-adds the robot, and where robots stay against walls, as they do in
    `gadanho2003v2`, a resumed run can drift from the uninterrupted one by 1e−3 mm."""

    @model_validator(mode="after")
    def _margins(self) -> Self:
        if self.contact_margin_mm <= self.skin_mm + self.collision_slop_mm:
            raise ValueError("contact_margin_mm must exceed skin_mm + collision_slop_mm")
        return self


class SensorSpec(Frozen):
    """Michel's IR sensor models (spec §2.2 `IRSensorDistanceValue`, `IRSensorLightValue`)."""

    pixel_mm: PositiveMM = 2.0
    """[SRC world.c] obstacles live in a bitmap of 2 mm pixels; probe offsets are in pixels."""
    light_dark: Annotated[float, Field(ge=0, le=10_000)] = 500.0
    """[SRC] ambient-light value in the dark."""
    light_floor: Annotated[float, Field(ge=0, le=10_000)] = 50.0
    """[SRC] the value never drops below this under strong light."""
    light_gain: Annotated[float, Field(ge=0, le=10_000)] = 450.0
    """[SRC] value −= cos(1.5 θ)·d·450 per lamp."""
    light_range_mm: PositiveMM = 250.0
    """[SRC] d = (250 − D)/250: a lamp farther than this is not seen."""
    light_aperture_rad: Annotated[float, Field(gt=0, le=math.pi)] = math.pi / 3
    """[SRC] a lamp is seen when its bearing to the sensor axis is within ±60°."""
    light_noise: Annotated[float, Field(ge=0, lt=1)] = 0.05
    """[SRC] ±5 % uniform noise on the light value."""
    proximity_noise: Annotated[float, Field(ge=0, lt=1)] = 0.10
    """[SRC] ±10 % multiplicative noise on the proximity value (0.90 + Rnd(2000)/10000)."""
    proximity_floor_noise: Annotated[int, Field(ge=1, le=100)] = 7
    """[SRC] a proximity value below 7 is replaced by Rnd(7)."""


class EnergySpec(Frozen):
    """Energy sources and consumption (spec §3.5; all [DEFAULT] calibration knobs, D6–D9)."""

    start: Annotated[float, Field(ge=0, le=1)] = 1.0
    """[PAPER §5.3] each trial starts with a fully recharged robot."""
    base_use: Annotated[float, Field(ge=0, le=0.1)] = 1.0e-4
    """[DEFAULT D6] energy used every step, standing still."""
    motor_use: Annotated[float, Field(ge=0, le=0.1)] = 2.0e-4
    """[DEFAULT D6] extra energy per step at full speed on both wheels ([PAPER] 'increasing with
    motor usage'): use = base_use + motor_use·(|v_L| + |v_R|)/(2·max_speed)."""
    release_radius_mm: PositiveMM = 160.0
    """[DEFAULT D9] a BUMP with the robot centre this close to an ON, idle lamp starts a release."""
    release_window: Annotated[int, Field(ge=1, le=100_000)] = 40
    """[DEFAULT D7] steps during which a bumped source releases energy ([PAPER] 'short period')."""
    gain: Annotated[float, Field(ge=0, le=1)] = 0.05
    """[DEFAULT D7] G: energy per step when the rear sensors see the releasing lamp fully.
    Calibrated (docs/calibration.md): the spec's 0.025 with θ = 0.4 gave Random 0.001 energy and
    let even a scripted bump-and-turn policy gain almost nothing; 0.05 with θ = 0.2 gives Random
    0.037 ± 0.011 against the paper's 0.02 ± 0.01."""
    rear_threshold: Annotated[float, Field(ge=0, lt=1)] = 0.2
    """[DEFAULT D7] θ: rear light (normalised) below this gives nothing. With the back against
    a guard the rear sensors see ≈ 0.45–0.6, so the spec's 0.4 left almost no gain."""
    releases: Annotated[int, Field(ge=1, le=1000)] = 3
    """[DEFAULT D8] releases before the source is exhausted ([PAPER] 'only a few times')."""
    recovery_steps: Annotated[int, Field(ge=0, le=10_000_000)] = 6000
    """[DEFAULT D8] an exhausted source (lamp off) recovers after this many steps ([PAPER]
    longer than the robot needs to waste the energy of one source)."""
    availability_radius_mm: PositiveMM = 250.0
    """[DEFAULT D5] I_a = 1 while a source this close to the robot is in its release window."""
    release_facing_rad: Annotated[float, Field(gt=0, le=math.pi)] = math.pi
    """[DEFAULT D9] a bump starts a release only while the lamp lies within this angle of the
    robot's heading: the robot must bump *into* the source ([PAPER §5.1] "the robot has to bump
    into it"), not brush its guard sideways or back into it. π (the first calibration): any
    bump within the release radius counts."""
    release_needs_new_hit: bool = False
    """[DEFAULT D9] a release starts only on a new hit: after a window ends, the source waits
    for a step without BUMP before a bump can start the next one. [PAPER §5.1] "for more energy
    it must restart the whole process by hitting the light again"; without it (False, the first
    calibration) a robot pinned against a guard chains all the windows back to back."""


class WorldSpec(Frozen):
    """One world: arena, obstacles, lamps, robot, sensors, energy. Frozen and validated."""

    name: Name = "default"
    """A label for reports."""
    width_mm: Annotated[float, Field(gt=0, le=MAX_ARENA_MM)] = 600.0
    """[DEFAULT D1] free interior width (spec §3.3)."""
    height_mm: Annotated[float, Field(gt=0, le=MAX_ARENA_MM)] = 600.0
    """[DEFAULT D1] free interior height."""
    wall_mm: Annotated[float, Field(gt=0, le=MAX_ARENA_MM)] = 20.0
    """[SRC world.h] bricks are 20 mm thick; the outer wall uses the same thickness."""
    obstacles: Annotated[tuple[Rect, ...], Field(max_length=MAX_OBSTACLES)] = ()
    """Interior bricks and walls (the outer wall is implicit)."""
    sources: Annotated[tuple[SourceSpec, ...], Field(max_length=MAX_SOURCES)] = ()
    """Energy sources (lamps)."""
    robot: RobotSpec = RobotSpec()
    physics: PhysicsSpec = PhysicsSpec()
    sensors: SensorSpec = SensorSpec()
    energy: EnergySpec = EnergySpec()
    distance_unit_mm: Annotated[float, Field(gt=0, le=MAX_ARENA_MM)] = 200.0
    """[DEFAULT D2] the paper's distance unit (spec §3.2-3); distances are also reported in mm."""
    distance_window: Annotated[int, Field(ge=2, le=100_000)] = 100
    """[PAPER §5.3] distance = diagonal of the bounding box of the positions in each such window."""
    start_clearance_mm: Annotated[float, Field(ge=0, le=200)] = 30.0
    """[SRC ChooseRandomPosition] a start pose is rejected when any of 9 points (centre and 8 at
    this radius, 15 px) lies on an obstacle; we also require the body to be clear of obstacles
    and the centre to be outside the pockets, free space cut off from the rest of the arena such
    as the inside of a lamp's guard (`sim.khepera.enclosed_pockets`)."""
    start_pose: (
        tuple[float, float, Annotated[float, Field(ge=-2 * math.tau, le=2 * math.tau)]] | None
    ) = None
    """Fixed start (x, y, α) instead of a random one; must be in free space (the body inside the
    arena and clear of every obstacle), α within ±2 turns."""

    @model_validator(mode="after")
    def _geometry(self) -> Self:
        w, h, t = self.width_mm, self.height_mm, self.wall_mm
        for i, r in enumerate(self.obstacles):  # may reach into the outer wall, not beyond it
            if r.x0 < -t or r.y0 < -t or r.x1 > w + t or r.y1 > h + t:
                raise ValueError(f"obstacles[{i}]: lies outside the arena (and its outer wall)")
        for i, s in enumerate(self.sources):
            if not (0 <= s.x <= self.width_mm and 0 <= s.y <= self.height_mm):
                raise ValueError(f"sources[{i}]: lies outside the arena")
        radius = self.robot.radius_mm
        for side in ("width_mm", "height_mm"):
            if getattr(self, side) <= 2 * radius:
                raise ValueError(f"{side}: must exceed the robot diameter ({2 * radius} mm)")
        if self.start_pose is not None:
            x, y, _ = self.start_pose
            if not (radius <= x <= w - radius and radius <= y <= h - radius):
                raise ValueError(f"start_pose: ({x}, {y}) puts the robot outside the arena")
            if _rect_gap(x, y, self) < radius:
                raise ValueError(f"start_pose: ({x}, {y}) puts the robot inside a wall or obstacle")
        return self

    def all_rects(self) -> tuple[Rect, ...]:
        """Interior obstacles plus the four outer walls."""
        w, h, t = self.width_mm, self.height_mm, self.wall_mm
        outer = (
            Rect(x0=-t, y0=-t, x1=w + t, y1=0),
            Rect(x0=-t, y0=h, x1=w + t, y1=h + t),
            Rect(x0=-t, y0=0, x1=0, y1=h),
            Rect(x0=w, y0=0, x1=w + t, y1=h),
        )
        return outer + self.obstacles


def _rect_gap(x: float, y: float, world: WorldSpec) -> float:
    """Distance from a point to the nearest obstacle (outer walls included), mm."""
    best = math.inf
    for r in world.all_rects():
        dx = max(r.x0 - x, 0.0, x - r.x1)
        dy = max(r.y0 - y, 0.0, y - r.y1)
        best = min(best, math.hypot(dx, dy))
    return best


def _wall(x0: float, y0: float, x1: float, y1: float, t: float) -> Rect:
    """A brick wall of thickness t centred on the segment (x0, y0)–(x1, y1) (axis-aligned)."""
    h = t / 2
    if x0 == x1:
        return Rect(x0=x0 - h, y0=min(y0, y1), x1=x0 + h, y1=max(y0, y1))
    return Rect(x0=min(x0, x1), y0=y0 - h, x1=max(x0, x1), y1=y0 + h)


def _corner_guard(cx: float, cy: float, g: float, t: float) -> list[Rect]:
    """Two walls along x = cx ± g and y = cy ± g boxing a lamp into the arena corner (cx, cy)."""
    sx = 1.0 if cx == 0 else -1.0
    sy = 1.0 if cy == 0 else -1.0
    gx, gy = cx + sx * g, cy + sy * g
    ex, ey = gx + sx * t / 2, gy + sy * t / 2  # the guard walls meet at their outer corner
    return [_wall(gx, cy, gx, ey, t), _wall(cx, gy, ex, gy, t)]


def default_world() -> WorldSpec:
    """Spec §3.3 [DEFAULT D1]: 600 × 600 mm interior, lamps boxed into opposite corners by brick
    guards, two 200 mm internal walls from the top and bottom walls at x = 300."""
    t = 20.0
    obstacles = [
        *_corner_guard(0, 0, 140, t),  # source A's guard along x = 140 and y = 140
        *_corner_guard(600, 600, 140, t),  # source B's guard along x = 460 and y = 460
        _wall(300, 0, 300, 200, t),  # W1 down from the top wall
        _wall(300, 600, 300, 400, t),  # W2 up from the bottom wall
    ]
    return WorldSpec(
        name="default",
        obstacles=tuple(obstacles),
        sources=(SourceSpec(x=70, y=70), SourceSpec(x=530, y=530)),
    )


def michel_world() -> WorldSpec:
    """Michel's 1000 × 1000 mm world with lamps at (100, 100) and (900, 900) (spec §3.3
    alternative); bricks box the lamps in as in the default world."""
    t = 20.0
    obstacles = [*_corner_guard(0, 0, 200, t), *_corner_guard(1000, 1000, 200, t)]
    return WorldSpec(
        name="michel",
        width_mm=1000,
        height_mm=1000,
        obstacles=tuple(obstacles),
        sources=(SourceSpec(x=100, y=100), SourceSpec(x=900, y=900)),
        distance_unit_mm=400.0,
    )


GADANHO2003_FILE = Path(__file__).with_name("gadanho2003.json")
"""The first calibration's world, as data: later changes to the defaults above cannot reach it."""
GADANHO2003V2_FILE = Path(__file__).with_name("gadanho2003v2.json")
"""The second calibration's world (docs/calibration.md §6–§8), the default until §9."""
GADANHO2003V3_FILE = Path(__file__).with_name("gadanho2003v3.json")
"""The third calibration's world (docs/calibration.md §9), the default of every command since
the Q-nets were recalibrated on EBII in it (`QNetSpec.temperature` 0.2)."""

GADANHO2003_ADDED: dict[str, dict[str, object]] = {
    "energy": {"release_facing_rad": math.pi, "release_needs_new_hit": False},
    "physics": {"renew_each_period": False, "side_push_mm": 0.0},
}
"""Fields added to WorldSpec after `gadanho2003` was frozen, with the values that mean what the
frozen file meant (any bump counts, releases chain without a new hit, contact spaces never
renewed). Their defaults are the same values; stating them here keeps the frozen world frozen
if a default ever changes."""


GADANHO2003V2_ADDED: dict[str, dict[str, object]] = {"physics": {"side_push_mm": 0.0}}
"""Fields added after `gadanho2003v2` was frozen, with the values that mean what its file meant
(no push away from a contact beside the robot)."""


def _frozen(path: Path, added: dict[str, dict[str, object]] | None = None) -> WorldSpec:
    data = json.loads(path.read_text(encoding="utf-8"))
    for block, values in (added or {}).items():
        data[block] = {**values, **data[block]}
    return WorldSpec.model_validate(data)


def gadanho2003_world() -> WorldSpec:
    """The world of the first reproduction (docs/calibration.md §1–5): the default arena with the
    parameters calibrated then, frozen on 2026-12-12, in which every learner starved.
    `tests/sim/test_world_presets.py` fails if the file or its meaning changes."""
    return _frozen(GADANHO2003_FILE, GADANHO2003_ADDED)


def gadanho2003v2_world() -> WorldSpec:
    """The world of the second calibration (docs/calibration.md §6), frozen on 2026-12-17: a
    release needs a new hit bumped into the source, sources give five releases and recover in
    8,000 steps, half the first calibration's consumption. Checksum-pinned like `gadanho2003`."""
    return _frozen(GADANHO2003V2_FILE, GADANHO2003V2_ADDED)


def gadanho2003v3_world() -> WorldSpec:
    """The world of the third calibration (docs/calibration.md §9), frozen on 2026-12-21:
    `gadanho2003v2` with Michel's push away from an obstacle beside the robot
    (`PhysicsSpec.side_push_mm` = one 2 mm pixel), so that a robot turning beside a wall leaves
    the contact instead of touching it for the whole turn. Checksum-pinned like the others."""
    return _frozen(GADANHO2003V3_FILE)


WORLD_PRESETS = {
    "default": default_world,
    "michel": michel_world,
    "gadanho2003": gadanho2003_world,
    "gadanho2003v2": gadanho2003v2_world,
    "gadanho2003v3": gadanho2003v3_world,
}
DEFAULT_WORLD = "gadanho2003v3"
"""The world `alec run`, the dashboard's form, the API and `make reproduce` use unless told."""


def world_preset(name: str) -> WorldSpec:
    """A named world; raises KeyError with the known names."""
    try:
        return WORLD_PRESETS[name]()
    except KeyError:
        raise KeyError(
            f"unknown world {name!r}; known: {', '.join(sorted(WORLD_PRESETS))}"
        ) from None
