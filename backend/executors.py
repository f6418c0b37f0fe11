"""Executors supply processes; the dispatcher owns the data. Both stream the same messages.

- `LocalExecutor`: long-lived worker processes (spawn context, one per core by default), each
  with its own pair of pipes — a SIGKILLed worker cannot corrupt a shared queue, and its death
  shows up as end-of-file on its pipe, which is reported as a failed job (the dispatcher then
  retries the batch from its last checkpoints) and the worker is replaced.
- `RayExecutor`: one streaming-generator task per batch on a Ray cluster (`RAY_ADDRESS`) or, without
  one, on a one-node head it starts on 127.0.0.1 (`backend.ray_node`: loopback listeners only, gone
  within seconds of this process, even after a SIGKILL); a crashed Ray worker or a lost node
  surfaces as an exception on the generator.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing as mp
import os
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from typing import TYPE_CHECKING, Any, Protocol

from backend.protocol import (
    CancelJob,
    FromWorker,
    JobEvent,
    JobFailed,
    JobFinished,
    JobSpec,
    Message,
    StopWorker,
    WorkerReady,
)

if TYPE_CHECKING:
    from lab.runner import BatchEvent

from backend import ray_node

log = logging.getLogger("alec.executor")


Sink = Callable[[Message], None]


class Executor(Protocol):
    """What the dispatcher needs from an executor. Messages go to the bound sink from any
    thread; `submit` is only called when `free_slots() > 0`."""

    def bind(self, sink: Sink) -> None: ...
    def free_slots(self) -> int: ...
    def submit(self, job: JobSpec) -> None: ...
    def cancel(self, job_id: int) -> None: ...
    def shutdown(self) -> None: ...


# -- local ---------------------------------------------------------------------------------------


@dataclass
class _Slot:
    proc: Any = None  # multiprocessing.Process (spawn context)
    jobs: Connection | None = None  # parent -> worker
    events: Connection | None = None  # worker -> parent
    job_id: int | None = None
    pid: int | None = None
    ready: bool = False


@dataclass
class _LocalState:
    slots: list[_Slot] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)


class LocalExecutor:
    """A pool of worker processes on this machine."""

    def __init__(self, workers: int, *, eager: bool = True, niceness: int | None = None) -> None:
        """`niceness`: of the worker processes (default `backend.worker.WORKER_NICENESS`)."""
        self.workers = workers
        self._niceness = niceness
        self._ctx = mp.get_context("spawn")
        self._state = _LocalState(slots=[_Slot() for _ in range(workers)])
        self._sink: Sink = lambda _msg: None
        self._wake_r, self._wake_w = self._ctx.Pipe(duplex=False)
        self._stopping = False
        self._reader = threading.Thread(target=self._read_loop, name="alec-executor", daemon=True)
        self._reader.start()
        if eager:  # start every worker now, so that the first batch does not wait for imports
            with self._state.lock:
                for slot in self._state.slots:
                    self._start(slot)

    # The dispatcher side ---------------------------------------------------------------------

    def bind(self, sink: Sink) -> None:
        self._sink = sink

    def free_slots(self) -> int:
        with self._state.lock:
            return sum(1 for s in self._state.slots if s.job_id is None)

    def worker_pids(self) -> list[int]:
        """PIDs of the live worker processes (for operators and tests)."""
        with self._state.lock:
            return [s.pid for s in self._state.slots if s.pid is not None]

    def ready_workers(self) -> int:
        """Workers that have finished importing the science stack."""
        with self._state.lock:
            return sum(1 for s in self._state.slots if s.ready)

    def busy_pids(self) -> list[int]:
        with self._state.lock:
            return [s.pid for s in self._state.slots if s.pid is not None and s.job_id is not None]

    def submit(self, job: JobSpec) -> None:
        with self._state.lock:
            slot = next(s for s in self._state.slots if s.job_id is None)
            if slot.proc is None or not slot.proc.is_alive():
                self._start(slot)
            slot.job_id = job.job_id
            jobs = slot.jobs
        assert jobs is not None
        try:
            jobs.send(job)
        except OSError as exc:  # the worker died between start and send
            self._sink(JobFailed(job.job_id, f"could not hand the batch to a worker: {exc}"))

    def cancel(self, job_id: int) -> None:
        with self._state.lock:
            slot = next((s for s in self._state.slots if s.job_id == job_id), None)
            jobs = slot.jobs if slot else None
        if jobs is not None:
            with contextlib.suppress(OSError):
                jobs.send(CancelJob(job_id))

    def shutdown(self) -> None:
        self._stopping = True
        self._wake_w.send(b"x")
        with self._state.lock:
            slots = list(self._state.slots)
        for slot in slots:
            if slot.proc is None:
                continue
            try:
                if slot.job_id is None and slot.jobs is not None:
                    slot.jobs.send(StopWorker())
                else:
                    slot.proc.terminate()
            except OSError:
                pass
        for slot in slots:
            if slot.proc is not None:
                slot.proc.join(timeout=5)
                if slot.proc.is_alive():
                    slot.proc.kill()
                    slot.proc.join(timeout=5)
        self._reader.join(timeout=5)

    # Worker management -----------------------------------------------------------------------

    def _start(self, slot: _Slot) -> None:
        from backend import worker

        jobs_r, jobs_w = self._ctx.Pipe(duplex=False)
        events_r, events_w = self._ctx.Pipe(duplex=False)
        niceness = worker.WORKER_NICENESS if self._niceness is None else self._niceness
        proc = self._ctx.Process(
            target=worker.main, args=(jobs_r, events_w, os.getpid(), niceness), daemon=True
        )
        proc.start()
        jobs_r.close()
        events_w.close()  # the worker holds the only write end: its death is EOF here
        slot.proc, slot.jobs, slot.events, slot.pid = proc, jobs_w, events_r, proc.pid
        self._wake_w.send(b"x")

    def _read_loop(self) -> None:
        while not self._stopping:
            with self._state.lock:
                conns: dict[Connection, _Slot] = {
                    s.events: s for s in self._state.slots if s.events
                }
            ready = wait([*conns, self._wake_r], timeout=1.0)
            for conn in ready:
                if conn is self._wake_r:
                    self._wake_r.recv()
                    continue
                assert isinstance(conn, Connection)
                slot = conns[conn]
                try:
                    msg = conn.recv()
                except (EOFError, OSError):
                    self._died(slot)
                    continue
                self._deliver(slot, msg)

    def _deliver(self, slot: _Slot, msg: FromWorker) -> None:
        if isinstance(msg, WorkerReady):
            with self._state.lock:
                slot.ready = True
            return
        if isinstance(msg, JobEvent):
            self._sink(msg)
            return
        with self._state.lock:
            if slot.job_id == msg.job_id:
                slot.job_id = None
        self._sink(msg)

    def _died(self, slot: _Slot) -> None:
        proc = slot.proc
        if proc is not None:
            proc.join(timeout=5)
        code = proc.exitcode if proc is not None else None
        with self._state.lock:
            job_id = slot.job_id
            if slot.events is not None:
                slot.events.close()
            if slot.jobs is not None:
                slot.jobs.close()
            pid = slot.pid
            slot.proc = slot.jobs = slot.events = slot.pid = None
            slot.job_id = None
            slot.ready = False
        if self._stopping:
            return
        log.warning("worker %s died (exit code %s)", pid, code)
        if job_id is not None:
            self._sink(JobFailed(job_id, f"worker process {pid} died (exit code {code})"))


# -- ray -----------------------------------------------------------------------------------------


def _ray_run_batch(
    spec_json: dict[str, Any],
    indices: list[int],
    resume: dict[int, bytes] | None,
    checkpoint_every: int,
) -> Iterator[BatchEvent]:
    from backend.worker import run_job, single_thread

    single_thread()
    yield from run_job(spec_json, indices, resume, checkpoint_every)


class RayExecutor:
    """Batches as Ray streaming-generator tasks (one CPU each)."""

    def __init__(
        self, workers: int, address: str | None = None, *, object_store_memory: int | None = None
    ) -> None:
        address = address or os.environ.get("RAY_ADDRESS") or None
        self._head: ray_node.RayNode | None = None
        if address is None:
            if ray_node.local_head_settings_missed():
                raise RuntimeError(
                    "Ray was imported before the executor could set it up for a loopback head; "
                    "start a head (`ray start --head`) and set RAY_ADDRESS"
                )
            head = ray_node.start_local_head(workers, object_store_memory=object_store_memory)
            self._head, address = head.node, head.address
            os.environ.update(head.client_env)  # before Ray reads it, at import
        import ray

        self._ray = ray
        self._owns_ray = not ray.is_initialized()
        if self._owns_ray:
            try:
                ray.init(address=address, log_to_driver=False)
            except BaseException:
                self._stop_head()
                raise
        self._remote = ray.remote(num_returns="streaming", max_retries=0, num_cpus=1)(
            _ray_run_batch
        )
        self.workers = workers
        self._sink: Sink = lambda _msg: None
        self._lock = threading.Lock()
        self._jobs: dict[int, tuple[Any, threading.Event]] = {}

    @property
    def head(self) -> ray_node.RayNode | None:
        """The head this executor started, if it started one."""
        return self._head

    def _stop_head(self) -> None:
        if self._head is not None:
            self._head.stop()
            self._head = None

    def bind(self, sink: Sink) -> None:
        self._sink = sink

    def free_slots(self) -> int:
        with self._lock:
            return self.workers - len(self._jobs)

    def submit(self, job: JobSpec) -> None:
        gen = self._remote.remote(
            job.spec_json, list(job.indices), job.resume, job.checkpoint_every
        )
        stop = threading.Event()
        with self._lock:
            self._jobs[job.job_id] = (gen, stop)
        threading.Thread(
            target=self._consume, args=(job.job_id, gen, stop), name="alec-ray", daemon=True
        ).start()

    def _consume(self, job_id: int, gen: Any, stop: threading.Event) -> None:
        msg: Message = JobFinished(job_id)
        try:
            for ref in gen:
                if stop.is_set():
                    break
                event = self._ray.get(ref)
                if stop.is_set():
                    break
                self._sink(JobEvent(job_id, event))
        except Exception as exc:  # a crashed worker, a raised error or a cancel
            msg = JobFinished(job_id) if stop.is_set() else JobFailed(job_id, repr(exc))
        with self._lock:
            self._jobs.pop(job_id, None)
        self._sink(msg)

    def cancel(self, job_id: int) -> None:
        with self._lock:
            entry = self._jobs.get(job_id)
        if entry is None:
            return
        gen, stop = entry
        stop.set()
        with contextlib.suppress(Exception):
            self._ray.cancel(gen)

    def shutdown(self) -> None:
        with self._lock:
            ids = list(self._jobs)
        for job_id in ids:
            self.cancel(job_id)
        if self._owns_ray:
            self._ray.shutdown()
        self._stop_head()


def make_executor(kind: str, workers: int) -> Executor:
    if kind == "ray":
        return RayExecutor(workers)
    return LocalExecutor(workers)
