"""The batched trial runner: N trials of one experiment in lockstep, period by period.

    for event in run_batch(exp, indices=range(exp.trials)):
        ...  # event.records: one PeriodRecord per trial; event.checkpoints: trial -> bytes

Results depend only on (experiment, trial index): not on the batch, the worker or a resume.
"""

from __future__ import annotations

import hashlib
import io
import json
import time
import zlib
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from agent.controller import BatchController
from lab import accumulators as ind
from lab.spec import ExperimentSpec, trial_seed
from sim.world import BatchWorld

CHECKPOINT_FORMAT = 1


@dataclass(frozen=True)
class PeriodRecord:
    """One trial's indicators for one period."""

    trial: int
    period: int
    values: dict[str, float]


@dataclass(frozen=True)
class BatchEvent:
    """What a batch yields at the end of every period."""

    period: int
    """The period that just finished (0-based)."""
    records: list[PeriodRecord]
    """One per trial of the batch, in the batch's order."""
    checkpoints: dict[int, bytes]
    """Trial index → complete state at the end of `period` (empty when not due)."""
    done: bool
    """True on the last period."""
    trial_steps_per_s: float
    """Throughput of this period (SPS × trials)."""


class Batch:
    """The live objects of a running batch: world, controller, accumulators."""

    def __init__(self, exp: ExperimentSpec, indices: Sequence[int]) -> None:
        if exp.controller.qnet is not None:
            import torch  # only controllers with Q-nets pay for torch

            torch.set_num_threads(1)  # one torch thread per worker process (STYLE.md)
        self.exp = exp
        self.indices = [int(i) for i in indices]
        if len(set(self.indices)) != len(self.indices):
            raise ValueError("indices: trial indices must be distinct")
        bad = [i for i in self.indices if not 0 <= i < exp.trials]
        if bad:
            raise ValueError(f"indices: {bad} outside 0…{exp.trials - 1}")
        self.seeds = np.array([trial_seed(exp.seed, i) for i in self.indices], dtype=np.int64)
        self.world = BatchWorld(exp.world, self.seeds)
        self.ctrl = BatchController(exp.controller, self.seeds, self.world.rng)
        self.acc = ind.new_accumulators(len(self.indices))
        self.next_period = 0

    def run_period(self) -> None:
        """One period of every trial."""
        ind.reset(self.acc)
        self.run_steps(self.next_period * self.exp.period, self.exp.period)
        self.next_period += 1

    def run_steps(self, t0: int, n: int) -> None:
        """The hot loop: steps t0 … t0 + n − 1 of every trial (spec §9.1)."""
        w, ctrl, acc, window = self.world, self.ctrl, self.acc, self.exp.world.distance_window
        period = self.exp.period
        for t in range(t0, t0 + n):
            if t % period == 0:
                w.begin_period()  # 0. where checkpoints are taken: fresh contact spaces
            obs = w.sense()  # 1. sense: sources, sensors, energy use and gain
            cmd = ctrl.step(t, obs)  # 2. goal system, learning and selection at triggers; act
            w.move(cmd)  # 3. move and collide (pymunk only where contact is possible)
            ind.record_step(acc, ctrl.phi, w.energy, w.bump, w.x, w.y, (t + 1) % window == 0)

    def records(self, period: int) -> list[PeriodRecord]:
        unit = self.exp.world.distance_unit_mm
        return [
            PeriodRecord(trial, period, ind.period_values(self.acc, k, unit))
            for k, trial in enumerate(self.indices)
        ]

    # --- checkpoints ---------------------------------------------------------------------------

    def checkpoint(self, k: int) -> bytes:
        """The complete state of the k-th trial of the batch at the current period boundary."""
        arrays: dict[str, np.ndarray] = {f"w.{n}": v for n, v in self.world.get_state(k).items()}
        arrays.update(self.ctrl.get_state(k))
        meta = {
            "format": CHECKPOINT_FORMAT,
            "experiment": experiment_hash(self.exp),
            "trial": self.indices[k],
            "period": self.next_period - 1,
        }
        return zlib.compress(pack_arrays(meta, arrays), 6)

    def restore(self, k: int, blob: bytes) -> int:
        """Load a checkpoint into the k-th trial; returns its period."""
        meta, arrays = decode_checkpoint(blob)
        if meta["experiment"] != experiment_hash(self.exp):
            raise ValueError("resume: the checkpoint belongs to another experiment spec")
        if meta["trial"] != self.indices[k]:
            raise ValueError(f"resume: checkpoint of trial {meta['trial']}, not {self.indices[k]}")
        self.world.set_state(k, {n[2:]: v for n, v in arrays.items() if n.startswith("w.")})
        self.ctrl.set_state(k, {n: v for n, v in arrays.items() if not n.startswith("w.")})
        return int(meta["period"])

    def resume(self, blobs: Mapping[int, bytes]) -> None:
        missing = [i for i in self.indices if i not in blobs]
        if missing:
            raise ValueError(f"resume: no checkpoint for trials {missing}")
        periods = {self.restore(k, blobs[i]) for k, i in enumerate(self.indices)}
        if len(periods) != 1:
            raise ValueError(f"resume: checkpoints are at different periods {sorted(periods)}")
        self.next_period = periods.pop() + 1


def pack_arrays(meta: Mapping[str, object], arrays: Mapping[str, np.ndarray]) -> bytes:
    """A JSON header and named arrays as one .npz blob (no pickle)."""
    buf = io.BytesIO()
    header = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    np.savez(buf, __meta__=header, **arrays)  # type: ignore[arg-type]  # numpy stubs
    return buf.getvalue()


def unpack_arrays(data: bytes) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The inverse of `pack_arrays`."""
    with np.load(io.BytesIO(data)) as z:
        arrays = {n: z[n] for n in z.files}
    return json.loads(arrays.pop("__meta__").tobytes()), arrays


def experiment_hash(exp: ExperimentSpec) -> str:
    return hashlib.sha256(exp.model_dump_json().encode()).hexdigest()[:16]


def decode_checkpoint(blob: bytes) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """(header, arrays) of a checkpoint."""
    return unpack_arrays(zlib.decompress(blob))


def checkpoint_period(blob: bytes) -> int:
    """The period a checkpoint was taken at (its state is at the end of that period)."""
    return int(decode_checkpoint(blob)[0]["period"])


def run_batch(
    exp: ExperimentSpec,
    indices: Sequence[int],
    resume: Mapping[int, bytes] | None = None,
    checkpoint_every: int = 1,
    stop: Callable[[], bool] | None = None,
) -> Iterator[BatchEvent]:
    """Run the trials `indices` of `exp` in lockstep, yielding one event per period.

    With `resume`, every trial continues from its checkpoint (all at the same period).
    Checkpoints are taken every `checkpoint_every` periods and at the last period.
    `stop()` is polled between periods (cancellation within one period)."""
    batch = Batch(exp, indices)
    if resume:
        batch.resume(resume)
    while batch.next_period < exp.n_periods:
        if stop is not None and stop():
            return
        started = time.perf_counter()
        batch.run_period()
        elapsed = max(time.perf_counter() - started, 1e-9)
        period = batch.next_period - 1
        done = batch.next_period == exp.n_periods
        due = done or (checkpoint_every > 0 and (period + 1) % checkpoint_every == 0)
        cps = {i: batch.checkpoint(k) for k, i in enumerate(batch.indices)} if due else {}
        sps = exp.period * len(batch.indices) / elapsed
        yield BatchEvent(period, batch.records(period), cps, done, sps)


def rules_at(exp: ExperimentSpec, blob: bytes) -> list[dict[str, object]] | None:
    """The rule set stored in a checkpoint; `matches` refers to the trial's last decision state
    (None for controllers without a cognitive system)."""
    if exp.controller.cognitive is None:
        return None
    meta, _ = decode_checkpoint(blob)
    batch = Batch(exp, [int(meta["trial"])])
    batch.restore(0, blob)
    return batch.ctrl.rule_set(0, batch.ctrl.x_prev[0])
