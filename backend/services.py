"""The server's long-lived objects: store, executor, dispatcher, broker, response cache."""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass, field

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
