"""The messages of a batch's life, between the dispatcher, an executor and a worker process.

    dispatcher ── JobSpec ──> executor ── ToWorker: JobSpec | CancelJob | StopWorker ──> worker
    dispatcher <── Message ── executor <── FromWorker: WorkerReady | JobEvent | JobFinished
                                                      | JobFailed ── worker

Every message is a frozen dataclass (pickled over the local executor's pipes; Ray carries the
`BatchEvent`s themselves). A worker never opens the database: what it computes reaches the
store only as `JobEvent`s the dispatcher persists.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from lab.runner import BatchEvent


@dataclass(frozen=True)
class JobSpec:
    """One batch: trials `indices` of an experiment, optionally resumed from checkpoints."""

    job_id: int
    spec_json: dict[str, Any]
    """The `ExperimentSpec` as JSON (the worker validates it again)."""
    indices: tuple[int, ...]
    resume: dict[int, bytes] | None
    """Trial index → the checkpoint to continue from, or None for a fresh start."""
    checkpoint_every: int


@dataclass(frozen=True)
class JobEvent:
    """A period of the batch finished: its indicators and any checkpoints due."""

    job_id: int
    event: BatchEvent


@dataclass(frozen=True)
class JobFailed:
    """The batch stopped with an error (a traceback, or why its worker died)."""

    job_id: int
    error: str


@dataclass(frozen=True)
class JobFinished:
    """The batch ran to its end, or stopped after a cancel."""

    job_id: int


Message = JobEvent | JobFailed | JobFinished
"""What an executor hands the dispatcher."""


@dataclass(frozen=True)
class CancelJob:
    """Stop batch `job_id` before its next period."""

    job_id: int


@dataclass(frozen=True)
class StopWorker:
    """Exit the worker process (sent to an idle worker at shutdown)."""


ToWorker = JobSpec | CancelJob | StopWorker
"""What a local worker reads from its jobs pipe."""


@dataclass(frozen=True)
class WorkerReady:
    """The worker has imported the science stack and waits for jobs."""

    pid: int


FromWorker = WorkerReady | JobEvent | JobFinished | JobFailed
"""What a local worker writes to its events pipe."""

_job_ids = itertools.count(1)


def next_job_id() -> int:
    """Job ids are unique per process, so an executor can outlive a dispatcher."""
    return next(_job_ids)
