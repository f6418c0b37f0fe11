"""The server's long-lived objects: store, executor, dispatcher, broker, response cache."""

from __future__ import annotations

import asyncio
import threading
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field

import anyio

from backend.broker import Broker
from backend.dispatcher import Dispatcher
from backend.executors import Executor, make_executor
from backend.settings import Settings
from backend.store import TERMINAL, ExperimentRecord, Store
from backend.versions import code_version

__all__ = ["ResponseCache", "Services", "code_version"]


@dataclass
class ResponseCache:
    """Serialized responses keyed by (route, experiment, variant), valid for one revision of
    the experiment (its stored period count and status). Small LRU."""

    size: int = 256
    _data: OrderedDict[tuple[object, ...], tuple[object, bytes]] = field(
        default_factory=OrderedDict
    )
    _lock: threading.Lock = field(default_factory=threading.Lock)
    _making: dict[tuple[object, ...], asyncio.Future[bytes]] = field(default_factory=dict)
    """Bodies being made (`get_or_make`), by (key, revision); event-loop side only."""

    def get(self, key: tuple[object, ...], revision: object) -> bytes | None:
        with self._lock:
            hit = self._data.get(key)
            if hit is None or hit[0] != revision:
                return None
            self._data.move_to_end(key)
            return hit[1]

    def put(self, key: tuple[object, ...], revision: object, body: bytes) -> None:
        with self._lock:
            self._data[key] = (revision, body)
            self._data.move_to_end(key)
            while len(self._data) > self.size:
                self._data.popitem(last=False)

    async def get_or_make(
        self, key: tuple[object, ...], revision: object, make: Callable[[], bytes]
    ) -> bytes:
        """The cached body, or `make()` run once in a worker thread however many requests
        ask for it meanwhile (every write makes a running experiment's bodies stale at once
        for all its readers: they wait for one computation instead of each doing it)."""
        body = self.get(key, revision)
        if body is not None:
            return body
        flight = (key, revision)
        pending = self._making.get(flight)
        if pending is not None:
            return await asyncio.shield(pending)
        future: asyncio.Future[bytes] = asyncio.get_running_loop().create_future()
        self._making[flight] = future
        try:
            body = await anyio.to_thread.run_sync(make)
        except BaseException as exc:
            future.set_exception(exc)
            future.exception()  # retrieved: the requests waiting get it, or nobody needs it
            raise
        finally:
            del self._making[flight]
        self.put(key, revision, body)
        future.set_result(body)
        return body


@dataclass
class FinishedExperiments:
    """Records of experiments in a terminal status: immutable until deleted (LRU)."""

    size: int = 1024
    _data: OrderedDict[int, ExperimentRecord] = field(default_factory=OrderedDict)
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def get(self, experiment_id: int) -> ExperimentRecord | None:
        with self._lock:
            rec = self._data.get(experiment_id)
            if rec is not None:
                self._data.move_to_end(experiment_id)
            return rec

    def remember(self, rec: ExperimentRecord) -> None:
        if rec.status not in TERMINAL:
            return
        with self._lock:
            self._data[rec.id] = rec
            while len(self._data) > self.size:
                self._data.popitem(last=False)

    def forget(self, experiment_id: int) -> None:
        with self._lock:
            self._data.pop(experiment_id, None)


@dataclass
class CurrentRecords:
    """Records of experiments still changing, each valid for the store generation it was read
    at (`Store.generation`): between two writes, readers of a running experiment share one
    read. Small LRU."""

    size: int = 256
    _data: OrderedDict[int, tuple[int, ExperimentRecord]] = field(default_factory=OrderedDict)
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def get(self, experiment_id: int, generation: int) -> ExperimentRecord | None:
        with self._lock:
            hit = self._data.get(experiment_id)
            return hit[1] if hit is not None and hit[0] == generation else None

    def put(self, generation: int, rec: ExperimentRecord) -> None:
        with self._lock:
            self._data[rec.id] = (generation, rec)
            self._data.move_to_end(rec.id)
            while len(self._data) > self.size:
                self._data.popitem(last=False)


class Services:
    """Everything the routes need; started by the app's lifespan (or by a test)."""

    def __init__(
        self, settings: Settings, *, executor: Executor | None = None, paused: bool = False
    ) -> None:
        self.settings = settings
        self.store = Store(settings.resolved_database_url)
        self._own_executor = executor is None
        self._executor = executor
        self._paused = paused
        self.broker = Broker()
        self.cache = ResponseCache()
        self.finished = FinishedExperiments()
        self.current = CurrentRecords()
        self.dispatcher: Dispatcher | None = None
        self.started = False

    @property
    def executor(self) -> Executor:
        assert self._executor is not None
        return self._executor

    def workers_ready(self) -> int | None:
        """Local workers done importing (None for executors without the notion)."""
        ready = getattr(self._executor, "ready_workers", None)
        return int(ready()) if callable(ready) else None

    def start(self) -> None:
        if self.started:
            return
        self.store.migrate()
        if self._executor is None:
            self._executor = make_executor(self.settings.executor, self.settings.workers)
        self.dispatcher = Dispatcher(
            self.store,
            self._executor,
            self.settings,
            self.broker,
            paused=self._paused,
            on_delete=self.finished.forget,
        )
        self.dispatcher.start()
        self.started = True

    def stop(self) -> None:
        if not self.started:
            return
        assert self.dispatcher is not None
        self.dispatcher.stop()
        if self._own_executor and self._executor is not None:
            self._executor.shutdown()
            self._executor = None
        self.store.dispose()
        self.started = False
