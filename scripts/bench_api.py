"""Benchmarks of the experiment service (run: `.venv/bin/python scripts/bench_api.py`).

1. Curves under load: GET /api/experiments/{id}/curves of a 100-trial × 60-period experiment
   (synthetic period results written straight through the store) from 20 concurrent httpx
   clients against a real `alec serve` (uvicorn) on loopback. Target: p95 < 50 ms.
2. Dispatcher + store overhead: trial-steps/s of `run_batch` alone vs the same experiment
   submitted through the API and run by the dispatcher on one local worker. Target: < 5 %.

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
        port = free_port()
        env = {
            **os.environ,
            "ALEC_DATABASE_URL": url,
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
                assert time.monotonic() < deadline, "server did not start"
                time.sleep(0.2)
            path = f"/api/experiments/{exp_id}/curves"
            t0 = time.perf_counter()
            first = httpx.get(base + path, timeout=30)
            first_ms = (time.perf_counter() - t0) * 1e3
            size = len(first.content)
            hammer(base, path, clients, clients * 5)  # warm-up
            lat = hammer(base, path, clients, requests)
            lat_t = hammer(base, path + "?trials=true", clients, requests // 4)
        finally:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=30)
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
        executor = LocalExecutor(workers=1)
        services = Services(settings, executor=executor)
        app = create_app(settings, services=services)
        with TestClient(app) as client:
            token = new_token()
            services.store.add_token(hash_token(token), "submit")
            h = {"Authorization": f"Bearer {token}"}
            body = {"preset": preset, "trials": trials, "period": period}
            assert services.dispatcher is not None
            counters = services.dispatcher.counters

            def dispatched(n_steps: int) -> tuple[float, float, float]:
                before = (counters.store_seconds, counters.worker_seconds)
                r = client.post("/api/experiments", json={**body, "steps": n_steps}, headers=h)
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
    ap.add_argument("--skip-curves", action="store_true")
    ap.add_argument("--skip-overhead", action="store_true")
    args = ap.parse_args()
    if not args.skip_curves:
        bench_curves(args.trials, args.periods, args.clients, args.requests)
    if not args.skip_overhead:
        bench_overhead(args.preset, args.run_trials, args.run_steps, args.run_period, args.reps)


if __name__ == "__main__":
    main()
