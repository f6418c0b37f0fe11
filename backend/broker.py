"""In-process publish/subscribe for progress events (dispatcher thread → SSE handlers)."""

from __future__ import annotations

import asyncio
import threading
from collections.abc import AsyncIterator
from dataclasses import dataclass, field
from typing import Any


@dataclass(eq=False)
class Subscription:
    """One SSE client's queue of events (the oldest are dropped when a client lags)."""

    experiment_id: int | None
    loop: asyncio.AbstractEventLoop
    queue: asyncio.Queue[dict[str, Any]] = field(default_factory=lambda: asyncio.Queue(256))

    def put(self, payload: dict[str, Any]) -> None:
        if self.queue.full():
            self.queue.get_nowait()
        self.queue.put_nowait(payload)

    async def __aiter__(self) -> AsyncIterator[dict[str, Any]]:
        while True:
            yield await self.queue.get()


class Broker:
    """Fan-out of event payloads; `publish` may be called from any thread."""

    def __init__(self) -> None:
        self._subs: set[Subscription] = set()
        self._lock = threading.Lock()

    def subscribe(self, experiment_id: int | None = None) -> Subscription:
        """Call from inside the event loop; `experiment_id=None` receives every event."""
        sub = Subscription(experiment_id, asyncio.get_running_loop())
        with self._lock:
            self._subs.add(sub)
        return sub

    def unsubscribe(self, sub: Subscription) -> None:
        with self._lock:
            self._subs.discard(sub)

    def publish(self, payload: dict[str, Any]) -> None:
        with self._lock:
            subs = list(self._subs)
        for sub in subs:
            mine = sub.experiment_id == payload.get("id") and payload.get("type") != "study"
            if sub.experiment_id is None or mine:
                try:
                    sub.loop.call_soon_threadsafe(sub.put, payload)
                except RuntimeError:  # the subscriber's loop is closed
                    self.unsubscribe(sub)
