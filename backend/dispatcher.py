"""The dispatcher: the only writer. One thread that owns every database write of the server.

Its inbox carries two kinds of items: write commands from the API (create, cancel, delete, …;
the caller waits on a future) and messages streamed back by the executor (period results and
checkpoints of a batch, a failed batch, a finished batch). Handling them one at a time in one
thread is what keeps SQLite safe and the store consistent:

1. schedule — promote the oldest queued experiment into trial batches when a slot is free,
   load their resume checkpoints, hand them to the executor;
2. persist  — one transaction per batch event (results + checkpoints + progress);
3. recover  — a failed batch is retried from its last checkpoints (bounded attempts); on start,
   experiments left running by a previous server are resumed the same way;
4. cancel   — a cancelled experiment's batches are told to stop and their later events dropped;
5. verify   — an imported trial someone wants to watch is re-simulated (at low priority: only
   when no experiment's batch is waiting) to rebuild its checkpoints; every period is compared
   with the imported indicators and the trial marked verified or mismatch.
"""

from __future__ import annotations

import logging
import math
import queue
import threading
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from pydantic import ValidationError

from backend import analysis
from backend.broker import Broker
from backend.executors import Executor
from backend.models import utcnow
from backend.protocol import JobEvent, JobFailed, JobFinished, JobSpec, Message, next_job_id
from backend.settings import Settings
from backend.store import (
    TERMINAL,
    ExperimentRecord,
    NewMember,
    PeriodRow,
    Progress,
    Store,
    StudyRecord,
)
from backend.versions import code_version
from lab.spec import ExperimentSpec

if TYPE_CHECKING:  # lab.verify imports the runner (numba, torch): only a re-simulation needs it
    from lab.verify import Mismatch

log = logging.getLogger("alec.dispatcher")


@dataclass
class Batch:
    """Trials of one experiment that run together, all resuming from the same period."""

    experiment_id: int
    indices: tuple[int, ...]
    resume_period: int  # -1: from scratch


@dataclass
class ActiveJob:
    job_id: int
    batch: Batch
    trial_steps_per_s: float = 0.0
    done: bool = False


@dataclass
class Resimulation:
    """An imported trial being re-simulated to rebuild its checkpoints and verify it."""

    experiment_id: int
    trial: int
    periods_total: int
    imported: dict[int, dict[str, float]]
    """The stored (imported) indicators, period -> indicator -> value."""
    job_id: int | None = None
    """None: waiting for a free worker."""
    resume_period: int = -1
    """The checkpoint it continues from (a re-simulation a previous server left unfinished)."""
    periods_done: int = 0
    started: float = 0.0
    mismatch: Mismatch | None = None

    @property
    def eta_seconds(self) -> float | None:
        ran = self.periods_done - (self.resume_period + 1)  # by this job
        if self.job_id is None or ran <= 0:
            return None
        elapsed = time.monotonic() - self.started
        return elapsed / ran * (self.periods_total - self.periods_done)


def describe_mismatch(m: Mismatch) -> str:
    """The detail stored with a mismatch: the first differing period and indicator."""
    return m.describe().split(", ", 1)[1]


@dataclass
class _Rate:
    t0: float
    periods0: int
    t: float
    periods: int
    total: int


@dataclass(frozen=True)
class _Command:
    fn: Callable[..., Any]
    args: tuple[Any, ...]
    future: Future[Any] | None


_STOP = object()


def is_imported(rec: ExperimentRecord) -> bool:
    """A completed experiment that never started here: loaded from a results file."""
    return rec.status == "completed" and rec.started_at is None


def progress_payload(
    rec: ExperimentRecord | Progress, eta: float | None, kind: str = "progress"
) -> dict[str, Any]:
    """The body of an SSE progress event."""
    return {
        "type": kind,
        "id": rec.id,
        "status": rec.status,
        "progress": rec.progress,
        "trials_done": rec.trials_done,
        "trials_total": rec.trials_total,
        "periods_done": rec.periods_done,
        "periods_total": rec.periods_total,
        "eta_seconds": eta,
    }


@dataclass
class Counters:
    """Process-lifetime counters for /metrics."""

    period_results_written: int = 0
    batches_retried: int = 0
    periods_resumed: int = 0
    """Trial-periods not recomputed on retries and restarts, thanks to checkpoints."""
    store_seconds: float = 0.0
    """Time spent persisting batch events."""
    worker_seconds: float = 0.0
    """Compute time the workers reported for the stored events (trials × steps / SPS)."""


class Dispatcher:
    def __init__(
        self,
        store: Store,
        executor: Executor,
        settings: Settings,
        broker: Broker | None = None,
        *,
        paused: bool = False,
        on_delete: Callable[[int], None] | None = None,
    ) -> None:
        self.store = store
        self.executor = executor
        self.settings = settings
        self.broker = broker or Broker()
        self.paused = paused
        self._on_delete = on_delete or (lambda _id: None)
        self.counters = Counters()
        self._inbox: queue.Queue[Any] = queue.Queue()
        self._pending: deque[Batch] = deque()
        self._active: dict[int, ActiveJob] = {}
        self._specs: dict[int, ExperimentSpec] = {}
        self._rates: dict[int, _Rate] = {}
        self._touched: dict[int, Any] = {}
        self._resims: dict[tuple[int, int], Resimulation] = {}
        """Re-simulations waiting or running, by (experiment, trial)."""
        self._maybe_queued = True
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        executor.bind(self._inbox.put)

    # -- lifecycle -----------------------------------------------------------------------------

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="alec-dispatcher", daemon=True)
        self._thread.start()
        self._ready.wait(timeout=60)

    def stop(self) -> None:
        if self._thread is None:
            return
        self._inbox.put(_STOP)
        self._thread.join(timeout=30)
        self._thread = None
        for job_id in list(self._active):  # their experiments stay running: resumed on start
            self.executor.cancel(job_id)
        self._active.clear()

    # -- the API's side: write commands --------------------------------------------------------

    def call(self, fn: Callable[..., Any], *args: Any, timeout: float = 60.0) -> Any:
        """Run `fn(*args)` in the dispatcher thread and return its result (or raise)."""
        future: Future[Any] = Future()
        self._inbox.put(_Command(fn, args, future))
        return future.result(timeout=timeout)

    def create(
        self, spec: ExperimentSpec, name: str, preset: str | None, key: str | None, version: str
    ) -> tuple[ExperimentRecord, bool]:
        """Queue a new experiment; with an idempotency key already used, return that one."""
        return self.call(self._create, spec, name, preset, key, version)

    def import_results(
        self,
        spec: ExperimentSpec,
        rows: list[PeriodRow],
        name: str,
        preset: str | None,
        key: str,
        version: str,
    ) -> tuple[ExperimentRecord, bool]:
        """Store a finished experiment from a results document (never scheduled); with its
        idempotency key already used, return that one."""
        return self.call(self._import, spec, rows, name, preset, key, version)

    def cancel(self, experiment_id: int) -> ExperimentRecord | None:
        return self.call(self._cancel, experiment_id)

    def delete(self, experiment_id: int) -> bool:
        return self.call(self._delete, experiment_id)

    def create_study(
        self, study_json: dict[str, Any], members: list[NewMember], name: str, version: str
    ) -> StudyRecord:
        """Queue a study's experiments (each then runs like any other) and record the study;
        a search's first trial is queued with them, each next one when the previous completes."""
        return self.call(self._create_study, study_json, members, name, version)

    def cancel_study(self, study_id: int) -> StudyRecord | None:
        """Cancel every experiment of a study that has not finished."""
        return self.call(self._cancel_study, study_id)

    def resimulate(self, experiment_id: int, trial: int) -> bool:
        """Queue the re-simulation of an imported trial that was never verified; True when it
        was queued now or is already under way."""
        return bool(self.call(self._resimulate, experiment_id, trial))

    def resimulation(self, experiment_id: int, trial: int) -> Resimulation | None:
        """The re-simulation of this trial waiting or running now, if any (read-only)."""
        return self._resims.get((experiment_id, trial))

    def touch_token(self, token_id: int) -> None:
        """Record a token's last use (coalesced, written with the next loop turn)."""
        self._inbox.put(_Command(self._touched.__setitem__, (token_id, utcnow()), None))

    # -- read-only views for the API -----------------------------------------------------------

    def eta(self, experiment_id: int) -> float | None:
        """Seconds until the experiment completes, from the rate observed by this process."""
        rate = self._rates.get(experiment_id)
        if rate is None or rate.periods <= rate.periods0 or rate.t <= rate.t0:
            return None
        speed = (rate.periods - rate.periods0) / (rate.t - rate.t0)
        return max(0.0, (rate.total - rate.periods) / speed)

    def trial_steps_per_s(self) -> float:
        return sum(j.trial_steps_per_s for j in list(self._active.values()))

    # -- the loop ------------------------------------------------------------------------------

    def _run(self) -> None:
        try:
            self._recover()
            self._recover_resimulations()
            for study in self.store.live_studies():
                self._advance_search(study)
        except Exception:
            log.exception("recovery failed")
        self._ready.set()
        while True:
            try:
                self._schedule()
            except Exception:
                log.exception("scheduling failed")
            try:
                item = self._inbox.get(timeout=0.5)
            except queue.Empty:
                self._flush_tokens()
                self._maybe_queued = True
                continue
            if item is _STOP:
                self._flush_tokens()
                return
            self._handle(item)
            while True:  # drain what else is waiting before scheduling again
                try:
                    item = self._inbox.get_nowait()
                except queue.Empty:
                    break
                if item is _STOP:
                    self._flush_tokens()
                    return
                self._handle(item)
            self._flush_tokens()

    def _handle(self, item: Any) -> None:
        if isinstance(item, _Command):
            try:
                result = item.fn(*item.args)
            except BaseException as exc:
                if item.future is not None:
                    item.future.set_exception(exc)
                else:
                    log.exception("command failed")
            else:
                if item.future is not None:
                    item.future.set_result(result)
            return
        try:
            self._on_message(item)
        except Exception as exc:
            log.exception("handling %r failed", type(item).__name__)
            job = self._active.get(getattr(item, "job_id", -1))
            if job is not None:
                self.executor.cancel(job.job_id)
                self._on_failed(JobFailed(job.job_id, f"could not store the results: {exc!r}"))

    def _flush_tokens(self) -> None:
        if self._touched:
            touched, self._touched = self._touched, {}
            try:
                self.store.touch_tokens(touched)
            except Exception:
                log.exception("could not record token use")

    # 1. schedule -------------------------------------------------------------------------------

    def _schedule(self) -> None:
        if self.paused:
            return
        while self.executor.free_slots() > 0:
            if not self._pending and not self._promote():
                self._submit_resimulation()  # low priority: only when no batch waits
                return
            if self._pending:  # an experiment that could not be promoted added no batch
                self._submit(self._pending.popleft())

    def _promote(self) -> bool:
        """Start the oldest queued experiment: split its trials into batches."""
        if not self._maybe_queued:
            return False
        queued = self.store.experiments_with_status("queued")
        if not queued:
            self._maybe_queued = False  # until the next submission (or an idle re-check)
            return False
        rec = queued[0]
        try:
            spec = self._spec(rec)
        except ValidationError as exc:
            self._unrunnable(rec, exc)
            return True
        self.store.start_experiment(rec.id)
        size = max(1, min(self.settings.batch_size, math.ceil(spec.trials / self.settings.workers)))
        for start in range(0, spec.trials, size):
            indices = tuple(range(start, min(start + size, spec.trials)))
            self._pending.append(Batch(rec.id, indices, -1))
        self._publish(rec.id)
        return True

    def _submit(self, batch: Batch) -> None:
        rec = self.store.get_experiment(batch.experiment_id)
        if rec is None or rec.status in TERMINAL:
            return
        try:
            self._spec(rec)
        except ValidationError as exc:
            self._unrunnable(rec, exc)
            return
        resume = None
        if batch.resume_period >= 0:
            wanted = dict.fromkeys(batch.indices, batch.resume_period)
            resume = self.store.checkpoints(batch.experiment_id, wanted)
        job_id = next_job_id()
        self._active[job_id] = ActiveJob(job_id, batch)
        self.store.mark_trials_running(batch.experiment_id, batch.indices)
        self.executor.submit(
            JobSpec(
                job_id=job_id,
                spec_json=rec.spec_json,
                indices=batch.indices,
                resume=resume,
                checkpoint_every=self.settings.checkpoint_every,
            )
        )

    # 2. persist --------------------------------------------------------------------------------

    def _on_message(self, msg: Message) -> None:
        resim = self._resim_of(getattr(msg, "job_id", -1))
        if resim is not None:
            self._on_resimulation(resim, msg)
        elif isinstance(msg, JobEvent):
            self._on_event(msg)
        elif isinstance(msg, JobFailed):
            self._on_failed(msg)
        elif isinstance(msg, JobFinished):
            job = self._active.pop(msg.job_id, None)
            if job is not None and not job.done:
                self._active[msg.job_id] = job
                self._on_failed(JobFailed(msg.job_id, "the batch stopped before its last period"))

    def _on_event(self, msg: JobEvent) -> None:
        job = self._active.get(msg.job_id)
        if job is None:  # a cancelled or superseded batch
            return
        ev = msg.event
        rows = [PeriodRow(r.trial, r.period, r.values) for r in ev.records]
        checkpoints = {int(t): (int(ev.period), bytes(b)) for t, b in ev.checkpoints.items()}
        done = job.batch.indices if ev.done else ()
        started = time.perf_counter()
        rec = self.store.record_event(
            job.batch.experiment_id, rows, checkpoints, done, self.settings.keep_checkpoint_every
        )
        self.counters.store_seconds += time.perf_counter() - started
        self.counters.period_results_written += len(rows)
        if ev.trial_steps_per_s > 0:
            steps = len(rows) * self._period_steps(job.batch.experiment_id)
            self.counters.worker_seconds += steps / float(ev.trial_steps_per_s)
        job.trial_steps_per_s = float(ev.trial_steps_per_s)
        if ev.done:
            job.done = True
            self._active.pop(msg.job_id, None)
        self._observe(rec)
        self._publish_record(rec)
        if rec.status == "completed":
            study = self.store.study_of_experiment(rec.id)
            if study is not None:
                self._advance_search(study)

    def _period_steps(self, experiment_id: int) -> int:
        spec = self._specs.get(experiment_id)
        return spec.period if spec is not None else 0

    def _observe(self, rec: Progress) -> None:
        now = time.monotonic()
        rate = self._rates.get(rec.id)
        if rate is None:
            self._rates[rec.id] = _Rate(
                now, rec.periods_done, now, rec.periods_done, rec.periods_total
            )
        else:
            rate.t, rate.periods = now, rec.periods_done
        if rec.status in TERMINAL:
            self._rates.pop(rec.id, None)

    # 3. recover --------------------------------------------------------------------------------

    def _on_failed(self, msg: JobFailed) -> None:
        job = self._active.pop(msg.job_id, None)
        if job is None:
            return
        exp_id = job.batch.experiment_id
        log.warning("batch %s of experiment %s failed: %s", msg.job_id, exp_id, msg.error)
        retry, exhausted = self.store.record_failure(
            exp_id, job.batch.indices, msg.error, self.settings.max_attempts
        )
        if exhausted:
            error = (
                f"trial {exhausted[0]} failed {self.settings.max_attempts} times; "
                f"last error: {msg.error}"
            )
            self._stop_experiment(exp_id, "failed", error)
            return
        if retry:
            self.counters.batches_retried += 1
            for batch in reversed(self._resume_batches(exp_id, retry)):
                self._pending.appendleft(batch)

    def _resume_batches(self, experiment_id: int, indices: list[int]) -> list[Batch]:
        """Roll trials back to their latest checkpoints; one batch per checkpoint period."""
        periods = self.store.prepare_resume(experiment_id, indices)
        self.counters.periods_resumed += sum(p + 1 for p in periods.values())
        groups: dict[int, list[int]] = {}
        for trial, period in sorted(periods.items()):
            groups.setdefault(period, []).append(trial)
        size = self.settings.batch_size
        out = []
        for period, trials in sorted(groups.items()):
            for start in range(0, len(trials), size):
                out.append(Batch(experiment_id, tuple(trials[start : start + size]), period))
        return out

    def _recover(self) -> None:
        """Resume the experiments a previous server left running."""
        for rec in self.store.experiments_with_status("running"):
            try:
                self._spec(rec)
            except ValidationError as exc:
                self._unrunnable(rec, exc)
                continue
            unfinished = [t.index for t in self.store.trials(rec.id) if t.status not in TERMINAL]
            if not unfinished:
                self.store.finish_experiment(rec.id, "failed", "no unfinished trial left")
                continue
            log.info("resuming experiment %s (%d trials)", rec.id, len(unfinished))
            self._pending.extend(self._resume_batches(rec.id, unfinished))

    # 4. cancel / delete / create ---------------------------------------------------------------

    def _stop_experiment(self, experiment_id: int, status: str, error: str | None) -> None:
        for job in [j for j in self._active.values() if j.batch.experiment_id == experiment_id]:
            self.executor.cancel(job.job_id)
            self._active.pop(job.job_id, None)
        self._pending = deque(b for b in self._pending if b.experiment_id != experiment_id)
        rec = self.store.finish_experiment(experiment_id, status, error)
        self._rates.pop(experiment_id, None)
        if rec is not None:
            self._publish_record(rec)

    def _cancel(self, experiment_id: int) -> ExperimentRecord | None:
        rec = self.store.get_experiment(experiment_id)
        if rec is None or rec.status in TERMINAL:
            return rec
        self._stop_experiment(experiment_id, "cancelled", None)
        return self.store.get_experiment(experiment_id)

    def _delete(self, experiment_id: int) -> bool:
        rec = self.store.get_experiment(experiment_id)
        if rec is None:
            return False
        if rec.status not in TERMINAL:
            self._stop_experiment(experiment_id, "cancelled", None)
        for key in [k for k in self._resims if k[0] == experiment_id]:
            job_id = self._resims.pop(key).job_id
            if job_id is not None:
                self.executor.cancel(job_id)
        deleted = self.store.delete_experiment(experiment_id)
        self._on_delete(experiment_id)
        self._specs.pop(experiment_id, None)
        self.broker.publish({"type": "deleted", "id": experiment_id, "status": "deleted"})
        return deleted

    def _create(
        self, spec: ExperimentSpec, name: str, preset: str | None, key: str | None, version: str
    ) -> tuple[ExperimentRecord, bool]:
        rec, created = self._once(
            key,
            lambda: self.store.create_experiment(
                spec, name=name, preset=preset, code_version=version, idempotency_key=key
            ),
        )
        self._maybe_queued |= created
        return rec, created

    def _import(
        self,
        spec: ExperimentSpec,
        rows: list[PeriodRow],
        name: str,
        preset: str | None,
        key: str,
        version: str,
    ) -> tuple[ExperimentRecord, bool]:
        return self._once(
            key,
            lambda: self.store.import_experiment(
                spec, rows, name=name, preset=preset, code_version=version, idempotency_key=key
            ),
        )

    def _once(
        self, key: str | None, insert: Callable[[], ExperimentRecord]
    ) -> tuple[ExperimentRecord, bool]:
        """The experiment an idempotency key already made, or a new one announced as created."""
        if key is not None:
            existing = self.store.find_idempotent(key)
            if existing is not None:
                return existing, False
        rec = insert()
        self._publish_record(rec, kind="created")
        return rec, True

    def _create_study(
        self, study_json: dict[str, Any], members: list[NewMember], name: str, version: str
    ) -> StudyRecord:
        study, exps = self.store.create_study(study_json, members, name=name, code_version=version)
        for rec in exps:
            self._publish_record(rec, kind="created")
        self._maybe_queued = True
        self.broker.publish({"type": "study", "id": study.id, "status": "queued"})
        if self._advance_search(study):
            return self.store.get_study(study.id) or study
        return study

    def _advance_search(self, study: StudyRecord) -> bool:
        """Queue a search's next trial when every earlier one has completed: the seeded sampler
        replayed over their stored results (nothing of it lives in memory, so a restarted
        server suggests the same). A failed, cancelled or deleted trial stops the search."""
        if study.cancelled_at is not None or study.spec_json.get("search") is None:
            return False
        from lab.search import replay
        from lab.study import StudyError, StudySpec, member_preset

        spec = StudySpec.model_validate(study.spec_json)
        trials = [m for m in study.members if m.baseline is None]
        ids = [m.experiment_id for m in trials if m.experiment_id is not None]
        by_id = self.store.experiments_by_id(ids)
        done = []
        for m in trials:
            rec = by_id.get(m.experiment_id) if m.experiment_id is not None else None
            if rec is None or rec.status != "completed":
                return False  # still running, or the search stopped
            layout = rec.layout()
            done.append(
                analysis.experiment_curves(
                    self.store.period_results_raw(rec.id), layout.trials, layout.n_periods
                )
            )
        try:
            _, nxt = replay(spec, done)
        except StudyError as exc:
            log.warning("search of study %s stopped: %s", study.id, exc)
            return False
        if nxt is None:
            return False
        new = self.store.add_study_member(
            study.id,
            len(done),
            NewMember(
                label=nxt.label,
                values=nxt.values,
                baseline=None,
                spec=nxt.spec,
                name=f"{spec.name}: {nxt.label}",
                preset=member_preset(spec, nxt),
            ),
            code_version(),
        )
        self._publish_record(new, kind="created")
        self._maybe_queued = True
        self.broker.publish({"type": "study", "id": study.id, "status": "running"})
        return True

    def _cancel_study(self, study_id: int) -> StudyRecord | None:
        study = self.store.get_study(study_id)
        if study is None:
            return None
        self.store.cancel_study(study_id)
        for m in study.members:
            if m.experiment_id is not None:
                self._cancel(m.experiment_id)
        self.broker.publish({"type": "study", "id": study_id, "status": "cancelled"})
        return self.store.get_study(study_id)

    # 5. verify --------------------------------------------------------------------------------

    def _resimulate(self, experiment_id: int, trial: int) -> bool:
        if (experiment_id, trial) in self._resims:
            return True
        rec = self.store.get_experiment(experiment_id)
        row = self.store.trial(experiment_id, trial)
        if rec is None or row is None or not is_imported(rec):
            return False
        if row.verification is not None:
            return False  # verified or mismatch: its result stands
        # A re-simulation that stopped early (a failed worker) continues where it got to.
        latest = self.store.latest_checkpoint_periods(experiment_id, [trial]).get(trial, -1)
        self._queue_resimulation(rec, trial, latest)
        self.store.record_resimulation(
            experiment_id, trial, {}, "resimulating", None, self.settings.keep_checkpoint_every
        )
        self._publish_trial(experiment_id, trial, "resimulating")
        return True

    def _queue_resimulation(self, rec: ExperimentRecord, trial: int, resume_period: int) -> None:
        spec = self._spec(rec)
        imported = dict(self.store.trial_periods(rec.id, trial))
        self._resims[rec.id, trial] = Resimulation(
            rec.id,
            trial,
            spec.n_periods,
            imported,
            resume_period=resume_period,
            periods_done=resume_period + 1,
        )

    def _recover_resimulations(self) -> None:
        """Continue the re-simulations a previous server left unfinished, from their latest
        checkpoints (the periods before it were compared already)."""
        for t in self.store.trials_being_verified():
            rec = self.store.get_experiment(t.experiment_id)
            if rec is None:
                continue
            latest = self.store.latest_checkpoint_periods(rec.id, [t.index]).get(t.index, -1)
            self._queue_resimulation(rec, t.index, latest)

    def _submit_resimulation(self) -> None:
        waiting = next((r for r in self._resims.values() if r.job_id is None), None)
        if waiting is None or self.executor.free_slots() <= 0:
            return
        rec = self.store.get_experiment(waiting.experiment_id)
        if rec is None:
            self._resims.pop((waiting.experiment_id, waiting.trial), None)
            return
        waiting.job_id, waiting.started = next_job_id(), time.monotonic()
        resume = None
        if waiting.resume_period >= 0:
            resume = self.store.checkpoints(rec.id, {waiting.trial: waiting.resume_period})
        self.executor.submit(
            JobSpec(
                job_id=waiting.job_id,
                spec_json=rec.spec_json,
                indices=(waiting.trial,),
                resume=resume,
                checkpoint_every=self.settings.checkpoint_every,
            )
        )

    def _resim_of(self, job_id: int) -> Resimulation | None:
        return next((r for r in self._resims.values() if r.job_id == job_id), None)

    def _on_resimulation(self, resim: Resimulation, msg: Message) -> None:
        key = (resim.experiment_id, resim.trial)
        if isinstance(msg, JobFailed | JobFinished):
            if isinstance(msg, JobFailed) or resim.periods_done < resim.periods_total:
                log.warning("re-simulation of %s stopped early: %s", key, msg)
                self.store.record_resimulation(*key, {}, None, None, 1)  # may be asked again
                self._publish_trial(*key, None)
            self._resims.pop(key, None)
            return
        assert isinstance(msg, JobEvent)
        from lab.verify import compare_period

        ev = msg.event
        for r in ev.records:
            if resim.mismatch is None:
                had = resim.imported.get(int(r.period))
                resim.mismatch = compare_period(resim.trial, int(r.period), had, r.values)
        resim.periods_done = int(ev.period) + 1
        status = "mismatch" if resim.mismatch else "verified" if ev.done else "resimulating"
        detail = describe_mismatch(resim.mismatch) if resim.mismatch else None
        checkpoints = {int(t): (int(ev.period), bytes(b)) for t, b in ev.checkpoints.items()}
        self.store.record_resimulation(
            *key, checkpoints, status, detail, self.settings.keep_checkpoint_every
        )
        if ev.done:
            self._resims.pop(key, None)
        self._publish_trial(*key, status)

    def _publish_trial(self, experiment_id: int, trial: int, verification: str | None) -> None:
        resim = self._resims.get((experiment_id, trial))
        self.broker.publish(
            {
                "type": "trial",
                "id": experiment_id,
                "trial": trial,
                "verification": verification,
                "periods_done": resim.periods_done if resim else None,
                "periods_total": resim.periods_total if resim else None,
            }
        )

    # helpers -----------------------------------------------------------------------------------

    def _unrunnable(self, rec: ExperimentRecord, exc: ValidationError) -> None:
        """A stored spec the current code rejects (stored by another code version)."""
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"])
        self._stop_experiment(
            rec.id,
            "failed",
            f"the spec stored by code version {rec.code_version} does not validate with "
            f"{code_version()}: {where}: {first['msg']}",
        )

    def _spec(self, rec: ExperimentRecord) -> ExperimentSpec:
        spec = self._specs.get(rec.id)
        if spec is None:
            spec = self._specs[rec.id] = rec.spec()
        return spec

    def _publish(self, experiment_id: int) -> None:
        rec = self.store.get_experiment(experiment_id)
        if rec is not None:
            self._publish_record(rec)

    def _publish_record(self, rec: ExperimentRecord | Progress, kind: str = "progress") -> None:
        self.broker.publish(progress_payload(rec, self.eta(rec.id), kind))
