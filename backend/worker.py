"""The local executor's worker process: runs `lab.runner.run_batch` and streams its events.

A worker never opens the database. It reads jobs from one pipe and writes events to another;
before each period (`run_batch(stop=…)`) it looks for a cancel message, so a cancel takes
effect within one period.
It exits by itself when its parent (the server) disappears.
"""

from __future__ import annotations

import contextlib
import functools
import os
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from multiprocessing.connection import Connection
from typing import TYPE_CHECKING, Any

from backend.protocol import (
    CancelJob,
    FromWorker,
    JobEvent,
    JobFailed,
    JobFinished,
    JobSpec,
    StopWorker,
    ToWorker,
    WorkerReady,
)

if TYPE_CHECKING:
    from lab.runner import BatchEvent


def single_thread() -> None:
    """One BLAS/torch thread per worker process (the batch is the unit of parallelism)."""
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    try:
        import torch

        torch.set_num_threads(1)
    except Exception:  # torch is optional for some controllers
        pass


WORKER_NICENESS = 10
"""Local workers run below the server's priority: on a machine whose cores they fill, the API
(reads, the dispatcher's writes) and the live view still get the CPU when they need it, and a
starting server answers before its workers have imported the science stack. It changes no
result, only who waits."""


def lower_priority(niceness: int) -> None:
    if niceness > 0:
        with contextlib.suppress(OSError):
            os.nice(niceness)


def _watch_parent(parent_pid: int) -> None:
    while True:
        time.sleep(1.0)
        if os.getppid() != parent_pid:
            os._exit(1)


def _cancelled(jobs: Connection, job_id: int) -> bool:
    while jobs.poll():
        msg: ToWorker = jobs.recv()
        if isinstance(msg, StopWorker):
            os._exit(0)
        if isinstance(msg, CancelJob) and msg.job_id == job_id:
            return True
    return False


def run_job(
    spec_json: dict[str, Any],
    indices: list[int],
    resume: dict[int, bytes] | None,
    checkpoint_every: int,
    stop: Callable[[], bool] | None = None,
) -> Iterator[BatchEvent]:
    """The event iterator of one batch (shared by the local and the Ray executor)."""
    from lab.runner import run_batch
    from lab.spec import ExperimentSpec

    exp = ExperimentSpec.model_validate(spec_json)
    return run_batch(
        exp, indices, resume=resume or None, checkpoint_every=checkpoint_every, stop=stop
    )


def _send(events: Connection, msg: FromWorker) -> None:
    events.send(msg)


def main(
    jobs: Connection, events: Connection, parent_pid: int, niceness: int = WORKER_NICENESS
) -> None:
    """Worker loop: a JobSpec -> a JobEvent per period, then JobFinished or JobFailed (with
    the traceback); StopWorker (or the pipe's end) exits (`backend.protocol`)."""
    lower_priority(niceness)
    single_thread()
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()
    import lab.runner  # pay the import (torch, numba) before the first job

    del lab.runner
    _send(events, WorkerReady(os.getpid()))
    while True:
        try:
            msg: ToWorker = jobs.recv()
        except EOFError:
            return
        if isinstance(msg, StopWorker):
            return
        if not isinstance(msg, JobSpec):
            continue  # a cancel for a batch that has ended
        job_id = msg.job_id
        try:
            stop = functools.partial(_cancelled, jobs, job_id)
            indices = list(msg.indices)
            for ev in run_job(msg.spec_json, indices, msg.resume, msg.checkpoint_every, stop):
                _send(events, JobEvent(job_id, ev))
            _send(events, JobFinished(job_id))
        except (BrokenPipeError, EOFError):
            return
        except Exception:
            _send(events, JobFailed(job_id, traceback.format_exc(limit=20)))
