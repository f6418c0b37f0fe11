"""The world contract: N independent Khepera trials advanced in lockstep.

    world = BatchWorld(spec, seeds)      # one trial per seed, random start poses
    obs = world.sense()                  # sensors, energy, availability at the current poses
    world.move(cmd)                      # cmd (N, 2) wheel speeds (v_L, v_R); moves and collides

A step is `sense` then `move`, as Michel's RobotRun (InitSensors → StepRobot → SolveEffectors →
TestCollision). All arrays are preallocated; `sense` returns views that the next step overwrites.
A trial's numbers depend only on its spec and seed, never on the batch it runs in.
"""

from __future__ import annotations

import numpy as np

from sim import kernels as kn
from sim.khepera import N_SENSORS, compile_world
from sim.observation import Observation
from sim.physics import ContactSolver
from sim.rng import STREAM_START, seed_streams
from sim.spec import WorldSpec

STATE_FIELDS = ("x", "y", "a", "cmd", "energy", "bump", "disp", "src", "rng", "dirty")
"""The arrays that make up a trial's complete world state (a checkpoint stores these)."""


class BatchWorld:
    """N trials of one world in lockstep. See the module docstring for the contract."""

    def __init__(self, spec: WorldSpec, seeds: np.ndarray) -> None:
        self.spec = spec
        self.cw = compile_world(spec)
        n = len(seeds)
        self.n = n
        L = len(spec.sources)
        self.rng = seed_streams(np.asarray(seeds, dtype=np.int64))
        self.x, self.y, self.a = np.zeros(n), np.zeros(n), np.zeros(n)
        self.px, self.py = np.zeros(n), np.zeros(n)
        self.target = np.zeros((n, 3))
        self.cmd = np.zeros((n, 2))
        self.energy = np.full(n, spec.energy.start)
        self.bump = np.zeros(n, dtype=np.bool_)
        self.contact = np.zeros(n, dtype=np.bool_)
        self.dirty = np.zeros(n, dtype=np.bool_)
        """(N,) trial i's pymunk space may hold cached arbiters (see `sim/physics.py`)."""
        self.disp = np.zeros(n)
        self.near = np.full((n, 5), np.nan)
        """(N, 5) `kernels.nearest_obstacle` (edge gap, dx, dy) and the pose (x, y) it was found
        at, left by each move for the next: derived from the poses, so not part of the state."""
        self.src = np.zeros((n, L, 4), dtype=np.int64)
        self.src[:, :, kn.SRC_ON] = 1
        self.src[:, :, kn.SRC_RELEASES] = spec.energy.releases
        self.rear_lamp = np.zeros((n, L))
        self.lamp_visible = np.zeros(L, dtype=np.bool_)
        """Scratch for the sensor kernel: which lamps the current robot may see."""
        self.obs = Observation(
            prox=np.zeros((n, N_SENSORS)),
            light=np.zeros((n, N_SENSORS)),
            energy=self.energy,
            bump=self.bump,
            disp=self.disp,
            light_intensity=np.zeros(n),
            obstacle=np.zeros(n),
            availability=np.zeros(n),
        )
        self.contacts = ContactSolver(spec, n)
        self.contact_steps = 0
        """Robot-steps resolved by pymunk so far (for benchmarks)."""
        for i in range(n):
            self._place(i)

    def _place(self, i: int) -> None:
        if self.spec.start_pose is not None:
            self.x[i], self.y[i], self.a[i] = self.spec.start_pose
            return
        cw, w = self.cw, self.spec
        self.x[i], self.y[i], self.a[i] = kn.start_pose(
            cw.rects,
            cw.bitmap,
            cw.pockets,
            cw.origin,
            w.width_mm,
            w.height_mm,
            w.start_clearance_mm,
            cw.params,
            self.rng,
            i,
            STREAM_START,
        )

    def sense(self) -> Observation:
        """Sources react to last step's bump, sensors read the current pose, energy is used and
        gained (spec §9.1 steps 1–2)."""
        cw, o = self.cw, self.obs
        kn.sense_kernel(
            self.x,
            self.y,
            self.a,
            self.bump,
            self.cmd,
            cw.bitmap,
            cw.clear_q,
            cw.probe_skip_q,
            cw.probe_reach_q,
            cw.probe_disc_q,
            cw.origin,
            cw.lamps,
            self.src,
            cw.params,
            self.rng,
            o.prox,
            o.light,
            self.rear_lamp,
            o.light_intensity,
            o.obstacle,
            self.lamp_visible,
            self.energy,
            o.availability,
        )
        return o

    def begin_period(self) -> None:
        """Called by the runner where checkpoints may be taken (`PhysicsSpec.renew_each_period`)."""
        if self.spec.physics.renew_each_period:
            self.contacts.renew()

    def move(self, cmd: np.ndarray) -> None:
        """Apply wheel speeds (N, 2) = (v_L, v_R): free robots in the kernel, the ones that may
        touch an obstacle through pymunk; then BUMP and displacement."""
        cw = self.cw
        self.cmd[:] = cmd
        contacts = kn.motion_kernel(
            self.x,
            self.y,
            self.a,
            self.px,
            self.py,
            self.cmd,
            cw.params,
            self.rng,
            cw.rects,
            self.target,
            self.contact,
            self.near,
        )
        if contacts:
            idx = self.contact.nonzero()[0]
            self.contacts.step(idx, self.x, self.y, self.a, self.target, self.dirty)
            self.contact_steps += len(idx)
        kn.after_move_kernel(
            self.x,
            self.y,
            self.a,
            self.px,
            self.py,
            cw.rects,
            cw.params,
            self.contact,
            self.bump,
            self.disp,
            self.near,
            self.dirty,
        )

    def get_state(self, i: int) -> dict[str, np.ndarray]:
        """Trial i's complete world state (copies)."""
        return {f: np.array(getattr(self, f)[i]) for f in STATE_FIELDS}

    def set_state(self, i: int, state: dict[str, np.ndarray]) -> None:
        for f in STATE_FIELDS:
            getattr(self, f)[i] = state[f]
