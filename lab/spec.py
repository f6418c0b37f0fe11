"""The experiment: one controller × one world × N trials, with the paper's protocol as default."""

from __future__ import annotations

from typing import Annotated, Any, Self

from pydantic import BaseModel, Field, model_validator

from agent.spec import ControllerSpec
from sim.spec import DEFAULT_WORLD, SPEC_CONFIG, WorldSpec, reject_loose_ints, world_preset

Trials = Annotated[int, Field(ge=1, le=10_000)]
"""A trial count (also `POST /api/experiments`' bound)."""
Steps = Annotated[int, Field(ge=1, le=100_000_000)]
"""A number of steps: a trial's, a period's, the summary's."""
Seed = Annotated[int, Field(ge=0, lt=2**63)]
"""A root seed (a 63-bit integer: every database stores it)."""


class ExperimentSpec(BaseModel):
    """What `alec run` and `POST /api/experiments` take. Immutable once created."""

    # each field's docstring is its OpenAPI description
    model_config = SPEC_CONFIG

    @model_validator(mode="before")
    @classmethod
    def _strict_ints(cls, data: Any) -> Any:
        return reject_loose_ints(cls, data)

    controller: ControllerSpec
    """The controller configuration."""
    world: WorldSpec = Field(default_factory=lambda: world_preset(DEFAULT_WORLD))
    """The world configuration (the calibrated reproduction world, `sim.spec.DEFAULT_WORLD`,
    by default)."""
    trials: Trials = 100
    """[PAPER §5.3] independent trials, each a new robot at a random start pose."""
    steps: Steps = 3_000_000
    """[PAPER §5.3] steps per trial."""
    period: Steps = 50_000
    """[PAPER §5.3] steps per period (60 periods of 50,000 in the paper)."""
    seed: Seed = 0
    """Root seed; trial i's streams derive from (seed, i) alone."""
    summary_steps: Steps = 500_000
    """[PAPER §5.3] tables summarise the last 500,000 steps of each trial (last 1/6 if shorter)."""

    end_moving_mm: Annotated[float, Field(ge=0, le=1000)] = 10.0
    """[DEFAULT] a trial whose last period has a mean 100-step bounding-box diagonal of at least
    this ended 'moving' (Table 4's text cells, spec §11.2)."""
    end_bumping_pct: Annotated[float, Field(ge=0, le=100)] = 50.0
    """[DEFAULT] otherwise it ended 'bumping' (pushing against a wall) when at least this % of
    its last period's steps had BUMP, else 'stationary'."""

    @model_validator(mode="after")
    def _periods(self) -> Self:
        if self.period > self.steps:
            raise ValueError("period: must not exceed steps")
        if self.steps % self.period:
            raise ValueError("period: must divide steps")
        w = self.world.distance_window
        if self.period % w:
            raise ValueError(f"period: must be a multiple of the distance window ({w} steps)")
        return self

    @property
    def n_periods(self) -> int:
        return self.steps // self.period

    def summary_periods(self) -> int:
        """Periods in the table summary: the last `summary_steps`, or the last sixth of a trial
        too short for that (at least one period)."""
        steps = self.summary_steps if self.summary_steps < self.steps else self.steps // 6
        return max(1, steps // self.period)


def trial_seed(root: int, index: int) -> int:
    """The seed of trial `index`: depends on (root, index) only, never on batching."""
    import numpy as np  # here: `alec --help` and `alec presets` start without numpy

    ss = np.random.SeedSequence(entropy=root, spawn_key=(index,))
    return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))
