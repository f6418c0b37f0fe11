"""Where the live view gets experiments and checkpoints: one small protocol, three sources.

    source = HttpSource("http://127.0.0.1:8000", token=None)   # the backend's REST API
    source = MemorySource(exp, {0: {3: blob}}, name="local")      # blobs held in memory
    source = bundle_source(Path("run.npz"))                       # `alec run --save-checkpoint`

The live view never imports `backend`: it reads the same REST API the dashboard reads.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import httpx

from lab.spec import ExperimentSpec


@dataclass(frozen=True)
class ExperimentInfo:
    """One line of the experiment picker."""

    id: int
    name: str
    preset: str | None
    status: str
    trials: int

    @property
    def label(self) -> str:
        return f"#{self.id} {self.name} ({self.status})"


@dataclass(frozen=True)
class Rebuild:
    """Where the server stands in rebuilding an imported trial's checkpoints (by re-simulating
    it, comparing every period with the imported indicators)."""

    verification: str | None
    """resimulating, verified, mismatch; None: nothing to rebuild (not imported, or done)."""
    detail: str | None = None
    """A mismatch's first differing period and indicator."""
    periods_done: int = 0
    periods_total: int = 0
    steps_done: int = 0
    eta_seconds: float | None = None

    @property
    def running(self) -> bool:
        return self.verification == "resimulating"


class SourceError(RuntimeError):
    """The source could not answer (unreachable, refused, not found); the message says why."""


class CheckpointSource(Protocol):
    """What the live view reads. Periods are 0-based; a checkpoint of period p is the state at
    the end of period p (the trial continues at step (p + 1) · period)."""

    def experiments(self) -> list[ExperimentInfo]:
        """Experiments to pick from, newest first."""
        ...

    def experiment(self, experiment_id: int) -> ExperimentSpec:
        """The full, immutable spec of one experiment."""
        ...

    def checkpoints(self, experiment_id: int, trial: int) -> list[int]:
        """Periods of the trial with a stored checkpoint, ascending."""
        ...

    def checkpoint(self, experiment_id: int, trial: int, period: int) -> bytes:
        """The checkpoint blob of one trial × period."""
        ...

    def periods(self, experiment_id: int, trial: int) -> dict[int, dict[str, float]]:
        """The stored indicators of the trial: period -> indicator -> value."""
        ...

    def rebuild(self, experiment_id: int, trial: int) -> Rebuild:
        """Ask for a trial without checkpoints to be rebuilt (an imported trial, re-simulated
        by the server); asking again reports progress."""
        ...


class HttpSource:
    """The backend's REST API (`/api/experiments/...`), with an optional bearer token."""

    def __init__(
        self,
        base_url: str,
        token: str | None = None,
        timeout: float = 10.0,
        client: httpx.Client | None = None,
    ) -> None:
        """`client` replaces the HTTP client (e.g. FastAPI's TestClient in tests)."""
        self.base_url = base_url.rstrip("/")
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        if client is None:
            client = httpx.Client(base_url=self.base_url, timeout=timeout)
        client.headers.update(headers)
        self._client = client

    def close(self) -> None:
        self._client.close()

    def _get(self, path: str, **params: Any) -> httpx.Response:
        try:
            r = self._client.get(path, params=params or None)
        except httpx.HTTPError as e:
            raise SourceError(f"cannot reach the API at {self.base_url}: {e}") from e
        if r.status_code != 200:
            try:
                detail = r.json().get("detail", r.text)
            except ValueError:
                detail = r.text
            raise SourceError(f"GET {path}: {r.status_code} {detail}")
        return r

    def experiments(self) -> list[ExperimentInfo]:
        body = self._get("/api/experiments", limit=50, offset=0).json()
        return [_info(e) for e in body.get("data", body.get("items", []))]

    def experiment(self, experiment_id: int) -> ExperimentSpec:
        body = self._get(f"/api/experiments/{experiment_id}").json()
        return ExperimentSpec.model_validate(body["spec"])

    def checkpoints(self, experiment_id: int, trial: int) -> list[int]:
        body = self._get(f"/api/experiments/{experiment_id}/trials/{trial}/checkpoints").json()
        return sorted(int(p) for p in body["periods"])

    def checkpoint(self, experiment_id: int, trial: int, period: int) -> bytes:
        path = f"/api/experiments/{experiment_id}/trials/{trial}/checkpoints/{period}"
        return self._get(path).content

    def periods(self, experiment_id: int, trial: int) -> dict[int, dict[str, float]]:
        body = self._get(f"/api/experiments/{experiment_id}/trials/{trial}/periods").json()
        return {int(row["period"]): dict(row["values"]) for row in body["data"]}

    def rebuild(self, experiment_id: int, trial: int) -> Rebuild:
        path = f"/api/experiments/{experiment_id}/trials/{trial}/resimulate"
        try:
            r = self._client.post(path)
        except httpx.HTTPError as e:
            raise SourceError(f"cannot reach the API at {self.base_url}: {e}") from e
        if r.status_code not in (200, 202):
            raise SourceError(f"POST {path}: {r.status_code} {r.text[:200]}")
        body = r.json()
        progress = body.get("resimulation") or {}
        return Rebuild(
            verification=body.get("verification"),
            detail=body.get("verification_detail"),
            periods_done=int(progress.get("periods_done", 0)),
            periods_total=int(progress.get("periods_total", 0)),
            steps_done=int(progress.get("steps_done", 0)),
            eta_seconds=progress.get("eta_seconds"),
        )


def _info(e: Mapping[str, Any]) -> ExperimentInfo:
    spec = e.get("spec") or {}
    return ExperimentInfo(
        id=int(e["id"]),
        name=str(e.get("name") or f"experiment {e['id']}"),
        preset=e.get("preset"),
        status=str(e.get("status", "?")),
        trials=int(spec.get("trials", e.get("trials_total", 1))),
    )


@dataclass
class MemorySource:
    """One experiment whose checkpoints are held in memory (examples, tests, bundles)."""

    exp: ExperimentSpec
    blobs: dict[int, dict[int, bytes]]
    """trial -> period -> checkpoint blob."""
    indicators: dict[int, dict[int, dict[str, float]]] = field(default_factory=dict)
    """trial -> period -> indicator -> value (what the run recorded)."""
    name: str = "local run"
    experiment_id: int = 1

    def _check(self, experiment_id: int) -> None:
        if experiment_id != self.experiment_id:
            raise SourceError(f"no experiment {experiment_id} (only {self.experiment_id})")

    def experiments(self) -> list[ExperimentInfo]:
        return [ExperimentInfo(self.experiment_id, self.name, None, "local", self.exp.trials)]

    def experiment(self, experiment_id: int) -> ExperimentSpec:
        self._check(experiment_id)
        return self.exp

    def checkpoints(self, experiment_id: int, trial: int) -> list[int]:
        self._check(experiment_id)
        return sorted(self.blobs.get(trial, {}))

    def checkpoint(self, experiment_id: int, trial: int, period: int) -> bytes:
        self._check(experiment_id)
        try:
            return self.blobs[trial][period]
        except KeyError:
            raise SourceError(f"trial {trial} has no checkpoint of period {period}") from None

    def periods(self, experiment_id: int, trial: int) -> dict[int, dict[str, float]]:
        self._check(experiment_id)
        return dict(self.indicators.get(trial, {}))

    def rebuild(self, experiment_id: int, trial: int) -> Rebuild:
        self._check(experiment_id)
        return Rebuild(None)  # what is in memory is all there is


def bundle_source(path: Path) -> MemorySource:
    """A source over a bundle written by `alec run --save-checkpoint FILE` (`lab.bundle`)."""
    from lab.bundle import BundleError, load_bundle  # the runner: numba, torch (see live.server)
    from lab.runner import checkpoint_period

    try:
        bundle = load_bundle(path)
    except (OSError, BundleError) as e:
        raise SourceError(f"{path} is not an alec checkpoint bundle ({e})") from e
    blobs = {trial: {checkpoint_period(blob): blob} for trial, blob in bundle.checkpoints.items()}
    indicators = {trial: dict(enumerate(rows)) for trial, rows in bundle.periods.items()}
    return MemorySource(bundle.spec, blobs, indicators, name=f"{bundle.controller} · {path.name}")
