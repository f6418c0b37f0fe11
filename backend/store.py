"""The store: the only module that touches the database (SQLite by default, PostgreSQL by URL).

Reads may come from any thread (each call opens its own short session). Writes come from the
dispatcher thread only (and `alec token create`); on SQLite they take the write lock up front
(`BEGIN IMMEDIATE`) so that a writer never fails on a stale snapshot, and WAL keeps readers
from ever waiting for it. Period results are written in batches: one transaction per
`BatchEvent` (`record_event`), MLflow's `log_batch` in spirit.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any, cast

from alembic import command
from alembic.config import Config
from sqlalchemy import (
    Engine,
    Table,
    and_,
    bindparam,
    create_engine,
    delete,
    event,
    func,
    insert,
    or_,
    select,
    update,
)
from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.engine import make_url
from sqlalchemy.orm import Session

from backend.models import (
    ApiToken,
    Base,
    Checkpoint,
    Experiment,
    PeriodResult,
    Study,
    StudyMember,
    Trial,
    utcnow,
)
from lab.search import MAX_SEARCH
from lab.spec import ExperimentSpec, trial_seed

MIGRATIONS = Path(__file__).parent / "migrations"
TERMINAL = frozenset({"completed", "failed", "cancelled"})


@dataclass(frozen=True)
class ExperimentRecord:
    """One experiment as stored (detached from any session)."""

    id: int
    name: str
    preset: str | None
    spec_json: dict[str, Any]
    status: str
    progress: float
    periods_done: int
    periods_total: int
    trials_total: int
    trials_done: int
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    code_version: str
    error: str | None
    idempotency_key: str | None

    def spec(self) -> ExperimentSpec:
        """The stored spec validated by the current code (raises ValidationError when it was
        stored by a version whose spec no longer validates)."""
        return ExperimentSpec.model_validate(self.spec_json)

    def layout(self) -> ExperimentSpec:
        """The stored spec without validation: enough for its counts (trials, periods,
        summary periods) even when the current code would reject it."""
        return ExperimentSpec.model_construct(**self.spec_json)

    @classmethod
    def of(cls, row: Experiment | Any) -> ExperimentRecord:
        """From an ORM object or a Core row with the same attribute names."""
        return cls(
            id=row.id,
            name=row.name,
            preset=row.preset,
            spec_json=json.loads(row.spec),
            status=row.status,
            progress=row.progress,
            periods_done=row.periods_done,
            periods_total=row.periods_total,
            trials_total=row.trials_total,
            trials_done=row.trials_done,
            created_at=row.created_at,
            started_at=row.started_at,
            finished_at=row.finished_at,
            code_version=row.code_version,
            error=row.error,
            idempotency_key=row.idempotency_key,
        )


@dataclass(frozen=True)
class TrialRecord:
    """One trial as stored."""

    experiment_id: int
    index: int
    seed: int
    status: str
    attempts: int
    heartbeat: datetime | None
    error: str | None
    last_period: int
    verification: str | None = None
    """An imported trial re-simulated here: resimulating, verified or mismatch."""
    verification_detail: str | None = None

    @classmethod
    def of(cls, row: Trial) -> TrialRecord:
        return cls(
            experiment_id=row.experiment_id,
            index=row.index,
            seed=row.seed,
            status=row.status,
            attempts=row.attempts,
            heartbeat=row.heartbeat,
            error=row.error,
            last_period=row.last_period,
            verification=row.verification,
            verification_detail=row.verification_detail,
        )


@dataclass(frozen=True)
class TokenRecord:
    """An API token (its hash only; the plaintext is never stored)."""

    id: int
    role: str
    name: str | None
    created_at: datetime
    last_used_at: datetime | None


@dataclass(frozen=True)
class Progress:
    """An experiment's progress after a write (what the dispatcher publishes)."""

    id: int
    status: str
    progress: float
    periods_done: int
    periods_total: int
    trials_done: int
    trials_total: int


@dataclass(frozen=True)
class PeriodRow:
    """One trial × period result as handed to `record_event`."""

    trial: int
    period: int
    values: Mapping[str, float]


def _add_experiment(
    s: Session,
    spec: ExperimentSpec,
    status: str,
    name: str,
    preset: str | None,
    code_version: str,
    idempotency_key: str | None,
) -> Experiment:
    """Add an experiment and its trials (seeds derived from the root seed), all `queued` or
    all `completed` (every period done, finished now)."""
    done = status == "completed"
    now, n = utcnow(), spec.n_periods
    row = Experiment(
        name=name,
        preset=preset,
        spec=json.dumps(spec.model_dump(mode="json"), sort_keys=True),
        status=status,
        progress=1.0 if done else 0.0,
        periods_done=spec.trials * n if done else 0,
        periods_total=spec.trials * n,
        trials_total=spec.trials,
        trials_done=spec.trials if done else 0,
        created_at=now,
        finished_at=now if done else None,
        code_version=code_version,
        idempotency_key=idempotency_key,
    )
    s.add(row)
    s.flush()
    s.add_all(
        Trial(
            experiment_id=row.id,
            index=i,
            seed=trial_seed(spec.seed, i),
            status=status,
            attempts=0,
            last_period=n - 1 if done else -1,
        )
        for i in range(spec.trials)
    )
    return row


def _period_params(experiment_id: int, rows: Sequence[PeriodRow]) -> list[dict[str, Any]]:
    """Bulk-insert parameters of period_results: each row's indicators (a JSON column)."""
    return [
        {
            "experiment_id": experiment_id,
            "trial_index": r.trial,
            "period": r.period,
            "values": dict(r.values),
        }
        for r in rows
    ]


def _table(model: type[Base]) -> Table:
    return cast(Table, model.__table__)


def _engine(url: str) -> Engine:
    parsed = make_url(url)
    if parsed.get_backend_name() != "sqlite":
        return create_engine(url, pool_size=5, max_overflow=20, pool_pre_ping=True)
    if parsed.database and parsed.database != ":memory:":
        Path(parsed.database).parent.mkdir(parents=True, exist_ok=True)
    engine = create_engine(
        url, connect_args={"check_same_thread": False, "timeout": 30}, pool_size=10, max_overflow=40
    )

    @event.listens_for(engine, "connect")
    def _pragmas(dbapi_conn: Any, _record: Any) -> None:
        dbapi_conn.isolation_level = None  # we emit BEGIN ourselves (see _begin)
        cur = dbapi_conn.cursor()
        cur.execute("PRAGMA journal_mode=WAL")
        cur.execute("PRAGMA busy_timeout=30000")
        cur.execute("PRAGMA foreign_keys=ON")
        cur.execute("PRAGMA synchronous=NORMAL")
        cur.close()

    @event.listens_for(engine, "begin")
    def _begin(conn: Any) -> None:
        immediate = conn.get_execution_options().get("alec_write", False)
        conn.exec_driver_sql("BEGIN IMMEDIATE" if immediate else "BEGIN")

    return engine


class Store:
    """All database access of the service."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.engine = _engine(url)
        self._write_engine = self.engine.execution_options(alec_write=True)
        self.dialect = self.engine.dialect.name
        self.generation = 0
        """Write transactions this store has ended (committed or not): a read made after
        reading `generation` is current until it changes. The server's only writer is its
        dispatcher, through this object, so this is what its response caches key on."""

    # -- lifecycle -----------------------------------------------------------------------------

    def migrate(self) -> None:
        """`alembic upgrade head` on this database."""
        cfg = Config()
        cfg.set_main_option("script_location", str(MIGRATIONS))
        with self._write_conn() as conn:
            cfg.attributes["connection"] = conn
            command.upgrade(cfg, "head")

    def dispose(self) -> None:
        self.engine.dispose()

    @contextmanager
    def _read(self) -> Iterator[Session]:
        with Session(self.engine, expire_on_commit=False) as session:
            yield session

    @contextmanager
    def _write(self) -> Iterator[Session]:
        try:
            with Session(self._write_engine, expire_on_commit=False) as session, session.begin():
                yield session
        finally:
            self.generation += 1  # after the commit: see `generation`

    @contextmanager
    def _write_conn(self) -> Iterator[Any]:
        """A Core connection in a write transaction (`_write` for executemany statements)."""
        try:
            with self._write_engine.begin() as conn:
                yield conn
        finally:
            self.generation += 1

    def _insert_ignore(self, table: Any) -> Any:
        """INSERT … ON CONFLICT DO NOTHING (a replayed period is identical by determinism)."""
        ins = postgresql.insert if self.dialect == "postgresql" else sqlite.insert
        return ins(table).on_conflict_do_nothing()

    # -- experiments: writes (dispatcher thread) -----------------------------------------------

    def create_experiment(
        self,
        spec: ExperimentSpec,
        *,
        name: str,
        preset: str | None,
        code_version: str,
        idempotency_key: str | None = None,
    ) -> ExperimentRecord:
        """Insert a queued experiment and its trials (seeds derived from the root seed)."""
        with self._write() as s:
            row = _add_experiment(s, spec, "queued", name, preset, code_version, idempotency_key)
            return ExperimentRecord.of(row)

    def import_experiment(
        self,
        spec: ExperimentSpec,
        rows: Sequence[PeriodRow],
        *,
        name: str,
        preset: str | None,
        code_version: str,
        idempotency_key: str,
    ) -> ExperimentRecord:
        """Insert a finished experiment with its trials and every period result in one
        transaction (`POST /api/experiments/import`): stored as the dispatcher leaves a
        completed one, so nothing ever schedules it. It never started here: no start time,
        no heartbeats."""
        with self._write() as s:
            row = _add_experiment(s, spec, "completed", name, preset, code_version, idempotency_key)
            s.flush()
            if rows:
                s.execute(insert(_table(PeriodResult)), _period_params(row.id, rows))
            return ExperimentRecord.of(row)

    def start_experiment(self, experiment_id: int) -> None:
        with self._write() as s:
            row = s.get_one(Experiment, experiment_id)
            row.status = "running"
            row.started_at = row.started_at or utcnow()

    def mark_trials_running(self, experiment_id: int, indices: Sequence[int]) -> None:
        with self._write() as s:
            s.execute(
                update(Trial)
                .where(Trial.experiment_id == experiment_id, Trial.index.in_(indices))
                .values(status="running", heartbeat=utcnow())
            )

    def record_event(
        self,
        experiment_id: int,
        rows: Sequence[PeriodRow],
        checkpoints: Mapping[int, tuple[int, bytes]],
        done: Iterable[int],
        keep_checkpoint_every: int,
    ) -> Progress:
        """Persist one batch event in one transaction: period results (bulk), checkpoints
        (pruned to the latest plus every K-th), trial progress, experiment progress/status.
        Core statements with executemany: this is the dispatcher's hot path."""
        now = utcnow()
        done = list(done)
        pr, tr, ex = (_table(m) for m in (PeriodResult, Trial, Experiment))
        with self._write_conn() as conn:
            if rows:
                conn.execute(self._insert_ignore(pr), _period_params(experiment_id, rows))
            if checkpoints:
                self._store_checkpoints(conn, experiment_id, checkpoints, keep_checkpoint_every)
            last: dict[int, int] = {}
            for r in rows:
                last[r.trial] = max(last.get(r.trial, -1), r.period)
            if last:
                conn.execute(
                    update(tr)
                    .where(
                        tr.c.experiment_id == experiment_id,
                        tr.c.index == bindparam("t"),
                        tr.c.last_period < bindparam("p"),
                    )
                    .values(last_period=bindparam("p"), heartbeat=now),
                    [{"t": t, "p": p} for t, p in last.items()],
                )
            if done:
                conn.execute(
                    update(tr)
                    .where(tr.c.experiment_id == experiment_id, tr.c.index.in_(done))
                    .values(status="completed", heartbeat=now)
                )
            periods_done, trials_done = conn.execute(
                select(
                    func.coalesce(func.sum(tr.c.last_period + 1), 0),
                    func.count().filter(tr.c.status == "completed"),
                ).where(tr.c.experiment_id == experiment_id)
            ).one()
            status, periods_total, trials_total = conn.execute(
                select(ex.c.status, ex.c.periods_total, ex.c.trials_total).where(
                    ex.c.id == experiment_id
                )
            ).one()
            values: dict[str, Any] = {
                "periods_done": int(periods_done),
                "trials_done": int(trials_done),
                "progress": int(periods_done) / periods_total if periods_total else 1.0,
            }
            if trials_done == trials_total and status not in TERMINAL:
                values.update(status="completed", finished_at=now)
                status = "completed"
            conn.execute(update(ex).where(ex.c.id == experiment_id).values(**values))
        return Progress(
            id=experiment_id,
            status=status,
            progress=values["progress"],
            periods_done=values["periods_done"],
            periods_total=int(periods_total),
            trials_done=values["trials_done"],
            trials_total=int(trials_total),
        )

    def _store_checkpoints(
        self,
        conn: Any,
        experiment_id: int,
        checkpoints: Mapping[int, tuple[int, bytes]],
        keep_checkpoint_every: int,
    ) -> None:
        """Insert trial -> (period, blob), then prune older ones to every K-th period."""
        cp, now = _table(Checkpoint), utcnow()
        conn.execute(
            self._insert_ignore(cp),
            [
                {
                    "experiment_id": experiment_id,
                    "trial_index": t,
                    "period": p,
                    "data": blob,
                    "created_at": now,
                }
                for t, (p, blob) in checkpoints.items()
            ],
        )
        for period in {p for p, _ in checkpoints.values()}:
            trials = [t for t, (p, _) in checkpoints.items() if p == period]
            conn.execute(
                delete(cp).where(
                    cp.c.experiment_id == experiment_id,
                    cp.c.trial_index.in_(trials),
                    cp.c.period < period,
                    (cp.c.period + 1) % keep_checkpoint_every != 0,
                )
            )

    def record_resimulation(
        self,
        experiment_id: int,
        trial: int,
        checkpoints: Mapping[int, tuple[int, bytes]],
        verification: str | None,
        detail: str | None,
        keep_checkpoint_every: int,
    ) -> None:
        """One event of an imported trial's re-simulation: its checkpoints and where its
        verification stands. Its period results (the imported ones) are never touched."""
        tr = _table(Trial)
        with self._write_conn() as conn:
            if checkpoints:
                self._store_checkpoints(conn, experiment_id, checkpoints, keep_checkpoint_every)
            conn.execute(
                update(tr)
                .where(tr.c.experiment_id == experiment_id, tr.c.index == trial)
                .values(verification=verification, verification_detail=detail)
            )

    def prepare_resume(self, experiment_id: int, indices: Sequence[int]) -> dict[int, int]:
        """Roll the unfinished trials `indices` back to their latest checkpoint: results past it
        are deleted (they will be recomputed identically). Returns trial -> checkpoint period
        (-1: no checkpoint, start from scratch)."""
        latest = self.latest_checkpoint_periods(experiment_id, indices)
        with self._write() as s:
            for trial in indices:
                period = latest.get(trial, -1)
                s.execute(
                    delete(PeriodResult).where(
                        PeriodResult.experiment_id == experiment_id,
                        PeriodResult.trial_index == trial,
                        PeriodResult.period > period,
                    )
                )
                s.execute(
                    update(Trial)
                    .where(Trial.experiment_id == experiment_id, Trial.index == trial)
                    .values(last_period=period, status="queued")
                )
            self._refresh_progress(s, experiment_id)
        return {t: latest.get(t, -1) for t in indices}

    def _refresh_progress(self, s: Session, experiment_id: int) -> None:
        exp = s.get_one(Experiment, experiment_id)
        total = s.scalar(
            select(func.coalesce(func.sum(Trial.last_period + 1), 0)).where(
                Trial.experiment_id == experiment_id
            )
        )
        exp.periods_done = int(total or 0)
        exp.progress = exp.periods_done / exp.periods_total if exp.periods_total else 1.0

    def record_failure(
        self, experiment_id: int, indices: Sequence[int], error: str, max_attempts: int
    ) -> tuple[list[int], list[int]]:
        """Count a failed run of the trials `indices`; returns (to retry, exhausted)."""
        retry: list[int] = []
        exhausted: list[int] = []
        with self._write() as s:
            trials = s.scalars(
                select(Trial).where(Trial.experiment_id == experiment_id, Trial.index.in_(indices))
            ).all()
            for t in trials:
                if t.status in TERMINAL:
                    continue
                t.attempts += 1
                t.error = error
                if t.attempts >= max_attempts:
                    t.status = "failed"
                    exhausted.append(t.index)
                else:
                    t.status = "queued"
                    retry.append(t.index)
        return sorted(retry), sorted(exhausted)

    def finish_experiment(
        self, experiment_id: int, status: str, error: str | None = None
    ) -> ExperimentRecord | None:
        """Set a terminal status; its unfinished trials get the same status."""
        with self._write() as s:
            exp = s.get(Experiment, experiment_id)
            if exp is None:
                return None
            if exp.status not in TERMINAL:
                exp.status = status
                exp.error = error
                exp.finished_at = utcnow()
                s.execute(
                    update(Trial)
                    .where(
                        Trial.experiment_id == experiment_id,
                        Trial.status.not_in(("completed", "failed")),
                    )
                    .values(status=status)
                )
            return ExperimentRecord.of(exp)

    def delete_experiment(self, experiment_id: int) -> bool:
        with self._write() as s:
            result = s.execute(delete(Experiment).where(Experiment.id == experiment_id))
            return bool(getattr(result, "rowcount", 0))

    # -- experiments: reads -------------------------------------------------------------------

    def get_experiment(self, experiment_id: int) -> ExperimentRecord | None:
        # Core, not the ORM: this runs on every read request.
        table = _table(Experiment)
        with self.engine.connect() as conn:
            row = conn.execute(select(table).where(table.c.id == experiment_id)).first()
            return ExperimentRecord.of(row) if row else None

    def find_idempotent(self, key: str) -> ExperimentRecord | None:
        with self._read() as s:
            row = s.scalar(select(Experiment).where(Experiment.idempotency_key == key))
            return ExperimentRecord.of(row) if row else None

    def list_experiments(
        self,
        *,
        limit: int,
        offset: int,
        status: str | None = None,
        preset: str | None = None,
        text: str | None = None,
    ) -> tuple[list[ExperimentRecord], int]:
        """A page of experiments, newest first, and the total matching the filters. `text`
        matches a substring of the name or the preset, ignoring case."""
        where = []
        if status:
            where.append(Experiment.status == status)
        if preset:
            where.append(Experiment.preset == preset)
        if text:
            # LIKE wildcards in the user's text are literal characters here.
            escaped = text.lower().replace("\\", "\\\\").replace("%", "\\%").replace("_", "\\_")
            like = f"%{escaped}%"
            where.append(
                or_(
                    func.lower(Experiment.name).like(like, escape="\\"),
                    func.lower(Experiment.preset).like(like, escape="\\"),
                )
            )
        cond = and_(True, *where)
        with self._read() as s:
            total = s.scalar(select(func.count()).select_from(Experiment).where(cond)) or 0
            rows = s.scalars(
                select(Experiment)
                .where(cond)
                .order_by(Experiment.id.desc())
                .limit(limit)
                .offset(offset)
            ).all()
            return [ExperimentRecord.of(r) for r in rows], int(total)

    def experiments_with_status(self, status: str) -> list[ExperimentRecord]:
        """Experiments in `status`, oldest first."""
        with self._read() as s:
            rows = s.scalars(
                select(Experiment).where(Experiment.status == status).order_by(Experiment.id)
            ).all()
            return [ExperimentRecord.of(r) for r in rows]

    def status_counts(self) -> dict[str, int]:
        with self._read() as s:
            rows = s.execute(
                select(Experiment.status, func.count()).group_by(Experiment.status)
            ).all()
            return {status: int(n) for status, n in rows}

    def running_trials(self) -> int:
        with self._read() as s:
            return int(
                s.scalar(select(func.count()).select_from(Trial).where(Trial.status == "running"))
                or 0
            )

    def trials(self, experiment_id: int) -> list[TrialRecord]:
        with self._read() as s:
            rows = s.scalars(
                select(Trial).where(Trial.experiment_id == experiment_id).order_by(Trial.index)
            ).all()
            return [TrialRecord.of(r) for r in rows]

    def trials_being_verified(self) -> list[TrialRecord]:
        """Trials whose re-simulation a previous server left unfinished."""
        with self._read() as s:
            rows = s.scalars(select(Trial).where(Trial.verification == "resimulating")).all()
            return [TrialRecord.of(r) for r in rows]

    def trial(self, experiment_id: int, index: int) -> TrialRecord | None:
        with self._read() as s:
            row = s.get(Trial, (experiment_id, index))
            return TrialRecord.of(row) if row else None

    def trial_periods(self, experiment_id: int, index: int) -> list[tuple[int, dict[str, float]]]:
        with self._read() as s:
            rows = s.execute(
                select(PeriodResult.period, PeriodResult.values)
                .where(
                    PeriodResult.experiment_id == experiment_id, PeriodResult.trial_index == index
                )
                .order_by(PeriodResult.period)
            ).all()
            return [(int(p), dict(v)) for p, v in rows]

    def period_results_raw(self, experiment_id: int) -> list[tuple[int, int, dict[str, float]]]:
        """All (trial, period, indicators) of an experiment, in key order."""
        pr = _table(PeriodResult)
        with self.engine.connect() as conn:
            rows = conn.execute(
                select(pr.c.trial_index, pr.c.period, pr.c["values"])
                .where(pr.c.experiment_id == experiment_id)
                .order_by(pr.c.trial_index, pr.c.period)
            ).all()
        return [(int(t), int(p), v) for t, p, v in rows]

    # -- checkpoints ---------------------------------------------------------------------------

    def checkpoint_periods(self, experiment_id: int, index: int) -> list[int]:
        with self._read() as s:
            return list(
                s.scalars(
                    select(Checkpoint.period)
                    .where(
                        Checkpoint.experiment_id == experiment_id, Checkpoint.trial_index == index
                    )
                    .order_by(Checkpoint.period)
                ).all()
            )

    def checkpoint_at_or_before(
        self, experiment_id: int, index: int, period: int
    ) -> tuple[int, bytes] | None:
        with self._read() as s:
            row = s.execute(
                select(Checkpoint.period, Checkpoint.data)
                .where(
                    Checkpoint.experiment_id == experiment_id,
                    Checkpoint.trial_index == index,
                    Checkpoint.period <= period,
                )
                .order_by(Checkpoint.period.desc())
                .limit(1)
            ).first()
            return (int(row[0]), bytes(row[1])) if row else None

    def latest_checkpoint_periods(
        self, experiment_id: int, indices: Sequence[int]
    ) -> dict[int, int]:
        with self._read() as s:
            rows = s.execute(
                select(Checkpoint.trial_index, func.max(Checkpoint.period))
                .where(
                    Checkpoint.experiment_id == experiment_id, Checkpoint.trial_index.in_(indices)
                )
                .group_by(Checkpoint.trial_index)
            ).all()
            return {int(t): int(p) for t, p in rows}

    def checkpoints(self, experiment_id: int, wanted: Mapping[int, int]) -> dict[int, bytes]:
        """The blobs of trial -> period pairs."""
        out: dict[int, bytes] = {}
        with self._read() as s:
            for trial, period in wanted.items():
                blob = s.scalar(
                    select(Checkpoint.data).where(
                        Checkpoint.experiment_id == experiment_id,
                        Checkpoint.trial_index == trial,
                        Checkpoint.period == period,
                    )
                )
                if blob is not None:
                    out[trial] = bytes(blob)
        return out

    # -- tokens --------------------------------------------------------------------------------

    def add_token(self, token_hash: str, role: str, name: str | None = None) -> TokenRecord:
        with self._write() as s:
            row = ApiToken(token_hash=token_hash, role=role, name=name, created_at=utcnow())
            s.add(row)
            s.flush()
            return TokenRecord(row.id, row.role, row.name, row.created_at, None)

    def token_by_hash(self, token_hash: str) -> TokenRecord | None:
        with self._read() as s:
            row = s.scalar(select(ApiToken).where(ApiToken.token_hash == token_hash))
            if row is None:
                return None
            return TokenRecord(row.id, row.role, row.name, row.created_at, row.last_used_at)

    def touch_tokens(self, last_used: Mapping[int, datetime]) -> None:
        with self._write() as s:
            for token_id, when in last_used.items():
                s.execute(update(ApiToken).where(ApiToken.id == token_id).values(last_used_at=when))

    # -- studies (lab.study): a named set of ordinary experiments --------------------------------

    def create_study(
        self,
        study_json: Mapping[str, Any],
        members: Sequence[NewMember],
        *,
        name: str,
        code_version: str,
    ) -> tuple[StudyRecord, list[ExperimentRecord]]:
        """Insert a study and one queued experiment per member, in one transaction. A search's
        trials take positions 0, 1, … as they come (`add_study_member`); its members given
        here (baselines) follow them all."""
        first_position = MAX_SEARCH if study_json.get("search") is not None else 0
        with self._write() as s:
            row = Study(
                name=name,
                spec=json.dumps(study_json, sort_keys=True),
                created_at=utcnow(),
                code_version=code_version,
            )
            s.add(row)
            s.flush()
            exps = [
                _add_member(s, row.id, position, m, code_version)
                for position, m in enumerate(members, first_position)
            ]
            return self._study_record(s, row), exps

    def add_study_member(
        self, study_id: int, position: int, m: NewMember, code_version: str
    ) -> ExperimentRecord:
        """Queue one more experiment of a study (a search's next trial) at `position`."""
        with self._write() as s:
            return _add_member(s, study_id, position, m, code_version)

    def study_of_experiment(self, experiment_id: int) -> StudyRecord | None:
        """The study an experiment belongs to, if any."""
        with self._read() as s:
            study_id = s.scalar(
                select(StudyMember.study_id).where(StudyMember.experiment_id == experiment_id)
            )
            row = s.get(Study, study_id) if study_id is not None else None
            return self._study_record(s, row) if row is not None else None

    def live_studies(self) -> list[StudyRecord]:
        """The studies not cancelled, oldest first."""
        with self._read() as s:
            query = select(Study).where(Study.cancelled_at.is_(None)).order_by(Study.id)
            return [self._study_record(s, r) for r in s.scalars(query).all()]

    def cancel_study(self, study_id: int) -> None:
        with self._write() as s:
            row = s.get(Study, study_id)
            if row is not None and row.cancelled_at is None:
                row.cancelled_at = utcnow()

    def get_study(self, study_id: int) -> StudyRecord | None:
        with self._read() as s:
            row = s.get(Study, study_id)
            return self._study_record(s, row) if row is not None else None

    def list_studies(self, *, limit: int, offset: int) -> tuple[list[StudyRecord], int]:
        """A page of studies, newest first, and the total."""
        with self._read() as s:
            total = s.scalar(select(func.count()).select_from(Study)) or 0
            rows = s.scalars(
                select(Study).order_by(Study.id.desc()).limit(limit).offset(offset)
            ).all()
            return [self._study_record(s, r) for r in rows], int(total)

    def experiments_by_id(self, ids: Sequence[int]) -> dict[int, ExperimentRecord]:
        with self._read() as s:
            rows = s.scalars(select(Experiment).where(Experiment.id.in_(list(ids)))).all()
            return {r.id: ExperimentRecord.of(r) for r in rows}

    @staticmethod
    def _study_record(s: Session, row: Study) -> StudyRecord:
        members = s.scalars(
            select(StudyMember).where(StudyMember.study_id == row.id).order_by(StudyMember.position)
        ).all()
        return StudyRecord(
            id=row.id,
            name=row.name,
            spec_json=json.loads(row.spec),
            created_at=row.created_at,
            cancelled_at=row.cancelled_at,
            code_version=row.code_version,
            members=tuple(
                StudyMemberRecord(
                    label=m.label,
                    values=json.loads(m.axis_values),
                    baseline=m.baseline,
                    position=m.position,
                    experiment_id=m.experiment_id,
                )
                for m in members
            ),
        )


def _add_member(
    s: Session, study_id: int, position: int, m: NewMember, code_version: str
) -> ExperimentRecord:
    """Insert a queued experiment and its study_members row."""
    exp = _add_experiment(s, m.spec, "queued", m.name, m.preset, code_version, None)
    s.flush()
    s.add(
        StudyMember(
            study_id=study_id,
            position=position,
            experiment_id=exp.id,
            label=m.label,
            axis_values=json.dumps(dict(m.values)),
            baseline=m.baseline,
        )
    )
    s.flush()
    return ExperimentRecord.of(exp)


@dataclass(frozen=True)
class MemberInfo:
    """What a study says of one of its experiments."""

    label: str
    values: Mapping[str, Any]
    """Axis path → value (empty for a baseline)."""
    baseline: str | None
    """The preset name when it is a baseline."""


@dataclass(frozen=True)
class NewMember(MemberInfo):
    """One experiment of a study to insert."""

    spec: ExperimentSpec
    name: str
    preset: str | None


@dataclass(frozen=True)
class StudyMemberRecord(MemberInfo):
    position: int
    experiment_id: int | None
    """None once the experiment was deleted."""


@dataclass(frozen=True)
class StudyRecord:
    id: int
    name: str
    spec_json: dict[str, Any]
    created_at: datetime
    cancelled_at: datetime | None
    code_version: str
    members: tuple[StudyMemberRecord, ...]
