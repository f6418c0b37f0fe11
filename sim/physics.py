"""Contacts through pymunk: the robot is a dynamic circle driven by force and torque.

Every trial has its own pymunk Space holding the static walls and its robot, so one trial's
contacts never touch another's numbers. The Space holds no state of its own between steps: before
each contact step the robot's pose is written in from the batch arrays, and if the previous
contact step ended touching a wall (`dirty`, part of the trial's state) its shape is removed and
re-added, which drops Chipmunk's cached arbiters (warm-start impulses). With a collision
persistence of one tick, a step that ends clear of every wall leaves no arbiter behind. A trial's
state is therefore exactly its arrays, and a checkpoint restores it bit for bit.

Michel's robot has no inertia: each step moves it by the commanded wheel travel. So a contact
step starts the body at rest; a first substep only applies the force m·v*/h that brings it to the
target velocity v* (Chipmunk integrates positions before velocities, and the contact solver then
corrects that velocity), and S more substeps of h = 1/S move it. In free space that is exactly one
step of travel. Setting `body.velocity` instead would let the robot sink into walls: the position
would move with an uncorrected velocity before any contact is solved.
"""

from __future__ import annotations

import functools

import numpy as np
import pymunk
from pymunk._chipmunk import lib as _cp

from sim import chipmunk
from sim.spec import WorldSpec


class ContactSolver:
    """Per-trial pymunk spaces, used only on steps where a robot could touch an obstacle."""

    def __init__(self, world: WorldSpec, n_trials: int, native: bool | None = None) -> None:
        """`native` None: Chipmunk is called from numba where `native_calls_ok` allows it."""
        ph, r = world.physics, world.robot.radius_mm
        self.substeps = ph.substeps
        self.h = 1.0 / ph.substeps
        self.mass = ph.mass
        self.moment = pymunk.moment_for_circle(ph.mass, 0.0, r)
        self.spaces: list[pymunk.Space] = []
        self.bodies: list[pymunk.Body] = []
        self.shapes: list[pymunk.Circle] = []
        self.world = world
        # The Chipmunk objects' addresses, for the native path (the lists keep them alive).
        self.ptrs = np.zeros((3, n_trials), dtype=np.uint64)
        for i in range(n_trials):
            self._set(i, *self._space())
        self.native = native_calls_ok() if native is None else native
        self.fns = chipmunk.addresses() if self.native else np.zeros(0, dtype=np.uint64)

    def _set(self, i: int, space: pymunk.Space, body: pymunk.Body, shape: pymunk.Circle) -> None:
        if i == len(self.spaces):
            self.spaces.append(space)
            self.bodies.append(body)
            self.shapes.append(shape)
        self.spaces[i], self.bodies[i], self.shapes[i] = space, body, shape
        for row, cdata in enumerate((space._space, body._body, shape._shape)):
            self.ptrs[row, i] = chipmunk.pointer(cdata)

    def _space(self) -> tuple[pymunk.Space, pymunk.Body, pymunk.Circle]:
        """A fresh Space with the static walls and the robot."""
        world = self.world
        ph, r = world.physics, world.robot.radius_mm
        space = pymunk.Space()
        space.collision_slop = ph.collision_slop_mm
        space.collision_persistence = 1  # only arbiters touching after the last substep stay
        walls = pymunk.Body(body_type=pymunk.Body.STATIC)
        space.add(walls)
        for rect in world.all_rects():
            corners = [
                (rect.x0, rect.y0),
                (rect.x1, rect.y0),
                (rect.x1, rect.y1),
                (rect.x0, rect.y1),
            ]
            brick = pymunk.Poly(walls, corners)
            brick.friction = ph.friction
            space.add(brick)
        body = pymunk.Body(ph.mass, self.moment)
        shape = pymunk.Circle(body, r + ph.skin_mm)
        shape.friction = ph.friction
        space.add(body, shape)
        return space, body, shape

    def renew(self) -> None:
        """Fresh spaces for every trial. Re-adding a shape to drop cached arbiters gives it a new
        id, and the ids order Chipmunk's contact work, so a space carries a little history; the
        runner renews the spaces where checkpoints are taken (`PhysicsSpec.renew_each_period`),
        so that a resumed run sees exactly the spaces the uninterrupted one saw."""
        for i in range(len(self.spaces)):
            self._set(i, *self._space())

    def step(
        self,
        idx: np.ndarray,
        x: np.ndarray,
        y: np.ndarray,
        a: np.ndarray,
        target: np.ndarray,
        dirty: np.ndarray,
    ) -> None:
        """Advance trials idx by one simulator step toward target (vx, vy, ω), with contacts.

        Michel's frame has Y down, so his heading α is minus pymunk's body angle. `dirty[i]`
        says the space may hold cached arbiters from trial i's previous contact step.

        The shapes, bodies and spaces are driven through Chipmunk's C functions
        (`pymunk._chipmunk.lib`) rather than pymunk's properties, `Space.add`/`remove` and
        `Space.step`: the same C calls with the same values (the properties only forward to
        them; the Python methods add bookkeeping for callbacks, deferred adds and the `shapes`
        listing that these spaces never use), without the Python overhead that made contacts a
        fifth of a batched step (issue 16); where `native_calls_ok`, by a numba kernel that makes
        the same calls by address (`sim.chipmunk.contact_kernel`)."""
        if self.native:
            chipmunk.contact_kernel(
                self.fns,
                idx,
                self.ptrs[0],
                self.ptrs[1],
                self.ptrs[2],
                x,
                y,
                a,
                target,
                dirty,
                self.mass,
                self.moment,
                self.h,
                self.substeps,
            )
            return
        m, inertia, h, cp = self.mass, self.moment, self.h, _cp
        for i in idx.tolist():
            cp_space, cp_body = self.spaces[i]._space, self.bodies[i]._body
            if dirty[i]:  # drop cached arbiters: contacts start fresh every step
                cp_shape = self.shapes[i]._shape
                cp.cpSpaceRemoveShape(cp_space, cp_shape)
                cp.cpSpaceAddShape(cp_space, cp_shape)
            cp.cpBodySetPosition(cp_body, (float(x[i]), float(y[i])))
            cp.cpBodySetAngle(cp_body, -float(a[i]))
            cp.cpBodySetVelocity(cp_body, (0.0, 0.0))
            cp.cpBodySetAngularVelocity(cp_body, 0.0)
            vx_t, vy_t, w_t = float(target[i, 0]), float(target[i, 1]), -float(target[i, 2])
            # Substep 0 starts at rest: its force takes the velocity to the target. The last
            # substep only moves; its velocity update is discarded (the next step starts at rest).
            cp.cpBodySetForce(cp_body, (m * vx_t / h, m * vy_t / h))
            cp.cpBodySetTorque(cp_body, inertia * w_t / h)
            cp.cpSpaceStep(cp_space, h)
            for _ in range(self.substeps - 1):
                v = cp.cpBodyGetVelocity(cp_body)
                cp.cpBodySetForce(cp_body, (m * (vx_t - v.x) / h, m * (vy_t - v.y) / h))
                w = cp.cpBodyGetAngularVelocity(cp_body)
                cp.cpBodySetTorque(cp_body, inertia * (w_t - w) / h)
                cp.cpSpaceStep(cp_space, h)
            cp.cpSpaceStep(cp_space, h)
            pos = cp.cpBodyGetPosition(cp_body)
            x[i], y[i] = pos.x, pos.y
            a[i] = -cp.cpBodyGetAngle(cp_body)
            dirty[i] = True  # until the after-move pass finds the body clear of every wall


@functools.cache
def native_calls_ok() -> bool:
    """May contact steps call Chipmunk from numba? Only on an ABI whose struct passing
    `sim.chipmunk` declares, and only if a few hundred contact steps of both paths from the same
    random poses (robots overlapping walls, pushed out by the solver) agree bit for bit; checked
    once per process."""
    return chipmunk.abi_supported() and _paths_agree()


def _paths_agree(trials: int = 12, steps: int = 25) -> bool:
    from sim.spec import default_world  # a world with inner obstacles and corners

    world = default_world()
    rng = np.random.default_rng(16)
    n = trials
    poses = [rng.uniform(0.0, world.width_mm, n), rng.uniform(0.0, world.height_mm, n)]
    poses.append(rng.uniform(-np.pi, np.pi, n))
    runs = []
    for native in (False, True):
        solver = ContactSolver(world, n, native=native)
        x, y, a = (p.copy() for p in poses)
        dirty = np.zeros(n, dtype=np.bool_)
        draws = np.random.default_rng(17)
        for step in range(steps):
            target = draws.uniform(-6.0, 6.0, (n, 3)) * np.array([1.0, 1.0, 0.05])
            idx = np.flatnonzero(draws.random(n) < 0.8).astype(np.int64)
            solver.step(idx, x, y, a, target, dirty)
            dirty[draws.random(n) < 0.3] = False  # some spaces left clean, as after_move does
            if step == steps // 2:
                solver.renew()
        runs.append(np.concatenate([x, y, a, dirty.astype(np.float64)]))
    return bool(np.array_equal(runs[0].view(np.uint64), runs[1].view(np.uint64)))
