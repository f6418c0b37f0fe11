"""Service settings: every knob is an `ALEC_*` environment variable (pydantic-settings)."""

from __future__ import annotations

import ipaddress
import os
from functools import cached_property
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict


def _cores() -> int:
    return os.cpu_count() or 1


class Settings(BaseSettings):
    """Configuration of `alec serve`; each field reads `ALEC_<FIELD>` (case-insensitive)."""

    model_config = SettingsConfigDict(
        env_prefix="ALEC_", extra="ignore", use_attribute_docstrings=True
    )

    data_dir: Path = Path("data")
    """Where the default SQLite database (`alec.db`) lives."""
    database_url: str | None = None
    """SQLAlchemy URL; default `sqlite:///<data_dir>/alec.db`. PostgreSQL:
    `postgresql+psycopg://user@host:5432/db`."""
    executor: Literal["local", "ray"] = "local"
    """Where trials run: a process pool on this machine, or a Ray cluster (`RAY_ADDRESS`)."""
    workers: Annotated[int, Field(ge=1, le=1024)] = Field(default_factory=_cores)
    """Worker processes (local) or concurrent batches (ray); default: the number of cores."""
    host: str = "127.0.0.1"
    """Interface the API binds to. Reads need a token unless this is a loopback address."""
    port: Annotated[int, Field(ge=1, le=65535)] = 8000
    """TCP port of the API."""
    checkpoint_every: Annotated[int, Field(ge=1, le=100_000)] = 1
    """Workers checkpoint every trial each this many periods (resume loses at most this many)."""
    keep_checkpoint_every: Annotated[int, Field(ge=1, le=100_000)] = 10
    """Besides the latest, keep the checkpoint of every K-th period (periods K-1, 2K-1, ...)
    for replay; the others are pruned as newer ones arrive."""
    max_attempts: Annotated[int, Field(ge=1, le=100)] = 3
    """Runs of a trial (first run + retries) before it is failed with the error recorded."""
    batch_size: Annotated[int, Field(ge=1, le=10_000)] = 10
    """Trials advanced in lockstep by one worker."""
    cors_origins: Annotated[list[str], NoDecode] = []
    """Origins allowed by CORS (comma-separated); empty (the default) keeps CORS closed."""
    live: bool = True
    """`alec serve` also starts the viser live view and proxies it at /live/."""
    live_port: Annotated[int, Field(ge=1, le=65535)] = 8081
    """Port of the viser live view (bound to loopback, reached through the API at /live/)."""
    max_body_bytes: Annotated[int, Field(ge=1024, le=2**31)] = 1 << 20
    """Largest request body of a write route (1 MiB; a full controller spec is ~5 KB): a
    larger one is a 413, refused from its Content-Length or as soon as the stream passes it."""
    max_import_bytes: Annotated[int, Field(ge=1024, le=2**33)] = 64 << 20
    """Largest results document `POST /api/experiments/import` takes (64 MiB; a paper-sized
    run of 100 trials × 60 periods is ~2 MB of JSON)."""
    allowed_hosts: Annotated[list[str], NoDecode] = []
    """While bound to loopback, requests must name a loopback host (localhost, *.localhost,
    127.0.0.0/8, ::1) or one of these (comma-separated) in their Host header, so that a web
    page cannot reach the open reads by DNS rebinding. Ignored off loopback."""
    metrics_public: bool = False
    """Serve /metrics without a token off loopback (on loopback it is always open)."""

    @field_validator("cors_origins", "allowed_hosts", mode="before")
    @classmethod
    def _split_origins(cls, value: object) -> object:
        if isinstance(value, str):
            return [o.strip() for o in value.split(",") if o.strip()]
        return value

    @cached_property
    def resolved_database_url(self) -> str:
        """`database_url`, or the SQLite file under `data_dir`."""
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.data_dir / 'alec.db').as_posix()}"

    @property
    def loopback_only(self) -> bool:
        """True when the API is reachable from this machine only (reads are then open)."""
        return is_loopback(self.host)


def is_loopback(host: str) -> bool:
    """Whether `host` names a loopback interface (127.0.0.0/8, ::1, localhost)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False
