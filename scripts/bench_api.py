"""Benchmarks of the experiment service (run: `.venv/bin/python scripts/bench_api.py`).

1. Curves under load: GET /api/experiments/{id}/curves of a 100-trial × 60-period experiment
   (synthetic period results written straight through the store) from 20 concurrent httpx
   clients against a real `alec serve` (uvicorn) on loopback. Target: p95 < 50 ms.
2. Dispatcher + store overhead: trial-steps/s of `run_batch` alone vs the same experiment
   submitted through the API and run by the dispatcher on one local worker. Target: < 5 %.
3. Reads under load (issue 16), on SQLite and on PostgreSQL: while a real experiment runs
   through the dispatcher (one local worker writing a batch event every period), 50 concurrent
   readers request the experiments list, one experiment and its curves (a completed
   100-trial × 60-period experiment and the running one). Reports requests/s, p50/p95/p99 and
   errors. Targets: SQLite p95 < 100 ms and p99 < 250 ms; PostgreSQL p95 < 150 ms.

Everything runs on this machine, against 127.0.0.1 only, with bounded request counts.
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from agent.presets import get_preset  # noqa: E402
from backend import analysis  # noqa: E402
from backend.store import PeriodRow, Store  # noqa: E402
from lab.spec import ExperimentSpec  # noqa: E402


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def pct(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q))


# -- 1. curves under load -------------------------------------------------------------------------


def seed_curves(store: Store, trials: int, periods: int) -> int:
    spec = ExperimentSpec(
        controller=get_preset("ebii"), trials=trials, steps=periods * 50_000, period=50_000
    )
    rec = store.create_experiment(spec, name="bench", preset="ebii", code_version="bench")
    rng = np.random.default_rng(0)
    for p in range(periods):
        rows = [
            PeriodRow(
                t,
                p,
                {
                    "reinforcement": float(rng.normal()),
                    "energy": float(rng.random()),
                    "distance": float(rng.random() * 3),
                    "distance_mm": float(rng.random() * 600),
                    "collisions": float(rng.integers(0, 40)),
                },
            )
            for t in range(trials)
        ]
        store.record_event(rec.id, rows, {}, range(trials) if p == periods - 1 else (), 10)
    return rec.id


def hammer(base: str, path: str, clients: int, requests: int) -> list[float]:
    """`clients` threads, each with its own keep-alive httpx.Client, sending `requests` GETs
    in all. (Sync httpx costs the client ~0.7 ms of CPU per request here, its async client
    ~1.9 ms: on two shared cores the load generator would otherwise starve the server.)"""
    latencies: list[float] = []
    lock = threading.Lock()
    per_client = requests // clients

    def one() -> None:
        mine = []
        with httpx.Client(base_url=base, timeout=30, trust_env=False) as client:
            for _ in range(per_client):
                t0 = time.perf_counter()
                r = client.get(path)
                mine.append(time.perf_counter() - t0)
                assert r.status_code == 200, r.text[:200]
        with lock:
            latencies.extend(mine)

    threads = [threading.Thread(target=one) for _ in range(clients)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return latencies


def bench_curves(trials: int, periods: int, clients: int, requests: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        url = f"sqlite:///{tmp}/alec.db"
        store = Store(url)
        store.migrate()
        exp_id = seed_curves(store, trials, periods)
        # the uncached path (store read + matrices + lab.stats + JSON), in this process
        cold = []
        for _ in range(10):
            t0 = time.perf_counter()
            rec = store.get_experiment(exp_id)
            assert rec is not None
            m = analysis.matrices(store.period_results_raw(exp_id), trials, periods)
            analysis.curves(m, with_trials=False)
            cold.append(time.perf_counter() - t0)
        store.dispose()
        with serving(url, tmp) as (base, _):
            path = f"/api/experiments/{exp_id}/curves"
            t0 = time.perf_counter()
            first = httpx.get(base + path, timeout=30)
            first_ms = (time.perf_counter() - t0) * 1e3
            size = len(first.content)
            hammer(base, path, clients, clients * 5)  # warm-up
            lat = hammer(base, path, clients, requests)
            lat_t = hammer(base, path + "?trials=true", clients, requests // 4)
    ms = [x * 1e3 for x in lat]
    ms_t = [x * 1e3 for x in lat_t]
    print(f"## curves: {trials} trials × {periods} periods, {clients} concurrent clients")
    print(f"uncached computation in-process: median {statistics.median(cold) * 1e3:.1f} ms")
    print(f"first request (cache miss, over HTTP): {first_ms:.1f} ms, body {size / 1e3:.0f} kB")
    print(
        f"{len(ms)} requests: p50 {pct(ms, 50):.1f} ms  p95 {pct(ms, 95):.1f} ms  "
        f"p99 {pct(ms, 99):.1f} ms  max {max(ms):.1f} ms  "
        f"({'PASS' if pct(ms, 95) < 50 else 'FAIL'} p95 < 50 ms)"
    )
    print(
        f"?trials=true, {len(ms_t)} requests: p50 {pct(ms_t, 50):.1f} ms  "
        f"p95 {pct(ms_t, 95):.1f} ms"
    )


# -- 2. dispatcher overhead ---------------------------------------------------------------------


def bench_overhead(preset: str, trials: int, steps: int, period: int, reps: int) -> None:
    """Alternate `run_batch` alone and the same experiment through the API + dispatcher +
    one worker, `reps` times each (the machine is shared: medians of interleaved runs)."""
    from fastapi.testclient import TestClient

    from backend.auth import hash_token, new_token
    from backend.executors import LocalExecutor
    from backend.main import create_app
    from backend.services import Services
    from backend.settings import Settings
    from lab.runner import run_batch

    spec = ExperimentSpec(controller=get_preset(preset), trials=trials, steps=steps, period=period)
    list(run_batch(spec.model_copy(update={"steps": period}), range(trials)))  # JIT warm-up

    def alone() -> float:
        t0 = time.perf_counter()
        for _ in run_batch(spec, range(trials)):
            pass
        return trials * steps / (time.perf_counter() - t0)

    with tempfile.TemporaryDirectory() as tmp:
        settings = Settings(database_url=f"sqlite:///{tmp}/alec.db", workers=1, batch_size=trials)
        executor = LocalExecutor(workers=1, niceness=0)  # as `alone`: the same priority
        services = Services(settings, executor=executor)
        app = create_app(settings, services=services)
        with TestClient(app, base_url="http://127.0.0.1") as client:  # a loopback Host
            token = new_token()
            services.store.add_token(hash_token(token), "submit")
            h = {"Authorization": f"Bearer {token}"}
            body = {"preset": preset, "trials": trials, "period": period}
            assert services.dispatcher is not None
            counters = services.dispatcher.counters

            def dispatched(n_steps: int) -> tuple[float, float, float]:
                before = (counters.store_seconds, counters.worker_seconds)
                r = client.post("/api/experiments", json={**body, "steps": n_steps}, headers=h)
                assert r.status_code == 201, r.text
                exp_id = r.json()["id"]
                while True:  # poll slowly: the span comes from the stored timestamps
                    rec = services.store.get_experiment(exp_id)
                    assert rec is not None
                    if rec.status == "completed":
                        break
                    assert rec.status in ("queued", "running"), rec.error
                    time.sleep(0.25)
                assert rec.started_at is not None and rec.finished_at is not None
                wall = (rec.finished_at - rec.started_at).total_seconds()
                store_s = counters.store_seconds - before[0]
                worker_s = counters.worker_seconds - before[1]
                return trials * n_steps / wall, store_s, trials * n_steps / max(worker_s, 1e-9)

            dispatched(period * 2)  # worker start-up and JIT warm-up
            runs = []
            for _ in range(reps):
                runs.append((alone(), *dispatched(steps)))
        executor.shutdown()
    a = statistics.median(r[0] for r in runs)
    d = statistics.median(r[1] for r in runs)
    store_ms = statistics.median(r[2] for r in runs) / (steps // period) * 1e3
    worker = statistics.median(r[3] for r in runs)
    overhead = 1 - d / a
    print(
        f"## dispatcher overhead: {preset}, {trials} trials × {steps:,} steps, period "
        f"{period:,} ({steps // period} batch events, checkpoint every period), "
        f"median of {reps} interleaved runs"
    )
    for i, r in enumerate(runs):
        print(f"  run {i}: alone {r[0]:,.0f}  dispatched {r[1]:,.0f} trial-steps/s")
    print(f"run_batch alone:        {a:,.0f} trial-steps/s")
    print(f"through the dispatcher: {d:,.0f} trial-steps/s (the worker's own rate {worker:,.0f})")
    print(f"store write per batch event: {store_ms:.2f} ms (overlapped with the worker)")
    print(f"overhead: {overhead * 100:.1f} % ({'PASS' if overhead < 0.05 else 'FAIL'} < 5 %)")


# -- 3. reads under load ------------------------------------------------------------------------

PG_URL = os.environ.get(
    "ALEC_TEST_POSTGRES_URL", "postgresql+psycopg://postgres@127.0.0.1:5432/test"
)
WRITER = {"preset": "random", "trials": 10, "steps": 50_000_000, "period": 2000, "seed": 7}
"""The experiment that writes during the reads: a batch event (10 period results and 10
checkpoints) every 2,000 steps, far more often than a paper-sized run writes."""


@contextmanager
def postgres_database() -> Iterator[str | None]:
    """A fresh PostgreSQL database (dropped afterwards), or None when there is no server."""
    from sqlalchemy import create_engine, text
    from sqlalchemy.engine import make_url

    try:
        admin = create_engine(PG_URL, isolation_level="AUTOCOMMIT")
        with admin.connect() as conn:
            conn.execute(text("select 1"))
    except Exception as exc:
        print(f"(PostgreSQL at {PG_URL} is unreachable: {type(exc).__name__}; skipped)")
        yield None
        return
    name = f"alec_bench_{uuid.uuid4().hex[:10]}"
    with admin.connect() as conn:
        conn.execute(text(f'CREATE DATABASE "{name}"'))
    try:
        yield make_url(PG_URL).set(database=name).render_as_string(hide_password=False)
    finally:
        with admin.connect() as conn:
            conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()


@contextmanager
def serving(url: str, tmp: str) -> Iterator[tuple[str, str]]:
    """`alec serve` on `url` with one worker; yields (base URL, a submit token)."""
    from backend.auth import hash_token, new_token

    store = Store(url)
    store.migrate()
    token = new_token()
    store.add_token(hash_token(token), "submit")
    store.dispose()
    port = free_port()
    env = {
        **os.environ,
        "ALEC_DATABASE_URL": url,
        "ALEC_DATA_DIR": tmp,
        "ALEC_PORT": str(port),
        "ALEC_WORKERS": "1",
        "ALEC_LIVE": "false",
    }
    proc = subprocess.Popen(
        [sys.executable, "-m", "cli.main", "serve"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
        cwd=ROOT,
    )
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 120
        while True:  # up, and its worker done importing (it would compete for the CPU)
            try:
                h = httpx.get(f"{base}/healthz", timeout=2).json()
                if h["workers_ready"] == h["workers"]:
                    break
            except (httpx.HTTPError, ValueError, KeyError):
                pass
            assert proc.poll() is None and time.monotonic() < deadline, "server did not start"
            time.sleep(0.2)
        yield base, token
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=30)


def read_mix(
    base: str, paths: list[str], clients: int, rounds: int
) -> tuple[dict[str, list[float]], int, float]:
    """`clients` threads (own keep-alive client each), each requesting every path `rounds`
    times, the paths in a per-client rotation. Returns latencies per path, errors, wall time."""
    per_path: dict[str, list[float]] = {p: [] for p in paths}
    errors = 0
    lock = threading.Lock()
    start = threading.Barrier(clients + 1)

    def one(k: int) -> None:
        nonlocal errors
        mine: dict[str, list[float]] = {p: [] for p in paths}
        bad = 0
        order = paths[k % len(paths) :] + paths[: k % len(paths)]
        with httpx.Client(base_url=base, timeout=30, trust_env=False) as client:
            start.wait()
            for _ in range(rounds):
                for path in order:
                    t0 = time.perf_counter()
                    try:
                        ok = client.get(path).status_code == 200
                    except httpx.HTTPError:
                        ok = False
                    mine[path].append(time.perf_counter() - t0)
                    bad += not ok
        with lock:
            for p, v in mine.items():
                per_path[p].extend(v)
            errors += bad

    threads = [threading.Thread(target=one, args=(k,)) for k in range(clients)]
    for t in threads:
        t.start()
    start.wait()
    t0 = time.perf_counter()
    for t in threads:
        t.join()
    return per_path, errors, time.perf_counter() - t0


def bench_reads_on(
    label: str, url: str, clients: int, rounds: int, limits: tuple[float, float | None]
) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        store = Store(url)
        store.migrate()
        done_id = seed_curves(store, 100, 60)
        store.dispose()
        with serving(url, tmp) as (base, token):
            h = {"Authorization": f"Bearer {token}"}
            r = httpx.post(f"{base}/api/experiments", json=WRITER, headers=h, timeout=30)
            run_id = r.json()["id"]
            deadline = time.monotonic() + 120
            while httpx.get(f"{base}/api/experiments/{run_id}").json()["periods_done"] < 10:
                assert time.monotonic() < deadline, "the writing experiment did not start"
                time.sleep(0.2)
            paths = [
                "/api/experiments",
                f"/api/experiments/{done_id}",
                f"/api/experiments/{done_id}/curves",
                f"/api/experiments/{run_id}",
                f"/api/experiments/{run_id}/curves",
            ]
            read_mix(base, paths, clients, 2)  # warm-up
            before = httpx.get(f"{base}/api/experiments/{run_id}").json()["periods_done"]
            per_path, errors, wall = read_mix(base, paths, clients, rounds)
            after = httpx.get(f"{base}/api/experiments/{run_id}").json()
            # The same load on the cheapest route: what this machine allows right now.
            ceil, _, ceil_wall = read_mix(base, ["/healthz"], clients, rounds * len(paths))
            httpx.post(f"{base}/api/experiments/{run_id}/cancel", headers=h, timeout=30)
    ms = [x * 1e3 for v in per_path.values() for x in v]
    p95, p99 = pct(ms, 95), pct(ms, 99)
    ok95 = p95 < limits[0] and (limits[1] is None or p99 < limits[1])
    want = f"p95 < {limits[0]} ms" + (f", p99 < {limits[1]} ms" if limits[1] else "")
    print(
        f"{label}: {len(ms)} requests by {clients} readers in {wall:.1f} s = "
        f"{len(ms) / wall:,.0f} req/s; p50 {pct(ms, 50):.1f} ms  p95 {p95:.1f} ms  "
        f"p99 {p99:.1f} ms  max {max(ms):.1f} ms; errors {errors}  "
        f"({'PASS' if ok95 and not errors else 'FAIL'} {want}, no errors)"
    )
    print(
        f"  meanwhile the writer stored {after['periods_done'] - before} trial-periods "
        f"({after['status']}, {after['periods_done']} in all)"
    )
    hz = [x * 1e3 for x in ceil["/healthz"]]
    print(
        f"  ceiling, GET /healthz by the same readers: {len(hz) / ceil_wall:,.0f} req/s, "
        f"p95 {pct(hz, 95):.1f} ms; the reads reach "
        f"{len(ms) / wall / (len(hz) / ceil_wall) * 100:.0f} % of its rate"
    )
    for path, v in per_path.items():
        pm = [x * 1e3 for x in v]
        shown = path.replace(str(done_id), "DONE").replace(str(run_id), "RUNNING")
        p50, p95, p99 = (pct(pm, q) for q in (50, 95, 99))
        print(f"  {shown:<34} p50 {p50:6.1f}  p95 {p95:6.1f}  p99 {p99:6.1f} ms")


def bench_reads(clients: int, rounds: int, sqlite: bool, postgres: bool) -> None:
    print(
        f"## reads under load: {clients} concurrent readers while an experiment writes "
        f"({WRITER['preset']}, {WRITER['trials']} trials, a batch event every "
        f"{WRITER['period']:,} steps, one worker)"
    )
    if sqlite:
        with tempfile.TemporaryDirectory() as tmp:
            bench_reads_on("SQLite", f"sqlite:///{tmp}/alec.db", clients, rounds, (100, 250))
    if postgres:
        with postgres_database() as pg:
            if pg is not None:
                bench_reads_on("PostgreSQL", pg, clients, rounds, (150, None))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--periods", type=int, default=60)
    ap.add_argument("--clients", type=int, default=20)
    ap.add_argument("--requests", type=int, default=2000)
    ap.add_argument("--preset", default="ebii")
    ap.add_argument("--run-trials", type=int, default=4)
    ap.add_argument("--run-steps", type=int, default=60_000)
    ap.add_argument("--run-period", type=int, default=1000)
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--readers", type=int, default=50)
    ap.add_argument("--rounds", type=int, default=8, help="each reader's passes over the paths")
    ap.add_argument("--skip-curves", action="store_true")
    ap.add_argument("--skip-overhead", action="store_true")
    ap.add_argument("--skip-reads", action="store_true")
    ap.add_argument("--skip-postgres", action="store_true")
    args = ap.parse_args()
    if not args.skip_reads:
        bench_reads(args.readers, args.rounds, True, not args.skip_postgres)
    if not args.skip_curves:
        bench_curves(args.trials, args.periods, args.clients, args.requests)
    if not args.skip_overhead:
        bench_overhead(args.preset, args.run_trials, args.run_steps, args.run_period, args.reps)


if __name__ == "__main__":
    main()
